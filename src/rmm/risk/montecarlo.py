r"""Two-body Monte Carlo probability of collision, sampled in equinoctial elements at TCA.

Method (CARA's two-body Monte Carlos, CARA note §6, /work/shared/research/curvilinear-nc.md;
Hall et al. 2018, AAS 18-244, "CDM mode"; Hall et al. 2023, AAS 23-398, SDMC):

1. Sampling (rmm.risk.mc.sampling). Each object's CDM Gaussian N(X̄, P) at TCA (inertial frame,
   m and m/s) is mapped to a Gaussian in equinoctial elements E = (n, a_f, a_g, χ, ψ, λ): Ē =
   E(X̄), Q = K P Kᵀ, K = ∂E/∂X by central differences; Q's negative eigenvalues are set to 0 and
   E = Ē + V diag(√λ) z. A long in-track uncertainty then lies along the curved orbit, not on its
   tangent line, which leaves the orbit by s²/2r (0.7 km at s = 100 km): sampling the Cartesian
   Gaussian instead (`sampling="cartesian"`, kept for comparison) puts such samples kilometres
   off their orbits and misses the hits (Hall et al. 2018 warn against it;
   tests/test_montecarlo_equinoctial.py shows it). Retrograde factor f_r = −1 when the inclination
   lies in (0.95π, 1.05π). Samples whose elements are not an ellipse are left out (`invalid`).
2. Motion: exact two-body, by the mean longitude only, λ(t) = λ₀ + n t, and the equinoctial
   Kepler equation (rmm.risk.mc.orbits; cheaper than rmm.geometry.kepler's universal variables for the
   same exact motion: tests check one against the other). Each sample pair moves independently.
3. Hits (rmm.risk.mc.search). A pair counts once if its first contact, |r2 − r1| < HBR, lies
   inside the window [t_a, t_b]: its minimum distance over the window is below the HBR and it is
   not in contact at t_a. Pairs already in contact at t_a are counted apart (CARA's Pc_0,
   `contact_at_start`), not as hits. The minimum over the window is certified: one minimum
   (convexity proven from the TCA states) found by safeguarded Newton, or a time grid with a
   Lipschitz check for slow encounters. Slow pairs that a bound from the two orbits' radial and
   cross-track separation (rmm.risk.mc.separation) keeps above the HBR at all times skip the
   grid (their distance is then that lower bound, > HBR), and those that a bound on coarser
   grids proves to stay above the HBR skip the fine grid (their distance is then an upper
   bound, > HBR).
4. The window [s from TCA]. Explicit (`window`; the caller passes the 3-D Nc's conjunction
   interval widened as SDMC does, `sdmc_window`), or by default the Coppola bounds clipped to
   ±P_min/4 (`default_window`). Whatever the window, it is never narrower than the spread of
   the samples' own closest approaches. Each pair's own closest approach is found (Newton on
   dr·dv = 0 with exact two-body moves, continued past the window edges). For a fast encounter
   (every pair of the first block certified to have one closest approach) a first pass over that
   block widens the window to the own closest-approach times of its 1 % nearest pairs. Then, if
   any pair that comes within the HBR at its own closest approach has that time outside the
   window, or is in contact at t_a, the window is widened to cover it (plus 10 %) and the run
   is repeated (at most 4 runs, never beyond `limits`: by default CARA's encounter segment
   [T_A, T_B], `encounter_segment`; beyond it the next minimum of the distance is another
   encounter). `window_requested`, `window`, `window_widened` and `window_covers` report what
   happened; `tca_spread` is the range of all samples' own closest-approach times.
5. Count. `n_samples`, or sized for ~400 hits from `pc_hint` (`required_samples`, as CARA's
   EstimateRequiredSamples(Pc, 0.1, 0.95)) up to `max_samples` (CARA: 3.7e7). Estimate = hits /
   trials, 95 % Clopper–Pearson interval. `hits_near_edges`: hits whose first contact lies in the
   first or last 5 % of the window (CARA's SDMC "Extended" indicator counts those).
6. Reproducible: the sample stream is cut into blocks of 32768 pairs, block j drawn from
   SeedSequence(seed, spawn_key=(j,)) (SFC64 streams, one per object: 20 % faster normals than
   PCG64). Blocks do not depend on the worker count and the hit decision for a pair depends on
   that pair only, so a seed gives the same hits with any number of threads or processes
   (`parallel`) and any batch size (tests/test_montecarlo*.py check it).
7. Parallel: processes, not threads. The work is many short numpy operations on arrays of a
   batch, so threads spend their time handing the GIL over: on geo_slow.kvn two threads took
   more wall time than one (6.0–6.7 s against 4.7–5.6 s) and twice the CPU. `parallel="auto"`
   (the default) forks a kept pool of processes (~2x on two cores) where that is safe — the main
   process of a program with one thread — and runs serially anywhere else: in a pool worker
   (`rmm batch --workers N` already keeps every core busy with one CDM each; nested pools would
   only fight for them) or beside other threads (a fork there can deadlock).

Speed (bench/montecarlo.py, one worker, CPU time): ~1.5e6 sample pairs per second on a fast LEO
crossing, ~1.3e6 on the debris-like case, ~1.3e5 on slow (grid-path) encounters with many near
pairs (GEO ±2 h, Pc 3 %) and ~3.6e5–6.7e5 on GEO drift over most of an orbit and a LEO formation
(the separation bound and the coarse grids: 4.3–6.8x over the fine grid alone; the fixtures
geo_slow and formation_pair, ~0.75e6 pairs each, in ~0.8 and ~1.0 s: bench/mc_slow.py); the
Cartesian sampling ~8e5 (each sample converted to elements). The heap is kept between blocks
(rmm.risk.mc.memory: glibc's trimming doubled the time).

Assumptions: two-body motion about a point Earth (μ = 3.986004418e14 m³/s²) over the window;
both objects' Gaussians at the same TCA, uncorrelated; HBR is the combined radius.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry.equinoctial import from_cartesian
from rmm.procs import fork_is_safe, in_pool_worker
from rmm.risk.mc.memory import keep_heap
from rmm.risk.mc.orbits import Orbits
from rmm.risk.mc.sampling import CartesianSampler, EquinoctialSampler, sampling_factor
from rmm.risk.mc.search import (
    convex_certified,
    distance,
    first_contact,
    newton_min,
    search_setup,
    window_min,
)
from rmm.risk.mc.window import (
    CARA_MAX_SAMPLES,
    coppola_bounds,
    default_window,
    encounter_segment,
    required_samples,
    sdmc_window,
)

__all__ = ["MonteCarloResult", "clopper_pearson", "coppola_bounds", "default_window",
           "encounter_segment", "min_distance", "montecarlo_pc", "required_samples",
           "sampling_factor", "sdmc_window"]

BLOCK = 1 << 15                # sample pairs per independently seeded block of the stream
_PILOT_NEAREST = 0.01          # the pilot widens the window over the nearest 1 % of pairs
_WIDEN_PASSES = 4
_EDGE_FRACTION = 0.05          # CARA SDMC: hits in the first or last 5 % of the span


@dataclass(frozen=True)
class MonteCarloResult:
    """Monte Carlo Pc: estimate = hits / trials, ci95 = Clopper-Pearson 95 % interval of it.

    Counts: samples (pairs drawn), invalid_samples (elements not an ellipse: left out), trials =
    samples − invalid_samples, hits (pairs whose first contact lies inside `window`: CARA's
    Pc_att), contact_at_start (pairs already in contact at the window start: not hits, CARA's
    Pc_0; `estimate_with_start` adds them), hits_near_edges (hits whose first contact lies in the
    first or last 5 % of the window: CARA's SDMC "Extended" indicator).
    Window [s from TCA]: window_requested (as given or default_window), window (used),
    window_widened, window_covers (every pair that comes within the HBR at its own closest
    approach has it inside the window and none is in contact at its start; False = the count may
    miss such pairs: the widening stopped at `limits` or was switched off), limits (never widened
    beyond), passes (runs over the samples, > 1 after a widening), tca_spread (range of the valid
    samples' own closest-approach times, where located: slow pairs the separation bound keeps
    away from the HBR have none), tca_spread_hits (of the pairs within the HBR there).
    Sampling: sampling ("equinoctial" | "cartesian"), cov_repaired (negative eigenvalues of Q, or
    of the Cartesian correlation matrix, set to 0), cov_min_eig (smallest eigenvalue of the
    correlation matrix of Q, resp. of the Cartesian covariance, before the clip).
    Run: seed, workers, slow_path_pairs (grid-path pairs, last pass), min_distance_min (smallest
    window-minimum distance sampled [m]; approximate above the HBR), elapsed_s, notes."""

    estimate: float
    ci95: tuple[float, float]
    samples: int
    hits: int
    seed: int
    hbr: float
    window: tuple[float, float]
    cov_repaired: tuple[bool, bool]        # object 1, object 2: negative eigenvalues clipped
    cov_min_eig: tuple[float, float]       # smallest eigenvalue of each correlation matrix
    slow_path_pairs: int                   # pairs that needed the grid search (last pass)
    elapsed_s: float
    min_distance_min: float                # smallest sampled miss distance in the window [m]
    sampling: str = "equinoctial"
    trials: int = 0
    contact_at_start: int = 0
    invalid_samples: int = 0
    window_requested: tuple[float, float] = (math.nan, math.nan)
    window_widened: bool = False
    window_covers: bool = True             # every within-HBR pair's own closest approach inside
    limits: tuple[float, float] = (-math.inf, math.inf)
    tca_spread: tuple[float, float] = (math.nan, math.nan)        # all samples' own CA times
    tca_spread_hits: tuple[float, float] = (math.nan, math.nan)   # pairs within HBR at own CA
    hits_near_edges: int = 0
    passes: int = 1
    workers: int = 1
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def pairs_per_s(self) -> float:
        return self.samples / self.elapsed_s if self.elapsed_s > 0 else math.inf

    @property
    def estimate_with_start(self) -> float:
        """(hits + contact_at_start) / trials: every pair in contact at some time of the window."""
        return (self.hits + self.contact_at_start) / self.trials if self.trials else math.nan


def clopper_pearson(hits: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial (Clopper-Pearson) confidence interval for hits out of n."""
    from scipy.special import betaincinv  # beta distribution quantile; lighter than stats

    if n <= 0:
        return 0.0, 1.0
    a = 0.5 * (1.0 - level)
    lo = 0.0 if hits == 0 else float(betaincinv(hits, n - hits + 1, a))
    hi = 1.0 if hits == n else float(betaincinv(hits + 1, n - hits, 1.0 - a))
    return lo, hi


# ------------------------------------------------------------------------------------------------
# one block of the sample stream


@dataclass
class _Tally:
    trials: int = 0
    invalid: int = 0
    hits: int = 0
    start: int = 0
    slow: int = 0
    near_edge: int = 0
    dmin: float = math.inf
    spread: tuple[float, float] = (math.inf, -math.inf)
    spread_hits: tuple[float, float] = (math.inf, -math.inf)
    uncovered: tuple[float, float] = (math.inf, -math.inf)   # own CA times outside the window
    start_uncovered: bool = False

    def add(self, o: _Tally) -> None:
        for k in ("trials", "invalid", "hits", "start", "slow", "near_edge"):
            setattr(self, k, getattr(self, k) + getattr(o, k))
        self.dmin = min(self.dmin, o.dmin)
        for k in ("spread", "spread_hits", "uncovered"):
            a, b = getattr(self, k), getattr(o, k)
            setattr(self, k, (min(a[0], b[0]), max(a[1], b[1])))
        self.start_uncovered |= o.start_uncovered


def _span(t) -> tuple[float, float]:
    t = t[np.isfinite(t)]
    return (float(t.min()), float(t.max())) if t.size else (math.inf, -math.inf)


def _draw(ctx, j, nb):
    """Orbits of block j's valid pairs at TCA and the number of invalid pairs."""
    seed, s1, s2 = ctx["seed"], ctx["s1"], ctx["s2"]
    ss = np.random.SeedSequence(seed, spawn_key=(j,))
    g1, g2 = (np.random.Generator(np.random.SFC64(c)) for c in ss.spawn(2))
    e1 = s1.elements(g1, nb)
    e2 = s2.elements(g2, nb)
    ok = Orbits.valid(e1) & Orbits.valid(e2)
    bad = int(nb - np.count_nonzero(ok))
    if bad:
        e1, e2 = e1[:, ok], e2[:, ok]
    return s1.orbits(e1), s2.orbits(e2), bad


def _own_closest(o1, o2, tmin, t_own, d_own, window, limits, hbr, lip):
    """Each pair's own closest approach: refines, past the window edge (within limits), the
    pairs whose estimate beyond an edge may come within the HBR. Updates t_own, d_own."""
    ta, tb = window
    edge = np.flatnonzero((d_own < hbr) & ((tmin <= ta) | (tmin >= tb)))
    if edge.size:
        a, b = o1.take(edge), o2.take(edge)
        a.advance(tmin[edge])
        b.advance(tmin[edge])
        d_own[edge], t_own[edge] = newton_min(a, b, limits[0], limits[1], hbr, lip)


def _run_chunk(o1, o2, ctx, window) -> tuple[_Tally, np.ndarray, np.ndarray]:
    hbr, setup, limits = ctx["hbr"], ctx["setup"], ctx["limits"]
    ta, tb = window
    out = _Tally(trials=o1.n.shape[0])
    if out.trials == 0:
        return out, np.empty(0), np.empty(0)
    dist, tmin, slow, own_t, own_d = window_min(o1, o2, window, hbr, setup)
    out.slow = int(np.count_nonzero(slow))
    out.dmin = float(dist.min())
    cand = np.flatnonzero(dist < hbr)
    if cand.size:
        d_start = distance(o1.take(cand), o2.take(cand), np.full(cand.size, ta))
        at_start = d_start < hbr
        out.start = int(np.count_nonzero(at_start))
        out.start_uncovered = bool(out.start)
        ih = cand[~at_start]
        out.hits = int(ih.size)
        if ih.size:
            t_first = first_contact(o1.take(ih), o2.take(ih), ta, tmin[ih], hbr, setup[2],
                                    ~slow[ih])
            edge = _EDGE_FRACTION * (tb - ta)
            out.near_edge = int(np.count_nonzero((t_first - ta < edge) | (tb - t_first < edge)))
    _own_closest(o1, o2, tmin, own_t, own_d, window, limits, hbr, setup[1])
    own_t = np.clip(own_t, limits[0], limits[1])
    out.spread = _span(own_t)
    within = own_d < hbr
    out.spread_hits = _span(own_t[within])
    out.uncovered = _span(own_t[within & ((own_t < ta) | (own_t > tb))])
    return out, own_d, own_t


def _run_block(j, nb, ctx, window) -> _Tally:
    o1, o2, bad = _draw(ctx, j, nb)
    tally = _Tally(invalid=bad)
    batch = ctx["batch"]
    n = o1.n.shape[0]
    if n <= batch:
        tally.add(_run_chunk(o1, o2, ctx, window)[0])
        return tally
    for s in range(0, n, batch):
        idx = np.arange(s, min(n, s + batch))
        part, _, _ = _run_chunk(o1.take(idx), o2.take(idx), ctx, window)
        tally.add(part)
    return tally


def _pilot(ctx, window, nb):
    """Own closest-approach times of the nearest 1 % (>= 100) pairs of block 0, when all its
    pairs are certified fast encounters (one closest approach each; slow encounters have
    several and are left to the verification of the hits). Returns (lo, hi, block 0's tally for
    this window or None)."""
    o1, o2, bad = _draw(ctx, 0, nb)
    if o1.n.shape[0] == 0:
        return math.inf, -math.inf, None
    rho, lip, _ = ctx["setup"]
    tau = max(abs(window[0]), abs(window[1]))
    if not convex_certified(o1.state(), o2.state(), o1.rp, o2.rp, rho, lip, tau).all():
        return math.inf, -math.inf, None
    tally, own_d, own_t = _run_chunk(o1, o2, ctx, window)
    tally.invalid = bad
    k = min(own_d.size, max(100, int(_PILOT_NEAREST * own_d.size)))
    near = np.argpartition(own_d, k - 1)[:k]
    lo, hi = _span(own_t[near])
    return lo, hi, tally


def _widen(window, lo, hi, limits, extra_start=False):
    """Hull of the window and [lo, hi] plus 10 % of its width each side, within limits."""
    ta, tb = window
    a, b = min(ta, lo), max(tb, hi)
    pad = 0.1 * (b - a)
    new_a = a - pad if a < ta else ta
    new_b = b + pad if b > tb else tb
    if extra_start:
        new_a = min(new_a, ta - 0.5 * (tb - ta))
    return max(new_a, limits[0]), min(new_b, limits[1])


# ------------------------------------------------------------------------------------------------
# public API


def _check_state(r, v, name):
    try:
        r = np.asarray(r, dtype=float).reshape(3)
        v = np.asarray(v, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise GeometryError(f"{name}: position and velocity must be 3-vectors") from None
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v))):
        raise GeometryError(f"{name}: state is not finite")
    return r, v


