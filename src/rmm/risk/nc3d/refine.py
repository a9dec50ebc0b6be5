r"""The time grid: CARA's adaptive refinement of the rate curve, the integration and its
convergence rules, and the conjunction interval (CARA note §3.3–3.5).

Starting from an equally spaced grid on the initial window, each pass evaluates the new points
(POP + rate, a vectorised call over all of them) and applies the first matching rule of §3.3:

 1. no POP converged anywhere: widen (first pass from a Coppola start: ±max(|τ0|, |τ1|, Δτ);
    else the whole segment [T_A, T_B]) or, when the grid already spans the segment, double Neph
    (while Neph <= 8·101) on a fresh grid; else
 2. with Ṅmax the largest rate (at n*), cut = ρ·Ṅmax, ρ = 2.5409e-6:
    b/c. n* at an end of the grid that is inside the segment: one point dT0 further out;
    d/e. an end rate above the cut inside the segment: the same;
    f.  Ṅmax = 0: walk toward the minimum of MD2eff by bisection, until MD2eff changes by < 1e-2
        (absolute or relative) over an interval < 0.1 of the grid span;
    g.  the 4 largest local peaks: bisect the side intervals whose rate drops by more than 0.2 of
        the peak or that are >= 2x the opposite interval; else bisect both intervals of every point
        holding more than 2 % of the trapezoid sum (end points also get a point ±dT0 outward,
        unclipped, when they lie inside the segment — CARA's quirk, kept); else bisect the
        intervals longer than 1/N_dur of the span of the points above the cut (+1 neighbour each
        side), N_dur = max(51, round((Neph − 1)/2)); else stop.
 3. stop after 250 passes (then not converged).

dT0 = max((Tmax − Tmin)/2, |T_A|/(250/3), |T_B|/(250/3)) of the initial grid. CARA's
AccelerateRefinement (default off) is not implemented.

The driver is a Python loop per event: each pass depends on the values of the previous one (the
rules branch on the rate curve), so passes cannot be batched across events without changing the
rules; the work inside a pass (POP iterations, Lebedev sums) is vectorised over its new points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rmm.risk.nc3d.params import DEFAULTS, Params
from rmm.risk.nc3d.pop import FAIL_ELEMENTS

__all__ = ["Curve", "Outcome", "refine", "integrate", "conjunction_interval"]

_FIELDS = ("ncdot", "ncdot_small_hbr", "md2eff", "ms2eff", "leb_numb", "pop_converged",
           "pop_iterations", "pop_failure")


@dataclass
class Curve:
    """The evaluated time points, sorted: t [s from TCA] and per point the rate ncdot [1/s] (NaN
    where the POP did not converge), ncdot_small_hbr [1/s], md2eff, ms2eff, leb_numb and the POP's
    converged / iterations / failure."""

    t: np.ndarray = field(default_factory=lambda: np.empty(0))
    ncdot: np.ndarray = field(default_factory=lambda: np.empty(0))
    ncdot_small_hbr: np.ndarray = field(default_factory=lambda: np.empty(0))
    md2eff: np.ndarray = field(default_factory=lambda: np.empty(0))
    ms2eff: np.ndarray = field(default_factory=lambda: np.empty(0))
    leb_numb: np.ndarray = field(default_factory=lambda: np.empty(0, int))
    pop_converged: np.ndarray = field(default_factory=lambda: np.empty(0, bool))
    pop_iterations: np.ndarray = field(default_factory=lambda: np.empty(0, int))
    pop_failure: np.ndarray = field(default_factory=lambda: np.empty(0, int))
    n_evals: int = 0

    def add(self, times, evaluate) -> None:
        """Evaluate the times not yet on the grid and insert them in order."""
        times = np.unique(np.asarray(times, float))
        times = times[~np.isin(times, self.t)]
        if times.size == 0:
            return
        values = evaluate(times)
        self.n_evals += times.size
        t = np.concatenate([self.t, times])
        order = np.argsort(t, kind="stable")
        self.t = t[order]
        for name in _FIELDS:
            setattr(self, name, np.concatenate([getattr(self, name), values[name]])[order])

    @property
    def rate(self) -> np.ndarray:
        """ncdot with NaN (unconverged POP) as 0, as CARA sums it."""
        return np.nan_to_num(self.ncdot, nan=0.0)


@dataclass
class Outcome:
    """The refined curve, how the refinement ended, and the window bookkeeping."""

    curve: Curve
    n_refine: int
    t_min_initial: float
    t_max_initial: float
    dt0: float


def _mid(t, i, j):
    return 0.5 * (t[i] + t[j])


def _next_points(c: Curve, t_a: float, t_b: float, dt0: float, n_dur: int,
                 params: Params) -> list[float]:
    """The new points of one pass (rules 2b–2g of CARA note §3.3); [] = stop."""
    t, rate = c.t, c.rate
    n = t.size
    r_max = float(rate.max()) if n else 0.0
    md = np.where(np.isfinite(c.md2eff), c.md2eff, np.inf)
    star = int(np.argmax(rate)) if r_max > 0.0 else int(np.argmin(md))
    cut = params.rate_cut_ratio * r_max
    if star == 0 and t[0] > t_a:                                         # b
        return [max(t[0] - dt0, t_a)]
    if star == n - 1 and t[-1] < t_b:                                    # c
        return [min(t[-1] + dt0, t_b)]
    if rate[0] > cut and t[0] > t_a:                                     # d
        return [max(t[0] - dt0, t_a)]
    if rate[-1] > cut and t[-1] < t_b:                                   # e
        return [min(t[-1] + dt0, t_b)]
    if n < 3:
        return []
    if r_max == 0.0:
        return _md_walk(t, md, star)                                     # f
    return _peak_points(t, rate, cut, t_a, t_b, dt0, n_dur, params)      # g


def _md_walk(t, md, star):
    """Rule f: bisect toward the smallest MD2eff when no rate is above 0."""
    n = t.size
    m = min(max(star, 1), n - 2)
    lo, hi = m - 1, m + 1
    b, a = (lo, hi) if md[lo] > md[hi] else (hi, lo)
    if abs(t[m] - t[a]) > 3.0 * abs(t[m] - t[b]):
        return [_mid(t, m, a)]
    d = abs(md[b] - md[m])
    md_min = float(np.min(md))
    small = (d < 1e-2) or (math.isfinite(md_min) and md_min > 0 and d < 1e-2 * md_min)
    if small and abs(t[m] - t[b]) < 0.1 * (t[-1] - t[0]):
        return []
    return [_mid(t, m, b)]


def _peak_points(t, rate, cut, t_a, t_b, dt0, n_dur, params: Params):
    """Rule g: peaks, then trapezoid shares, then resolution of the conjunction span."""
    n = t.size
    left = np.concatenate([[-np.inf], rate[:-1]])
    right = np.concatenate([rate[1:], [-np.inf]])
    peaks = np.flatnonzero((rate > 0.0) & (rate > left) & (rate > right))
    peaks = peaks[np.argsort(rate[peaks])[::-1][:4]]
    new: list[float] = []
    for p in peaks:
        for side in (-1, 1):
            q, o = p + side, p - side
            if not 0 <= q < n:
                continue
            drop = rate[p] - rate[q] > params.peak_tol * rate[p]
            longer = 0 <= o < n and abs(t[q] - t[p]) >= 2.0 * abs(t[o] - t[p])
            if drop or longer:
                new.append(_mid(t, p, q))
    if new:
        return new
    steps = np.diff(t)
    width = 0.5 * (np.concatenate([[0.0], steps]) + np.concatenate([steps, [0.0]]))
    share = width * rate
    total = share.sum()
    for j in np.flatnonzero(share > params.share_tol * total):
        if j > 0:
            new.append(_mid(t, j - 1, j))
        elif t[0] > t_a:
            new.append(t[0] - dt0)                                       # unclipped (CARA)
        if j < n - 1:
            new.append(_mid(t, j, j + 1))
        elif t[-1] < t_b:
            new.append(t[-1] + dt0)
    if new:
        return new
    keep = rate > cut
    keep = keep | np.concatenate([keep[1:], [False]]) | np.concatenate([[False], keep[:-1]])
    idx = np.flatnonzero(keep)
    span = t[idx[-1]] - t[idx[0]]
    pair = keep[:-1] & keep[1:] & (steps > span / n_dur)
    return [_mid(t, i, i + 1) for i in np.flatnonzero(pair)]


def refine(evaluate, t_min: float, t_max: float, t_a: float, t_b: float, n_eph: int, *,
           coppola: tuple[float, float] | None = None, params: Params = DEFAULTS) -> Outcome:
    """CARA's adaptive refinement (module doc) from the grid linspace(t_min, t_max, n_eph).

    evaluate(times) → dict of arrays (the Curve fields) for those times; coppola: (τ0, τ1) when
    the initial window is Coppola's (it changes how an all-unconverged first pass widens)."""
    curve = Curve()
    curve.add(np.linspace(t_min, t_max, n_eph), evaluate)
    t0_init, t1_init = t_min, t_max
    dt0 = max((t_max - t_min) / 2.0, abs(t_a) / (250.0 / 3.0), abs(t_b) / (250.0 / 3.0))
    n_refine = 0
    first = True
    while True:
        if not np.any(curve.pop_converged):
            if curve.t[0] <= t_a and curve.t[-1] >= t_b:
                if n_eph > params.max_neph_doubling:
                    break
                n_eph *= 2
                lo, hi = t_a, t_b
            elif coppola is not None and first:
                tau0, tau1 = coppola
                half = max(abs(tau0), abs(tau1), tau1 - tau0)
                lo, hi = max(-half, t_a), min(half, t_b)
            else:
                lo, hi = t_a, t_b
            fresh = Curve()
            fresh.n_evals = curve.n_evals
            fresh.add(np.linspace(lo, hi, n_eph), evaluate)
            curve = fresh
        else:
            n_dur = max(51, round((n_eph - 1) / 2))                     # CARA's N_dur
            new = _next_points(curve, t_a, t_b, dt0, n_dur, params)
            before = curve.t.size
            curve.add(new, evaluate)
            if curve.t.size == before:
                break
        first = False
        n_refine += 1
        if n_refine > params.n_refine_max:
            break
    return Outcome(curve, n_refine, t0_init, t1_init, dt0)


