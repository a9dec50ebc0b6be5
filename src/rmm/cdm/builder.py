"""The one builder: token stream (from either lexer) -> validated Cdm model.

Every rule and every message lives here, so KVN and XML inputs are judged alike. Errors are CdmError
`FILE:LINE: KEYWORD: what is wrong`; with lenient=True unknown keywords, non-standard enumeration
values, CDM 2.0 keywords in a 1.0 message and incompatible units become warnings (same format).
Read in both modes, as Orekit reads them: an empty value of an optional keyword (absent, with a
warning, and written back empty; an empty mandatory value is an error) and CDM 2.0's
COLLISION_PERCENTILE as a list of integers.

Comments: in KVN a COMMENT belongs to the section of the next keyword, except before `OBJECT = ...`
(and at the end of the file), where it belongs to the section before (CARA puts `COMMENT HBR = ...`
at the end of the relative section). In XML a comment belongs to the element that holds it.
"""

from __future__ import annotations

import math
import re
from itertools import repeat

import numpy as np

from rmm.cdm import tokens
from rmm.cdm.keywords import (
    COV_KEYS,
    ENUMS,
    EXTRA_ROWS,
    RELSV_KEYS,
    ROW_KEYS,
    SPECS,
    STATE_KEYS,
    VERSION_KEY,
    XYZ_KEYS,
    scalar_specs,
)
from rmm.cdm.model import Cdm, Data, Header, Metadata, ObjectSegment, Relative, comment_hbr
from rmm.cdm.times import fast_time, parse_time
from rmm.cdm.units import convert_factor, describe, normalise
from rmm.errors import CdmError

# the hot loop compares token kinds with literals: 0 KEY, 1 COMMENT, 2 SECTION_START, 3 SECTION_END
assert (tokens.KEY, tokens.COMMENT, tokens.SECTION_START, tokens.SECTION_END) == (0, 1, 2, 3)
VERSIONS = ("1.0", "2.0")
CONTAINERS = frozenset({
    "header", "body", "relativeMetadataData", "relativeStateVector", "segment", "metadata", "data",
    "odParameters", "additionalParameters", "stateVector", "covarianceMatrix", "RTNCovariance",
    "XYZCovariance", "sig3EigVec3Covariance", "additionalCovMetadata", "userDefinedParameters",
})
_CONTAINER_PART = {"header": "H", "relativeMetadataData": "R", "metadata": "M", "data": "D"}
_MANDATORY = {p: [s for s in scalar_specs(p) if s.mandatory] for p in "HRMD"}
_BAD_CHARS = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")
_INF = (math.inf, -math.inf)


_ALL9 = COV_KEYS + ROW_KEYS["CDRG"] + ROW_KEYS["CSRP"] + ROW_KEYS["CTHR"]
_ALL_ROW_KEYS = frozenset(_ALL9[21:])