def _check_window(window, what):
    try:
        t0, t1 = (float(x) for x in window)
    except (TypeError, ValueError):
        raise GeometryError(f"{what} must be (t_start, t_stop) in seconds") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise GeometryError(f"{what} must have finite t_start < t_stop, got ({t0}, {t1})")
    return t0, t1


def montecarlo_pc(r1, v1, cov1, r2, v2, cov2, hbr: float,
                  window: tuple[float, float] | None = None, n_samples: int | None = None,
                  seed: int | None = None, batch: int = BLOCK, mu: float = MU_EARTH,
                  workers: int | None = None, *, sampling: str = "equinoctial",
                  pc_hint: float | None = None, max_samples: int = CARA_MAX_SAMPLES,
                  limits: tuple[float, float] | None = None,
                  cover_closest_approaches: bool = True,
                  parallel: str = "auto") -> MonteCarloResult:
    """Two-body Monte Carlo probability of collision (module docstring).

    r1, v1, r2, v2: (3,) mean states at TCA [m, m/s], inertial frame; cov1, cov2: (6,6) inertial
    state covariances [m², m²/s, m²/s²] (position first); hbr: combined hard-body radius [m].
    window: (t_a, t_b) [s from TCA]; None = default_window (Coppola bounds within ±P_min/4).
    n_samples: sample pairs; None = required_samples(pc_hint) (~400 hits) capped at max_samples.
    seed: integer for reproducibility (a fresh one is drawn and reported when None).
    sampling: "equinoctial" (default) or "cartesian".
    limits: the window is never widened beyond them (default: encounter_segment, CARA's
    [T_A, T_B]; pass nc3d's segment when there is one).
    cover_closest_approaches: widen the window to the samples' own closest approaches (step 4);
    False keeps the window as given (reported in window_covers).
    workers: processes or threads (parallel = "auto" | "processes" | "threads"; None or 0 =
    min(cpu count, 4)); "auto": processes where a fork is safe, else one (module doc, 7);
    batch: pairs processed at once within a block (memory ~2 kB x batch per worker).
    The result depends only on the seed, the inputs and n_samples."""
    r1, v1 = _check_state(r1, v1, "object 1")
    r2, v2 = _check_state(r2, v2, "object 2")
    hbr = float(hbr)
    if not (math.isfinite(hbr) and hbr > 0):
        raise GeometryError(f"hard-body radius must be positive, got {hbr}")
    if parallel not in ("auto", "threads", "processes"):
        raise GeometryError(f"parallel must be 'auto', 'threads' or 'processes', got "
                            f"{parallel!r}")
    if sampling not in ("equinoctial", "cartesian"):
        raise GeometryError(f"sampling must be 'equinoctial' or 'cartesian', got {sampling!r}")
    sampler = EquinoctialSampler if sampling == "equinoctial" else CartesianSampler
    s1 = sampler(r1, v1, cov1, "object 1", mu)
    s2 = sampler(r2, v2, cov2, "object 2", mu)
    # refuses non-elliptic means; samples with a perigee below 0.95 x the means' take the grid path
    setup = search_setup(np.stack([r1, r2]), np.stack([v1, v2]), mu, 0.95)
    limits = (encounter_segment(r1, v1, r2, v2, mu=mu) if limits is None
              else _check_window(limits, "limits"))
    if window is None:
        window = default_window(r1, v1, cov1, r2, v2, cov2, hbr, mu)
    requested = _check_window(window, "window")
    if n_samples is None:
        n_samples = required_samples(pc_hint, maximum=int(max_samples))
    n_samples = int(n_samples)
    batch = int(batch)
    if n_samples < 1 or batch < 1:
        raise GeometryError("n_samples and batch must be positive")
    workers = min(os.cpu_count() or 1, 4) if not workers else max(1, int(workers))
    if parallel == "auto":
        parallel = "processes" if workers > 1 and can_fork_pool(workers) else "serial"
        if parallel == "serial":
            workers = 1
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (1 << 63))
    seed = int(seed)
    if seed < 0:
        raise GeometryError(f"seed must be a non-negative integer, got {seed}")
    ctx = dict(seed=seed, s1=s1, s2=s2, hbr=hbr, setup=setup, limits=limits,
               batch=min(batch, BLOCK))
    blocks = [(j, min(BLOCK, n_samples - j * BLOCK)) for j in range(-(-n_samples // BLOCK))]

    keep_heap()
    start = time.perf_counter()
    win = requested
    limits = (min(limits[0], win[0]), max(limits[1], win[1]))
    notes = []
    first = None                 # block 0's tally when the pilot ran it with the final window
    if cover_closest_approaches:
        lo, hi, first = _pilot(ctx, win, blocks[0][1])
        if math.isfinite(lo) and (lo < win[0] or hi > win[1]):
            win = _widen(win, lo, hi, limits)
            first = None
    passes = 0
    while True:
        passes += 1
        if first is not None and ctx["batch"] >= BLOCK:     # the pilot was block 0 of this run
            tally = _run_all(blocks[1:], ctx, win, workers, parallel)
            tally.add(first)
        else:
            tally = _run_all(blocks, ctx, win, workers, parallel)
        first = None
        unc = tally.uncovered
        need = math.isfinite(unc[0]) or tally.start_uncovered
        if not (cover_closest_approaches and need) or passes >= _WIDEN_PASSES:
            break
        new = _widen(win, unc[0] if math.isfinite(unc[0]) else win[0],
                     unc[1] if math.isfinite(unc[1]) else win[1], limits,
                     extra_start=tally.start_uncovered)
        if new == win:
            break
        win = new
    elapsed = time.perf_counter() - start
    covers = not (math.isfinite(tally.uncovered[0]) or tally.start)
    if not covers:
        notes.append("some samples' encounters are not inside the window"
                     + (" (widening stopped at the limits)" if cover_closest_approaches else ""))
    trials = tally.trials
    return MonteCarloResult(
        estimate=tally.hits / trials if trials else math.nan,
        ci95=clopper_pearson(tally.hits, trials), samples=n_samples, hits=tally.hits, seed=seed,
        hbr=hbr, window=win, cov_repaired=(s1.repaired, s2.repaired),
        cov_min_eig=(s1.min_eig, s2.min_eig), slow_path_pairs=tally.slow, elapsed_s=elapsed,
        min_distance_min=tally.dmin, sampling=sampling, trials=trials,
        contact_at_start=tally.start, invalid_samples=tally.invalid, window_requested=requested,
        window_widened=win != requested, window_covers=covers, limits=limits,
        tca_spread=_nan_span(tally.spread), tca_spread_hits=_nan_span(tally.spread_hits),
        hits_near_edges=tally.near_edge, passes=passes, workers=workers, notes=tuple(notes))


def _nan_span(s):
    return s if math.isfinite(s[0]) else (math.nan, math.nan)


def _run_all(blocks, ctx, window, workers, parallel) -> _Tally:
    if workers == 1 or len(blocks) <= 1:
        parts = [_run_block(j, nb, ctx, window) for j, nb in blocks]
    elif parallel == "processes":
        pool = _KeptPool.get(workers)
        tasks = [(j, nb, ctx, window) for j, nb in blocks]
        parts = list(pool.map(_run_task, tasks, chunksize=max(1, len(tasks) // (4 * workers))))
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=workers) as pool:
            parts = list(pool.map(lambda jb: _run_block(jb[0], jb[1], ctx, window), blocks))
    total = _Tally()
    for p in parts:
        total.add(p)
    return total


def can_fork_pool(workers: int) -> bool:
    """A pool of `workers` forked processes is safe and useful here (rmm.procs): this process is
    not a pool worker itself (which also inherits its parent's kept pool object, not the pool),
    and it already keeps that pool or may fork one."""
    if in_pool_worker():
        return False
    return _KeptPool.has(workers) or fork_is_safe()


def _run_task(task) -> _Tally:
    keep_heap()
    return _run_block(*task)


class _KeptPool:
    """The one pool of forked processes this process keeps for its next runs (closed at exit);
    `pid` is the process that made it: a forked child inherits the object, not the pool."""

    pool = None
    workers = 0
    pid = 0

    @classmethod
    def get(cls, workers: int):
        """The kept pool of `workers` processes, made (fork) when there is none of that size."""
        if cls.pool is not None and cls.pid == os.getpid() and cls.workers == workers:
            return cls.pool
        import atexit
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        cls.close(wait=False)
        cls.pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("fork"))
        cls.workers, cls.pid = workers, os.getpid()
        atexit.unregister(cls.close)
        atexit.register(cls.close)
        return cls.pool

    @classmethod
    def has(cls, workers: int) -> bool:
        return cls.pool is not None and cls.pid == os.getpid() and cls.workers == workers

    @classmethod
    def close(cls, wait: bool = True) -> None:
        """Close the kept pool before the interpreter tears its modules down (a pool left to
        the garbage collector at exit prints 'Exception ignored ... weakref_cb')."""
        if cls.pool is not None and cls.pid == os.getpid():
            cls.pool.shutdown(wait=wait, cancel_futures=True)
        cls.pool, cls.workers, cls.pid = None, 0, 0


def min_distance(r1, v1, r2, v2, window: tuple[float, float], hbr: float = 1.0,
                 mu: float = MU_EARTH) -> np.ndarray:
    """Minimum two-body distance [m] over the window (t_start, t_stop) [s] of each pair of states
    (n,3) given at t = 0; accurate to ~1e-6 hbr (the search tolerance scales with hbr)."""
    r1, v1, r2, v2 = (np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1, 3))
                      for x in (r1, v1, r2, v2))
    setup = search_setup(np.concatenate([r1, r2]), np.concatenate([v1, v2]), mu, 1.0)
    o1 = _orbits_of(r1, v1, mu)
    o2 = _orbits_of(r2, v2, mu)
    return window_min(o1, o2, (float(window[0]), float(window[1])), float(hbr), setup,
                      far_exit=False)[0]


def _orbits_of(r, v, mu):
    from rmm.risk.mc.sampling import retrograde_factor

    fr = retrograde_factor(r[0], v[0])
    el = from_cartesian(r, v, mu, fr).T
    if not np.all(np.isfinite(el)):
        raise GeometryError("min_distance: states without equinoctial elements")
    return Orbits.from_elements(np.ascontiguousarray(el), fr, mu)