def _trapz_cumulative(t, y):
    if t.size < 2:
        return np.zeros_like(t)
    return np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (y[1:] + y[:-1]))])


def integrate(c: Curve, params: Params = DEFAULTS):
    """(Nc, Nc_small_hbr, cumulative Nc) by the trapezoid rule; NaN rates count 0; <= 1e-300 → 0."""
    cum = _trapz_cumulative(c.t, c.rate)
    nc = float(cum[-1]) if cum.size else 0.0
    sh = _trapz_cumulative(c.t, np.nan_to_num(c.ncdot_small_hbr, nan=0.0))
    nc_sh = float(sh[-1]) if sh.size else 0.0
    return (nc if nc > params.pc_tiny else 0.0), (nc_sh if nc_sh > params.pc_tiny else 0.0), cum


def converged(o: Outcome, user_limits: bool, params: Params = DEFAULTS) -> tuple[bool, str | None]:
    """CARA's convergence verdict (note §3.4) and, if not converged, why."""
    c = o.curve
    conv = c.pop_converged
    if o.n_refine >= params.n_refine_max:
        return False, f"time refinement did not finish in {params.n_refine_max} passes"
    if not np.any(conv):
        return False, "peak-overlap iteration converged at no time point"
    r_max = float(np.nanmax(np.where(conv, c.ncdot, -np.inf)))
    if not math.isfinite(r_max):
        return False, "collision rate not finite"
    if np.all(conv):
        return True, None
    if np.any(c.pop_failure >= FAIL_ELEMENTS):
        return False, "peak-overlap centre with undefined elements at some time point"
    if r_max == 0.0:
        if np.nanmin(c.ms2eff) > params.md2_cut or user_limits:
            return True, None
        return False, "zero rate where computed and unconverged peak-overlap points elsewhere"
    hot = np.flatnonzero(c.rate >= params.rate_cut_ratio * r_max)
    bad = ~conv
    for j in hot:
        if (j > 0 and bad[j - 1]) or (j < conv.size - 1 and bad[j + 1]):
            return False, "peak-overlap iteration did not converge next to a significant rate"
    return True, None


