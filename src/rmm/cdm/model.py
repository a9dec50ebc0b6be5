"""The CDM as pydantic models. Values are SI (m, m/s, m², kg, s); degrees and % stay as given.

Cdm.header (Header): version ("1.0"/"2.0"), comment, creation_date, originator, message_for,
    message_id, classification.
Cdm.relative (Relative): comment, tca, miss_distance, relative_speed,
    relative_position_rtn (3,) [m], relative_velocity_rtn (3,) [m/s], collision_probability, ...:
    one snake_case attribute per relative keyword (conjunction_id, collision_max_probability, ...).
Cdm.object1 / Cdm.object2 (ObjectSegment): .metadata (Metadata) and .data (Data).
  Metadata: comment, object ("OBJECT1"/"OBJECT2"), object_designator, ..., ref_frame, ...
  Data: comment; the OD and additional parameter keywords (time_lastob_start, area_pc, hbr, ...);
    state (6,) [m, m/s] in metadata.ref_frame (the CDM gives km and km/s);
    covariance_rtn (6,6) or None; covariance_rtn_9x9 (9,9) or None (rows absent from the message
    are zero; covariance_extra_rows names the present ones, e.g. ("CDRG",));
    covariance_xyz (6,6) or None (CDM 2.0 ALT_COV_TYPE = XYZ, in ALT_COV_REF_FRAME);
    user_defined {NAME: text} (USER_DEFINED_NAME / <USER_DEFINED parameter="NAME">);
    comment_hbr [m] or None (CARA "COMMENT HBR = 10 [m]" in the segment, else the relative
    section's).
Array keywords also have read-only attributes in SI: relative.relative_position_r, data.x [m],
data.x_dot [m/s], data.cr_r, data.cdrg_drg, data.cx_x, ... (None when absent).
Optional keywords absent from the message are None. An optional numeric keyword sent as `NaN`
(CARA does) is None too; the writers send it back as NaN (the model remembers which keys were NaN).
An optional keyword sent with an empty value is None as well and is written back empty.
relative.collision_percentile is a list of integers (CDM 2.0: `COLLISION_PERCENTILE = 50 51 52`).
RECOMMENDED_OD_SPAN / ACTUAL_OD_SPAN are in seconds (the CDM gives days), APOAPSIS_ALTITUDE /
PERIAPSIS_ALTITUDE in m (CDM: km), LEAD_TIME_REQD_BEFORE_TCA in s (CDM: hours).
"""

from __future__ import annotations

import math
import re
from datetime import datetime
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, create_model

from rmm.cdm.keywords import COV_KEYS, RELSV_KEYS, ROW_KEYS, STATE_KEYS, XYZ_KEYS, scalar_specs

_new = object.__new__
_setattr = object.__setattr__
_set_fields_set = BaseModel.__dict__["__pydantic_fields_set__"].__set__
_set_extra = BaseModel.__dict__["__pydantic_extra__"].__set__
_set_private = BaseModel.__dict__["__pydantic_private__"].__set__
_PY_TYPE = {"str": str, "float": float, "int": int, "intlist": list[int], "time": datetime}