def _sym_index(n: int) -> np.ndarray:
    """(n, n) positions in the row-by-row lower-triangle list: m = np.array(values)[index]."""
    return np.array([[max(i, j) * (max(i, j) + 1) // 2 + min(i, j) for j in range(n)]
                     for i in range(n)])


_SYM6 = _sym_index(6)
_SYM9 = _sym_index(9)


def _fast_entry(spec):
    """(code, part, attr, unit, factor, nan_ok, allowed) for the builder's inline path.

    code: 1 number, 2 number with a unit factor (km, d, ...), 3 number in an array (state,
    covariance, relative vector), 4 the same with a factor, 5 text, 6 enumeration, 7 time,
    8 integer. Array numbers are stored under their keyword, the others under their attribute."""
    array = spec.index >= 0 or spec.group in ("cov", "cov9", "xyz")
    if spec.type == "float":
        code = (3 if array else 1) + (spec.factor != 1.0)
    else:
        code = {"str": 5, "time": 7, "int": 8}.get(spec.type, 6)
    nan_ok = code in (1, 2, 8) and not spec.mandatory   # optional numbers may be sent as NaN
    return (code, spec.part, spec.keyword if array else spec.attr, spec.unit, spec.factor,
            nan_ok, ENUMS.get(spec.type))


# the inline tables: for a 1.0 message the CDM 2.0 keywords take the reference path (a warning
# or an error); before the version is known, every keyword does
FAST = {kw: _fast_entry(spec) for kw, spec in SPECS.items() if spec.type != "intlist"}
FAST_V1 = {kw: e for kw, e in FAST.items() if not SPECS[kw].v2}


class _Part:
    """Values of one section while it is being read."""

    __slots__ = ("code", "label", "vals", "arr", "raw", "nan", "empty", "seen", "comment", "line")

    def __init__(self, code: str, label: str, line: int):
        self.code = code
        self.label = label
        self.vals: dict = {}
        self.arr: dict = {}
        self.raw: dict = {}
        self.nan: set = set()
        self.empty: set = set()  # optional keywords given with an empty value
        self.seen: dict = {}
        self.comment: list = []
        self.line = line


class Builder:
    def __init__(self, name: str, lenient: bool, warnings: list[str], xml: bool,
                 inline: bool = True):
        self.inline = inline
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
        self.cur: dict[str, _Part] = {}   # the parts a keyword may go to without a transition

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
        """Consume the tokens. The common case (a known keyword, in its section, first seen, in the
        standard unit, a plain number / text / calendar time) is handled inline; everything else,
        including every error and warning, goes through `key`, the reference path."""
        key = self.key
        cur = self.cur
        table = {} if not self.inline else FAST_V1 if self.version == "1.0" else FAST
        fast_get = table.get
        pending = self.pending
        last = self.last
        if not isinstance(tokens, list):
            tokens = list(tokens)
        for kind, kw, value, unit, line in tokens:
            if kind == 0:
                f = fast_get(kw)
                if f is not None:
                    part = cur.get(f[1])
                    if part is not None and (unit is None or unit == f[3]):
                        seen = part.seen
                        if kw not in seen:
                            if pending:  # comments before it: to this part or the one before
                                self.last = last
                                self.flush_for_key(kw, part)
                                pending = self.pending
                            code = f[0]
                            if code <= 4:
                                try:
                                    v = float(value)
                                except ValueError:
                                    v = None
                                if v is not None and v - v == 0.0 and "_" not in value:
                                    if code == 3:
                                        part.arr[f[2]] = v
                                    elif code == 1:
                                        part.vals[f[2]] = v
                                    else:
                                        part.raw[kw] = value
                                        (part.arr if code == 4 else part.vals)[f[2]] = v * f[4]
                                    seen[kw] = line
                                    last = part
                                    continue
                                if v != v and f[5]:
                                    part.nan.add(kw)
                                    seen[kw] = line
                                    last = part
                                    continue
                            elif code == 5:
                                if value and (value.isprintable() or not _BAD_CHARS.search(value)):
                                    part.vals[f[2]] = value
                                    seen[kw] = line
                                    last = part
                                    continue
                            elif code == 7:
                                t = fast_time(value)
                                if t is not None:
                                    part.vals[f[2]] = t
                                    seen[kw] = line
                                    last = part
                                    continue
                            elif code == 6:
                                if value.upper() in f[6] and value.isprintable():
                                    part.vals[f[2]] = value
                                    seen[kw] = line
                                    last = part
                                    continue
                            elif value == "NaN":
                                part.nan.add(kw)
                                seen[kw] = line
                                last = part
                                continue
                            elif "_" not in value and value[-1:].isdigit():
                                try:
                                    part.vals[f[2]] = int(value)
                                    seen[kw] = line
                                    last = part
                                    continue
                                except ValueError:
                                    pass
                self.last = last
                key(kw, value, unit, line)
                last = self.last
                cur = self.cur
                pending = self.pending
                if self.inline:
                    fast_get = (FAST_V1 if self.version == "1.0" else FAST).get
            elif kind == 1:
                pending.append((value, unit))
            elif kind == 3:
                self.flush(last)
                pending = self.pending
            elif kind == 2 and kw not in CONTAINERS:
                self.complain(line, kw, "unexpected element with child elements")
        self.last = last
        self.last_line = next((t[4] for t in reversed(tokens) if t[0] <= 1), 1)
        return self.finish()

    def flush(self, part: _Part | None) -> None:
        """Pending comments to `part` (end of the file or of an XML section)."""
        if self.pending and part is not None:
            part.comment.extend(text for text, _hint in self.pending)
            self.pending = []

    def flush_for_key(self, kw: str, part: _Part) -> None:
        """Pending comments before keyword `kw` of `part`: a comment with a section hint (XML: the
        section that holds it) goes to `part` if it is that section, else to the section before;
        without a hint (KVN) to `part`, except before OBJECT, where it closes the section before."""
        last = self.last or part
        for text, hint in self.pending:
            if hint is None:
                target = last if kw == "OBJECT" else part
            else:
                target = part if hint == part.code else last
            target.comment.append(text)
        self.pending = []

    def part_for(self, spec, kw: str, value: str, line: int) -> _Part:
        code = spec.part
        if code == "H":
            if self.relative is not None or self.segments:
                self.error(line, kw, "header keyword after the header")
            if self.header is None:
                self.header = _Part("H", "header", line)
                self.cur = {"H": self.header}
            return self.header
        if code == "R":
            if self.segments:
                self.error(line, kw, f"relative-section keyword inside the "
                                     f"{self.segments[-1][0].label.split()[0]} segment")
            if self.relative is None:
                self.relative = _Part("R", "relative metadata/data", line)
                self.cur = {"R": self.relative}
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
        self.cur = {"M": meta, "D": data}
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
            self.flush_for_key(kw, part)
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
            # an optional keyword: absent, as Orekit reads it (its issue 1319); written back empty
            part.empty.add(kw)
            self.warn(line, kw, "empty value of an optional keyword: taken as absent")
            return
        typ = spec.type
        if typ == "float":
            self.float_key(spec, part, kw, value, unit, line)
            return
        if unit:
            if typ == "str" and not self.xml:  # KVN text with brackets, e.g. "SAT [A]"
                value = f"{value} {unit}" if unit[:1] == "[" else f"{value} [{unit}]"
            else:
                self.complain(line, kw, f"unit [{unit}] given for a keyword without unit")
        if typ == "str":
            if not value.isprintable() and _BAD_CHARS.search(value):
                self.error(line, kw, "control character or line break in the value")
            part.vals[spec.attr] = value
        elif typ == "time":
            try:
                part.vals[spec.attr] = parse_time(value)
            except ValueError as exc:
                self.error(line, kw, str(exc))
        elif typ == "intlist":  # CDM 2.0 COLLISION_PERCENTILE = 50 51 52 (Orekit issue 940)
            try:
                if "_" in value:
                    raise ValueError
                part.vals[spec.attr] = [int(x) for x in value.split()]
            except ValueError:
                self.error(line, kw, f"{value!r} is not an integer or a list of integers")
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
            if not value.isprintable() and _BAD_CHARS.search(value):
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
            self.cur = {"H": self.header}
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
            if (not value.isprintable() and _BAD_CHARS.search(value)
                    or not name.replace("_", "").isalnum()):
                self.error(line, kw, "bad USER_DEFINED name or value")
            data.seen[kw] = line
            self.user_defined[len(self.segments) - 1][name] = value
            if self.pending:
                self.flush_for_key(kw, data)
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
        rvals = rel.vals  # the parts end here: no copies (fast() copies)
        rvals["comment"] = rel.comment
        pos = self.vector(rel, RELSV_KEYS[:3])
        vel = self.vector(rel, RELSV_KEYS[3:])
        rvals["relative_position_rtn"] = pos
        rvals["relative_velocity_rtn"] = vel
        relative = Relative.fast(rvals, rel.raw, frozenset(rel.nan), frozenset(rel.empty))
        hvals = header.vals
        hvals["version"] = self.version
        hvals["comment"] = header.comment
        segs = [self.segment(i, m, d, rel.comment) for i, (m, d) in enumerate(self.segments)]
        return Cdm.fast({"header": Header.fast(hvals, header.raw, frozenset(header.nan),
                                               frozenset(header.empty)),
                         "relative": relative, "object1": segs[0], "object2": segs[1]})

    def check_mandatory(self, part: _Part, code: str) -> None:
        vals, seen = part.vals, part.seen
        for s in _MANDATORY[code]:
            if s.attr not in vals and s.keyword not in seen:
                self.error(part.line, s.keyword, f"mandatory keyword missing from {part.label}")

    def vector(self, part: _Part, keys: list[str]):
        got = list(map(part.arr.get, keys))
        if got.count(None) == len(got):
            return None
        if None in got:
            k = keys[got.index(None)]
            self.error(part.line, k, f"missing from {part.label} "
                                     f"(the other components of the vector are given)")
        return np.array(got)

    def matrix(self, part: _Part, keys: list[str], what: str, required: bool):
        if not required and part.arr.keys().isdisjoint(keys):
            return None
        got = list(map(part.arr.get, keys))
        if None in got:
            k = keys[got.index(None)]
            self.error(part.line, k, f"{what} keyword missing from {part.label}")
        return np.array(got)[_SYM6]

    def segment(self, i: int, meta: _Part, data: _Part, rel_comments: list[str]):
        self.check_mandatory(meta, "M")
        self.check_mandatory(data, "D")
        arr = data.arr
        state = list(map(arr.get, STATE_KEYS))
        if None in state:
            k = STATE_KEYS[state.index(None)]
            self.error(data.line, k, f"state vector keyword missing from {data.label}")
        dvals = data.vals
        dvals["state"] = np.array(state)
        dvals["comment"] = data.comment
        cov = self.matrix(data, COV_KEYS, "covariance", self.version == "1.0")
        dvals["covariance_rtn"] = cov
        keys_given = arr.keys()
        if not keys_given.isdisjoint(_ALL_ROW_KEYS):
            rows = []
            for row in EXTRA_ROWS:
                keys = ROW_KEYS[row]
                if not keys_given.isdisjoint(keys):
                    for k in keys:
                        if k not in arr:
                            self.error(data.line, k, f"covariance keyword missing from "
                                                     f"{data.label} (row {row} is partly given)")
                    rows.append(row)
            if cov is None:
                self.error(data.line, "CR_R", f"covariance keyword missing from {data.label} "
                                              f"(the {rows[0]} row needs the 6x6 covariance)")
            got = list(map(arr.get, _ALL9, repeat(0.0, len(_ALL9))))
            dvals["covariance_rtn_9x9"] = np.array(got)[_SYM9]
            dvals["covariance_extra_rows"] = tuple(rows)
        alt = (meta.vals.get("alt_cov_type") or "").upper()
        dvals["covariance_xyz"] = self.matrix(data, XYZ_KEYS, "XYZ covariance", alt == "XYZ")
        if self.user_defined[i]:
            dvals["user_defined"] = self.user_defined[i]
        own = comment_hbr(meta.comment + data.comment)
        dvals["comment_hbr"] = own if own is not None else comment_hbr(rel_comments)
        mvals = meta.vals
        mvals["comment"] = meta.comment
        return ObjectSegment.fast({
            "metadata": Metadata.fast(mvals, meta.raw, frozenset(meta.nan), frozenset(meta.empty)),
            "data": Data.fast(dvals, data.raw, frozenset(data.nan), frozenset(data.empty)),
        })


def _clip(text: str) -> str:
    """A keyword as it may appear in a message: printable, at most 40 characters."""
    text = "".join(c if c.isprintable() else "?" for c in text[:40])
    return text or "?"


def build(tokens, *, name: str, lenient: bool, warnings: list[str], xml: bool,
          inline: bool = True) -> Cdm:
    """The Cdm of a token stream. inline=False sends every keyword through the reference path
    (the tests check both give the same model, errors and warnings)."""
    return Builder(name, lenient, warnings, xml, inline).run(tokens)


__all__ = ["build", "comment_hbr", "Builder"]
