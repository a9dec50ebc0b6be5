"""Two-body Monte Carlo collision probability.

Both objects' 6-D Gaussian states at TCA are sampled, every sample pair is propagated with the
vectorised Kepler propagator (rmm.kepler) over the encounter window, each pair's minimum distance
within the window is found, and pairs closer than the hard-body radius count as hits. The estimate
is hits / samples with a Clopper-Pearson 95 % interval.

Minimum-distance search (per pair, d(t) = |dr(t)|, dr = r2 - r1, g(t) = dr.dv = (d^2)'/2):

* Convexity certificate (cheap, from the TCA states). Let rho = 0.95 x the lower perigee radius
  of the two mean orbits (pairs whose perigee is lower take the grid path) and R an upper bound of
  |dr| over the window. The gravity-gradient norm bound 2 mu / r^3 gives |da| <= L |dr| with
  L = 2 mu / (rho sqrt(3)/2)^3 (valid while R <= rho). Comparing with
  u'' = L (|dr0| + |dv0| |t| + u) bounds the departure from straight-line motion,
  u(t) = |dr0| (cosh kt - 1) + |dv0|/k (sinh kt - kt), k = sqrt(L); so
  R = |dr0| + |dv0| tau + u(tau) and |dv| >= V = |dv0| - L R tau over |t| <= tau. If
  V^2 > L R^2 then g' = |dv|^2 + dr.da > 0 on the whole window: d^2 is strictly convex there and
  has exactly one minimum (possibly at an edge). Fast encounters (LEO, km/s, windows of seconds
  to minutes) pass it. rho, L and the grid step are fixed per run, so results do not depend on
  the batch size.
* Certified pairs: safeguarded Newton on g(t) = 0 inside the window, started from the quadratic
  estimate of the TCA states, each step a Kepler propagation of both objects, with a bracket kept
  from the signs of g (bisection when Newton leaves it; the window edges are evaluated when the
  root lies beyond them, which gives the edge minimum). It stops when the next step is short enough
  that the 2nd-order Taylor step from the propagated states is exact to < 1e-6 HBR; usually after
  one propagation.
* Other pairs (slow encounters: GEO at cm/s, formations, long windows): a time grid over the window
  with step <= T/64 of the shorter orbit and at least 8 steps (two-body relative motion has a few
  stationary points of d^2 per orbit, so a step of 1/64 orbit separates them); every grid point is
  a candidate (edges included), and each grid interval where g changes sign from - to + (a local
  minimum) is refined by the same safeguarded Newton inside that interval. The minimum over all
  candidates is the pair's minimum distance, so several local minima are all examined.

Covariances not positive semi-definite are repaired by clipping the negative eigenvalues of the
correlation matrix (scale-free between m^2 and m^2/s^2) to zero, and reported; a zero covariance
samples a point.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import CovarianceError, GeometryError
from rmm.kepler import orbit_period, propagate

__all__ = ["MonteCarloResult", "clopper_pearson", "min_distance", "montecarlo_pc",
           "sampling_factor"]

_NEWTON_STEPS = 30
_BLOCK = 1 << 15               # samples per independently seeded block of the stream
_GRID_PER_ORBIT = 64
_GRID_MIN_STEPS = 8
_GRID_CELLS = 1 << 18          # (grid points x pairs) per slow-path sub-batch: ~60 MB peak
_EIG_RTOL = 1e-12              # negative eigenvalues of the correlation above -this are rounding


@dataclass(frozen=True)
class MonteCarloResult:
    """Monte Carlo Pc: estimate = hits / samples, ci95 = Clopper-Pearson 95 % interval."""

    estimate: float
    ci95: tuple[float, float]
    samples: int
    hits: int
    seed: int
    hbr: float
    window: tuple[float, float]
    cov_repaired: tuple[bool, bool]        # object 1, object 2: negative eigenvalues clipped
    cov_min_eig: tuple[float, float]       # smallest eigenvalue of each correlation matrix
    slow_path_pairs: int                   # pairs that needed the grid search
    elapsed_s: float
    min_distance_min: float                # smallest sampled miss distance [m]

    @property
    def pairs_per_s(self) -> float:
        return self.samples / self.elapsed_s if self.elapsed_s > 0 else math.inf


def clopper_pearson(hits: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial (Clopper-Pearson) confidence interval for hits out of n."""
    from scipy.special import betaincinv  # beta distribution quantile; lighter than stats

    a = 0.5 * (1.0 - level)
    lo = 0.0 if hits == 0 else float(betaincinv(hits, n - hits + 1, a))
    hi = 1.0 if hits == n else float(betaincinv(hits + 1, n - hits, 1.0 - a))
    return lo, hi


