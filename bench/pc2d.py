"""Throughput and accuracy of the 2-D Pc (foster, chan) on 1e6 random realistic encounters.

Encounters: HBR log-uniform 1-30 m; sigma_major log-uniform 10 m - 10 km; aspect ratio log-uniform
1-100 with sigma_minor >= 10 m; covariance orientation uniform; miss at Mahalanobis distance
uniform 0-5 in a uniform direction. Baseline: scipy.integrate.dblquad per case (measured on a
small subset, extrapolated). Accuracy: the benchmark batch against the independent nested-quad
reference of tests/pc2d_reference.py on a subsample. The machine is shared: timings are noisy;
the best of several repeats is reported (and the median).

Run: python bench/pc2d.py [n]
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rmm.risk.pc2d import _C_QUAD, _SERIES_ORDERS, _classify, _prepare, chan, foster

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support

from support.pc2d_reference import rotated_encounter  # noqa: E402  (tests/)


def encounters(n, seed=1):
    rng = np.random.default_rng(seed)
    hbr = np.exp(rng.uniform(math.log(1.0), math.log(30.0), n))
    s1 = np.exp(rng.uniform(math.log(10.0), math.log(1e4), n))
    ratio = np.exp(rng.uniform(0.0, np.log(np.minimum(100.0, s1 / 10.0)), n))
    s2 = s1 / ratio
    ang = rng.uniform(0, np.pi, n)
    lm = rng.uniform(0, 5, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    miss, cov = rotated_encounter(s1, s2, ang, lm, ph)
    return miss, cov, hbr


def hard_encounters(n, seed=3):
    """HBR 3-1000 sigma_minor, ratios up to 1e4, Mahalanobis up to 10 (mostly quadrature)."""
    rng = np.random.default_rng(seed)
    s1 = 10 ** rng.uniform(0, 2, n)
    s2 = s1 / 10 ** rng.uniform(0, 4, n)
    hbr = s2 * 10 ** rng.uniform(0.5, 3, n)
    lm = rng.uniform(0, 10, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    cov = np.zeros((n, 2, 2))
    cov[:, 0, 0], cov[:, 1, 1] = s1**2, s2**2
    miss = np.stack([lm * s1 * np.cos(ph), lm * s2 * np.sin(ph)], -1)
    return miss, cov, hbr


def timed(fun, repeats):
    """(result, best wall s, median wall s, best CPU s of this process)."""
    times, cpus = [], []
    out = None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fun()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return out, min(times), statistics.median(times), min(cpus)


def dblquad_pc(m, cv, r):
    from scipy import integrate

    inv = np.linalg.inv(cv)
    norm = 1.0 / (2 * math.pi * math.sqrt(np.linalg.det(cv)))

    def f(y, x):
        d0, d1 = x - m[0], y - m[1]
        return norm * math.exp(-0.5 * (inv[0, 0] * d0 * d0 + 2 * inv[0, 1] * d0 * d1
                                       + inv[1, 1] * d1 * d1))

    v, _ = integrate.dblquad(f, -r, r, lambda x: -math.sqrt(r * r - x * x),
                             lambda x: math.sqrt(r * r - x * x), epsabs=0, epsrel=1e-10)
    return v


def main():
    n = int(float(sys.argv[1])) if len(sys.argv) > 1 else 1_000_000
    miss, cov, hbr = encounters(n)
    foster(miss[:1000], cov[:1000], hbr[:1000])  # warm-up (caches, imports)
    pc, f_best, f_med, f_cpu = timed(lambda: foster(miss, cov, hbr), 7)
    pcc, c_best, c_med, c_cpu = timed(lambda: chan(miss, cov, hbr), 7)

    s1, s2, mx, my, r, code, _ = _prepare(miss, cov, hbr)
    cls = _classify(s1, s2, mx, my, r, code)
    names = [f"series N={k}" for k in _SERIES_ORDERS] + ["quadrature"]
    print(f"{n} encounters; method mix (share of cases):")
    for i, name in enumerate(names):
        print(f"  {name:14s} {np.count_nonzero(cls == i) / n * 100:6.2f} %")

    # informational: a batch of hard cases (HBR >> sigma_minor, far misses: the quadrature class)
    hm, hc, hh = hard_encounters(20000)
    hpc, h_best, _, h_cpu = timed(lambda: foster(hm, hc, hh), 3)

    # baseline: plain dblquad per case on a subset
    sub = np.random.default_rng(7).choice(n, 20, replace=False)
    t = time.perf_counter()
    base = [dblquad_pc(miss[i], cov[i], hbr[i]) for i in sub]
    t_dbl = (time.perf_counter() - t) / len(sub)
    base_err = max(abs(b - pc[i]) / pc[i] for b, i in zip(base, sub, strict=True))

    # accuracy against the independent nested-quad reference (both integration orders)
    from support.pc2d_reference import reference_pc

    acc = np.random.default_rng(8).choice(n, 200, replace=False)
    hard = np.flatnonzero(cls == _C_QUAD)
    if hard.size:
        acc = np.concatenate([acc, np.random.default_rng(9).choice(hard, min(50, hard.size),
                                                                     replace=False)])
    errs, cerrs = [], []
    for i in acc:
        a, b = reference_pc(miss[i], cov[i], hbr[i])
        ref = 0.5 * (a + b)
        errs.append(abs(pc[i] - ref) / ref)
        cerrs.append(abs(pcc[i] - ref) / ref)
    herrs = []
    for i in np.random.default_rng(10).choice(len(hh), 30, replace=False):
        a, b = reference_pc(hm[i], hc[i], hh[i])
        if a > 0:
            herrs.append(abs(hpc[i] - 0.5 * (a + b)) / (0.5 * (a + b)))
    print()
    print(f"{'method':28s} {'best s':>9s} {'median s':>9s} {'CPU s':>9s} {'Pc/s (wall)':>12s}")
    print(f"{'foster (this module)':28s} {f_best:9.3f} {f_med:9.3f} {f_cpu:9.3f} {n / f_best:12.3e}")
    print(f"{'chan (eqs. 1-3)':28s} {c_best:9.3f} {c_med:9.3f} {c_cpu:9.3f} {n / c_best:12.3e}")
    print(f"{'foster, 2e4 hard cases':28s} {h_best:9.3f} {'':9s} {h_cpu:9.3f} {2e4 / h_best:12.3e}")
    print(f"{'dblquad per case (extrap.)':28s} {t_dbl * n:9.1f} {'':9s} {'':9s} {1 / t_dbl:12.3e}")
    print("(wall = best of 7 on a shared machine; CPU = this process's CPU time, best of 7)")
    print(f"\nfoster speed-up over dblquad: {t_dbl * n / f_best:.0f}x")
    print(f"accuracy vs nested-quad reference on {len(acc)} cases "
          f"({min(50, hard.size)} from the quadrature class):")
    print(f"  foster worst relative error {max(errs):.2e}, median {statistics.median(errs):.1e}")
    print(f"  chan   worst relative error {max(cerrs):.2e}, median {statistics.median(cerrs):.1e}")
    print(f"  foster on {len(herrs)} of the hard cases: worst relative error {max(herrs):.2e}")
    print(f"  dblquad(epsrel=1e-10) baseline vs foster: worst {base_err:.1e} on {len(sub)} cases")
    print(f"RESULT foster_pc_per_s {n / f_best:.4g} 1/s")
    print(f"RESULT chan_pc_per_s {n / c_best:.4g} 1/s")


if __name__ == "__main__":
    main()
