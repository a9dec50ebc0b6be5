r"""Curvilinear 3-D expected collision count Nc (Hall 2021) as NASA CARA's Pc3D_Hall computes it
(CARA note: /work/shared/research/curvilinear-nc.md, sections cited as §).

    nc3d(r1, v1, cov1, r2, v2, cov2, hbr, *, window=None, limits=None, n_eph=None) -> Nc3dResult
    nc3d_many(events, **options) -> list[Nc3dResult | RmmError]

Inputs: both inertial states at TCA (m, m/s), their 6×6 inertial covariances (m², m²/s, m²/s²)
and the combined hard-body radius HBR (m). Times in results are seconds from the given TCA.

Method (one module per step):
  pdf.py     each covariance read as a Gaussian in equinoctial elements at TCA (§1.5), retrograde
             re-orientation (§1.2); two-body motion moves only λ (§2.1);
  pop.py     at every time, the linearisation centre of each object whose image is the peak-overlap
             position of the two PDFs, by CARA's fixed-point iteration with the energy-limited step
             (§2.3); the relative Gaussian about it (§2.4);
  rate.py    the collision rate Ṅc(t): flux into the HBR sphere, 5810-point Lebedev rule with
             Coppola's ν factor, the small-HBR rate and the MS2eff > 1491 cut (§3.1);
  window.py  Coppola's linear bounds τ0, τ1, the vis-viva periods, the encounter segment
             [T_A, T_B] (§3.2);
  refine.py  CARA's adaptive refinement, trapezoid integration, convergence rules, conjunction
             interval (§3.3–3.5);
  params.py  CARA's defaults (§3.6).

Pc = min(1, Nc) when converged, else None with a reason (Hall: Nc = Pc for a temporally
isolated encounter; Nc >= Pc otherwise). Not implemented: CARA's DCP cross-correlation correction
(§3.8, no DCP data reach this function), the element-space NPD remediation (off by default in
CARA), the Texpand window modes (§3.7) and AccelerateRefinement (off by default).

Window modes: window=None (default: Coppola's [τ0, τ1] then adaptive refinement, CARA method 3.0);
window="segment" (the whole encounter segment [T_A, T_B] as initial window, i.e. CARA's
Tmin/Tmax_initial = ∓∞, method 3.5); window=(t0, t1) explicit (±inf allowed, meaning T_A/T_B).
limits=(T_A, T_B) forces the segment limits (skips the segment search). n_eph: points of the
initial grid (CARA default 101). CARA's Alfano tests: window=limits=(−T_L, T_L), n_eph=1000.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from rmm.errors import CovarianceError, GeometryError, RmmError
from rmm.risk.nc3d import pop, rate, refine, window
from rmm.risk.nc3d import window as window_mod
from rmm.risk.nc3d.params import DEFAULTS, Params
from rmm.risk.nc3d.pdf import PairPdf, UndefinedElements, pair_pdf
from rmm.risk.nc3d.pop import RelativeGaussian, peak_overlap, relative_gaussian
from rmm.risk.nc3d.rate import collision_rate

__all__ = ["nc3d", "nc3d_many", "Nc3dResult", "Params", "DEFAULTS", "PairPdf", "pair_pdf",
           "relative_gaussian", "peak_overlap", "RelativeGaussian", "collision_rate", "pop",
           "rate", "refine", "window"]


@dataclass
class Nc3dResult:
    """One event's curvilinear 3-D Nc and what an analyst checks. Times in s from the given TCA.

    pc: min(1, Nc) when converged, else None; nc: the expected number of collisions Nc (also when
      not converged, for diagnosis; None when it could not be computed); converged: bool;
      reason: why not converged / undefined (None when converged);
    t_peak: time of the peak rate (CARA TpeakConj) [s]; t_a_conj, t_b_conj: the conjunction
      interval (CARA TaConj, TbConj, §3.5) [s]; t_a, t_b: the encounter-segment limits (CARA
      Tmin_limit/Tmax_limit, T_A/T_B) [s]; segment_found: False when T_A, T_B are CARA's ∓P0/2
      fallback; limits_given: the caller forced them;
    tau0, tau1: Coppola's linear bounds (γ = 1e-16) [s]; t_min, t_max: the final grid span [s];
    t_min_initial, t_max_initial: the initial window [s];
    period1, period2: vis-viva orbital periods [s];
    pop_iter_max, pop_iter_mean: POP iterations over the grid; pop_failures: grid points whose POP
      failed (energy >= 0 or undefined elements); pop_unconverged: points whose POP did not converge;
    n_rate_evals: time points evaluated; n_refine: refinement passes;
    avg_leb_numb: CARA's AvgLebNumb (rate-weighted number of sphere points above 1e-3 of the
      maximum; CARA's 3D-Nc 'inaccurate' indicator is max(0, (58.1 − it)/58.1) > 0.01);
    nc_small_hbr: Nc from the small-HBR rate (CARA Nc_SmallHBR);
    reoriented: states were re-expressed in the rotated frame of §1.2;
    t, ncdot: the grid [s] and the rate there [1/s] (NaN where the POP did not converge)."""

    pc: float | None
    nc: float | None
    converged: bool
    reason: str | None = None
    t_peak: float = math.nan
    t_a_conj: float = math.nan
    t_b_conj: float = math.nan
    t_a: float = math.nan
    t_b: float = math.nan
    segment_found: bool = False
    limits_given: bool = False
    tau0: float = math.nan
    tau1: float = math.nan
    t_min: float = math.nan
    t_max: float = math.nan
    t_min_initial: float = math.nan
    t_max_initial: float = math.nan
    period1: float = math.nan
    period2: float = math.nan
    pop_iter_max: int = 0
    pop_iter_mean: float = math.nan
    pop_failures: int = 0
    pop_unconverged: int = 0
    n_rate_evals: int = 0
    n_refine: int = 0
    avg_leb_numb: float = math.nan
    nc_small_hbr: float | None = None
    reoriented: bool = False
    t: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    ncdot: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)


@functools.lru_cache(maxsize=1)
def _blas_controller():
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread():
    """A context in which BLAS runs on one thread. nc3d's matrix products are small (the sphere
    sum's (5810 × 10) @ (10 × 3m) per block, batched 3×3 and 6×6 products): on the shared 2-core
    machine OpenBLAS's own threads made a whole nc3d 2.2x slower in CPU time (median over the
    fixture LEO events, 170-182 ms against 76-83 ms, bench/nc3d.py)."""
    return _blas_controller().limit(limits=1, user_api="blas")


def _checked(r1, v1, cov1, r2, v2, cov2, hbr):
    vecs = [np.asarray(x, dtype=float) for x in (r1, v1, r2, v2)]
    covs = [np.asarray(c, dtype=float) for c in (cov1, cov2)]
    if any(x.shape != (3,) for x in vecs):
        raise GeometryError("nc3d: states must be 3-vectors r1, v1, r2, v2 [m, m/s]")
    if any(c.shape != (6, 6) for c in covs):
        raise CovarianceError("nc3d: covariances must be 6x6 inertial [m², m²/s, m²/s²]")
    if not all(np.all(np.isfinite(x)) for x in vecs):
        raise GeometryError("nc3d: state not finite")
    if not all(np.all(np.isfinite(c)) for c in covs):
        raise CovarianceError("nc3d: covariance not finite")
    h = float(np.sum(np.asarray(hbr, dtype=float)))      # two radii are summed, as CARA does
    if not h > 0.0:
        raise GeometryError(f"nc3d: combined HBR must be positive, got {h}")
    return vecs, covs, h


def _initial_window(win, tau0, tau1, t_a, t_b):
    if win is None:
        lo, hi = tau0, tau1
    elif isinstance(win, str):
        if win != "segment":
            raise ValueError(f"nc3d: window must be None, 'segment' or (t0, t1), got {win!r}")
        lo, hi = t_a, t_b
    else:
        lo, hi = (float(x) for x in win)
        lo = t_a if lo == -math.inf else lo
        hi = t_b if hi == math.inf else hi
    lo, hi = max(lo, t_a), min(hi, t_b)                   # §3.2: intersected with the segment
    if not lo < hi:
        lo, hi = t_a, t_b
    return lo, hi


def nc3d(r1, v1, cov1, r2, v2, cov2, hbr, *, window=None, limits=None, n_eph: int | None = None,
         params: Params = DEFAULTS) -> Nc3dResult:
    """Curvilinear 3-D Nc of one event (module doc). r, v (3,) inertial at TCA [m, m/s]; cov
    (6, 6) inertial [m², m²/s, m²/s²]; hbr [m] combined (or two radii, summed). window, limits,
    n_eph: see the module doc. Raises GeometryError / CovarianceError for unusable input (wrong
    shapes, non-finite values, HBR <= 0); undefined elements give a result with pc None and the
    reason."""
    with one_blas_thread():
        return _nc3d(r1, v1, cov1, r2, v2, cov2, hbr, window, limits, n_eph, params)


def _nc3d(r1, v1, cov1, r2, v2, cov2, hbr, window, limits, n_eph, params) -> Nc3dResult:
    (r1, v1, r2, v2), (cov1, cov2), h = _checked(r1, v1, cov1, r2, v2, cov2, hbr)
    n_eph = params.n_eph if n_eph is None else int(n_eph)
    if n_eph < 3:
        raise ValueError(f"nc3d: n_eph must be at least 3, got {n_eph}")
    if math.isinf(h):
        return Nc3dResult(pc=1.0, nc=math.inf, converged=True, reason="infinite HBR: Pc = 1")
    tau0, tau1 = window_mod.coppola_bounds(r1, v1, cov1, r2, v2, cov2, h, params.gamma)
    p1, p2 = window_mod.period(r1, v1), window_mod.period(r2, v2)
    base = dict(tau0=tau0, tau1=tau1, period1=p1, period2=p2, limits_given=limits is not None)
    try:
        pdf = pair_pdf(r1, v1, cov1, r2, v2, cov2)
    except UndefinedElements as exc:
        return Nc3dResult(pc=None, nc=None, converged=False, reason=str(exc), **base)
    if limits is not None:
        t_a, t_b = (float(x) for x in limits)
        found = True
    else:
        tau_m = 0.5 * (tau0 + tau1)
        t_a, t_b, found = window_mod.segment_limits(pdf.e0, p1, p2, tau_m, pdf.mu)
    if not t_a < t_b:
        raise GeometryError(f"nc3d: segment limits must satisfy T_A < T_B, got {t_a}, {t_b}")
    lo, hi = _initial_window(window, tau0, tau1, t_a, t_b)

    def evaluate(times):
        rel = relative_gaussian(pdf, times, h, params)
        rt = collision_rate(rel, h, params)
        return dict(ncdot=rt.ncdot, ncdot_small_hbr=rt.ncdot_small_hbr, md2eff=rt.md2eff,
                    ms2eff=rt.ms2eff, leb_numb=rt.leb_numb, pop_converged=rel.converged,
                    pop_iterations=rel.iterations, pop_failure=rel.failure)

    coppola = (tau0, tau1) if window is None else None
    out = refine.refine(evaluate, lo, hi, t_a, t_b, n_eph, coppola=coppola, params=params)
    c = out.curve
    nc, nc_sh, cum = refine.integrate(c, params)
    ok, why = refine.converged(out, limits is not None, params)
    t_peak, t_ac, t_bc = refine.conjunction_interval(c, nc, cum, params) if ok else (math.nan,) * 3
    return Nc3dResult(
        pc=min(1.0, nc) if ok else None, nc=nc, converged=ok, reason=why,
        t_peak=t_peak, t_a_conj=t_ac, t_b_conj=t_bc, t_a=t_a, t_b=t_b, segment_found=found,
        t_min=float(c.t[0]), t_max=float(c.t[-1]), t_min_initial=out.t_min_initial,
        t_max_initial=out.t_max_initial, pop_iter_max=int(c.pop_iterations.max()),
        pop_iter_mean=float(c.pop_iterations.mean()),
        pop_failures=int(np.count_nonzero(c.pop_failure)),
        pop_unconverged=int(np.count_nonzero(~c.pop_converged)), n_rate_evals=c.n_evals,
        n_refine=out.n_refine, avg_leb_numb=refine.avg_leb_numb(c, nc), nc_small_hbr=nc_sh,
        reoriented=pdf.reoriented, t=c.t, ncdot=c.ncdot, **base)


def nc3d_many(events, **options) -> list[Nc3dResult | RmmError]:
    """nc3d of each event of `events` (an iterable of (r1, v1, cov1, r2, v2, cov2, hbr) tuples or
    of dicts with those keys): element i is event i's Nc3dResult, or the RmmError nc3d raised for
    it (a bad event never fails the others). A loop over events: the refinement branches per event
    (refine.py); each event's work is vectorised over its time points and sphere points."""
    keys = ("r1", "v1", "cov1", "r2", "v2", "cov2", "hbr")
    out: list[Nc3dResult | RmmError] = []
    with one_blas_thread():
        for ev in events:
            args = [ev[k] for k in keys] if isinstance(ev, dict) else list(ev)
            try:
                out.append(nc3d(*args, **options))
            except RmmError as exc:
                out.append(exc)
    return out