class _Section(BaseModel):
    """Base: numpy fields allowed; equality compares arrays by value."""

    model_config = ConfigDict(arbitrary_types_allowed=True, defer_build=True)
    _raw: dict = PrivateAttr(default_factory=dict)    # keyword -> value text in the standard unit
    _nan: frozenset = PrivateAttr(default=frozenset())  # keywords sent as NaN
    _empty: frozenset = PrivateAttr(default=frozenset())  # optional keywords sent empty

    def __eq__(self, other: object) -> bool:
        if type(self) is not type(other):
            return NotImplemented
        for name in type(self).model_fields:
            a, b = self.__dict__.get(name), other.__dict__.get(name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or a.shape != b.shape or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return self._nan == other._nan and self._empty == other._empty

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def fast(cls, values: dict[str, Any], raw: dict | None = None,
             nan: frozenset = frozenset(), empty: frozenset = frozenset()):
        """Build without re-validation (the builder has validated every value already)."""
        obj = _new(cls)
        d = cls._defaults.copy()  # type: ignore[attr-defined]
        d.update(values)
        _setattr(obj, "__dict__", d)
        # the slots pydantic keeps beside __dict__, set through their descriptors (no __setattr__)
        _set_fields_set(obj, set(values))
        _set_extra(obj, None)
        _set_private(obj, {"_raw": raw or {}, "_nan": nan, "_empty": empty})
        return obj


def _fields(part: str) -> dict[str, Any]:
    fields: dict[str, Any] = {}
    for s in scalar_specs(part):
        typ = _PY_TYPE.get(s.type, str)
        fields[s.attr] = (typ, ...) if s.mandatory else (typ | None, None)
    return fields


def _make(name: str, part: str, base: type, doc: str) -> type:
    model = create_model(name, __base__=base, __doc__=doc, **_fields(part))
    model._defaults = {n: f.default for n, f in model.model_fields.items()  # type: ignore
                       if not f.is_required() and f.default_factory is None}
    return model


class _HeaderBase(_Section):
    version: str
    comment: list[str] = Field(default_factory=list)


class _RelativeBase(_Section):
    comment: list[str] = Field(default_factory=list)
    relative_position_rtn: np.ndarray | None = None
    relative_velocity_rtn: np.ndarray | None = None


class _MetadataBase(_Section):
    comment: list[str] = Field(default_factory=list)


class _DataBase(_Section):
    comment: list[str] = Field(default_factory=list)
    state: np.ndarray
    covariance_rtn: np.ndarray | None = None
    covariance_rtn_9x9: np.ndarray | None = None
    covariance_extra_rows: tuple[str, ...] = ()
    covariance_xyz: np.ndarray | None = None
    user_defined: dict[str, str] = Field(default_factory=dict)
    comment_hbr: float | None = None


Header = _make("Header", "H", _HeaderBase, "CDM header (CCSDS_CDM_VERS is `version`).")
Relative = _make("Relative", "R", _RelativeBase, "Relative metadata/data, SI.")
Metadata = _make("Metadata", "M", _MetadataBase, "Object metadata.")
Data = _make("Data", "D", _DataBase, "Object data, SI; state in m and m/s.")


class ObjectSegment(_Section):
    metadata: Metadata  # type: ignore[valid-type]
    data: Data  # type: ignore[valid-type]

    @property
    def comment_hbr(self) -> float | None:
        return self.data.comment_hbr


class Cdm(_Section):
    """A Conjunction Data Message. See the module docstring for the attributes."""

    header: Header  # type: ignore[valid-type]
    relative: Relative  # type: ignore[valid-type]
    object1: ObjectSegment
    object2: ObjectSegment

    @property
    def comment_hbr(self) -> float | None:
        """Pair HBR [m] from CARA-style comments: relative section, else object 1, else object 2."""
        hbr = _own_hbr(self.relative.comment)
        if hbr is not None:
            return hbr
        for seg in (self.object1, self.object2):
            hbr = _own_hbr(seg.metadata.comment + seg.data.comment)
            if hbr is not None:
                return hbr
        return None


for _m in (ObjectSegment, Cdm):
    _m._defaults = {}  # type: ignore[attr-defined]


def _own_hbr(comments: list[str]) -> float | None:
    return comment_hbr(comments)


_HBR = re.compile(r"^HBR\s*[=:]\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
                  r"\s*(?:\[\s*(\w+)\s*\])?", re.IGNORECASE)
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


def _element(field: str, index, row: str | None = None):
    def get(self):
        arr = getattr(self, field)
        if arr is None or (row is not None and row not in self.covariance_extra_rows):
            return None
        return float(arr[index])
    return property(get, doc=f"{field}[{index}] (SI), read-only")


def _add_keyword_properties() -> None:
    """One read-only snake_case attribute per array keyword too: relative.relative_position_r,
    data.x (m), data.x_dot (m/s), data.cr_r, data.cdrg_r, data.cx_x, ... (SI, None if absent)."""
    tri = [(i, j) for i in range(9) for j in range(i + 1)]
    for k, kw in enumerate(RELSV_KEYS):
        field = "relative_position_rtn" if k < 3 else "relative_velocity_rtn"
        setattr(Relative, kw.lower(), _element(field, k % 3))
    for k, kw in enumerate(STATE_KEYS):
        setattr(Data, kw.lower(), _element("state", k))
    for kw, ij in zip(COV_KEYS, tri, strict=False):
        setattr(Data, kw.lower(), _element("covariance_rtn", ij))
    rows9 = ROW_KEYS["CDRG"] + ROW_KEYS["CSRP"] + ROW_KEYS["CTHR"]
    for kw, ij in zip(rows9, tri[21:], strict=True):
        setattr(Data, kw.lower(), _element("covariance_rtn_9x9", ij, kw.split("_")[0]))
    for kw, ij in zip(XYZ_KEYS, tri, strict=False):
        setattr(Data, kw.lower(), _element("covariance_xyz", ij))


_add_keyword_properties()