def sampling_factor(cov, name: str) -> tuple[np.ndarray, bool, float]:
    """A (6,6) factor F with F F^T = the covariance (eigen-clipped to PSD in correlation form).

    Returns (F, repaired, min_eig) where min_eig is the smallest eigenvalue of the correlation
    matrix before clipping."""
    try:
        c = np.array(cov, dtype=float)
    except (TypeError, ValueError):
        raise CovarianceError(f"{name}: covariance is not numeric") from None
    if c.shape != (6, 6):
        raise CovarianceError(f"{name}: covariance must be 6x6, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise CovarianceError(f"{name}: covariance has non-finite entries")
    scale = max(float(np.max(np.abs(c))), 1e-300)
    if np.max(np.abs(c - c.T)) > 1e-8 * scale:
        raise CovarianceError(f"{name}: covariance is not symmetric")
    diag = np.diag(c).copy()
    if np.any(diag < 0):
        raise CovarianceError(f"{name}: covariance has negative variances")
    if np.all(diag == 0):
        return np.zeros((6, 6)), False, 0.0
    sd = np.sqrt(diag)
    inv = np.where(sd > 0, 1.0 / np.where(sd > 0, sd, 1.0), 0.0)
    corr = 0.5 * (c + c.T) * inv[:, None] * inv[None, :]
    w, q = np.linalg.eigh(corr)
    min_eig = float(w[0])
    repaired = min_eig < -_EIG_RTOL * max(float(w[-1]), 1.0)
    w = np.clip(w, 0.0, None)
    f = sd[:, None] * (q * np.sqrt(w)[None, :])
    return f, bool(repaired), min_eig


def _accel(r, mu):
    rn = np.sqrt(np.einsum("...i,...i->...", r, r))
    return r * (-mu / (rn * rn * rn))[..., None]


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _relative(r1, v1, r2, v2, t, mu):
    """dr, dv, da at offsets t (per pair) by Kepler propagation of both objects."""
    ra, va = propagate(r1, v1, t, mu)
    rb, vb = propagate(r2, v2, t, mu)
    return rb - ra, vb - va, _accel(rb, mu) - _accel(ra, mu)


def _perigee(r, v, mu):
    r2 = _dot(r, r)
    v2 = _dot(v, v)
    rv = _dot(r, v)
    p = (r2 * v2 - rv * rv) / mu              # |r x v|^2 / mu (Lagrange identity)
    alpha = 2.0 / np.sqrt(r2) - v2 / mu
    e = np.sqrt(np.clip(1.0 - p * alpha, 0.0, None))
    return p / (1.0 + e)


def _lipschitz(rho: float) -> float:
    """L = 2 mu / (rho sqrt(3)/2)^3 (mu = 1 here; scaled by the caller): bounds the gravity-gradient
    norm 2 mu / r^3 on any chord of length <= rho between points at radius >= rho."""
    return 2.0 / (rho * (0.5 * math.sqrt(3.0))) ** 3


def _convex_certified(r1, v1, r2, v2, rho, lip, tau, mu):
    """True where d^2 is provably strictly convex over |t| <= tau (see module docstring); both
    perigees must be >= rho for the bound L to hold."""
    dr0 = r2 - r1
    dv0 = v2 - v1
    a = np.sqrt(_dot(dr0, dr0))
    b = np.sqrt(_dot(dv0, dv0))
    k = math.sqrt(lip)
    kt = k * tau
    r_max = a * math.cosh(kt) + b * (tau + (math.sinh(kt) - kt) / k)   # |dr0| + |dv0| tau + u
    v_min = b - lip * tau * r_max
    return ((r_max <= rho) & (v_min > 0) & (v_min * v_min > lip * r_max * r_max)
            & (_perigee(r1, v1, mu) >= rho) & (_perigee(r2, v2, mu) >= rho))


def _newton_min(r1, v1, r2, v2, t, lo, hi, lo_known, hi_known, lip, hbr, mu):
    """Minimum of |dr(t)| with g = dr.dv having at most one - to + root in [lo, hi], many
    independent problems at once (states at TCA, per-problem brackets). Returns the distance."""
    n = t.shape[0]
    dist = np.full(n, np.inf)
    idx = np.arange(n)
    tol_d = 1e-6 * hbr
    sl = math.sqrt(lip)
    for _ in range(_NEWTON_STEPS):
        dr, dv, da = _relative(r1, v1, r2, v2, t, mu)
        g = _dot(dr, dv)
        vv = _dot(dv, dv)
        gp = vv + _dot(dr, da)
        neg = g < 0
        lo = np.where(neg, t, lo)
        lo_known |= neg
        hi = np.where(neg, hi, t)
        hi_known |= ~neg
        with np.errstate(divide="ignore", invalid="ignore"):
            p = t - g / gp
        tn = np.where((p >= hi) & ~hi_known, hi, np.where((p <= lo) & ~lo_known, lo,
                                                          0.5 * (lo + hi)))
        np.copyto(tn, p, where=(gp > 0) & (p >= lo) & (p <= hi))
        s = tn - t
        # accept when the 2nd-order Taylor step s is exact to tol_d (|jerk| s^3 / 6 with the
        # gravity-gradient bound |jerk| <= L (|dv| + sqrt(L) |dr|)) and the Newton root error
        # |g''| s^2 / (2 g') with |g''| <= 3 |dv| L |dr| + |dr| |jerk| moves d by <= tol_d
        vn = np.sqrt(vv)
        rn = np.sqrt(_dot(dr, dr))
        jerk = lip * (vn + sl * rn)
        s2 = s * s
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            root_err = (3.0 * lip * vn + jerk) * rn * s2 / (2.0 * gp)
        done = ((jerk * s2 * np.abs(s) <= 6.0 * tol_d) & (gp > 0) & (root_err * vn <= tol_d)) | (
            (hi - lo) * vn <= tol_d)                           # or bracket collapsed (edge)
        if done.all():
            sd = s[:, None]
            x = dr + sd * (dv + (0.5 * sd) * da)
            dist[idx] = np.sqrt(_dot(x, x))
            return dist
        if done.any():
            sd = s[done][:, None]
            x = dr[done] + sd * (dv[done] + (0.5 * sd) * da[done])
            dist[idx[done]] = np.sqrt(_dot(x, x))
        keep = ~done
        idx = idx[keep]
        r1, v1, r2, v2 = r1[keep], v1[keep], r2[keep], v2[keep]
        t, lo, hi = tn[keep], lo[keep], hi[keep]
        lo_known, hi_known = lo_known[keep], hi_known[keep]
    # not converged after many safeguarded steps: evaluate where we are (never seen in tests)
    dr, _, _ = _relative(r1, v1, r2, v2, t, mu)
    dist[idx] = np.sqrt(_dot(dr, dr))
    return dist


def _fast_pairs(r1, v1, r2, v2, lip, window, hbr, mu):
    """Certified-convex pairs: one minimum in the window, Newton from the TCA quadratic guess."""
    t0, t1 = window
    dr = r2 - r1
    dv = v2 - v1
    da = _accel(r2, mu) - _accel(r1, mu)
    g = _dot(dr, dv)
    gp = _dot(dv, dv) + _dot(dr, da)
    t = np.clip(-g / gp, t0, t1)
    n = t.shape[0]
    return _newton_min(r1, v1, r2, v2, t, np.full(n, t0), np.full(n, t1), np.zeros(n, bool),
                       np.zeros(n, bool), lip, hbr, mu)


def _slow_pairs(r1, v1, r2, v2, lip, window, hbr, mu, step):
    """Grid search + refinement of every local minimum of d^2 in the window."""
    t0, t1 = window
    k = max(_GRID_MIN_STEPS, math.ceil((t1 - t0) / step))
    grid = np.linspace(t0, t1, k + 1)
    m = r1.shape[0]
    out = np.empty(m)
    per = max(1, _GRID_CELLS // (k + 1))
    for s in range(0, m, per):
        sl = slice(s, s + per)
        a1, b1, a2, b2 = r1[sl], v1[sl], r2[sl], v2[sl]
        # the universal anomaly of one sample at each grid time starts the iteration of all
        chi1 = propagate(a1[0], b1[0], grid, mu, return_chi=True)[2][:, None]
        chi2 = propagate(a2[0], b2[0], grid, mu, return_chi=True)[2][:, None]
        ra, va = propagate(a1, b1, grid[:, None], mu, chi0=chi1)          # (k+1, mb, 3)
        rb, vb = propagate(a2, b2, grid[:, None], mu, chi0=chi2)
        dr = rb - ra
        dmin = np.sqrt(np.min(_dot(dr, dr), axis=0))        # every grid point is a candidate
        g = _dot(dr, vb - va)                                 # (k+1, mb)
        kk, jj = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))     # local-minimum brackets
        if kk.size:
            ga, gb = g[kk, jj], g[kk + 1, jj]
            lo, hi = grid[kk], grid[kk + 1]
            tg = lo - ga * (hi - lo) / (gb - ga)
            known = np.ones(kk.size, bool)
            d = _newton_min(a1[jj], b1[jj], a2[jj], b2[jj], tg, lo, hi, known, known.copy(),
                            lip, hbr, mu)
            np.minimum.at(dmin, jj, d)
        out[sl] = dmin
    return out


