"""Writers: Cdm -> KVN text, Cdm -> XML text, and the ordered layout both share (also used for
JSON).

Values are written in the standard's units (SI in the model converted back; the original text is
reused where the model still holds the value read, so km values round-trip exactly). Keys sent as
NaN are written as NaN, optional keys sent empty are written empty. Comments are written at the
start of their section (KVN: after `OBJECT = ...` for object metadata), which the reader maps back
to the same section.
"""

from __future__ import annotations

from datetime import datetime

import numpy as np

from rmm.cdm.keywords import (
    COV_KEYS,
    ROW_KEYS,
    SPECS,
    XYZ_KEYS,
    Spec,
)
from rmm.cdm.times import format_time

_ORDER = {p: [s for s in SPECS.values() if s.part == p] for p in "HRMD"}


def _tri(n: int):
    return [(i, j) for i in range(n) for j in range(i + 1)]


_POS6 = dict(zip(COV_KEYS, _tri(6), strict=True))
_POSX = dict(zip(XYZ_KEYS, _tri(6), strict=True))
_POS9 = dict(zip(COV_KEYS + ROW_KEYS["CDRG"] + ROW_KEYS["CSRP"] + ROW_KEYS["CTHR"], _tri(9),
                 strict=True))


def _std(section, spec: Spec, si: float) -> float:
    """SI value -> value in the standard unit (the text read, if the model still holds it)."""
    if spec.factor == 1.0:
        return si
    raw = section._raw.get(spec.keyword)
    if raw is not None:
        try:
            v = float(raw)
            if v * spec.factor == si:
                return v
        except ValueError:
            pass
    return si / spec.factor


def _array_value(section, spec: Spec, data_rows: tuple[str, ...]):
    kw = spec.keyword
    d = section.__dict__
    if spec.group == "relsv":
        vec = d["relative_position_rtn"] if spec.index < 3 else d["relative_velocity_rtn"]
        return None if vec is None else float(vec[spec.index % 3])
    if spec.group == "state":
        return float(d["state"][spec.index])
    if spec.group == "cov":
        m = d["covariance_rtn"]
        return None if m is None else float(m[_POS6[kw]])
    if spec.group == "cov9":
        m = d["covariance_rtn_9x9"]
        if m is None or kw.split("_")[0] not in data_rows:
            return None
        return float(m[_POS9[kw]])
    if spec.group == "xyz":
        m = d["covariance_xyz"]
        return None if m is None else float(m[_POSX[kw]])
    return None


def section_entries(section, part: str) -> list[tuple[str, str, object, str | None]]:
    """[(group, keyword, value in standard unit, unit)] of one section in the standard's order.

    value: str ("" for an optional key sent empty), int, list of int (COLLISION_PERCENTILE),
    float (math.nan for a key sent as NaN) or datetime."""
    out = []
    d = section.__dict__
    nan = section._nan
    empty = section._empty
    rows = d.get("covariance_extra_rows", ())
    for spec in _ORDER[part]:
        kw = spec.keyword
        if spec.index >= 0 or spec.group in ("cov", "cov9", "xyz"):
            v = _array_value(section, spec, rows)
            if v is None:
                continue
            if spec.factor != 1.0:
                v = _std(section, spec, v)
        else:
            v = d.get(spec.attr)
            if v is None:
                if kw in nan:
                    out.append((spec.group, kw, float("nan"), spec.unit))
                elif kw in empty:  # sent empty: written back empty, without a unit
                    out.append((spec.group, kw, "", None))
                continue
            if spec.type == "float":
                v = _std(section, spec, v)
        out.append((spec.group, kw, v, spec.unit))
    if part == "D":
        for name, value in d.get("user_defined", {}).items():
            out.append(("ud", "USER_DEFINED_" + name, value, None))
    return out


def layout(cdm) -> list[tuple[str, str, list[str], list]]:
    """[(section name, part code, comments, entries)] for header, relative, object1/2 meta+data."""
    out = [("header", "H", cdm.header.comment, section_entries(cdm.header, "H")),
           ("relative", "R", cdm.relative.comment, section_entries(cdm.relative, "R"))]
    for name in ("object1", "object2"):
        seg = getattr(cdm, name)
        out.append((name, "M", seg.metadata.comment, section_entries(seg.metadata, "M")))
        out.append((name, "D", seg.data.comment, section_entries(seg.data, "D")))
    return out


