"""The maneuver products of an assessment: what the report of an alerting CDM shows besides the
assessment itself (the sweep over the configured Δv options × epochs, the options table, the
trade space, the options re-checked with the recommended method, the along-track geometry), all
computed here, before the report, which only draws and writes them.

`report_products(a, read, settings)` is the entry point (`rmm assess --out` and the batch
workers call it through rmm.pipeline.reports); `plan_maneuvers` and `recheck_maneuvers` are its
parts, for a Conjunction built any other way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rmm.assess.conjunction import conjunction_from_read
from rmm.errors import RmmError
from rmm.geometry.encounter import encounter_basis, refine_tca
from rmm.geometry.frames import ITRF_FRAMES, itrf_to_inertial, normalise_frame, rtn_basis
from rmm.maneuver import sweep
from rmm.maneuver.analytic import max_ground_track_error
from rmm.maneuver.plan import ground_track_inputs, recommendations_from
from rmm.maneuver.recheck import recheck_method, recheck_options

# The sweep behind the maneuver figures uses the [maneuver] config section (Δv options, epochs,
# direction, target, B-plane tolerance); the trade space (McKinley Fig. 2) spans Δv from -2 to
# +2 cm/s every 0.05 cm/s and phasing 0-24 h every 5 min, computed with the same two-body sweep
# (fine enough in Δv for the log10 Pc contours: Pc changes by decades within 0.1 cm/s on GEO).
TRADE_DV_MPS = np.round(np.linspace(-0.02, 0.02, 81), 7)
TRADE_PHASING_S = np.arange(0.0, 24 * 3600.0 + 1, 300.0)


@dataclass
class ManeuverProducts:
    """What the maneuver figures and the options table need, from rmm.maneuver."""

    sweep: Any  # rmm.maneuver.SweepResult over the Δv options × epochs
    xy0: np.ndarray  # (m,n,2) post-maneuver relative position in the ORIGINAL encounter plane
    recommendations: list[dict[str, Any]]  # rmm.maneuver.plan.recommendations rows
    target_pc: float | None
    target_miss_m: float | None = None
    trade: Any | None = None  # SweepResult over TRADE_DV_MPS × TRADE_PHASING_S
    ground_track_error_m: np.ndarray | None = None  # (len(TRADE_DV_MPS),) when configured
    pc_method: str = "foster"  # where the options' Pc comes from (rmm.maneuver.recheck)
    notes: list[str] = field(default_factory=list)  # the re-evaluation's notes


def recheck_maneuvers(p: ManeuverProducts, a: Any, c: Any, cov6: Any, settings: Any) -> None:
    """Issue 13 item 6: for an event that is not short-term valid and whose recommended Pc is the
    3-D Nc or the Monte Carlo, the options' Pc re-evaluated with that method on the post-maneuver
    states (rmm.maneuver.recheck); the sweep and its figures stay 2-D, and the table says so."""
    method = recheck_method(a)
    if method is None or cov6 is None:
        return
    p.notes += recheck_options(c, cov6, p.recommendations, p.sweep.direction, method, settings,
                               target_pc=p.target_pc)
    p.pc_method = method


def plan_maneuvers(c: Any, settings: Any) -> ManeuverProducts:
    """Run the rmm.maneuver pieces the report shows for conjunction `c` (rmm.maneuver.Conjunction),
    with the config defaults. Not `rmm.maneuver.plan.plan` as a whole: its sizing and
    general-direction searches are not shown in the report and cost most of the time budget."""
    m = settings.maneuver
    epochs = np.arange(m.epoch_min_s, m.epoch_max_s + 0.5 * m.epoch_step_s, m.epoch_step_s)
    target_miss = m.target_miss_m if (m.target_miss_m or 0.0) > 0 else None  # 0 = not used
    target_pc = None if target_miss is not None else m.target_pc
    kw = {"bplane_tol": m.bplane_tolerance_m, "mu": c.mu, "pc_floor": m.pc_floor}
    s = sweep(c.r1, c.v1, c.r2, c.v2, c.cov_pos, c.hbr, np.asarray(m.options_mps, float), epochs,
              direction=m.direction, **kw)
    # the options table from the sweep just made (the same grid: no second evaluation); Pc
    # certified below pc_floor reads 0 there, which meets any target as the value it stands for
    recs = recommendations_from(epochs, s.dv_mps, s.pc, s.miss_distance_m, s.delta_sma_m,
                                s.radial_separation_m, s.bplane_error_m, target_pc, target_miss)
    trade = sweep(c.r1, c.v1, c.r2, c.v2, c.cov_pos, c.hbr, TRADE_DV_MPS, TRADE_PHASING_S,
                  direction="intrack", **kw)
    gt_curve = None
    gt = ground_track_inputs(settings)
    if gt is not None:
        speed = float(np.linalg.norm(c.v1))
        gt_curve = np.asarray(max_ground_track_error(TRADE_DV_MPS, speed, gt)[0])
        err = np.asarray(max_ground_track_error(np.array([r["dv_mps"] for r in recs]), speed,
                                                gt)[0])
        for r, e in zip(recs, err, strict=True):
            r["ground_track_error_m"] = float(e)
    rtn0 = np.asarray(rtn_basis(c.r1, c.v1), dtype=float)
    plane0 = np.asarray(encounter_basis(c.r1, c.v1, c.r2, c.v2), dtype=float)[:2]
    rho = np.asarray(s.miss_rtn_m) @ rtn0  # back to inertial (rtn0 orthonormal)
    return ManeuverProducts(s, rho @ plane0.T, recs, target_pc, target_miss, trade, gt_curve)


def along_track_geometry(cdm: Any) -> dict[str, Any] | None:
    """Each object's along-track unit vector projected on the encounter plane and its σT [m]
    (the report's along-track paths, Aida §2.4).

    From the CDM the same way as the assessment (inertial states, TCA refinement, encounter
    basis of rmm.geometry.encounter); None when the CDM does not allow it.
    """
    try:
        states = []
        for obj in (cdm.object1, cdm.object2):
            x = np.asarray(obj.data.state, dtype=float)
            r, v = x[:3], x[3:]
            frame = str(getattr(obj.metadata.ref_frame, "value", obj.metadata.ref_frame))
            if normalise_frame(frame) in ITRF_FRAMES:
                r, v = (np.asarray(u, dtype=float) for u in itrf_to_inertial(r, v))
            states += [r, v]
        r1, v1, r2, v2 = states
        _, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
        plane = np.asarray(encounter_basis(r1, v1, r2, v2), dtype=float)[:2]
        out = {}
        for k, (obj, r, v) in enumerate(((cdm.object1, r1, v1), (cdm.object2, r2, v2)), 1):
            t_hat = np.asarray(rtn_basis(r, v), dtype=float)[1]
            cov = obj.data.covariance_rtn
            sig = math.sqrt(max(float(cov[1, 1]), 0.0)) if cov is not None else None
            out[f"along_track_xy{k}"] = plane @ t_hat
            out[f"sigma_t{k}"] = sig
        return out
    except Exception:  # the path is an extra; never fail a report for it
        return None


def report_products(a: Any, read: Any, settings: Any) -> tuple[ManeuverProducts | None,
                                                                 dict[str, Any] | None]:
    """(maneuver products or None, along-track geometry or None) for the report of assessment
    `a` of the CDM `read` (rmm.cdm.ReadResult); what cannot be computed is said in a.warnings."""
    along = along_track_geometry(read.cdm)
    try:
        cc = conjunction_from_read(read, a.file, settings, hbr_override=a.hbr_m)
        products = plan_maneuvers(cc.conjunction, settings)
        recheck_maneuvers(products, a, cc.conjunction, cc.cov6, settings)
        return products, along
    except RmmError as exc:
        a.warnings.append(f"report: no maneuver sweep: {exc}")
    except Exception as exc:  # a bug in the sweep must not cost the rest of the report
        a.warnings.append(f"report: no maneuver sweep (internal error, a bug, please report "
                          f"it): {type(exc).__name__}: {exc}")
    return None, along
