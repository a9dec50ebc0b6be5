"""The one builder: token stream (from either lexer) -> validated Cdm model.

Every rule and every message lives here, so KVN and XML inputs are judged alike. Errors are CdmError
`FILE:LINE: KEYWORD: what is wrong`; with lenient=True unknown keywords, non-standard enumeration
values, CDM 2.0 keywords in a 1.0 message and incompatible units become warnings (same format).

Comments: in KVN a COMMENT belongs to the section of the next keyword, except before `OBJECT = ...`
(and at the end of the file), where it belongs to the section before (CARA puts `COMMENT HBR = ...`
at the end of the relative section). In XML a comment belongs to the element that holds it.
"""

from __future__ import annotations

import math
import re

import numpy as np

from rmm.cdm import tokens as T
from rmm.cdm.keywords import (
    COV_KEYS,
    ENUMS,
    EXTRA_ROWS,
    PART_NAMES,
    RELSV_KEYS,
    ROW_KEYS,
    SPECS,
    STATE_KEYS,
    VERSION_KEY,
    XYZ_KEYS,
    scalar_specs,
)
from rmm.cdm.model import Cdm, Data, Header, Metadata, ObjectSegment, Relative
from rmm.cdm.times import parse_time
from rmm.cdm.units import convert_factor, describe, normalise
from rmm.errors import CdmError

VERSIONS = ("1.0", "2.0")
CONTAINERS = frozenset({
    "header", "body", "relativeMetadataData", "relativeStateVector", "segment", "metadata", "data",
    "odParameters", "additionalParameters", "stateVector", "covarianceMatrix", "RTNCovariance",
    "XYZCovariance", "sig3EigVec3Covariance", "additionalCovMetadata", "userDefinedParameters",
})
_CONTAINER_PART = {"header": "H", "relativeMetadataData": "R", "metadata": "M", "data": "D"}
_MANDATORY = {p: [s for s in scalar_specs(p) if s.mandatory] for p in "HRMD"}
_BAD_CHARS = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")
_HBR = re.compile(r"^HBR\s*[=:]\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
                  r"\s*(?:\[\s*(\w+)\s*\])?", re.IGNORECASE)
_INF = (math.inf, -math.inf)


def comment_hbr(comments: list[str]) -> float | None:
    """HBR [m] from a CARA-style comment `HBR = 10 [m]` (km converted; no unit means m)."""
    for text in comments:
        if text[:3].upper() != "HBR":
            continue
        m = _HBR.match(text)
        if m:
            value = float(m.group(1)) * (1e3 if (m.group(2) or "").lower() == "km" else 1.0)
            if math.isfinite(value):
                return value
    return None


def _cov_index(keys: list[str], n: int, axes_rows: int):
    """Index arrays (i, j) of lower-triangle keys listed row by row."""
    ii, jj = [], []
    for i in range(axes_rows):
        for j in range(i + 1):
            ii.append(i)
            jj.append(j)
    return np.array(ii[: len(keys)]), np.array(jj[: len(keys)])


_I6, _J6 = _cov_index(COV_KEYS, 21, 6)
_ALL9 = COV_KEYS + ROW_KEYS["CDRG"] + ROW_KEYS["CSRP"] + ROW_KEYS["CTHR"]
_I9, _J9 = _cov_index(_ALL9, 45, 9)


class _Part:
    """Values of one section while it is being read."""

    __slots__ = ("code", "label", "vals", "arr", "raw", "nan", "seen", "comment", "line")

    def __init__(self, code: str, label: str, line: int):
        self.code = code
        self.label = label
        self.vals: dict = {}
        self.arr: dict = {}
        self.raw: dict = {}
        self.nan: set = set()
        self.seen: dict = {}
        self.comment: list = []
        self.line = line


