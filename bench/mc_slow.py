"""Benchmark: the slow-path (grid) Monte Carlo of the decision on the fixtures whose encounters
are slow, fixtures/cdm/geo_slow.kvn (GEO drift, ~0.94 orbit) and formation_pair.kvn (LEO
formation, ~0.9 orbit), with the exact inputs `rmm assess` gives the Monte Carlo (captured by
wrapping rmm.risk.montecarlo.montecarlo_pc while rmm.assess.steps2d.assess_file runs), sized
for ~400 hits, in one process (workers=1), CPU time, best of a few runs.

Compared in the same run, same seed:
  * now: this checkout;
  * no separation bound: this checkout with rmm.risk.mc.separation switched off (every slow
    pair then takes the coarse grids of rmm.risk.mc.search.far_pairs);
  * baseline: an earlier revision (default aea2ce3, the grid path before the separation bound
    and the many-times Kepler start), extracted with `git archive` and run in a child process.
Hits, contact at start and hits near the window edges are asserted equal in all three.

    python bench/mc_slow.py [--reps N] [--baseline REV | --no-baseline]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ("geo_slow", "formation_pair")
BASELINE = "aea2ce3"


def fixture_inputs(name):
    """(args, kwargs) of the Monte Carlo call `rmm assess` makes for the fixture."""
    import rmm.risk.montecarlo as mc
    from rmm.assess.steps2d import assess_file
    from rmm.config import load_config

    seen = []
    real = mc.montecarlo_pc

    def spy(*args, **kw):
        seen.append((args, dict(kw)))
        return real(*args, **dict(kw, n_samples=min(kw.get("n_samples") or 20_000, 20_000)))

    mc.montecarlo_pc = spy
    try:
        assess_file(ROOT / "fixtures" / "cdm" / f"{name}.kvn", load_config(None))
    finally:
        mc.montecarlo_pc = real
    if len(seen) != 1:
        raise SystemExit(f"{name}: expected one Monte Carlo call, saw {len(seen)}")
    return seen[0]


def timed_runs(reps, separation=True):
    """{fixture: (best CPU s, pairs, hits, contact at start, hits near edges)}, workers=1."""
    import scipy.special  # noqa: F401  (imported by the first Clopper-Pearson call: not timed)

    import rmm.risk.montecarlo as mc

    search = None
    if not separation:
        import numpy as np

        from rmm.risk.mc import search
        real_bound = search.separation_bound
        search.separation_bound = lambda o1, o2: np.full(o1.n.shape[0], -np.inf)
    out = {}
    try:
        for name in FIXTURES:
            args, kw = fixture_inputs(name)
            kw = dict(kw, workers=1)
            mc.montecarlo_pc(*args, **dict(kw, n_samples=40_000))            # warm-up
            best, res = float("inf"), None
            for _ in range(reps):
                c0 = time.process_time()
                res = mc.montecarlo_pc(*args, **kw)
                best = min(best, time.process_time() - c0)
            out[name] = (best, res.samples, res.hits, res.contact_at_start, res.hits_near_edges)
    finally:
        if search is not None:
            search.separation_bound = real_bound
    return out


def separation_share(name):
    """Share of the fixture's slow pairs the separation bound clears (first block)."""
    import numpy as np

    from rmm.risk.mc import search
    from rmm.risk.montecarlo import montecarlo_pc

    args, kw = fixture_inputs(name)
    counts = []
    real = search.separation_bound

    def counting(o1, o2):
        b = real(o1, o2)
        counts.append((int(np.sum(b >= 1.001 * args[6])), b.size))
        return b

    search.separation_bound = counting
    try:
        montecarlo_pc(*args, **dict(kw, workers=1, n_samples=32768))
    finally:
        search.separation_bound = real
    cleared, total = map(sum, zip(*counts, strict=True))
    return cleared / total


def baseline_runs(rev, reps):
    """timed_runs of revision rev in a child process (None when it cannot be extracted)."""
    try:
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], check=True,
                             capture_output=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"baseline {rev}: not available ({exc}); skipped")
        return None
    with tempfile.TemporaryDirectory() as tmp:
        with tarfile.open(fileobj=BytesIO(tar)) as t:
            t.extractall(tmp, filter="data")
        env = dict(os.environ, PYTHONPATH=str(Path(tmp) / "src"))
        out = subprocess.run([sys.executable, __file__, "--child", "--reps", str(reps)],
                             env=env, check=True, capture_output=True, text=True).stdout
    return {k: tuple(v) for k, v in json.loads(out.splitlines()[-1]).items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE)
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    opt = ap.parse_args()
    if opt.child:
        print(json.dumps(timed_runs(opt.reps)))
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} "
          f"(shared: best of {opt.reps} runs, CPU time of one process)")
    base = None if opt.no_baseline else baseline_runs(opt.baseline, opt.reps)
    now = timed_runs(opt.reps)
    nosep = timed_runs(opt.reps, separation=False)
    print(f"{'fixture':16s} {'pairs':>8s} {'hits':>5s} {'cleared':>8s} "
          f"{'baseline':>9s} {'no bound':>9s} {'now':>7s} {'speed-up':>9s}")
    speedups = {}
    for name in FIXTURES:
        t_now, pairs, *hits = now[name]
        t_nosep, _, *hits_nosep = nosep[name]
        assert hits_nosep == hits, (name, hits, hits_nosep)
        t_base = ""
        if base is not None:
            assert list(base[name][2:]) == hits, (name, hits, base[name])
            speedups[name] = base[name][0] / t_now
            t_base = f"{base[name][0]:.2f} s"
        share = separation_share(name)
        print(f"{name:16s} {pairs:8d} {hits[0]:5d} {100 * share:7.1f}% {t_base:>9s} "
              f"{t_nosep:7.2f} s {t_now:5.2f} s "
              f"{(f'{speedups[name]:.2f}x' if name in speedups else '-'):>9s}")
    print("same hits, contact at start and hits near edges in every column"
          + (f" (baseline {opt.baseline})" if base is not None else ""))
    for name in FIXTURES:
        print(f"RESULT mc_slow_{name}_cpu_s {now[name][0]:.3g} s")
        print(f"RESULT mc_slow_{name}_bound_speedup {nosep[name][0] / now[name][0]:.3g} x")
        if name in speedups:
            print(f"RESULT mc_slow_{name}_speedup {speedups[name]:.3g} x")


if __name__ == "__main__":
    main()