def _search_setup(r, v, mu, rho_factor):
    """(rho, L, slow grid step) for a run, from representative states (n,3): rho = rho_factor x
    their lowest perigee, step = 1/64 of their shortest period. One set per run, so the results
    do not depend on the batch size."""
    rho = rho_factor * float(np.min(_perigee(r, v, mu)))
    step = float(np.min(orbit_period(r, v, mu))) / _GRID_PER_ORBIT
    return rho, mu * _lipschitz(rho), step


def _min_distances(r1, v1, r2, v2, window, hbr, mu, setup):
    """Minimum distance over the window for each pair; returns (dist, number of slow pairs)."""
    rho, lip, slow_step = setup
    tau = max(abs(window[0]), abs(window[1]))
    fast = _convex_certified(r1, v1, r2, v2, rho, lip, tau, mu)
    if fast.all():
        return _fast_pairs(r1, v1, r2, v2, lip, window, hbr, mu), 0
    dist = np.empty(r1.shape[0])
    if fast.any():
        i = np.flatnonzero(fast)
        dist[i] = _fast_pairs(r1[i], v1[i], r2[i], v2[i], lip, window, hbr, mu)
    slow = ~fast
    if slow.any():
        i = np.flatnonzero(slow)
        dist[i] = _slow_pairs(r1[i], v1[i], r2[i], v2[i], lip, window, hbr, mu, slow_step)
    return dist, int(np.count_nonzero(slow))


