"""A Conjunction (inertial states, combined covariance, HBR at TCA) from a CDM: the maneuver
planner's input.

The CDM → inertial conversion is rmm.assess.inputs' (frames, ITRF → pseudo-inertial, RTN covariance
rotation with the CDM's own states before the TCA refinement, covariance checks, HBR precedence);
nothing of it is re-implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path

import numpy as np

from rmm.assess.hbr import resolve_hbr
from rmm.assess.inputs import checked_covariance, describe, inertial_states
from rmm.assess.result import Assessment
from rmm.cdm import read_cdm
from rmm.config import Settings
from rmm.errors import CovarianceError, GeometryError
from rmm.fmt import iso
from rmm.geometry.encounter import refine_tca
from rmm.geometry.frames import cov_rtn_to_inertial
from rmm.maneuver.gsoc import Conjunction


@dataclass
class CdmConjunction:
    conjunction: Conjunction
    file: str
    tca: str | None  # ISO 8601 UTC, the refined TCA (the sweep's epochs count back from it)
    hbr_source: str
    objects: list[str]  # object names/designators, primary first
    designators: list[str | None]
    warnings: list[str]
    # each object's 6x6 inertial covariance (zeros when it has none), rotated with the CDM's own
    # state: what the 3-D Nc and the Monte Carlo of the options need (rmm.maneuver.recheck)
    cov6: tuple[np.ndarray, np.ndarray] | None = None


def conjunction_from_cdm(path: Path | str, settings: Settings,
                         hbr_override: float | None = None, lenient: bool = False) -> CdmConjunction:
    """Read a CDM and return the conjunction at its (linearly refined) TCA."""
    res = read_cdm(path, lenient=lenient, max_bytes=settings.cdm.max_file_bytes)
    return conjunction_from_read(res, path, settings, hbr_override)


def conjunction_from_read(res, path: Path | str, settings: Settings,
                          hbr_override: float | None = None) -> CdmConjunction:
    """`conjunction_from_cdm` of a CDM already read (`rmm.cdm.ReadResult`) from `path`."""
    cdm = res.cdm
    a = Assessment(file=str(path))
    describe(cdm, a)
    r1, v1, r2, v2 = inertial_states(cdm, a)
    covs = [checked_covariance(obj, s, a)
            for obj, s in ((cdm.object1, a.objects[0]), (cdm.object2, a.objects[1]))]
    if covs[0] is None and covs[1] is None:
        raise CovarianceError(f"{path}: neither object has a covariance: no Pc can be computed")
    hbr, source = resolve_hbr(cdm, settings.risk, hbr_override)
    speed = float(np.linalg.norm(v2 - v1))
    if speed < settings.assess.min_relative_speed_mps:
        raise GeometryError(f"{path}: relative speed {speed:.3g} m/s is below "
                            f"assess.min_relative_speed_mps: no encounter plane, no sweep")
    # CARA's order, as rmm.assess: each RTN covariance rotated with the CDM's own state of its
    # object, then the states (not the covariances) moved to the refined TCA
    full = [np.zeros((6, 6)) if cov is None else np.asarray(cov_rtn_to_inertial(cov, r, v))
            for cov, r, v in ((covs[0], r1, v1), (covs[1], r2, v2))]
    pos = full[0][:3, :3] + full[1][:3, :3]
    dt, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
    pos, note = _repaired_position_cov(pos, hbr)
    tca = cdm.relative.tca
    names = [s.name or s.designator or s.label for s in a.objects]
    return CdmConjunction(
        Conjunction.make(r1, v1, r2, v2, pos, hbr), str(path),
        iso(tca + timedelta(seconds=float(dt))) if tca is not None else None, source, names,
        [s.designator for s in a.objects],
        list(res.warnings) + a.warnings + a.covariance_notes + ([note] if note else []),
        cov6=(full[0], full[1]))


def _repaired_position_cov(pos: np.ndarray, hbr: float) -> tuple[np.ndarray, str | None]:
    """Eigenvalue-clip a combined 3x3 position covariance that is not positive definite.

    The floor is rmm.risk.maxpc.repair_cov2's, (1e-4·HBR)², so every encounter plane the sweep
    projects it on gets a positive-definite 2x2 (a negative eigenvalue would make the sizing
    take a square root of a negative determinant). Returns (cov, note or None)."""
    if not np.isfinite(pos).all() or not pos.any():
        return pos, None
    sym = 0.5 * (pos + pos.T)
    lam, vec = np.linalg.eigh(sym)
    floor = max((1e-4 * float(hbr)) ** 2, 1e-12 * float(abs(lam).max()))
    if lam.min() >= floor:
        return pos, None
    fixed = (vec * np.maximum(lam, floor)) @ vec.T
    return fixed, (f"combined position covariance not positive definite (smallest eigenvalue "
                   f"{lam.min():.4g} m²): eigenvalues clipped to {floor:.3g} m² for the sweep")
