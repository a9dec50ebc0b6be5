"""alfano_max (Aida eqs. 2-3, exact maximum over covariance scaling) on arrays of 128 events, as
rmm batch calls it (rmm/assess.py `_pc_2d`, one call per chunk): the current search (analytic
seed + certified model steps, rmm.risk.maxpc._climb) against the previous one (20-point grid + 9
zoom rounds of 10 points over log k, kept below as `old_alfano_max` for this comparison), same run.

Event sets:
  batch   the encounter-plane inputs alfano_max receives when the fixture CDMs, perturbed as in
          bench/batch.py (object 2 moved by up to 0.3 km), are assessed in chunks of 128;
  random  sigma_major 1-1e3 m, sigma ratio 1-1e3, HBR 1e-3..10 sigma_minor, Mahalanobis 0-8,
          random orientation and miss direction;
  wide    sigma ratio 1-1e4, HBR 1e-3..1e3 sigma_minor, Mahalanobis 0-10.
Timing: CPU time (time.process_time) of this process, best of 5 interleaved repeats, per event;
the machine is shared by several developers: noisy, compare the two columns of one run. "evals" counts Pc
evaluations per event (all events, inside-the-disk ones included), "fallback" the events the new
search hands to the grid + zoom. Accuracy: pc new/old - 1 over the events (the old search is
exact to ~1e-11 where foster is; on very thin ellipses, ratio > ~3e3, it rounds the entries of
k^2 C, which moves foster by ~1e-9: the new search scales the sigmas exactly).
frisbee_max (one object without covariance) likewise against `old_frisbee_max`: on the events
of the batch mix that have one covariance only (in chunks of their share of a 128-CDM chunk) and
on random ones (known covariance scaled by 1e-3..1, one in ten zero).
Unimodality: local maxima of log Pc on a 400-point log-k grid over [lo, hi] for 2000 random
encounters (wide set parameters), counted with a 1e-11 relative noise threshold.

Run: python bench/maxpc.py [n_random]
"""

from __future__ import annotations

import math
import random
import sys
import time
from pathlib import Path

import numpy as np

import rmm.risk.maxpc as maxpc
from rmm.risk.maxpc import _maximise, alfano_max, frisbee_max
from rmm.risk.pc2d import _as_inputs, _prepare, foster

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/support: the one way bench reaches test helpers

from support.pc2d_reference import rotated_encounter  # noqa: E402  (tests/)

CHUNK = 128
OLD_POINTS = [0]


def counted_foster(m, c, r):
    OLD_POINTS[0] += int(np.prod(np.broadcast_shapes(np.shape(m)[:-1], np.shape(c)[:-2],
                                                     np.shape(r))))
    return foster(m, c, r)


def old_alfano_max(miss, cov, hbr):
    """The previous exact search of alfano_max (pc, k2), for cases with the miss outside the
    disk, 0 < R < inf (flat arrays): grid + zoom (`_maximise`) of foster(miss, k^2 cov, R)."""
    s1, s2, mx, my, r, code, shape = _prepare(miss, cov, hbr)
    dist = np.hypot(mx, my)
    gap = np.maximum(dist - r, 1e-9 * dist)
    lo = np.log(1e-3 * gap / s1)
    hi = np.log(10.0 * (dist + r) / s2)

    def fun(x, rows=None):
        k2x = np.exp(2.0 * x)
        if rows is not None:
            return counted_foster(miss[rows], cov[rows] * k2x[:, None, None], r[rows])
        return counted_foster(miss[:, None, :], cov[:, None] * k2x[..., None, None], r[:, None])

    def log_bound(x):
        g = (dist - r)[:, None]
        return -0.5 * (g * g) / (np.exp(2.0 * x) * (s1**2)[:, None])

    x, f = _maximise(fun, lo, hi, log_bound)
    p1 = counted_foster(miss, cov, r)
    return np.maximum(f, p1), np.where(f >= p1, np.exp(2.0 * x), 1.0)


