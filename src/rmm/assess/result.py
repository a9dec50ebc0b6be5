"""What an assessment says: the result dataclasses (`Assessment` and its parts) and their JSON.

`Assessment.to_json()` is what `rmm assess --json` prints and `rmm batch` stores;
`Assessment.from_json` reads it back (the batch reports rebuild their assessments from it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, is_dataclass
from typing import Any

import numpy as np


@dataclass
class PcResult:
    """Probabilities of collision by method; None where a method was not run or does not apply."""

    foster: float | None = None  # Aida eq. 1, exact 2-D integral
    chan: float | None = None  # Chan eqs. 1-3, analytic cross-check (series, slight bias)
    max: float | None = None  # the maximum Pc that applies (max_method)
    max_method: str | None = None  # "alfano" (covariance scaling, Aida eqs. 2-3) or "frisbee"
    alfano_max: float | None = None
    alfano_k2: float | None = None  # scale factor k² of the maximum (Aida eq. 3)
    dilution_side: bool | None = None  # the actual covariance is larger than the worst-case one
    frisbee_max: float | None = None  # one object without covariance
    nc3d: float | None = None  # min(Nc, 1) of the curvilinear 3-D Nc when converged (rmm.risk.nc3d)
    nc3d_nc: float | None = None  # Nc, the expected number of collisions (also when not converged)
    nc3d_cartesian: float | None = None  # rmm 0.1's Cartesian 3-D Pc (validity.nc3d_cartesian)
    montecarlo: float | None = None  # equinoctial two-body Monte Carlo (Assessment.montecarlo)
    montecarlo_ci95: list[float] | None = None
    montecarlo_samples: int | None = None
    montecarlo_hits: int | None = None
    recommended: float | None = None  # the number the risk level and the alert use
    recommended_method: str | None = None  # foster, foster_unvalidated, frisbee_max, nc3d, montecarlo
    recommended_reason: str | None = None  # why (rmm.risk.multistep)
    unavailable_reason: str | None = None  # why no 2-D Pc was computed


@dataclass
class ObjectSummary:
    label: str  # "OBJECT1" / "OBJECT2"
    designator: str | None = None
    name: str | None = None
    international_designator: str | None = None
    object_type: str | None = None
    ref_frame: str | None = None
    covariance_method: str | None = None
    maneuverable: str | None = None
    has_covariance: bool | None = None
    hbr_m: float | None = None


@dataclass
class Encounter2D:
    """The encounter-plane quantities the Pc was computed from (after any repair)."""

    miss_xy_m: list[float]
    cov_xy_m2: list[list[float]]
    sigma_major_m: float
    sigma_minor_m: float
    angle_deg: float  # major axis from the plane's x axis (≈ object 1 radial), degrees
    mahalanobis: float


@dataclass
class Nc3dSummary:
    """What an analyst checks of the curvilinear 3-D Nc (rmm.risk.nc3d.Nc3dResult); times in s
    from the CDM's TCA."""

    window: str  # initial window: "coppola" (CARA method 3.0) or "segment" (method 3.5)
    converged: bool
    reason: str | None = None  # why not converged
    pc: float | None = None
    nc: float | None = None
    peak_s: float | None = None  # peak collision rate (TpeakConj)
    conjunction_s: list[float | None] | None = None  # [TaConj, TbConj]
    segment_s: list[float | None] | None = None  # encounter segment [T_A, T_B]
    segment_found: bool | None = None  # False: CARA's -+P/2 fallback
    coppola_s: list[float | None] | None = None  # Coppola's linear bounds [tau0, tau1]
    grid_s: list[float | None] | None = None  # final grid span
    pop_iterations_max: int | None = None
    pop_iterations_mean: float | None = None
    pop_failures: int | None = None
    pop_unconverged: int | None = None
    avg_leb_numb: float | None = None
    rate_evaluations: int | None = None
    refinements: int | None = None
    indicators: dict[str, float | None] = field(default_factory=dict)  # CARA's 3-D indicators
    indicator_cutoffs: dict[str, float] = field(default_factory=dict)
    violations: list[str] = field(default_factory=list)


@dataclass
class McSummary:
    """The equinoctial (or Cartesian) two-body Monte Carlo run by rmm assess (rmm.risk.montecarlo);
    times in s from the CDM's TCA."""

    why: str  # what asked for it: the decision's question, --mc or montecarlo.auto
    sampling: str
    estimate: float | None = None
    ci95: list[float | None] | None = None
    hits: int | None = None
    trials: int | None = None
    samples: int | None = None
    capped: bool = False  # the sized sample count was cut at montecarlo.max_samples
    seed: int | None = None
    window_s: list[float] | None = None  # the window used
    window_requested_s: list[float] | None = None  # from nc3d (CARA's SDMC rule) or the default
    window_widened: bool | None = None
    window_covers: bool | None = None  # every sampled encounter inside the window
    limits_s: list[float] | None = None
    hits_near_edges: int | None = None  # CARA's SDMC 'extended': hits in the first/last 5 %
    contact_at_start: int | None = None
    invalid_samples: int | None = None