class Builder:
    def __init__(self, name: str, lenient: bool, warnings: list[str], xml: bool):
        self.name = name
        self.lenient = lenient
        self.warnings = warnings
        self.xml = xml
        self.version: str | None = None
        self.header: _Part | None = None
        self.relative: _Part | None = None
        self.segments: list[tuple[_Part, _Part]] = []
        self.last: _Part | None = None
        self.pending: list[str] = []
        self.last_line = 1
        self.user_defined: list[dict] = [{}, {}]

    # -- messages -------------------------------------------------------------------------------
    def error(self, line: int | None, key: str | None, reason: str):
        raise CdmError(reason, file=self.name, line=line, key=key)

    def complain(self, line: int, key: str, reason: str, note: str = "") -> None:
        """An error in strict mode, a warning (with `note` added) with lenient=True."""
        if not self.lenient:
            self.error(line, key, reason)
        self.warn(line, key, reason + note)

    def warn(self, line: int, key: str, reason: str) -> None:
        self.warnings.append(f"{self.name}:{line}: {key}: {reason}")

    # -- the stream -----------------------------------------------------------------------------
    def run(self, tokens) -> Cdm:
        key = self.key
        for tok in tokens:
            kind = tok[0]
            if kind == 0:
                key(tok[1], tok[2], tok[3], tok[4])
            elif kind == 1:
                self.pending.append(tok[2])
                self.last_line = tok[4]
            elif kind == 3:
                self.flush(self.last)
            elif kind == 2 and tok[1] not in CONTAINERS:
                self.complain(tok[4], tok[1], "unexpected element with child elements")
        return self.finish()

    def flush(self, part: _Part | None) -> None:
        if self.pending and part is not None:
            part.comment.extend(self.pending)
            self.pending = []

    def part_for(self, spec, kw: str, value: str, line: int) -> _Part:
        code = spec.part
        if code == "H":
            if self.relative is not None or self.segments:
                self.error(line, kw, "header keyword after the header")
            if self.header is None:
                self.header = _Part("H", "header", line)
            return self.header
        if code == "R":
            if self.segments:
                self.error(line, kw, f"relative-section keyword inside the "
                                     f"{self.segments[-1][0].label.split()[0]} segment")
            if self.relative is None:
                self.relative = _Part("R", "relative metadata/data", line)
            return self.relative
        if kw == "OBJECT":
            return self.new_segment(value, line)
        if not self.segments:
            self.error(line, kw, "object keyword before OBJECT = OBJECT1")
        meta, data = self.segments[-1]
        return meta if code == "M" else data

    def new_segment(self, value: str, line: int) -> _Part:
        which = value.strip().upper()
        n = len(self.segments)
        if which not in ("OBJECT1", "OBJECT2"):
            self.error(line, "OBJECT", f"{value!r} is not OBJECT1 or OBJECT2")
        if which == "OBJECT2" and n == 0:
            self.error(line, "OBJECT", "OBJECT2 before OBJECT1")
        if which == "OBJECT1" and n >= 1:
            self.error(line, "OBJECT", "second OBJECT1 segment")
        if which == "OBJECT2" and n >= 2:
            self.error(line, "OBJECT", "second OBJECT2 segment")
        meta = _Part("M", f"{which} metadata", line)
        data = _Part("D", f"{which} data", line)
        self.segments.append((meta, data))
        return meta

    def key(self, kw: str, value: str, unit: str | None, line: int) -> None:
        self.last_line = line
        spec = SPECS.get(kw)
        if spec is None:
            self.other_key(kw, value, unit, line)
            return
        if self.version is None:
            self.error(line, VERSION_KEY, f"must be the first keyword (found {kw})")
        part = self.part_for(spec, kw, value, line)
        if self.pending:
            if kw == "OBJECT" and not self.xml:
                self.flush(self.last)
            self.flush(part)
        self.last = part
        first = part.seen.get(kw)
        if first is not None:
            self.error(line, kw, f"duplicate keyword (first at line {first})")
        part.seen[kw] = line
        if spec.v2 and self.version == "1.0":
            self.complain(line, kw, "CDM 2.0 keyword in a CCSDS_CDM_VERS = 1.0 message")
        if not value:
            if spec.mandatory or spec.index >= 0 or spec.group in ("cov", "cov9", "xyz"):
                self.error(line, kw, "empty value")
            return
        typ = spec.type
        if typ == "float":
            self.float_key(spec, part, kw, value, unit, line)
            return
        if unit:
            if typ == "str" and not self.xml:
                value = f"{value} [{unit}]"
            else:
                self.complain(line, kw, f"unit [{unit}] given for a keyword without unit")
        if typ == "str":
            if _BAD_CHARS.search(value):
                self.error(line, kw, "control character or line break in the value")
            part.vals[spec.attr] = value
        elif typ == "time":
            try:
                part.vals[spec.attr] = parse_time(value)
            except ValueError as exc:
                self.error(line, kw, str(exc))
        elif typ == "int":
            if value.lower() == "nan":
                part.nan.add(kw)
                return
            try:
                if "_" in value:
                    raise ValueError
                part.vals[spec.attr] = int(value)
            except ValueError:
                self.error(line, kw, f"{value!r} is not an integer")
        else:
            allowed = ENUMS[typ]
            if value.upper() not in allowed:
                self.complain(line, kw, f"{value!r} is not one of {', '.join(sorted(allowed))}")
            if _BAD_CHARS.search(value):
                self.error(line, kw, "control character or line break in the value")
            part.vals[spec.attr] = value

    def float_key(self, spec, part: _Part, kw: str, value: str, unit: str | None,
                  line: int) -> None:
        try:
            v = float(value)
        except ValueError:
            self.error(line, kw, f"{value!r} is not a number")
        if v != v:
            if spec.mandatory or spec.index >= 0 or spec.group in ("cov", "cov9", "xyz"):
                self.error(line, kw, "NaN is not allowed for this keyword")
            part.nan.add(kw)
            return
        if v in _INF or "_" in value:
            self.error(line, kw, f"{value!r} is not a finite number")
        std = spec.unit
        exact = True
        if unit and unit != std:
            exact = False
            given = normalise(unit)
            if given[:1] == "[":
                self.complain(line, kw, f"unterminated unit bracket [{given[1:]}",
                              f"; value taken in {std}" if std else "")
                given = std or ""
            if given != std and given:
                f = convert_factor(given, std)
                if f is None:
                    self.complain(line, kw, f"unit [{unit}] is not {describe(std)}",
                                  f"; value taken in {std}" if std else "")
                else:
                    self.warn(line, kw, f"unit [{unit}] converted to {std}: "
                                        f"{value} {unit} = {v * f!r} {std}")
                    v *= f
        if spec.factor != 1.0:
            if exact:
                part.raw[kw] = value
            v *= spec.factor
        if spec.index >= 0 or spec.group in ("cov", "cov9", "xyz"):
            part.arr[kw] = v
        else:
            part.vals[spec.attr] = v

    def other_key(self, kw: str, value: str, unit: str | None, line: int) -> None:
        if kw == VERSION_KEY:
            if self.version is not None:
                self.error(line, kw, "duplicate keyword")
            if self.header is not None:
                self.error(line, kw, "must be the first keyword")
            if value not in VERSIONS:
                self.error(line, kw, f"unsupported version {value!r} (expected 1.0 or 2.0)")
            self.version = value
            self.header = _Part("H", "header", line)
            self.flush(self.header)
            self.last = self.header
            return
        if self.version is None:
            self.error(line, VERSION_KEY, f"must be the first keyword (found {_clip(kw)})")
        if kw.startswith("USER_DEFINED_") and len(kw) > 13:
            if not self.segments:
                self.complain(line, kw, "USER_DEFINED parameter outside an object segment",
                              "; ignored")
                return
            if self.version == "1.0":
                self.complain(line, kw, "CDM 2.0 keyword in a CCSDS_CDM_VERS = 1.0 message")
            data = self.segments[-1][1]
            name = kw[13:]
            if kw in data.seen:
                self.error(line, kw, f"duplicate keyword (first at line {data.seen[kw]})")
            if _BAD_CHARS.search(value) or not name.replace("_", "").isalnum():
                self.error(line, kw, "bad USER_DEFINED name or value")
            data.seen[kw] = line
            self.user_defined[len(self.segments) - 1][name] = value
            self.flush(data)
            self.last = data
            return
        self.complain(line, _clip(kw), "unknown keyword", "; ignored")

    # -- the end: mandatory keys, arrays, the model ----------------------------------------------
    def finish(self) -> Cdm:
        self.flush(self.last)
        end = self.last_line
        if self.version is None:
            self.error(1, VERSION_KEY,
                       "missing: not a CDM (first line must be CCSDS_CDM_VERS = 1.0)")
        header = self.header
        assert header is not None
        self.check_mandatory(header, "H")
        if self.relative is None:
            line = self.segments[0][0].line if self.segments else end
            self.error(line, "TCA", "mandatory keyword missing from relative metadata/data")
        rel = self.relative
        self.check_mandatory(rel, "R")
        if len(self.segments) < 2:
            which = "OBJECT1" if not self.segments else "OBJECT2"
            self.error(end, "OBJECT", f"{which} segment missing")
        rvals = dict(rel.vals)
        rvals["comment"] = rel.comment
        pos = self.vector(rel, RELSV_KEYS[:3])
        vel = self.vector(rel, RELSV_KEYS[3:])
        rvals["relative_position_rtn"] = pos
        rvals["relative_velocity_rtn"] = vel
        relative = Relative.fast(rvals, rel.raw, frozenset(rel.nan))
        hvals = dict(header.vals)
        hvals["version"] = self.version
        hvals["comment"] = header.comment
        segs = [self.segment(i, m, d, rel.comment) for i, (m, d) in enumerate(self.segments)]
        return Cdm.fast({"header": Header.fast(hvals, header.raw, frozenset(header.nan)),
                         "relative": relative, "object1": segs[0], "object2": segs[1]})

    def check_mandatory(self, part: _Part, code: str) -> None:
        vals, seen = part.vals, part.seen
        for s in _MANDATORY[code]:
            if s.attr not in vals and s.keyword not in seen:
                self.error(part.line, s.keyword, f"mandatory keyword missing from {part.label}")

    def vector(self, part: _Part, keys: list[str]):
        arr = part.arr
        got = [arr.get(k) for k in keys]
        if got[0] is None and got[1] is None and got[2] is None:
            return None
        for k, v in zip(keys, got, strict=True):
            if v is None:
                self.error(part.line, k, f"missing from {part.label} "
                                         f"(the other components of the vector are given)")
        return np.array(got)

    def matrix(self, part: _Part, keys: list[str], what: str, required: bool):
        arr = part.arr
        got = [arr.get(k) for k in keys]
        if not required and all(v is None for v in got):
            return None
        for k, v in zip(keys, got, strict=True):
            if v is None:
                self.error(part.line, k, f"{what} keyword missing from {part.label}")
        m = np.zeros((6, 6))
        m[_I6, _J6] = got
        m[_J6, _I6] = got
        return m

    def segment(self, i: int, meta: _Part, data: _Part, rel_comments: list[str]):
        self.check_mandatory(meta, "M")
        self.check_mandatory(data, "D")
        arr = data.arr
        state = [arr.get(k) for k in STATE_KEYS]
        for k, v in zip(STATE_KEYS, state, strict=True):
            if v is None:
                self.error(data.line, k, f"state vector keyword missing from {data.label}")
        dvals = dict(data.vals)
        dvals["state"] = np.array(state)
        dvals["comment"] = data.comment
        cov = self.matrix(data, COV_KEYS, "covariance", self.version == "1.0")
        dvals["covariance_rtn"] = cov
        rows = []
        for row in EXTRA_ROWS:
            keys = ROW_KEYS[row]
            if any(k in arr for k in keys):
                for k in keys:
                    if k not in arr:
                        self.error(data.line, k, f"covariance keyword missing from {data.label} "
                                                 f"(row {row} is partly given)")
                rows.append(row)
        if rows:
            if cov is None:
                self.error(data.line, "CR_R", f"covariance keyword missing from {data.label} "
                                              f"(the {rows[0]} row needs the 6x6 covariance)")
            m9 = np.zeros((9, 9))
            got = [arr.get(k, 0.0) for k in _ALL9]
            m9[_I9, _J9] = got
            m9[_J9, _I9] = got
            dvals["covariance_rtn_9x9"] = m9
            dvals["covariance_extra_rows"] = tuple(rows)
        alt = (meta.vals.get("alt_cov_type") or "").upper()
        dvals["covariance_xyz"] = self.matrix(data, XYZ_KEYS, "XYZ covariance", alt == "XYZ")
        if self.user_defined[i]:
            dvals["user_defined"] = self.user_defined[i]
        own = comment_hbr(meta.comment + data.comment)
        dvals["comment_hbr"] = own if own is not None else comment_hbr(rel_comments)
        mvals = dict(meta.vals)
        mvals["comment"] = meta.comment
        return ObjectSegment.fast({
            "metadata": Metadata.fast(mvals, meta.raw, frozenset(meta.nan)),
            "data": Data.fast(dvals, data.raw, frozenset(data.nan)),
        })


def _clip(text: str) -> str:
    """A keyword as it may appear in a message: printable, at most 40 characters."""
    text = "".join(c if c.isprintable() else "?" for c in text[:40])
    return text or "?"


def build(tokens, *, name: str, lenient: bool, warnings: list[str], xml: bool) -> Cdm:
    return Builder(name, lenient, warnings, xml).run(tokens)


__all__ = ["build", "comment_hbr", "PART_NAMES", "T"]
