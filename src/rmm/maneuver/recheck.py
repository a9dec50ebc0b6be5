"""The maneuver options' Pc with the method the assessment recommends (issue 13, item 6).

The Δv × epoch sweep (rmm.maneuver.gsoc, Aida §3.2-3.4) is a 2-D Pc at every grid point: fast,
and what the figures and the option search use. Where the assessment found the 2-D assumptions
violated (`short_term_valid` false) and recommended the curvilinear 3-D Nc or the Monte Carlo
instead (rmm.risk.multistep), a 2-D Pc of a maneuver option is not the number to act on: each
option row (burn epoch, Δv) is re-evaluated with that method on the post-maneuver states — the
primary burnt at its epoch and propagated two-body to the TCA, the secondary as it is, both
6×6 covariances as at TCA (the sweep's own assumption, Aida §3.2) — and the row says which
method its Pc comes from (`pc_method`; the sweep's value stays in `pc_2d`).

A Monte Carlo row is sized for ~400 hits at the larger of the 2-D value and the target, capped
at montecarlo.max_samples; it meets a Pc target only when its whole 95 % interval is at or
below it (no hits in 1e7 pairs: 3.7e-7). A 3-D Nc that does not converge keeps the 2-D value,
labelled so, with a note.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rmm.errors import RmmError
from rmm.maneuver.gsoc import Conjunction, burn_states, direction_vectors, forward_to_tca
from rmm.risk.nc3d import nc3d

RECHECKED = ("nc3d", "montecarlo")


def recheck_method(a: Any) -> str | None:
    """The method the options of assessment `a` are re-evaluated with, or None (the 2-D Pc is
    the recommendation, or the event is short-term valid)."""
    if a is None or a.short_term_valid is not False:
        return None
    method = a.pc.recommended_method
    return method if method in RECHECKED else None


def post_maneuver_primary(c: Conjunction, epoch_offset_s: float, dv_mps: float,
                          direction: str) -> tuple[np.ndarray, np.ndarray]:
    """The primary's state (r, v) at the conjunction's TCA after a burn of dv_mps along
    `direction` epoch_offset_s before it (rmm.maneuver.gsoc: the sweep's own propagation)."""
    b = burn_states(c, np.array([float(epoch_offset_s)]))
    u = direction_vectors(b, direction)
    r, v = forward_to_tca(c, b, (float(dv_mps) * u)[:, None, :])
    return np.asarray(r)[0, 0], np.asarray(v)[0, 0]


def recheck_options(c: Conjunction, cov6: tuple[np.ndarray, np.ndarray], rows: list[dict],
                    direction: str, method: str, settings: Any, *,
                    target_pc: float | None = None) -> list[str]:
    """Re-evaluate each option row in place with `method` ("nc3d" or "montecarlo"); returns the
    notes for the table. Rows gain `pc_2d`, `pc_method` (and `pc_ci95` for the Monte Carlo);
    `pc` and `meets_target` (when the target is a Pc) follow the re-evaluated value."""
    if method not in RECHECKED:
        raise ValueError(f"recheck_options: method must be one of {RECHECKED}, got {method!r}")
    cov1, cov2 = (np.asarray(x, dtype=float) for x in cov6)
    notes = [f"the options' Pc is re-evaluated with {method} (the method recommended for this "
             f"event: its 2-D assumptions fail); the Δv × epoch sweep that chose the epochs, and "
             f"its figures, use the 2-D Pc"]
    for row in rows:
        row["pc_2d"] = row.get("pc")
        r1, v1 = post_maneuver_primary(c, row["epoch_offset_s"], row["dv_mps"], direction)
        args = (r1, v1, cov1, c.r2, c.v2, cov2, c.hbr)
        try:
            if method == "nc3d":
                value, hi = _nc3d(args)
            else:
                value, hi, row["pc_ci95"] = _montecarlo(args, row["pc_2d"], target_pc, settings)
        except RmmError as exc:
            value = hi = None
            notes.append(f"option {row['dv_mps']:+g} m/s at -{row['epoch_offset_s']:g} s: "
                         f"{method} not computed ({exc.one_line()}); its Pc is the 2-D one")
        if value is None:
            row["pc_method"] = "foster (2-D: " + method + " did not converge)"
            continue
        row["pc"], row["pc_method"] = value, method
        if target_pc is not None:
            row["meets_target"] = bool(hi <= target_pc)
    return notes


def _nc3d(args) -> tuple[float | None, float | None]:
    res = nc3d(*args)
    return (res.pc, res.pc) if res.converged else (None, None)


def _montecarlo(args, pc_2d, target_pc, settings):
    from rmm.risk.montecarlo import montecarlo_pc, required_samples

    m = settings.montecarlo
    hint = max(x for x in (pc_2d or 0.0, target_pc or 0.0, 1e-300) if math.isfinite(x))
    n = m.samples if m.samples > 0 else required_samples(hint, maximum=m.max_samples)
    mc = montecarlo_pc(*args, n_samples=n, seed=m.seed, batch=m.batch,
                       workers=m.workers or None, sampling=m.sampling)
    return float(mc.estimate), float(mc.ci95[1]), [float(mc.ci95[0]), float(mc.ci95[1])]
