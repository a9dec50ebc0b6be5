"""Two-body state-transition matrices per second (rmm.geometry.kepler.stm), in the batch sizes nc3d uses
(one event: ~50-400 time points) and a large batch, against the previous Stumpff evaluation
(a Python-level loop over 14 series terms for each of c0..c5) measured in the same run.

    python bench/stm.py

The machine is shared: timings are noisy (best of 5 repeats).
"""

from __future__ import annotations

import math
import time

import numpy as np

from rmm.geometry import kepler


def _stumpff_all_loop(z):
    """The previous c0..c5: per-term Python loop (kept here as the baseline)."""
    small = z < 1.0
    zs = np.where(small, z, 0.0)
    ser = [sum((-zs) ** k / math.factorial(n + 2 * k) for k in range(14)) for n in range(6)]
    zc = np.where(small, 1.0, z)
    s = np.sqrt(zc)
    c0, c1 = np.cos(s), np.sin(s) / s
    c2 = (1.0 - c0) / zc
    c3 = (1.0 - c1) / zc
    c4 = (0.5 - c2) / zc
    c5 = (1.0 / 6.0 - c3) / zc
    return [np.where(small, a, b) for a, b in zip(ser, (c0, c1, c2, c3, c4, c5), strict=True)]


def leo_states(n, span):
    rng = np.random.default_rng(7)
    r = np.array([6.9e6, 0.0, 0.0]) + rng.normal(0, 1e3, (n, 3))
    v = np.array([0.0, 7.6e3 * 0.6, 7.6e3 * 0.8]) + rng.normal(0, 1.0, (n, 3))
    return r, v, np.linspace(-span, span, n)


def best_rate(n, span, repeat=5):
    r, v, dt = leo_states(n, span)
    calls = max(1, 20_000 // n)
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(calls):
            phi = kepler.stm(r, v, dt)
        best = min(best, time.perf_counter() - t0)
    return calls * n / best, phi


def main() -> None:
    cases = [("nc3d pulse (50 times, +-0.1 s)", 50, 0.1),
             ("nc3d event (165 times, +-1 s)", 165, 1.0),
             ("window scan (161 times, +-1000 s)", 161, 1000.0),
             ("large batch (100k, +-1 d)", 100_000, 86400.0)]
    print(f"{'case':36s} {'STM/s now':>12s} {'STM/s before':>13s} {'speed-up':>9s} {'max rel diff':>13s}")
    rates = []
    for name, n, span in cases:
        now, phi_now = best_rate(n, span)
        saved = kepler._stumpff_all
        kepler._stumpff_all = _stumpff_all_loop
        try:
            before, phi_before = best_rate(n, span)
        finally:
            kepler._stumpff_all = saved
        # per block (position/velocity rows x columns), relative to the block's largest entry
        scale = np.array([[np.abs(phi_before[:, i:i + 3, j:j + 3]).max() for j in (0, 3)]
                          for i in (0, 3)]).repeat(3, 0).repeat(3, 1)
        diff = np.max(np.abs(phi_now - phi_before) / scale)
        rates.append(now)
        print(f"{name:36s} {now:12.4g} {before:13.4g} {now / before:9.2f} {diff:13.2e}")
    print("(shared machine: timings are noisy; best of 5)")
    print(f"RESULT stm_per_s_event {rates[1]:.4g} 1/s")
    print(f"RESULT stm_per_s_large_batch {rates[-1]:.4g} 1/s")


if __name__ == "__main__":
    main()
