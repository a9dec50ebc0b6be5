"""The 3-D checks of `rmm assess`: nc3d, the usage-violation indicators, the optional Monte Carlo,
and the recommended Pc. Fills the `Assessment` fields the 2-D step leaves for them.

Called by rmm.assess for a chunk of events at once, with both inertial states (at the refined TCA)
and inertial 6×6 covariances (zeros for an object without covariance), stacked (n, 3) / (n, 6, 6).
A failure here (e.g. a non-elliptic orbit) never loses the 2-D result: it becomes a warning, nc3d
stays null, and `recommend` says what was used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rmm.errors import RmmError


def nc3d_many(r1, v1, cov1, r2, v2, cov2, hbr, *, sigma_window: float, rtol: float) -> list:
    """rmm.risk.nc3d.nc3d_many (branch nc3dvec) when it is there, else nc3d event by event:
    element i is the Nc3dResult of event i or the RmmError its nc3d raised."""
    try:
        from rmm.risk.nc3d_cartesian import nc3d_many as many
    except ImportError:
        many = _nc3d_each
    return many(r1, v1, cov1, r2, v2, cov2, hbr, sigma_window=sigma_window, rtol=rtol)


def _nc3d_each(r1, v1, cov1, r2, v2, cov2, hbr, **options) -> list:
    from rmm.risk.nc3d_cartesian import nc3d

    out = []
    for i in range(len(hbr)):
        try:
            out.append(nc3d(r1[i], v1[i], cov1[i], r2[i], v2[i], cov2[i], float(hbr[i]),
                            **options))
        except RmmError as exc:
            out.append(exc)
    return out


def apply_3d_many(assessments: list, r1, v1, cov1, r2, v2, cov2, settings) -> None:
    """nc3d + indicators (+ Monte Carlo when asked) → a.short_term_valid, a.violations,
    a.indicators, a.pc.nc3d*, a.pc.montecarlo*, a.pc.recommended(_method), for each event."""
    from rmm.risk.validity import ValidityCutoffs, check

    vs = settings.validity
    if not vs.nc3d or not assessments:
        return
    cut = ValidityCutoffs.from_settings(vs)
    hbr = np.array([a.hbr_m for a in assessments], dtype=float)
    results = nc3d_many(r1, v1, cov1, r2, v2, cov2, hbr, sigma_window=vs.sigma_k,
                        rtol=vs.nc3d_rtol)
    results = [None if isinstance(res, RmmError) else res for res in
               _nc3d_warnings(assessments, results)]
    nan = float("nan")
    nc = np.array([nan if res is None else res.nc for res in results], dtype=float)
    peak = np.array([nan if res is None else res.rate_peak_time for res in results], dtype=float)
    pc2d = np.array([nan if a.pc.foster is None else a.pc.foster for a in assessments])
    v = check(r1, v1, cov1, r2, v2, cov2, pc2d=pc2d, nc3d=nc, rate_peak_time=peak, cutoffs=cut)
    valid = np.asarray(v.short_term_valid).tolist()
    values = {k: np.asarray(x, dtype=float).tolist() for k, x in v.indicators.items()}
    duration = np.asarray(v.duration_s, dtype=float).tolist()
    period = np.asarray(v.period_s, dtype=float).tolist()
    for i, (a, res) in enumerate(zip(assessments, results, strict=True)):
        a.short_term_valid = bool(valid[i])
        a.violations = list(v.violations[i])
        a.indicators = {k: _num(x[i]) for k, x in values.items()}
        a.indicator_cutoffs = dict(v.cutoffs)
        a.encounter_duration_s = _num(duration[i])
        a.orbital_period_s = _num(period[i])
        inputs = (r1[i], v1[i], cov1[i], r2[i], v2[i], cov2[i])
        _recommend(a, inputs, res, duration[i], period[i], settings, cut)


def _nc3d_warnings(assessments: list, results: list) -> list:
    """Fill the nc3d fields and warnings of each event; returns `results` unchanged."""
    from rmm.risk.validity import nc_probability

    for a, res in zip(assessments, results, strict=True):
        if isinstance(res, RmmError):
            a.warnings.append(f"nc3d not computed: {res.one_line()}")
            continue
        for label, rep in zip(("OBJECT1", "OBJECT2"), res.cov_repaired, strict=True):
            if rep:
                a.warnings.append(f"nc3d: {label} 6x6 covariance not positive semidefinite: "
                                  f"negative correlation eigenvalues clipped to zero")
        pc = a.pc
        pc.nc3d = float(nc_probability(res.nc))
        pc.nc3d_nc = res.nc
        pc.nc3d_poisson = res.pc
        pc.nc3d_window_s = [res.window[0], res.window[1]]
        pc.nc3d_rate_peak_s = res.rate_peak_time
    return results


def _recommend(a: Any, inputs: tuple, res, duration: float, period: float, settings,
               cut) -> None:
    """The optional Monte Carlo, then the recommended Pc (rmm.risk.validity.recommend)."""
    from rmm.risk.validity import recommend

    pc = a.pc
    current = pc.recommended if pc.recommended is not None else pc.nc3d
    mcs = settings.montecarlo
    if mcs.auto and current is not None and current >= mcs.auto_min_pc:
        _montecarlo(a, *inputs, settings, res, duration, period)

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


def _montecarlo(a, r1, v1, cov1, r2, v2, cov2, settings, res, duration, period) -> None:
    """rmm.risk.montecarlo over the nc3d window widened by 25 % each side (or, without nc3d, the
    ±k-sigma encounter duration capped at half an orbit)."""
    from rmm.risk.montecarlo import montecarlo_pc

    mcs = settings.montecarlo
    if res is not None:
        lo, hi = res.window
        pad = 0.25 * (hi - lo)
        window = (lo - pad, hi + pad)
    else:
        half = min(float(duration), 0.5 * float(period))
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
