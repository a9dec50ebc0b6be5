"""What a parsed CDM gives the maths, checked: the identity of the message and objects
(`describe`), both states in one inertial frame (`inertial_states`) and each object's RTN
covariance with CARA's data-quality gates (`checked_covariance`). Each fills the Assessment it is
given (frame, warnings, covariance notes) and raises an RmmError for what cannot be assessed.
The frame maths is rmm.geometry.frames'; this module only knows where the CDM keeps the inputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rmm.assess.result import Assessment, ObjectSummary
from rmm.errors import CovarianceError, GeometryError
from rmm.fmt import iso
from rmm.geometry.frames import ITRF_FRAMES, normalise_frame, pair_in_inertial
from rmm.risk.multistep import MAX_POSITION_VARIANCE, huge_position_variance

DIAGONAL_KEYS = ("CR_R", "CT_T", "CN_N", "CRDOT_RDOT", "CTDOT_TDOT", "CNDOT_NDOT")


def _get(obj: Any, name: str, default: Any = None) -> Any:
    return getattr(obj, name, default) if obj is not None else default


def describe(cdm: Any, a: Assessment) -> None:
    """Header and object identity: filled first so that even a refused CDM says what it was."""
    h, rel = cdm.header, cdm.relative
    a.message_id = _get(h, "message_id")
    a.originator = _get(h, "originator")
    a.creation_date = iso(_get(h, "creation_date"))
    a.cdm_version = _get(h, "version")
    a.conjunction_id = _get(rel, "conjunction_id")
    a.tca = iso(_get(rel, "tca"))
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


def inertial_states(cdm: Any, a: Assessment) -> tuple[np.ndarray, ...]:
    """Both states at TCA in one inertial frame [m, m/s] (rmm.geometry.frames.pair_in_inertial)."""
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


def checked_covariance(obj: Any, summary: ObjectSummary, a: Assessment) -> np.ndarray | None:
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
    if huge_position_variance(cov):  # CARA note §4: PcMultiStep's first data-quality gate
        raise CovarianceError(f"{label}: a position variance is at or above (0.99 x 10 Earth radii)"
                              f"² = {MAX_POSITION_VARIANCE:.4g} m²: covariance unusable (CARA "
                              f"computes no Pc from it)")
    if (summary.covariance_method or "").upper() == "DEFAULT":
        raise CovarianceError(f"{label}: COVARIANCE_METHOD = DEFAULT: a default covariance says "
                              f"nothing about this object's uncertainty; refusing to compute a Pc")
    ev = np.linalg.eigvalsh(cov[:3, :3])
    if ev[0] <= 0:
        a.covariance_notes.append(f"{label} position covariance not positive definite "
                                  f"(smallest eigenvalue {ev[0]:.4g} m²)")
    return cov
