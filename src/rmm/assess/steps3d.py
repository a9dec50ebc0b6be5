"""The 3-D step of `rmm assess`: NASA CARA's PcMultiStep after the 2-D Pc (rmm.risk.multistep
holds the decision on numbers and documents it step by step; this module computes the numbers).

Called by rmm.assess for a chunk of events at once with the CDM's own states (not moved to the
refined TCA: CARA passes its 2D-Nc/3D-Nc the states that are NOT TCA-corrected, CARA note §5.2
step 5) and the inertial 6×6 covariances (zeros for an object without covariance), stacked
(n, 3) / (n, 6, 6); times in the results are seconds from the CDM's TCA. Per event:

  step 1 gate  an object without covariance keeps Frisbee's maximum Pc; a zero velocity
               covariance keeps the 2-D Pc (no indicators, no 3-D; `zero_velocity_covariance`);
  step 3       CARA's usage-violation indicators (rmm.risk.usage) → short_term_valid;
  step 4       where they fire (or did not converge): the curvilinear 3-D Nc (rmm.risk.nc3d) with
               the window `nc3d_window` chooses, and its own indicators;
  step 5       the Monte Carlo (rmm.risk.montecarlo, equinoctial by default) where
               `montecarlo_question` asks for one, on the window CARA's PcMultiStepWithSDMC
               derives from the 3-D Nc (`sdmc_window`), sized for ~400 hits at the larger value
               and capped at montecarlo.max_samples; then `recommend`.

A failure of any 3-D part never loses the 2-D result: it becomes a warning and the decision
reads the part as missing. scipy, nc3d, the Monte Carlo and the Cartesian nc3d are imported
inside the functions that need them: an event that needs no 3-D pays for none of them.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from rmm.assess.result import McSummary, Nc3dSummary
from rmm.errors import RmmError
from rmm.risk.multistep import (
    Cutoffs,
    Evidence,
    McEvidence,
    Scale,
    montecarlo_question,
    nc3d_indicators,
    nc3d_window,
    recommend,
    zero_velocity_covariance,
)
from rmm.risk.nc3d import nc3d
from rmm.risk.usage import UsageCutoffs, usage_violations_many


def apply_3d_many(assessments: list, r1, v1, cov1, r2, v2, cov2, settings) -> None:
    """Steps 1 (after the 2-D Pc) to 5 of the decision for each event: fills a.indicators,
    a.short_term_valid, a.nc3d, a.montecarlo and a.pc.recommended(_method, _reason)."""
    if not assessments:
        return
    vs = settings.validity
    scale, cut = Scale.from_risk(settings.risk), Cutoffs.from_settings(vs)
    if vs.nc3d_cartesian:
        _cartesian(assessments, r1, v1, cov1, r2, v2, cov2)
    inputs = [(r1[i], v1[i], cov1[i], r2[i], v2[i], cov2[i]) for i in range(len(assessments))]
    todo = []
    for i, a in enumerate(assessments):
        pc = a.pc
        if pc.recommended_method == "frisbee_max":        # step 1: an object without covariance
            pc.recommended_reason = ("Frisbee's maximum Pc: one object has no covariance (CARA's "
                                     "gate: all-zero position diagonal; no indicators, no 3-D)")
            continue
        gate = _velocity_gate(a, cov1[i], cov2[i])
        if gate is not None and pc.foster is not None:  # step 1 after the 2-D Pc
            a.covariance_notes.append(f"{gate}: the 2-D Pc is kept without indicators or 3-D Nc "
                                      f"(CARA's PcMultiStep gate)")
            evidence = Evidence(pc.foster, None, gate=gate)
        elif not vs.nc3d:
            evidence = Evidence(pc.foster, None)
        else:
            todo.append(i)
            continue
        forced = _forced(a, settings)
        if forced:
            evidence = replace(evidence, mc=_montecarlo(a, inputs[i], None, forced, settings))
        _decide(a, evidence, scale, cut)
    usage = _usage_many([inputs[i] for i in todo], [assessments[i].hbr_m for i in todo], vs)
    for i, uv in zip(todo, usage, strict=True):
        a = assessments[i]
        window = _fill_usage(a, uv, vs)
        evidence = Evidence(a.pc.foster, a.short_term_valid)
        res = None
        if not a.short_term_valid:                         # step 4
            res = _nc3d(a, inputs[i], window)
            evidence = _with_nc3d(a, evidence, res, window, cut)
        why = montecarlo_question(evidence, scale, cut)
        if not settings.montecarlo.resolve:
            if why is not None:
                a.warnings.append(f"{why}: no Monte Carlo (montecarlo.resolve = false)")
            why = None
        why = why or _forced(a, settings)
        if why:
            evidence = replace(evidence, mc=_montecarlo(a, inputs[i], res, why, settings))
        _decide(a, evidence, scale, cut)


def _decide(a, e: Evidence, scale: Scale, cut: Cutoffs) -> None:
    rec = recommend(e, scale, cut)
    pc = a.pc
    pc.recommended, pc.recommended_method, pc.recommended_reason = rec.value, rec.method, rec.reason
    a.warnings += [w for w in rec.warnings if w not in a.warnings]


def _velocity_gate(a, c1, c2) -> str | None:
    for obj, c in zip(a.objects, (c1, c2), strict=True):
        why = zero_velocity_covariance(c)
        if why is not None:
            return f"{obj.label} {why}"
    return None


def _forced(a, settings) -> str | None:
    """--mc (montecarlo.auto with auto_min_pc = 0) or montecarlo.auto above auto_min_pc."""
    m = settings.montecarlo
    pc = a.pc.foster if a.pc.foster is not None else a.pc.recommended
    if m.auto and (m.auto_min_pc <= 0 or (pc is not None and pc >= m.auto_min_pc)):
        return "--mc" if m.auto_min_pc <= 0 else f"montecarlo.auto (Pc >= {m.auto_min_pc:g})"
    return None


# ----------------------------------------------------------------------------- step 3


def _usage_many(events: list[tuple], hbr: list[float], vs) -> list:
    """rmm.risk.usage.usage_violations_many over the events (one batched call): element i is
    event i's UsageViolations or the RmmError it raised."""
    if not events:
        return []
    cut = UsageCutoffs(extended=vs.usage_extended, offset=vs.usage_offset,
                       inaccurate=vs.usage_inaccurate)
    stacked = [np.stack([ev[j] for ev in events]) for j in range(6)]
    return usage_violations_many(*stacked, np.asarray(hbr, dtype=float), cutoffs=cut)


