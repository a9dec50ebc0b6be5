"""The 3-D checks of `rmm assess`: nc3d, the usage-violation indicators, the optional Monte Carlo,
and the recommended Pc. Fills the `Assessment` fields the 2-D step leaves for them.

Called by rmm.assess with both inertial states (at the refined TCA) and inertial 6×6 covariances
(zeros for an object without covariance). A failure here (e.g. a non-elliptic orbit) never loses
the 2-D result: it becomes a warning, nc3d stays null, and `recommend` says what was used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rmm.errors import RmmError


def apply_3d(a: Any, r1, v1, cov1, r2, v2, cov2, settings) -> None:
    """nc3d + indicators (+ Monte Carlo when asked) → a.short_term_valid, a.violations,
    a.indicators, a.pc.nc3d*, a.pc.montecarlo*, a.pc.recommended(_method)."""
    from rmm.risk.validity import ValidityCutoffs, check, nc_probability, recommend

    vs = settings.validity
    if not vs.nc3d:
        return
    cut = ValidityCutoffs.from_settings(vs)
    pc = a.pc
    res = None
    if a.hbr_m is not None:
        try:
            from rmm.risk.nc3d import nc3d

            res = nc3d(r1, v1, cov1, r2, v2, cov2, a.hbr_m, sigma_window=vs.sigma_k,
                       rtol=vs.nc3d_rtol)
        except RmmError as exc:
            a.warnings.append(f"nc3d not computed: {exc.one_line()}")
    if res is not None:
        for label, rep in zip(("OBJECT1", "OBJECT2"), res.cov_repaired, strict=True):
            if rep:
                a.warnings.append(f"nc3d: {label} 6x6 covariance not positive semidefinite: "
                                  f"negative correlation eigenvalues clipped to zero")
        pc.nc3d = float(nc_probability(res.nc))
        pc.nc3d_nc = res.nc
        pc.nc3d_poisson = res.pc
        pc.nc3d_window_s = [res.window[0], res.window[1]]
        pc.nc3d_rate_peak_s = res.rate_peak_time
    v = check(r1, v1, cov1, r2, v2, cov2, pc2d=pc.foster,
              nc3d=None if res is None else res.nc,
              rate_peak_time=None if res is None else res.rate_peak_time, cutoffs=cut)
    a.short_term_valid = bool(v.short_term_valid)
    a.violations = list(v.violations)
    a.indicators = {k: _num(x) for k, x in v.indicators.items()}
    a.indicator_cutoffs = dict(v.cutoffs)
    a.encounter_duration_s = _num(v.duration_s)
    a.orbital_period_s = _num(v.period_s)

    current = pc.recommended if pc.recommended is not None else pc.nc3d
    mcs = settings.montecarlo
    if mcs.auto and current is not None and current >= mcs.auto_min_pc:
        _montecarlo(a, r1, v1, cov1, r2, v2, cov2, settings, res, v)

    if pc.recommended_method == "frisbee_max":
        # one object has no covariance: the worst case stays the recommendation
        if not a.short_term_valid:
            a.warnings.append("short-term assumptions violated and one object has no covariance: "
                              "Frisbee's maximum Pc kept (nc3d uses one covariance only)")
        return
    rec, method = recommend(pc.foster, None if res is None else res.nc, pc.montecarlo,
                            short_term_valid=a.short_term_valid, mc_ci95=pc.montecarlo_ci95,
                            cutoffs=cut)
    if rec is not None:
        pc.recommended, pc.recommended_method = rec, method
    if method == "foster_unvalidated":
        a.warnings.append("short-term (2-D) assumptions violated and no 3-D result: the 2-D Pc "
                          "is shown unvalidated")


def _montecarlo(a, r1, v1, cov1, r2, v2, cov2, settings, res, validity) -> None:
    """rmm.risk.montecarlo over the nc3d window widened by 25 % each side (or, without nc3d, the
    ±k-sigma encounter duration capped at half an orbit)."""
    from rmm.risk.montecarlo import montecarlo_pc

    mcs = settings.montecarlo
    if res is not None:
        lo, hi = res.window
        pad = 0.25 * (hi - lo)
        window = (lo - pad, hi + pad)
    else:
        half = min(float(validity.duration_s), 0.5 * float(validity.period_s))
        if not (math.isfinite(half) and half > 0):
            a.warnings.append("Monte Carlo not run: no finite encounter window")
            return
        window = (-half, half)
    try:
        mc = montecarlo_pc(r1, v1, cov1, r2, v2, cov2, a.hbr_m, window, n_samples=mcs.samples,
                           seed=mcs.seed, batch=mcs.batch)
    except RmmError as exc:
        a.warnings.append(f"Monte Carlo not computed: {exc.one_line()}")
        return
    a.pc.montecarlo = _num(mc.estimate)
    a.pc.montecarlo_ci95 = [_num(mc.ci95[0]), _num(mc.ci95[1])]
    a.pc.montecarlo_samples = int(mc.samples)
    a.pc.montecarlo_hits = int(mc.hits)
    a.pc.montecarlo_window_s = [float(window[0]), float(window[1])]


def _num(x) -> float | None:
    v = float(np.asarray(x, dtype=float))
    return v if math.isfinite(v) else None