def old_frisbee_max(miss_xy, cov_known_xy, hbr):
    """The previous frisbee_max: grid + zoom of foster(miss, cov + s^2 u u^T, R) over log s."""
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_known_xy, hbr)
    miss, cov, rr, _ = _as_inputs(miss_xy, cov_known_xy, hbr)
    pc = np.full(r.size, np.nan)
    ok = code == 0
    p0 = np.full(r.size, np.nan)
    if ok.any():
        p0[ok] = counted_foster(miss[ok], cov[ok], r[ok])
    dist = np.hypot(miss[:, 0], miss[:, 1])
    simple = ok & ((dist == 0) | (r == 0) | np.isposinf(r))
    pc[simple] = p0[simple]
    work = np.flatnonzero(ok & ~simple)
    if work.size:
        m, cv, rw, dw = miss[work], cov[work], r[work], dist[work]
        u = m / dw[:, None]
        uu = u[:, :, None] * u[:, None, :]
        gap = np.maximum(np.abs(dw - rw), 1e-6 * rw)
        lo = np.log(1e-3 * gap)
        hi = np.log(10.0 * (dw + rw) + 10.0 * s1[work])

        def fun(x):
            s2x = np.exp(2.0 * x)
            return counted_foster(m[:, None, :], cv[:, None] + s2x[..., None, None] * uu[:, None],
                                  rw[:, None])

        _, f = _maximise(fun, lo, hi)
        pc[work] = np.maximum(f, p0[work])
    return pc.reshape(shape)


def frisbee_events(n, seed):
    """random_events with the known covariance scaled by 1e-3..1 (the missing object's would
    dominate), one in ten zero."""
    miss, cov, hbr = random_events(n, seed)
    rng = np.random.default_rng(seed + 100)
    cov = cov * (10 ** rng.uniform(-3, 0, n))[:, None, None]
    cov[rng.uniform(size=n) < 0.1] = 0.0
    return miss, cov, hbr