def _fill_usage(a, uv, vs) -> str | None:
    """a.indicators & co. from a UsageViolations; returns nc3d's initial window (step 4)."""
    if isinstance(uv, Exception):
        a.short_term_valid = False
        a.indicators_converged = False
        a.warnings.append(f"usage-violation indicators not computed: {_one_line(uv)}")
        return nc3d_window((), False)
    a.indicators = {"npd_primary": bool(uv.npd_primary), "npd_secondary": bool(uv.npd_secondary),
                    "npd_combined": bool(uv.npd_combined), "extended": _num(uv.extended),
                    "offset": _num(uv.offset), "inaccurate": _num(uv.inaccurate)}
    a.indicator_cutoffs = {"extended": vs.usage_extended, "offset": vs.usage_offset,
                           "inaccurate": vs.usage_inaccurate}
    a.violations = list(uv.fired)
    a.indicators_converged = bool(uv.converged)
    a.short_term_valid = bool(uv.converged) and not uv.fired
    a.orbital_period_s = _num(uv.period_min_s)
    a.usage = {k: _jsonable(getattr(uv, k, None)) for k in (
        "t_rl", "sigma_rl", "t_cl", "sigma_cl", "log_pc_correction", "nc2d_small_hbr",
        "nc2d_lo", "nc2d_hi", "period_min_s", "refinements", "reason")}
    if not uv.converged:
        a.warnings.append("usage-violation indicators did not converge"
                          + (f": {uv.reason}" if getattr(uv, "reason", None) else ""))
    return nc3d_window(tuple(uv.fired), bool(uv.converged))


# ----------------------------------------------------------------------------- step 4


def _nc3d(a, inputs: tuple, window: str | None):
    """The curvilinear 3-D Nc (rmm.risk.nc3d imports scipy: only here)."""
    try:
        return nc3d(*inputs, a.hbr_m, window=window)
    except RmmError as exc:
        a.warnings.append(f"nc3d not computed: {exc.one_line()}")
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        a.warnings.append(f"nc3d not computed: {type(exc).__name__}: {exc}")
    return None


def _with_nc3d(a, e: Evidence, res, window: str | None, cut: Cutoffs) -> Evidence:
    """a.nc3d and a.pc.nc3d* from the result, the 3-D indicators; the evidence with them."""

    if res is None:
        return e
    values, fired = nc3d_indicators(res.t_a_conj, res.t_b_conj, res.t_a, res.t_b,
                                    res.avg_leb_numb, res.nc, cut)
    a.nc3d = Nc3dSummary(
        window=window or "coppola", converged=bool(res.converged), reason=res.reason,
        pc=_num(res.pc), nc=_num(res.nc), peak_s=_num(res.t_peak),
        conjunction_s=[_num(res.t_a_conj), _num(res.t_b_conj)],
        segment_s=[_num(res.t_a), _num(res.t_b)], segment_found=bool(res.segment_found),
        coppola_s=[_num(res.tau0), _num(res.tau1)], grid_s=[_num(res.t_min), _num(res.t_max)],
        pop_iterations_max=int(res.pop_iter_max), pop_iterations_mean=_num(res.pop_iter_mean),
        pop_failures=int(res.pop_failures), pop_unconverged=int(res.pop_unconverged),
        avg_leb_numb=_num(res.avg_leb_numb), rate_evaluations=int(res.n_rate_evals),
        refinements=int(res.n_refine), indicators=values,
        indicator_cutoffs={"extended": cut.nc3d_extended, "offset": cut.nc3d_offset,
                           "inaccurate": cut.nc3d_inaccurate,
                           "inaccurate_min_nc": cut.nc3d_inaccurate_min_nc},
        violations=fired if res.converged else [])
    a.pc.nc3d, a.pc.nc3d_nc = _num(res.pc), _num(res.nc)
    if not res.converged:
        a.warnings.append(f"nc3d did not converge: {res.reason}")
        return e
    if fired:
        a.warnings.append(f"the 3-D Nc's own indicators fired: {', '.join(fired)}")
    return Evidence(e.pc2d, e.short_term_valid, a.pc.nc3d, tuple(fired))