def min_distance(r1, v1, r2, v2, window: tuple[float, float], hbr: float = 1.0,
                 mu: float = MU_EARTH) -> np.ndarray:
    """Minimum two-body distance [m] over the window (t_start, t_stop) [s] of each pair of states
    (n,3) given at t = 0; accurate to ~1e-6 hbr (the search tolerance scales with hbr)."""
    r1, v1, r2, v2 = (np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 3))
                      for x in (r1, v1, r2, v2))
    setup = _search_setup(np.concatenate([r1, r2]), np.concatenate([v1, v2]), mu, 1.0)
    d, _ = _min_distances(r1, v1, r2, v2, (float(window[0]), float(window[1])), float(hbr), mu,
                          setup)
    return d


def _check_state(r, v, name):
    try:
        r = np.asarray(r, dtype=float).reshape(3)
        v = np.asarray(v, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise GeometryError(f"{name}: position and velocity must be 3-vectors") from None
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v))):
        raise GeometryError(f"{name}: state is not finite")
    return r, v


def _run_block(j, nb, ctx):
    """Block j of the sample stream (nb pairs): its own seeded streams, so the samples depend only
    on (seed, j) — not on batch size, thread count or scheduling. Returns (hits, slow, min d)."""
    seed, m1, m2, f1t, f2t, batch, window, hbr, mu, setup = ctx
    ss = np.random.SeedSequence(seed, spawn_key=(j,))
    g1, g2 = (np.random.default_rng(c) for c in ss.spawn(2))
    x1 = g1.standard_normal((nb, 6)) @ f1t
    x1 += m1
    x2 = g2.standard_normal((nb, 6)) @ f2t
    x2 += m2
    hits = slow = 0
    dmin = math.inf
    for s in range(0, nb, batch):
        a, b = x1[s:s + batch], x2[s:s + batch]
        try:
            d, n_slow = _min_distances(a[:, :3], a[:, 3:], b[:, :3], b[:, 3:], window, hbr, mu,
                                       setup)
        except GeometryError as exc:
            raise GeometryError(f"Monte Carlo samples (covariance too large?): {exc}") from None
        hits += int(np.count_nonzero(d < hbr))
        slow += n_slow
        dmin = min(dmin, float(d.min()))
    return hits, slow, dmin


