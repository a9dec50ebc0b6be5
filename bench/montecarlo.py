"""Benchmark: two-body Monte Carlo Pc (rmm.risk.montecarlo) in sample pairs per second, including
sampling, two-body motion, the closest-approach search and the first-contact bookkeeping.

Sampling in equinoctial elements (the default) and Cartesian (`sampling="cartesian"`) in the
same run, on:
  * a fast LEO crossing (60 deg, 7.5 km/s relative, window +-2 s; the issue's speed target),
  * a debris-like crossing (15 km/s, in-track sigma 100 km, radial/cross-track 1 km: the hits
    are ~250 km down-track, the window is widened to them),
  * a slow LEO shallow-angle encounter (~10 m/s, +-200 s) and a GEO drift encounter (cm/s,
    +-2 h): the grid path; then the grid path on the scale of fixtures/cdm/geo_slow.kvn (GEO,
    most of an orbit) and formation_pair.kvn (LEO formation, ~1 orbit) with and without the
    pruning of far pairs (rmm.risk.mc.search.far_pairs), same seed: same hits asserted.
Per core = pairs / CPU second of one worker (process time: what one core delivers even when the
shared machine gives the process less than a full core); wall = pairs / elapsed second.
Scaling: the same run with 1 and 2 worker threads, and with two processes of one thread each
(multiprocessing, spawn) on half the pairs each, so threads can be compared with processes; on a
shared machine with autogroup scheduling a session gets its share whatever its thread count, so
the per-block fixed (GIL-held) share is measured too, which bounds the threads' speed-up.
Baseline in the same run: a straightforward per-pair loop (rmm.geometry.kepler propagation of one pair at a
time, bounded Brent minimisation of the distance with scipy) on a subset.

    python bench/montecarlo.py [N_FAST]
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

from rmm.constants import MU_EARTH as MU
from rmm.geometry.kepler import propagate
from rmm.risk.montecarlo import montecarlo_pc, sampling_factor

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support: the one way
from support import mc_cases  # noqa: E402                                # bench reaches test helpers


def leo_fast():
    r = 7000e3
    v = np.sqrt(MU / r)
    r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, v, 0.0])
    a = np.radians(60.0)
    v2 = np.array([0.0, v * np.cos(a), v * np.sin(a)])
    z = (v2 - v1) / np.linalg.norm(v2 - v1)
    x = np.array([1.0, 0.0, 0.0])
    r2 = r1 + 30.0 * x + 10.0 * np.cross(z, x)
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([50.0, 200.0, 40.0]) ** 2
    c[3:, 3:] = np.eye(3) * 1e-4
    return (r1, v1, c, r2, v2, c.copy()), 10.0, (-2.0, 2.0)


def debris():
    """As tests/mc_reference.debris_case(k_w=2.5, hbr=200, sig_r=sig_n=1000)."""
    from rmm.geometry import equinoctial as eq

    radius, th = 7000e3, np.radians(170.0)
    v = np.sqrt(MU / radius)
    r1, v1 = np.array([radius, 0.0, 0.0]), np.array([0.0, v, 0.0])
    w_hat = np.array([0.0, np.cos(th / 2), np.sin(th / 2)])
    r2 = r1 + 2.5 * np.hypot(100e3 * np.cos(th / 2), 1e3 * np.sin(th / 2)) * w_hat
    v2 = np.sqrt(MU / np.linalg.norm(r2)) * np.array([0.0, np.cos(th), np.sin(th)])
    el = eq.from_cartesian(r2, v2)
    q = np.diag([(0.75e3 * el[0] / radius) ** 2, 0.5 * (1e3 / radius) ** 2,
                 0.5 * (1e3 / radius) ** 2, (0.5e3 / radius) ** 2, (0.5e3 / radius) ** 2,
                 (100e3 / radius) ** 2])
    jac = eq.jacobian(el)
    c2 = jac @ q @ jac.T
    return (r1, v1, np.zeros((6, 6)), r2, v2, 0.5 * (c2 + c2.T)), 200.0, None


def leo_slow():
    r = 7000e3
    v = np.sqrt(MU / r)
    r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, v, 0.0])
    a = np.radians(0.08)                              # ~10 m/s relative speed
    v2 = np.array([0.0, v * np.cos(a), v * np.sin(a)])
    r2 = r1 + np.array([15.0, 0.0, 0.0])
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([30.0, 300.0, 30.0]) ** 2
    c[3:, 3:] = np.diag([0.3, 0.03, 0.03]) ** 2
    return (r1, v1, c, r2, v2, c.copy()), 10.0, (-200.0, 200.0)


def geo_slow():
    return mc_cases.geo_slow(), 20.0, (-7200.0, 7200.0)


def geo_orbit():
    """GEO drift over most of an orbit (-7.2 h .. +15.5 h), HBR 10 m: the window and scale of
    fixtures/cdm/geo_slow.kvn under the SDMC rule (whole segment)."""
    case, _, _ = geo_slow()
    return case, 10.0, (-25800.0, 55700.0)


def formation():
    """LEO formation (closed relative ellipse ~100 m, slow drift), window ~1 orbit, HBR 10 m:
    the scale of fixtures/cdm/formation_pair.kvn."""
    return mc_cases.formation_leo(), 10.0, (-1400.0, 3800.0)


CASES = {"leo_fast": leo_fast, "debris": debris, "leo_slow": leo_slow, "geo_slow": geo_slow,
         "geo_orbit": geo_orbit, "formation": formation}


def loop_baseline(case, hbr, window, n, seed=0):
    """Per pair: bounded Brent minimisation (scipy) of the Kepler distance, from a 9-point scan."""
    from scipy.optimize import minimize_scalar

    r1, v1, c1, r2, v2, c2 = case
    rng = np.random.default_rng(seed)
    f1, _, _ = sampling_factor(c1, "1")
    f2, _, _ = sampling_factor(c2, "2")
    t0 = time.perf_counter()
    for _ in range(n):
        x1 = np.concatenate([r1, v1]) + f1 @ rng.standard_normal(6)
        x2 = np.concatenate([r2, v2]) + f2 @ rng.standard_normal(6)

        def dist(t, x1=x1, x2=x2):
            return float(np.linalg.norm(propagate(x2[:3], x2[3:], t)[0]
                                        - propagate(x1[:3], x1[3:], t)[0]))

        grid = np.linspace(window[0], window[1], 9)
        k = int(np.argmin([dist(t) for t in grid]))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, 8)]
        minimize_scalar(dist, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    return n / (time.perf_counter() - t0)


def timed(name, n, sampling="equinoctial", workers=1, seed=1, reps=1):
    """(best wall pairs/s, best CPU pairs/s, result) over reps runs."""
    case, hbr, window = CASES[name]()
    best_wall = best_cpu = 0.0
    res = None
    for _ in range(reps):
        c0 = time.process_time()
        res = montecarlo_pc(*case, hbr=hbr, window=window, n_samples=n, seed=seed,
                            workers=workers, sampling=sampling)
        cpu = time.process_time() - c0
        best_wall = max(best_wall, n / res.elapsed_s)
        best_cpu = max(best_cpu, n / cpu)
    return best_wall, best_cpu, res


def _child(args):
    name, n, seed = args
    case, hbr, window = CASES[name]()
    res = montecarlo_pc(*case, hbr=hbr, window=window, n_samples=n, seed=seed, workers=1)
    return res.hits


def two_processes(name, n):
    """Wall pairs/s of two processes (one thread each) doing n/2 pairs each, started before the
    clock (spawn: each imports rmm), so only the Monte Carlo is timed."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_child, [(name, 20_000, 0)] * 2)              # warm-up: imports, first calls
        t0 = time.perf_counter()
        pool.map(_child, [(name, n // 2, 1), (name, n // 2, 2)])
        return n / (time.perf_counter() - t0)


def fixed_share(name):
    """CPU time of a 256-pair block over that of a 32768-pair block: the per-block cost that
    does not scale with the pairs, i.e. ~ the Python interpreter's share, during which the GIL is
    held (numpy releases it only inside its array loops). Amdahl: 2 threads <= 1/(f + (1-f)/2)."""
    from rmm.risk import montecarlo as mc
    from rmm.risk.mc.memory import keep_heap
    from rmm.risk.mc.search import search_setup

    keep_heap()
    case, hbr, window = CASES[name]()
    r1, v1, c1, r2, v2, c2 = case
    s1, s2 = mc.EquinoctialSampler(r1, v1, c1, "1"), mc.EquinoctialSampler(r2, v2, c2, "2")
    setup = search_setup(np.stack([r1, r2]), np.stack([v1, v2]), MU, 0.95)
    ctx = dict(seed=1, s1=s1, s2=s2, hbr=hbr, setup=setup, limits=(-1e3, 1e3), batch=mc.BLOCK)

    def best(nb, reps):
        out = np.inf
        for _ in range(reps):
            c0 = time.process_time()
            mc._run_block(0, nb, ctx, window)
            out = min(out, time.process_time() - c0)
        return out

    return best(256, 40) / best(mc.BLOCK, 6)


def pruning(name, n, seed=1):
    """CPU pairs/s of the slow path with and without the pruning of far pairs (the separation
    bound, rmm.risk.mc.separation, and the coarse grids, rmm.risk.mc.search.far_pairs; switched
    off by replacing them with 'no bound' and 'no pair is far'), same seed and pairs: (with,
    without, result with, result without)."""
    from rmm.risk.mc import search

    real_far, real_bound = search.far_pairs, search.separation_bound

    def none_far(o1, o2, grid, hbr):
        m = o1.n.shape[0]
        return np.zeros(m, bool), np.full(m, np.inf), np.zeros(m)

    _, with_cpu, res = timed(name, n, seed=seed)
    search.far_pairs = none_far
    search.separation_bound = lambda o1, o2: np.full(o1.n.shape[0], -np.inf)
    try:
        _, without_cpu, ref = timed(name, n, seed=seed)
    finally:
        search.far_pairs, search.separation_bound = real_far, real_bound
    assert (res.hits, res.contact_at_start, res.hits_near_edges) == (
        ref.hits, ref.contact_at_start, ref.hits_near_edges), (res, ref)
    return with_cpu, without_cpu, res, ref


def row(label, n, wall, cpu, res, extra=""):
    print(f"{label:44s} {n:9d} {res.hits:6d} {res.estimate:10.3e} "
          f"[{res.ci95[0]:.2e},{res.ci95[1]:.2e}] {wall:10.4g} {cpu:10.4g}  {extra}")


def main(n_fast=2_000_000):
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} cores, load average {load:.2f} (shared: timings are noisy)")
    print(f"{'case':44s} {'samples':>9s} {'hits':>6s} {'Pc':>10s} {'95% CI':>19s} "
          f"{'pairs/s':>10s} {'pairs/cpu-s':>10s}")
    for name in CASES:                                              # warm-up
        timed(name, 20_000)
    eq_wall, eq_cpu, res = timed("leo_fast", n_fast, reps=3)
    row("fast LEO 7.5 km/s, equinoctial, 1 thread", n_fast, eq_wall, eq_cpu, res)
    ca_wall, ca_cpu, res = timed("leo_fast", n_fast, "cartesian", reps=3)
    row("fast LEO 7.5 km/s, cartesian, 1 thread", n_fast, ca_wall, ca_cpu, res)
    nd = n_fast // 2
    de_wall, de_cpu, res = timed("debris", nd, reps=2)
    row("debris 15 km/s, equinoctial, 1 thread", nd, de_wall, de_cpu, res,
        f"window {res.window[0]:.1f}..{res.window[1]:.1f} s")
    dc_wall, dc_cpu, res = timed("debris", nd, "cartesian", reps=2)
    row("debris 15 km/s, cartesian, 1 thread", nd, dc_wall, dc_cpu, res)
    ns = max(n_fast // 20, 1000)
    wall, cpu, res = timed("leo_slow", ns)
    row("slow LEO ~10 m/s +-200 s, equinoctial", ns, wall, cpu, res,
        f"grid path {res.slow_path_pairs}")
    ng = max(n_fast // 40, 1000)
    wall, cpu, res = timed("geo_slow", ng)
    row("GEO drift cm/s +-2 h, equinoctial", ng, wall, cpu, res, f"grid path {res.slow_path_pairs}")

    slow = {}
    for name, label in (("leo_slow", "slow LEO ~10 m/s +-200 s"),
                        ("geo_orbit", "GEO drift, -7 h..+15 h"),
                        ("formation", "LEO formation, ~1 orbit")):
        n = max(n_fast // 16, 1000)
        with_cpu, without_cpu, res, ref = pruning(name, n)
        slow[name] = (with_cpu, without_cpu)
        row(f"{label}, pruned", n, res.pairs_per_s, with_cpu, res)
        row(f"{label}, fine grid only", n, ref.pairs_per_s, without_cpu, ref,
            f"pruning {with_cpu / without_cpu:.2f}x, same hits")

    w1, _, r1 = timed("leo_fast", n_fast, workers=1, reps=2)
    w2, c2, r2 = timed("leo_fast", n_fast, workers=2, reps=2)
    assert r1.hits == r2.hits
    p2 = two_processes("leo_fast", n_fast)
    print(f"scaling, fast LEO equinoctial, wall pairs/s: 1 thread {w1:.4g}, 2 threads {w2:.4g} "
          f"({w2 / w1:.2f}x), 2 processes {p2:.4g} ({p2 / w1:.2f}x); same hits with 1 and 2 "
          f"threads: {r1.hits}")
    f = fixed_share("leo_fast")
    print(f"per-block fixed (GIL-held) share, fast LEO: {100 * f:.1f} % -> 2 threads at most "
          f"{1 / (f + (1 - f) / 2):.2f}x on an idle machine (Amdahl)")
    loop = loop_baseline(*leo_fast(), 200)
    print(f"baseline per-pair loop (kepler + Brent): {loop:.3g} pairs/s; equinoctial MC per core "
          f"{eq_cpu / loop:.0f}x")
    print(f"RESULT mc_equinoctial_pairs_per_s_per_core {eq_cpu:.4g} 1/s")
    print(f"RESULT mc_cartesian_pairs_per_s_per_core {ca_cpu:.4g} 1/s")
    print(f"RESULT mc_equinoctial_debris_pairs_per_s_per_core {de_cpu:.4g} 1/s")
    print(f"RESULT mc_equinoctial_speedup_2_threads {w2 / w1:.3g} x")
    print(f"RESULT mc_equinoctial_speedup_2_processes {p2 / w1:.3g} x")
    print(f"RESULT mc_equinoctial_vs_loop {eq_cpu / loop:.4g} x")
    print(f"RESULT mc_equinoctial_fixed_share {100 * f:.3g} %")
    print(f"RESULT montecarlo_pairs_per_s {eq_wall:.4g} 1/s")
    for name, (with_cpu, without_cpu) in slow.items():
        print(f"RESULT mc_slow_{name}_pairs_per_s_per_core {with_cpu:.4g} 1/s")
        print(f"RESULT mc_slow_{name}_pruning_speedup {with_cpu / without_cpu:.3g} x")


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 2_000_000)