@dataclass
class Assessment:
    file: str | None = None
    message_id: str | None = None
    conjunction_id: str | None = None
    originator: str | None = None
    creation_date: str | None = None
    cdm_version: str | None = None
    objects: list[ObjectSummary] = field(default_factory=list)
    frame: str | None = None  # the inertial frame the geometry was computed in
    tca: str | None = None  # the CDM's TCA (ISO 8601 UTC)
    tca_refined: str | None = None  # TCA + tca_shift_s: the closest approach of the given states
    tca_shift_s: float | None = None
    miss_distance_m: float | None = None  # at the refined TCA
    miss_distance_reported_m: float | None = None
    miss_rtn_m: list[float] | None = None  # object 2 relative to object 1, object 1's RTN
    relative_speed_mps: float | None = None
    relative_velocity_rtn_mps: list[float] | None = None
    encounter: Encounter2D | None = None
    hbr_m: float | None = None
    hbr_source: str | None = None  # "cli", "cdm_hbr", "cdm_comment", "config"
    hbr_shape: str | None = None  # "circle", "square", "square-equal-area" (risk.hbr_shape)
    pc: PcResult = field(default_factory=PcResult)
    pc_reported: float | None = None  # the CDM's own COLLISION_PROBABILITY
    pc_reported_method: str | None = None
    pc_relative_difference: float | None = None  # (foster - reported) / reported
    covariance_repaired: bool = False
    covariance_notes: list[str] = field(default_factory=list)
    # CARA's usage-violation indicators of the 2-D Pc (rmm.risk.usage), filled by rmm.assess.steps3d:
    short_term_valid: bool | None = None  # none fired and all converged; None = not computed
    violations: list[str] = field(default_factory=list)  # the indicators that fired
    indicators: dict[str, Any] = field(default_factory=dict)  # npd_* (bool), extended, offset, inaccurate
    indicator_cutoffs: dict[str, float] = field(default_factory=dict)
    indicators_converged: bool | None = None
    usage: dict[str, Any] | None = None  # the indicators' diagnostics (times, sigmas, 2D-Nc limits)
    orbital_period_s: float | None = None  # the shorter of the two periods
    nc3d: Nc3dSummary | None = None  # the curvilinear 3-D Nc, where the indicators fired
    montecarlo: McSummary | None = None  # the Monte Carlo, where it ran
    risk: str | None = None  # level name from risk.levels, by pc.recommended
    alert: bool | None = None  # pc.recommended >= risk.alert_pc
    alert_pc: float | None = None
    warnings: list[str] = field(default_factory=list)
    error: str | None = None  # the one-line reason when the file could not be assessed

    @property
    def assessed(self) -> bool:
        """True when a recommended Pc exists (so a risk level could be given)."""
        return self.error is None and self.pc.recommended is not None

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (NaN and infinities become null); equal to _json_safe(asdict(self)),
        without asdict's deep copies (a batch makes one per CDM)."""
        return _json_safe(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Assessment:
        """The Assessment back from `to_json` (keys it does not know, e.g. batch's, are ignored)."""
        fields = _known(cls, data)
        fields["objects"] = [ObjectSummary(**_known(ObjectSummary, o))
                             for o in data.get("objects") or []]
        fields["pc"] = PcResult(**_known(PcResult, data.get("pc") or {}))
        enc = data.get("encounter")
        fields["encounter"] = None if enc is None else Encounter2D(**_known(Encounter2D, enc))
        for name, kind in (("nc3d", Nc3dSummary), ("montecarlo", McSummary)):
            part = data.get(name)
            fields[name] = None if part is None else kind(**_known(kind, part))
        return cls(**fields)


def _known(kind: type, data: dict[str, Any]) -> dict[str, Any]:
    names = kind.__dataclass_fields__
    return {k: v for k, v in data.items() if k in names}


_AS_IS = frozenset({str, int, bool, type(None)})  # exact types returned unchanged
_FIELDS: dict[type, tuple[str, ...] | None] = {}  # dataclass type -> field names (None: not one)


def _json_safe(x: Any) -> Any:
    """`x` as JSON-ready values: dataclasses as dicts (field order), tuples and arrays as lists,
    numpy scalars as Python ones, NaN and infinities as None. The common exact types (str, int,
    bool, None, float, list, dict, the result dataclasses) take a fast path without isinstance
    chains; anything else goes through `_json_safe_other`, which gives the same values."""
    t = type(x)
    if t in _AS_IS:
        return x
    if t is float:
        return x if _isfinite(x) else None
    if t is list:
        return [v if type(v) in _AS_IS or (type(v) is float and _isfinite(v)) else _json_safe(v)
                for v in x]
    if t is dict:
        return {k: v if type(v) in _AS_IS or (type(v) is float and _isfinite(v))
                else _json_safe(v) for k, v in x.items()}
    names = _FIELDS.get(t, ())
    if names == ():
        plain = is_dataclass(t) and not issubclass(t, str | int)
        names = _FIELDS[t] = tuple(t.__dataclass_fields__) if plain else None
    if names is None:
        return _json_safe_other(x)
    out = {}
    for name in names:
        v = getattr(x, name)
        out[name] = (v if type(v) in _AS_IS or (type(v) is float and _isfinite(v))
                     else _json_safe(v))
    return out


def _json_safe_other(x: Any) -> Any:
    """`_json_safe` of the less common types (subclasses, tuples, numpy values, unknown ones)."""
    if isinstance(x, str | bool | int | None):
        return x
    if is_dataclass(x) and not isinstance(x, type):
        return {name: _json_safe(getattr(x, name)) for name in x.__dataclass_fields__}
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


_isfinite = math.isfinite