def montecarlo_pc(r1, v1, cov1, r2, v2, cov2, hbr: float, window: tuple[float, float],
                  n_samples: int = 1_000_000, seed: int | None = None, batch: int = 1 << 15,
                  mu: float = MU_EARTH, workers: int | None = None) -> MonteCarloResult:
    """Two-body Monte Carlo probability of collision.

    r1, v1, r2, v2: (3,) mean states at TCA [m, m/s] in an inertial frame; cov1, cov2: (6,6)
    inertial state covariances [m^2, m^2/s, m^2/s^2] (position first); hbr: combined hard-body
    radius [m]; window: (t_start, t_stop) [s] relative to TCA; n_samples pairs, processed `batch`
    at a time (memory ~ 1 kB x min(batch, 32768) per worker); seed: integer for reproducibility (a
    fresh one is drawn and reported when None); workers: threads (numpy releases the GIL; default
    min(cpu count, 4)). The samples and the result depend only on the seed and n_samples, not on
    batch or workers."""
    r1, v1 = _check_state(r1, v1, "object 1")
    r2, v2 = _check_state(r2, v2, "object 2")
    hbr = float(hbr)
    if not (math.isfinite(hbr) and hbr > 0):
        raise GeometryError(f"hard-body radius must be positive, got {hbr}")
    try:
        t0, t1 = (float(x) for x in window)
    except (TypeError, ValueError):
        raise GeometryError("window must be (t_start, t_stop) in seconds") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise GeometryError(f"window must have finite t_start < t_stop, got ({t0}, {t1})")
    n_samples = int(n_samples)
    batch = int(batch)
    if n_samples < 1 or batch < 1:
        raise GeometryError("n_samples and batch must be positive")
    workers = min(os.cpu_count() or 1, 4) if workers is None else max(1, int(workers))
    f1, rep1, e1 = sampling_factor(cov1, "object 1")
    f2, rep2, e2 = sampling_factor(cov2, "object 2")
    # refuses non-elliptic means; samples with a perigee below 0.95 x the means' take the grid path
    setup = _search_setup(np.stack([r1, r2]), np.stack([v1, v2]), mu, 0.95)
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (1 << 63))
    seed = int(seed)
    if seed < 0:
        raise GeometryError(f"seed must be a non-negative integer, got {seed}")
    ctx = (seed, np.concatenate([r1, v1]), np.concatenate([r2, v2]),
           np.ascontiguousarray(f1.T), np.ascontiguousarray(f2.T),      # contiguous: faster @
           batch, (t0, t1), hbr, mu, setup)
    blocks = [(j, min(_BLOCK, n_samples - j * _BLOCK))
              for j in range(-(-n_samples // _BLOCK))]
    start = time.perf_counter()
    if workers == 1 or len(blocks) == 1:
        parts = [_run_block(j, nb, ctx) for j, nb in blocks]
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=workers) as pool:
            parts = list(pool.map(lambda jb: _run_block(jb[0], jb[1], ctx), blocks))
    elapsed = time.perf_counter() - start
    hits = sum(p[0] for p in parts)
    return MonteCarloResult(
        estimate=hits / n_samples, ci95=clopper_pearson(hits, n_samples), samples=n_samples,
        hits=hits, seed=seed, hbr=hbr, window=(t0, t1), cov_repaired=(rep1, rep2),
        cov_min_eig=(e1, e2), slow_path_pairs=sum(p[1] for p in parts), elapsed_s=elapsed,
        min_distance_min=min(p[2] for p in parts))
