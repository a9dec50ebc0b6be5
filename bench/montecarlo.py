"""Benchmark: two-body Monte Carlo Pc (rmm.risk.montecarlo) in sample pairs per second, including
sampling, Kepler propagation and the minimum-distance search.

Cases: a fast LEO crossing (60 deg, 7.5 km/s relative, window +-2 s), a slow LEO shallow-angle
encounter (~10 m/s, window +-200 s) and a GEO drift encounter (cm/s, window +-2 h). Baseline
measured in the same run: a straightforward per-pair loop (Kepler propagation of one pair at a
time, bounded Brent minimisation of the distance over the window with scipy) on a subset.
The machine is shared: timings are noisy; wall and CPU (process) time are both shown.

    python bench/montecarlo.py [N_FAST]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from rmm.constants import MU_EARTH as MU
from rmm.kepler import propagate
from rmm.risk.montecarlo import montecarlo_pc, sampling_factor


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
    r = 42164e3
    v = np.sqrt(MU / r)
    r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, v, 0.0])
    r2 = r1 + np.array([0.0, 30.0, 20.0])
    v2 = v1 + np.array([0.01, -0.02, 0.005])
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([40.0, 150.0, 40.0]) ** 2
    c[3:, 3:] = np.diag([0.005, 0.003, 0.005]) ** 2
    return (r1, v1, c, r2, v2, c.copy()), 20.0, (-7200.0, 7200.0)


def loop_baseline(case, hbr, window, n, seed=0):
    """Per pair: bounded Brent minimisation (scipy) of the Kepler distance, from a 9-point scan."""
    from scipy.optimize import minimize_scalar

    r1, v1, c1, r2, v2, c2 = case
    rng = np.random.default_rng(seed)
    f1, _, _ = sampling_factor(c1, "1")
    f2, _, _ = sampling_factor(c2, "2")
    hits = 0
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
        res = minimize_scalar(dist, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
        hits += res.fun < hbr
    return n / (time.perf_counter() - t0)


def run(name, make, n, n_loop):
    case, hbr, window = make()
    montecarlo_pc(*case, hbr=hbr, window=window, n_samples=min(n, 20_000), seed=0)   # warm-up
    c0 = time.process_time()
    res = montecarlo_pc(*case, hbr=hbr, window=window, n_samples=n, seed=1)
    cpu = time.process_time() - c0
    loop = loop_baseline(case, hbr, window, n_loop)
    print(f"{name:34s} {n:9d} {res.hits:7d} {res.estimate:10.3e} "
          f"[{res.ci95[0]:.2e},{res.ci95[1]:.2e}] {res.pairs_per_s:11.4g} {n / cpu:11.4g} "
          f"{loop:9.3g} {res.pairs_per_s / loop:8.0f}x  slow-path {res.slow_path_pairs}")
    return res.pairs_per_s


def main(n_fast=1_000_000):
    print(f"{'case':34s} {'samples':>9s} {'hits':>7s} {'Pc':>10s} {'95% CI':>19s} "
          f"{'pairs/s':>11s} {'pairs/cpu-s':>11s} {'loop/s':>9s} {'speed-up':>9s}")
    fast = run("fast LEO crossing, 7.5 km/s, +-2 s", leo_fast, n_fast, 300)
    run("slow LEO, ~10 m/s, +-200 s", leo_slow, max(n_fast // 5, 1000), 100)
    run("GEO drift, cm/s, +-2 h", geo_slow, max(n_fast // 10, 1000), 50)
    print("(shared machine: timings are noisy; pairs/s is wall clock incl. sampling, propagation "
          "and minimum-distance search)")
    print(f"RESULT montecarlo_pairs_per_s {fast:.4g} 1/s")


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 1_000_000)