def value_text(v) -> str:
    if isinstance(v, float):
        if v != v:
            return "NaN"
        return repr(v)
    if isinstance(v, datetime):
        return format_time(v)
    if isinstance(v, np.generic):
        return repr(v.item())
    if isinstance(v, list):
        return " ".join(str(x) for x in v)
    return str(v)


def to_kvn(cdm) -> str:
    """The CDM as KVN text (wide key column, standard units in brackets)."""
    lines = [f"{'CCSDS_CDM_VERS':<35}= {cdm.header.version}"]
    for _name, part, comments, entries in layout(cdm):
        if part == "M":
            obj = entries[0]
            lines.append(f"{obj[1]:<35}= {value_text(obj[2])}")
            entries = entries[1:]
        lines.extend(f"COMMENT {c}".rstrip() for c in comments)
        for _g, kw, v, unit in entries:
            text = value_text(v)
            lines.append(f"{kw:<35}= {text} [{unit}]" if unit else f"{kw:<35}= {text}".rstrip())
    return "\n".join(lines) + "\n"


_CONTAINER = {"relsv": "relativeStateVector", "od": "odParameters",
              "add": "additionalParameters", "state": "stateVector", "cov": "covarianceMatrix",
              "cov9": "covarianceMatrix", "xyz": "XYZCovariance", "sig3": "sig3EigVec3Covariance",
              "ud": "userDefinedParameters"}


def _xml_entries(out: list[str], entries, indent: str) -> None:
    from xml.sax.saxutils import escape, quoteattr  # stdlib, but it imports urllib.request

    open_c = None
    for group, kw, v, unit in entries:
        c = _CONTAINER.get(group)
        if c != open_c:
            if open_c:
                out.append(f"{indent}</{open_c}>")
            if c:
                out.append(f"{indent}<{c}>")
            open_c = c
        pad = indent + ("  " if c else "")
        text = escape(value_text(v))
        if group == "ud":
            out.append(f"{pad}<USER_DEFINED parameter={quoteattr(kw[13:])}>{text}</USER_DEFINED>")
        elif unit:
            out.append(f'{pad}<{kw} units="{escape(unit)}">{text}</{kw}>')
        else:
            out.append(f"{pad}<{kw}>{text}</{kw}>")
    if open_c:
        out.append(f"{indent}</{open_c}>")


def _xml_comments(out: list[str], comments: list[str], indent: str) -> None:
    from xml.sax.saxutils import escape

    out.extend(f"{indent}<COMMENT>{escape(c)}</COMMENT>" for c in comments)


def to_xml(cdm) -> str:
    """The CDM as CCSDS XML text (units as attributes)."""
    from xml.sax.saxutils import escape  # imports urllib.request: only when XML is written

    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<cdm id="CCSDS_CDM_VERS" version="{escape(cdm.header.version)}">']
    lay = layout(cdm)
    _, _, comments, entries = lay[0]
    out.append("  <header>")
    _xml_comments(out, comments, "    ")
    _xml_entries(out, entries, "    ")
    out.append("  </header>")
    out.append("  <body>")
    _, _, comments, entries = lay[1]
    out.append("    <relativeMetadataData>")
    _xml_comments(out, comments, "      ")
    _xml_entries(out, entries, "      ")
    out.append("    </relativeMetadataData>")
    for k in (2, 4):
        out.append("    <segment>")
        _, _, comments, entries = lay[k]
        out.append("      <metadata>")
        _xml_comments(out, comments, "        ")
        _xml_entries(out, entries, "        ")
        out.append("      </metadata>")
        _, _, comments, entries = lay[k + 1]
        out.append("      <data>")
        _xml_comments(out, comments, "        ")
        _xml_entries(out, entries, "        ")
        out.append("      </data>")
        out.append("    </segment>")
    out.append("  </body>")
    out.append("</cdm>")
    return "\n".join(out) + "\n"


__all__ = ["to_kvn", "to_xml", "layout", "section_entries", "value_text"]
