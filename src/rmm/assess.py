"""Turn one parsed CDM into a risk result an operator can trust: `assess_cdm`, `assess_file`.

Frame: both states at TCA in one inertial frame (EME2000/GCRF as given; ITRF turned into a
pseudo-inertial frame aligned with ITRF at TCA, v_in = v + ω⊕×r). Each object's RTN covariance is
rotated into that frame with the RTN basis of the object's *inertial* state (as CARA and Orekit do).
Units: SI (m, m/s, m², s). Assumptions of the 2-D Pc (Aida §2.1): straight-line relative motion,
static, uncorrelated Gaussian position errors; whether they hold is judged elsewhere
(`short_term_valid`, `violations`, `indicators` are left for the 3-D checks, and `pc.recommended` is
the only number the risk level reads).

HBR precedence (the first that applies):
  1. `hbr_override` (the CLI's `--hbr`), source "cli";
  2. CDM 2.0 `HBR` of the objects (per object): the pair HBR is their sum; when only one object
     gives it, the other object's config default radius is added, source "cdm_hbr";
  3. a CARA-style `COMMENT HBR = … [m]` (`Cdm.comment_hbr`, already the pair HBR), "cdm_comment";
  4. the config defaults `risk.primary_radius_m + risk.secondary_radius_m`, source "config".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from rmm.config import RiskSettings, Settings
from rmm.errors import ConfigError, CovarianceError, GeometryError, RmmError

DIAGONAL_KEYS = ("CR_R", "CT_T", "CN_N", "CRDOT_RDOT", "CTDOT_TDOT", "CNDOT_NDOT")


# ----------------------------------------------------------------------------- result structure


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
    nc3d: float | None = None  # filled by the 3-D checks (branch nc3d)
    montecarlo: float | None = None
    montecarlo_ci95: list[float] | None = None
    recommended: float | None = None  # the number the risk level and the alert use
    recommended_method: str | None = None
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
    pc: PcResult = field(default_factory=PcResult)
    pc_reported: float | None = None  # the CDM's own COLLISION_PROBABILITY
    pc_reported_method: str | None = None
    pc_relative_difference: float | None = None  # (foster - reported) / reported
    covariance_repaired: bool = False
    covariance_notes: list[str] = field(default_factory=list)
    short_term_valid: bool | None = None  # filled by the 3-D checks (branch nc3d)
    violations: list[str] = field(default_factory=list)
    indicators: dict[str, Any] = field(default_factory=dict)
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
        """A JSON-ready dict (NaN and infinities become null)."""
        return _json_safe(asdict(self))


def _json_safe(x: Any) -> Any:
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


# ----------------------------------------------------------------------------- entry points


def assess_file(path: Path | str, settings: Settings, hbr_override: float | None = None,
                lenient: bool = False) -> Assessment:
    """Read and assess one CDM file. Never raises for a bad file: `error` holds the reason."""
    name = str(path)
    try:
        from rmm.cdm import read_cdm

        result = read_cdm(path, lenient=lenient, max_bytes=settings.cdm.max_file_bytes)
    except RmmError as exc:
        return Assessment(file=name, error=exc.one_line())
    except Exception as exc:  # a bug in the reader must not stop the other files
        return Assessment(file=name, error=_internal(exc))
    a = assess_cdm(result.cdm, settings=settings, hbr_override=hbr_override, source=name)
    a.warnings[:0] = list(result.warnings)
    return a


def assess_cdm(cdm: Any, *, settings: Settings, hbr_override: float | None = None,
               source: str | None = None) -> Assessment:
    """Assess a parsed CDM. A CDM that cannot be assessed gives an Assessment with `error` set."""
    a = Assessment(file=source)
    try:
        _describe(cdm, a)
        _assess(cdm, a, settings, hbr_override)
    except RmmError as exc:
        a.error = exc.one_line()
    except Exception as exc:  # never let one CDM take down a batch
        a.error = _internal(exc)
    return a


def _internal(exc: Exception) -> str:
    text = str(exc).replace("\n", " ")
    return f"internal error (a bug, please report it): {type(exc).__name__}: {text}"


# ----------------------------------------------------------------------------- steps


def _get(obj: Any, name: str, default: Any = None) -> Any:
    return getattr(obj, name, default) if obj is not None else default


def _iso(t: datetime | None) -> str | None:
    if t is None:
        return None
    return t.isoformat(timespec="microseconds").replace("+00:00", "Z")


def _describe(cdm: Any, a: Assessment) -> None:
    """Header and object identity: filled first so that even a refused CDM says what it was."""
    h, rel = cdm.header, cdm.relative
    a.message_id = _get(h, "message_id")
    a.originator = _get(h, "originator")
    a.creation_date = _iso(_get(h, "creation_date"))
    a.cdm_version = _get(h, "version")
    a.conjunction_id = _get(rel, "conjunction_id")
    a.tca = _iso(_get(rel, "tca"))
    a.miss_distance_reported_m = _get(rel, "miss_distance")
    a.pc_reported = _get(rel, "collision_probability")
    a.pc_reported_method = _get(rel, "collision_probability_method")
    for label, obj in (("OBJECT1", cdm.object1), ("OBJECT2", cdm.object2)):
        md, data = obj.metadata, obj.data
        a.objects.append(ObjectSummary(
            label=label,
            designator=_str(_get(md, "object_designator")),
            name=_str(_get(md, "object_name")),
            international_designator=_str(_get(md, "international_designator")),
            object_type=_str(_get(md, "object_type")),
            ref_frame=_str(_get(md, "ref_frame")),
            covariance_method=_str(_get(md, "covariance_method")),
            maneuverable=_str(_get(md, "maneuverable")),
            hbr_m=_get(data, "hbr"),
        ))


def _str(x: Any) -> str | None:
    if x is None:
        return None
    return str(getattr(x, "value", x))


def _assess(cdm: Any, a: Assessment, settings: Settings, hbr_override: float | None) -> None:
    from rmm.encounter import encounter_geometry, refine_tca
    from rmm.frames import cov_rtn_to_inertial, rtn_basis
    from rmm.risk.maxpc import alfano_max, frisbee_max, repair_cov2
    from rmm.risk.pc2d import chan, foster

    cfg = settings.assess
    r1, v1, r2, v2 = _inertial_states(cdm, a)
    covs = [_checked_covariance(obj, summary, a)
            for obj, summary in ((cdm.object1, a.objects[0]), (cdm.object2, a.objects[1]))]
    if covs[0] is None and covs[1] is None:
        raise CovarianceError("neither object has a covariance: no Pc can be computed")
    a.hbr_m, a.hbr_source = resolve_hbr(cdm, settings.risk, hbr_override)

    dv = float(np.linalg.norm(v2 - v1))
    a.relative_speed_mps = dv
    if dv < cfg.min_relative_speed_mps:
        a.miss_distance_m = float(np.linalg.norm(r2 - r1))
        a.pc.unavailable_reason = (
            f"relative speed {dv:.3g} m/s is below assess.min_relative_speed_mps = "
            f"{cfg.min_relative_speed_mps:g}: the encounter plane is undefined, no 2-D Pc")
        a.warnings.append(a.pc.unavailable_reason)
        return

    # TCA refinement: shift both states linearly to the closest approach (CDM TCA is rounded)
    dt, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
    a.tca_shift_s = float(dt)
    tca = _get(cdm.relative, "tca")
    if tca is not None:
        a.tca_refined = _iso(tca + timedelta(seconds=a.tca_shift_s))
    if abs(a.tca_shift_s) > cfg.max_tca_shift_s:
        a.warnings.append(f"TCA refinement moved the closest approach by {a.tca_shift_s:+.3f} s "
                          f"(more than assess.max_tca_shift_s = {cfg.max_tca_shift_s:g} s)")

    basis1 = np.asarray(rtn_basis(r1, v1))
    a.miss_rtn_m = (basis1 @ (r2 - r1)).tolist()
    a.relative_velocity_rtn_mps = (basis1 @ (v2 - v1)).tolist()
    a.miss_distance_m = float(np.linalg.norm(r2 - r1))

    pos = []
    for cov, r, v in ((covs[0], r1, v1), (covs[1], r2, v2)):
        pos.append(np.zeros((3, 3)) if cov is None
                   else np.asarray(cov_rtn_to_inertial(cov, r, v))[:3, :3])
    enc = encounter_geometry(r1, v1, pos[0], r2, v2, pos[1])
    miss_xy = np.asarray(enc.miss_xy, dtype=float)
    cov_raw = np.asarray(enc.cov_xy, dtype=float)

    cov_xy, repaired = repair_cov2(cov_raw, a.hbr_m)
    cov_xy = np.asarray(cov_xy, dtype=float)
    if bool(np.asarray(repaired)):
        a.covariance_repaired = True
        ev = np.linalg.eigvalsh(cov_raw)
        a.covariance_notes.append(
            f"combined encounter-plane covariance not positive definite (eigenvalues "
            f"{ev[0]:.4g}, {ev[1]:.4g} m²): repaired by eigenvalue clipping")
    a.encounter = _encounter2d(miss_xy, cov_xy)

    hbr = a.hbr_m
    pc = a.pc
    pc.foster = _f(foster(miss_xy, cov_xy, hbr))
    pc.chan = _f(chan(miss_xy, cov_xy, hbr))
    missing = [s.label for s, c in zip(a.objects, covs, strict=True) if c is None]
    if missing:
        pc.frisbee_max = _clip_pc(frisbee_max(miss_xy, cov_xy, hbr))
        pc.max, pc.max_method = pc.frisbee_max, "frisbee"
        known = a.objects[1 if missing[0] == "OBJECT1" else 0].label
        a.covariance_notes.append(
            f"{missing[0]} has no covariance: foster and chan use {known}'s covariance only; "
            f"the recommended Pc is Frisbee's maximum Pc")
        pc.recommended, pc.recommended_method = pc.frisbee_max, "frisbee_max"
    else:
        m = alfano_max(miss_xy, cov_xy, hbr)
        pc.alfano_max = _clip_pc(m.pc)
        pc.alfano_k2 = _f(m.k2)
        pc.dilution_side = bool(np.asarray(m.dilution_side))
        pc.max, pc.max_method = pc.alfano_max, "alfano"
        pc.recommended, pc.recommended_method = pc.foster, "foster"

    _compare_reported(a, cfg.max_pc_difference)
    _risk(a, settings.risk)


def _f(x: Any) -> float | None:
    v = float(np.asarray(x, dtype=float))
    return v if math.isfinite(v) else None


def _clip_pc(x: Any) -> float | None:
    """A maximum-Pc formula can exceed 1 near zero miss (Aida eq. 2 is ∝ 1/l²): clip to [0, 1]."""
    v = float(np.asarray(x, dtype=float))
    if math.isnan(v):
        return None
    return min(max(v, 0.0), 1.0)


def _inertial_states(cdm: Any, a: Assessment) -> tuple[np.ndarray, ...]:
    """Both states at TCA in one inertial frame [m, m/s] (rmm.frames.pair_in_inertial)."""
    from rmm.frames import ITRF_FRAMES, normalise_frame, pair_in_inertial

    states = []
    for obj, label in ((cdm.object1, "OBJECT1"), (cdm.object2, "OBJECT2")):
        x = _get(obj.data, "state")
        x = None if x is None else np.asarray(x, dtype=float)
        if x is None or x.shape != (6,) or not np.all(np.isfinite(x)):
            raise GeometryError(f"{label}: state vector missing or not finite")
        states.append(x)
    f1, f2 = (s.ref_frame or "<missing>" for s in a.objects)
    r1, v1, r2, v2 = pair_in_inertial(states[0], f1, states[1], f2)
    n1, n2 = normalise_frame(f1), normalise_frame(f2)
    if n1 != n2:
        a.warnings.append(f"objects in different frames ({n1}, {n2}) treated as one "
                          f"(their offset is tens of milliarcseconds, up to ~1 m in LEO)")
    a.frame = f"{n1} -> pseudo-inertial at TCA" if n1 in ITRF_FRAMES else n1
    return r1, v1, r2, v2


def _checked_covariance(obj: Any, summary: ObjectSummary, a: Assessment) -> np.ndarray | None:
    """The object's 6×6 RTN covariance, or None when it has none (absent, or zero position block).

    Refuses (CovarianceError) negative or non-finite variances and COVARIANCE_METHOD = DEFAULT.
    """
    label = summary.label
    cov = _get(obj.data, "covariance_rtn")
    if cov is not None:
        cov = np.asarray(cov, dtype=float)
    if cov is None or (np.all(np.isfinite(cov[:3, :3])) and not np.any(cov[:3, :3])):
        summary.has_covariance = False
        return None
    summary.has_covariance = True
    if not np.all(np.isfinite(cov)):
        raise CovarianceError(f"{label}: covariance has non-finite values")
    diag = np.diag(cov)
    bad = [f"{k} = {d:.4g}" for k, d in zip(DIAGONAL_KEYS, diag, strict=True) if d < 0]
    if bad:
        raise CovarianceError(f"{label}: negative variance {', '.join(bad)}: covariance unusable")
    if (summary.covariance_method or "").upper() == "DEFAULT":
        raise CovarianceError(f"{label}: COVARIANCE_METHOD = DEFAULT: a default covariance says "
                              f"nothing about this object's uncertainty; refusing to compute a Pc")
    ev = np.linalg.eigvalsh(cov[:3, :3])
    if ev[0] <= 0:
        a.covariance_notes.append(f"{label} position covariance not positive definite "
                                  f"(smallest eigenvalue {ev[0]:.4g} m²)")
    return cov


def resolve_hbr(cdm: Any, risk: RiskSettings, hbr_override: float | None = None
                ) -> tuple[float, str]:
    """The pair hard-body radius [m] and where it came from (see the module docstring)."""
    if hbr_override is not None:
        if not (math.isfinite(hbr_override) and hbr_override >= 0):
            raise ConfigError(f"--hbr: must be a finite radius >= 0 m, got {hbr_override}")
        return float(hbr_override), "cli"
    h1 = _get(cdm.object1.data, "hbr")
    h2 = _get(cdm.object2.data, "hbr")
    h1 = h1 if h1 is not None and math.isfinite(h1) and h1 >= 0 else None
    h2 = h2 if h2 is not None and math.isfinite(h2) and h2 >= 0 else None
    if h1 is not None or h2 is not None:
        r1 = h1 if h1 is not None else risk.primary_radius_m
        r2 = h2 if h2 is not None else risk.secondary_radius_m
        return float(r1 + r2), "cdm_hbr"
    hc = _get(cdm, "comment_hbr")
    if hc is not None and math.isfinite(hc) and hc >= 0:
        return float(hc), "cdm_comment"
    return float(risk.primary_radius_m + risk.secondary_radius_m), "config"


def _encounter2d(miss_xy: np.ndarray, cov_xy: np.ndarray) -> Encounter2D:
    from rmm.encounter import mahalanobis_2d, principal_axes

    major, minor, angle = principal_axes(cov_xy)
    return Encounter2D(
        miss_xy_m=miss_xy.tolist(), cov_xy_m2=cov_xy.tolist(),
        sigma_major_m=float(major), sigma_minor_m=float(minor),
        angle_deg=math.degrees(float(angle)), mahalanobis=float(mahalanobis_2d(miss_xy, cov_xy)))


def _compare_reported(a: Assessment, max_diff: float) -> None:
    rep, ours = a.pc_reported, a.pc.foster
    if rep is None or ours is None or not math.isfinite(rep):
        return
    if rep > 0:
        a.pc_relative_difference = (ours - rep) / rep
        if abs(a.pc_relative_difference) > max_diff:
            a.warnings.append(
                f"our foster Pc {ours:.3e} differs from the CDM's reported {rep:.3e} by "
                f"{100 * a.pc_relative_difference:+.1f} % (the sender's HBR or method may differ; "
                f"HBR here {a.hbr_m:g} m from {a.hbr_source})")


def _risk(a: Assessment, risk: RiskSettings) -> None:
    a.alert_pc = risk.alert_pc
    pc = a.pc.recommended
    if pc is None:
        return
    a.risk = risk.level_for(pc)
    a.alert = pc >= risk.alert_pc