def random_events(n, seed, ratio=3.0, hbr=(-3.0, 1.0), lmax=8.0):
    rng = np.random.default_rng(seed)
    s1 = 10 ** rng.uniform(0, 3, n)
    s2 = s1 / 10 ** rng.uniform(0, ratio, n)
    r = s2 * 10 ** rng.uniform(*hbr, n)
    lm = rng.uniform(0, lmax, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    ang = rng.uniform(0, np.pi, n)
    miss, cov = rotated_encounter(s1, s2, ang, lm, ph)
    return miss, cov, r


def batch_events(n=1280):
    """What alfano_max receives in rmm batch on perturbed fixture CDMs (nc3d off: not needed)."""
    from rmm.assess import assess_many
    from rmm.cdm import parse_cdm
    from rmm.config import Settings
    from support.generators import perturbed

    rng = random.Random(12345)
    texts = [p.read_text() for p in sorted((ROOT / "fixtures" / "cdm").glob("*.kvn"))]
    cdms = [parse_cdm(perturbed(texts[i % len(texts)], rng, f"B-{i}").encode()).cdm
            for i in range(n)]
    s = Settings()
    s = s.model_copy(update={"validity": s.validity.model_copy(update={"nc3d": False})})
    seen = {"alfano_max": [], "frisbee_max": []}
    real = {name: getattr(maxpc, name) for name in seen}

    def spy(name):
        def f(m, c, h):
            if np.ndim(h) == 1:
                seen[name].append((np.array(m), np.array(c), np.array(h)))
            return real[name](m, c, h)
        return f

    for name in seen:
        setattr(maxpc, name, spy(name))
    try:
        for a in range(0, n, CHUNK):
            assess_many(cdms[a:a + CHUNK], s)
    finally:
        for name in seen:
            setattr(maxpc, name, real[name])
    return [tuple(np.concatenate([x[k] for x in seen[name]]) for k in range(3)) for name in seen]


def timed_pair(fun_old, fun_new, repeats=5):
    """(out_old, best CPU s, out_new, best CPU s), the two interleaved (load changes hit both)."""
    best = [np.inf, np.inf]
    outs = [None, None]
    for _ in range(repeats):
        for k, fun in enumerate((fun_old, fun_new)):
            t = time.process_time()
            outs[k] = fun()
            best[k] = min(best[k], time.process_time() - t)
    return outs[0], best[0], outs[1], best[1]


def chunked(fun, miss, cov, hbr, parts=2):
    outs = [fun(miss[a:a + CHUNK], cov[a:a + CHUNK], hbr[a:a + CHUNK])
            for a in range(0, len(hbr), CHUNK)]
    if parts == 1:
        return np.concatenate(outs)
    return [np.concatenate([o[k] for o in outs]) for k in range(parts)]


def new_pc_k2(miss, cov, hbr):
    m = alfano_max(miss, cov, hbr)
    return m.pc, m.k2


def old_pc_k2(miss, cov, hbr):
    """old_alfano_max on the cases outside the disk, alfano_max's special cases elsewhere."""
    s1, s2, mx, my, r, code, _ = _prepare(miss, cov, hbr)
    work = (np.hypot(mx, my) > r) & (r > 0) & np.isfinite(r)
    pc, k2 = np.ones(len(hbr)), np.zeros(len(hbr))
    if work.any():
        pc[work], k2[work] = old_alfano_max(miss[work], cov[work], hbr[work])
    return pc, k2


class Counter:
    """Counts Pc evaluations of the new search (maxpc._scaled_pc) and fallback events."""

    def __init__(self):
        self.points = 0
        self.fallback = 0

    def __enter__(self):
        self.sp, self.gr = maxpc._scaled_pc, maxpc._alfano_grid

        def sp(stack, rows, x):
            self.points += len(rows)
            return self.sp(stack, rows, x)

        def gr(stack, lo, hi):
            self.fallback += len(stack)
            return self.gr(stack, lo, hi)

        maxpc._scaled_pc, maxpc._alfano_grid = sp, gr
        return self

    def __exit__(self, *exc):
        maxpc._scaled_pc, maxpc._alfano_grid = self.sp, self.gr


def old_points(miss, cov, hbr):
    """Pc evaluations per event of the old search (foster points, k = 1 included)."""
    OLD_POINTS[0] = 0
    chunked(old_pc_k2, miss, cov, hbr)
    return OLD_POINTS[0] / len(hbr)


def compare(name, miss, cov, hbr):
    n = len(hbr)
    chunked(new_pc_k2, miss[:CHUNK], cov[:CHUNK], hbr[:CHUNK])  # warm-up
    (po, ko), t_old, (pn, kn), t_new = timed_pair(lambda: chunked(old_pc_k2, miss, cov, hbr),
                                                  lambda: chunked(new_pc_k2, miss, cov, hbr))
    with Counter() as cnt:
        chunked(new_pc_k2, miss, cov, hbr)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(pn / po - 1.0)
        krel = np.abs(kn / ko - 1.0)
    krel = krel[np.isfinite(krel)]
    row = dict(name=name, n=n, old=t_old / n * 1e6, new=t_new / n * 1e6,
               ev_old=old_points(miss, cov, hbr), ev_new=cnt.points / n,
               fallback=cnt.fallback / n, rel=np.nanmax(rel), rel_med=np.nanmedian(rel),
               over=int(np.count_nonzero(rel > 1e-9)), krel=np.max(krel), krel_med=np.median(krel))
    return row


def compare_frisbee(name, miss, cov, hbr, chunk):
    """old vs new frisbee_max in chunks of `chunk` events (rmm batch gives it the events of a
    128-CDM chunk that have one covariance only)."""
    n = len(hbr)

    def run(fun):
        return np.concatenate([fun(miss[a:a + chunk], cov[a:a + chunk], hbr[a:a + chunk])
                               for a in range(0, n, chunk)])

    run(frisbee_max)
    po, t_old, pn, t_new = timed_pair(lambda: run(old_frisbee_max), lambda: run(frisbee_max))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(pn / po - 1.0)
    return dict(name=name, n=n, chunk=chunk, old=t_old / n * 1e6, new=t_new / n * 1e6,
                rel=np.nanmax(rel), over=int(np.count_nonzero(rel > 1e-9)))


def unimodal(n=2000, m=400):
    from rmm.risk.maxpc import _scaled_pc

    miss, cov, hbr = random_events(n, 21, ratio=4.0, hbr=(-3.0, 3.0), lmax=10.0)
    s1, s2, mx, my, r, _, _ = _prepare(miss, cov, hbr)
    w = np.hypot(mx, my) > r
    stack = np.stack([s1, s2, mx, my, r], 1)[w]
    dist = np.hypot(stack[:, 2], stack[:, 3])
    gap = dist - stack[:, 4]
    lo, hi = np.log(1e-3 * gap / stack[:, 0]), np.log(10 * (dist + stack[:, 4]) / stack[:, 1])
    x = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, m)
    with np.errstate(divide="ignore"):
        lp = np.log(_scaled_pc(stack, np.repeat(np.arange(len(stack)), m), x.ravel())).reshape(x.shape)
        d = np.diff(lp, axis=1)
    tol = 1e-11 * np.maximum(1.0, np.abs(lp[:, :-1]))
    sgn = np.where(d > tol, 1, np.where(d < -tol, -1, 0))
    peaks = []
    for srow in sgn:
        s = srow[srow != 0]
        peaks.append(int(np.count_nonzero((s[:-1] == 1) & (s[1:] == -1))))
    return len(stack), np.bincount(peaks)