# ----------------------------------------------------------------------------- step 5


def _montecarlo(a, inputs: tuple, res, why: str, settings) -> McEvidence | None:
    """The Monte Carlo on CARA's SDMC window from the 3-D Nc (CARA note §6.2): the conjunction
    interval widened to max(3 (TbConj − TaConj), 180 s) within the segment, or the whole segment
    when the 3-D Nc had violations or did not converge; the Monte Carlo's own default window
    (Coppola's bounds within ±P/4) without a 3-D result. Sized for ~400 hits at the larger of
    the 2-D and 3-D values (montecarlo.samples = 0), capped at montecarlo.max_samples."""
    from rmm.risk.montecarlo import montecarlo_pc, required_samples, sdmc_window

    m = settings.montecarlo
    window = limits = None
    if res is not None and math.isfinite(res.t_a) and math.isfinite(res.t_b):
        limits = (res.t_a, res.t_b)
        whole = not res.converged or bool(a.nc3d and a.nc3d.violations) or not (
            math.isfinite(res.t_a_conj) and math.isfinite(res.t_b_conj))
        try:
            window = sdmc_window(res.t_a_conj, res.t_b_conj, res.t_a, res.t_b, violations=whole)
        except RmmError:
            window = limits
    values = [x for x in (a.pc.foster, a.pc.nc3d) if x is not None and x > 0]
    hint = max(values) if values else None
    n = m.samples if m.samples > 0 else required_samples(hint, maximum=m.max_samples)
    capped = m.samples == 0 and n >= m.max_samples
    try:
        mc = montecarlo_pc(*inputs, a.hbr_m, window=window, limits=limits, n_samples=n,
                           seed=m.seed, batch=m.batch, workers=m.workers or None,
                           sampling=m.sampling)
    except RmmError as exc:
        a.warnings.append(f"Monte Carlo not computed: {exc.one_line()}")
        return None
    a.montecarlo = McSummary(
        why=why, sampling=mc.sampling, estimate=_num(mc.estimate),
        ci95=[_num(mc.ci95[0]), _num(mc.ci95[1])], hits=int(mc.hits), trials=int(mc.trials),
        samples=int(mc.samples), capped=capped, seed=int(mc.seed),
        window_s=[float(mc.window[0]), float(mc.window[1])],
        window_requested_s=[float(mc.window_requested[0]), float(mc.window_requested[1])],
        window_widened=bool(mc.window_widened), window_covers=bool(mc.window_covers),
        limits_s=[_num(mc.limits[0]), _num(mc.limits[1])], hits_near_edges=int(mc.hits_near_edges),
        contact_at_start=int(mc.contact_at_start), invalid_samples=int(mc.invalid_samples))
    p = a.pc
    p.montecarlo, p.montecarlo_ci95 = a.montecarlo.estimate, a.montecarlo.ci95
    p.montecarlo_samples, p.montecarlo_hits = a.montecarlo.trials, a.montecarlo.hits
    if mc.hits_near_edges:
        a.warnings.append(f"Monte Carlo: {mc.hits_near_edges} hits in the first or last 5 % of "
                          f"its window (CARA's SDMC 'extended')")
    if not mc.window_covers:
        a.warnings.append("Monte Carlo: some sampled encounters lie outside its window")
    return McEvidence(mc.estimate, mc.ci95[0], mc.ci95[1], int(mc.hits), int(mc.trials),
                      covers=bool(mc.window_covers), capped=capped)


# ----------------------------------------------------------------------------- the old method


def _cartesian(assessments, r1, v1, cov1, r2, v2, cov2) -> None:
    """pc.nc3d_cartesian: rmm 0.1's Cartesian 3-D Pc, for comparison only (never recommended)."""
    from rmm.risk.nc3d_cartesian import nc3d_many

    hbr = np.array([a.hbr_m for a in assessments], dtype=float)
    for a, res in zip(assessments, nc3d_many(r1, v1, cov1, r2, v2, cov2, hbr), strict=True):
        if isinstance(res, RmmError):
            a.warnings.append(f"nc3d_cartesian not computed: {res.one_line()}")
        else:
            a.pc.nc3d_cartesian = _num(min(res.nc, 1.0))


def _one_line(exc: Exception) -> str:
    return exc.one_line() if isinstance(exc, RmmError) else f"{type(exc).__name__}: {exc}"


def _jsonable(x: Any) -> Any:
    if isinstance(x, (bool, int, str)) or x is None:
        return x
    try:
        return _num(x)
    except (TypeError, ValueError):
        return str(x)


def _num(x) -> float | None:
    if x is None:
        return None
    v = float(np.asarray(x, dtype=float))
    return v if math.isfinite(v) else None