def conjunction_interval(c: Curve, nc: float, cum: np.ndarray, params: Params = DEFAULTS):
    """(TpeakConj, TaConj, TbConj) [s from TCA] (CARA note §3.5): the peak-rate time and the
    extreme times whose rate is >= ρ·max, widened to the points where the folded cumulative
    fraction min(F, 1 − F) exceeds 1e-6 (plus one neighbour). NaN when Nc = 0."""
    rate = c.rate
    if not nc > 0.0 or rate.max() <= 0.0:
        return math.nan, math.nan, math.nan
    peak = int(np.argmax(rate))
    hot = np.flatnonzero(rate >= params.rate_cut_ratio * rate[peak])
    lo, hi = hot[0], hot[-1]
    f = cum / cum[-1]
    inside = np.flatnonzero(np.minimum(f, 1.0 - f) > 1e-6)
    if inside.size:
        lo = min(lo, max(inside[0] - 1, 0))
        hi = max(hi, min(inside[-1] + 1, c.t.size - 1))
    return float(c.t[peak]), float(c.t[lo]), float(c.t[hi])


def avg_leb_numb(c: Curve, nc: float) -> float:
    """AvgLebNumb = ∫ Ṅc·LebNumb dt / Nc (CARA note §3.5): the rate-weighted number of sphere
    points carrying the integrand (58.1 = 1 % of 5810 is CARA's accuracy threshold)."""
    if not nc > 0.0:
        return math.nan
    return float(_trapz_cumulative(c.t, c.rate * c.leb_numb)[-1] / nc)