def main():
    n = int(float(sys.argv[1])) if len(sys.argv) > 1 else 4096
    t = time.perf_counter()
    batch, batch_frisbee = batch_events()
    sets = [("batch", batch), ("random", random_events(n, 11)),
            ("wide", random_events(n, 12, ratio=4.0, hbr=(-3.0, 3.0), lmax=10.0))]
    print(f"event sets ready in {time.perf_counter() - t:.1f} s (batch: {len(batch[2])} alfano_max "
          f"events, {len(batch_frisbee[2])} frisbee_max events)")
    rows = [compare(name, *ev) for name, ev in sets]
    per_chunk = max(1, round(len(batch_frisbee[2]) / math.ceil(len(batch[2]) / CHUNK)))
    frows = [compare_frisbee("batch", *batch_frisbee, per_chunk),
             compare_frisbee("random", *frisbee_events(n // 4, 13), CHUNK)]
    print()
    print(f"{'set':7s} {'events':>6s} {'old us/ev':>10s} {'new us/ev':>10s} {'speed-up':>9s} "
          f"{'evals old':>9s} {'evals new':>9s} {'fallback':>8s} {'max |dpc|':>10s} {'>1e-9':>6s} "
          f"{'med |dk2|':>10s} {'max |dk2|':>10s}")
    for w in rows:
        print(f"{w['name']:7s} {w['n']:6d} {w['old']:10.1f} {w['new']:10.1f} {w['old'] / w['new']:8.1f}x "
              f"{w['ev_old']:9.1f} {w['ev_new']:9.2f} {w['fallback'] * 100:7.2f}% {w['rel']:10.2e} "
              f"{w['over']:6d} {w['krel_med']:10.1e} {w['krel']:10.1e}")
    print("(CPU time of this process, best of 5 interleaved, chunks of 128 events; shared machine: noisy;"
          " |dpc| = |pc_new/pc_old - 1|, |dk2| likewise for k2)")
    print(f"\n{'frisbee':7s} {'events':>6s} {'chunk':>6s} {'old us/ev':>10s} {'new us/ev':>10s} "
          f"{'speed-up':>9s} {'max |dpc|':>10s} {'>1e-9':>6s}")
    for w in frows:
        print(f"{w['name']:7s} {w['n']:6d} {w['chunk']:6d} {w['old']:10.1f} {w['new']:10.1f} "
              f"{w['old'] / w['new']:8.1f}x {w['rel']:10.2e} {w['over']:6d}")
    print("(frisbee differences above 1e-9 are the old search's: it rounded the thin sums "
          "cov + s^2 u u^T to doubles, ~1e-8 noise in foster; the new one forms them in extended "
          "precision and agrees with tests/test_maxpc_against_quadrature.py's reference to ~1e-10)")
    cases, hist = unimodal()
    print(f"\nunimodality: {cases} encounters outside the disk, local maxima of log Pc on a 400-point"
          f" log-k grid: " + ", ".join(f"{k}: {v}" for k, v in enumerate(hist) if v))
    b = rows[0]
    print(f"RESULT alfano_max_batch_old_us_per_event {b['old']:.4g} us")
    print(f"RESULT alfano_max_batch_new_us_per_event {b['new']:.4g} us")
    print(f"RESULT alfano_max_batch_speedup {b['old'] / b['new']:.3g} x")
    print(f"RESULT alfano_max_random_speedup {rows[1]['old'] / rows[1]['new']:.3g} x")
    print(f"RESULT alfano_max_max_rel_diff_random {rows[1]['rel']:.3g} 1")
    print(f"RESULT alfano_max_max_rel_diff_batch {b['rel']:.3g} 1")
    print(f"RESULT frisbee_max_batch_speedup {frows[0]['old'] / frows[0]['new']:.3g} x")

if __name__ == "__main__":
    main()
