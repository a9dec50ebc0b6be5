"""Benchmark: the GSOC sweep of 201 Δv × 1441 epochs (24 h at 1 min, 289,641 cases) with Pc at
every point, against a straightforward per-case Python loop (same functions, one case at a time)
measured on a subset in the same run and extrapolated.

Pc at every point: foster where its rigorous upper bound reaches pc_floor = 1e-30 (the default),
certified < 1e-30 (reported 0) elsewhere; the run also times pc_floor = 0 (foster everywhere) and
checks that the two agree.

Run: python bench/maneuver.py [--loop-cases 500] [--repeat 5]
The machine is shared: timings are noisy; the best of --repeat runs is reported.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "fixtures" / "cdm" / "leo_high_pc.kvn"


def load_case():
    if FIXTURE.exists():
        from rmm.assess.conjunction import conjunction_from_cdm
        from rmm.config import Settings

        c = conjunction_from_cdm(FIXTURE, Settings()).conjunction
        return f"fixture {FIXTURE.relative_to(ROOT)}", (c.r1, c.v1, c.r2, c.v2, c.cov_pos, c.hbr)
    from support.synthetic import leo_crossing

    return "constructed LEO crossing (500 km, 60°, fixtures/cdm not present)", leo_crossing()


def one_case(r1, v1, r2, v2, cov, hbr, offset, dv):
    """The per-case loop body: the same steps as the sweep, for a single (epoch, Δv)."""
    from rmm.geometry.encounter import encounter_geometry
    from rmm.geometry.kepler import propagate
    from rmm.risk.pc2d import foster

    rb, vb = propagate(r1, v1, -offset)
    vn = vb + dv * vb / np.linalg.norm(vb)
    rp, vp = propagate(rb, vn, offset)
    dr, dvel = r2 - rp, v2 - vp
    dt = -(dr @ dvel) / (dvel @ dvel)
    rp, vp = propagate(rp, vp, dt)
    rs, vs = propagate(r2, v2, dt)
    dr, dvel = rs - rp, vs - vp
    t2 = -(dr @ dvel) / (dvel @ dvel)
    rp, rs = rp + vp * t2, rs + vs * t2
    enc = encounter_geometry(rp, vp, cov, rs, vs, np.zeros((3, 3)))
    return float(foster(enc.miss_xy, enc.cov_xy, hbr)), float(np.linalg.norm(rs - rp))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loop-cases", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    from rmm.maneuver import sweep

    name, (r1, v1, r2, v2, cov, hbr) = load_case()
    dv = np.linspace(-0.1, 0.1, 201)
    ep = np.arange(0.0, 86400.0 + 1.0, 60.0)
    n_cases = dv.size * ep.size
    sweep(r1, v1, r2, v2, cov, hbr, dv, ep)  # warm-up
    times, cpu = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        s = sweep(r1, v1, r2, v2, cov, hbr, dv, ep)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    best = min(times)
    best_cpu = min(cpu)  # CPU time of this process: less sensitive to other users of the machine
    exact_times = []
    for _ in range(max(2, args.repeat // 2)):
        t0 = time.perf_counter()
        se = sweep(r1, v1, r2, v2, cov, hbr, dv, ep, pc_floor=0.0)
        exact_times.append(time.perf_counter() - t0)
    exact = min(exact_times)
    n_floor = int(np.count_nonzero(s.pc_below_floor))
    floor_ok = bool(np.all(se.pc[s.pc_below_floor] < s.pc_floor))
    same = bool(np.array_equal(se.pc[~s.pc_below_floor], s.pc[~s.pc_below_floor]))

    # time without the Pc, to show where the time goes
    import rmm.maneuver.gsoc as gsoc

    real_foster = gsoc.foster
    gsoc.foster = lambda m, c, h: np.zeros(np.shape(h))
    t0 = time.perf_counter()
    sweep(r1, v1, r2, v2, cov, hbr, dv, ep)
    geo = time.perf_counter() - t0
    gsoc.foster = real_foster

    rng = np.random.default_rng(0)
    ii = rng.integers(0, ep.size, args.loop_cases)
    jj = rng.integers(0, dv.size, args.loop_cases)
    t0 = time.perf_counter()
    loop = [one_case(r1, v1, r2, v2, cov, hbr, ep[i], dv[j]) for i, j in zip(ii, jj, strict=True)]
    t_loop = time.perf_counter() - t0
    per_case = t_loop / args.loop_cases
    extrapolated = per_case * n_cases
    lp = np.array(loop)
    dmiss = np.max(np.abs(lp[:, 1] - s.miss_distance_m[ii, jj]))
    dpc = np.max(np.abs(lp[:, 0] - se.pc[ii, jj]) / np.maximum(lp[:, 0], 1e-300))
    ratio = extrapolated / best
    foster_src = getattr(real_foster, "__module__", "?")

    print(f"case: {name}; Pc by {foster_src}.foster")
    print(f"grid: {dv.size} dv x {ep.size} epochs = {n_cases:,} cases (+-0.1 m/s, 0..24 h step 1 min)")
    print(f"{'what':<44} {'time':>12}")
    print(f"{'sweep with Pc, best of ' + str(args.repeat):<44} {best:10.3f} s")
    print(f"{'  runs':<44} {', '.join(f'{t:.3f}' for t in times)} s"
          f" (median {statistics.median(times):.3f})")
    print(f"{'  CPU time of the process, best':<44} {best_cpu:10.3f} s"
          f"  (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"{'  of which geometry (sweep without Pc)':<44} {geo:10.3f} s")
    print(f"{'sweep, foster at every point (pc_floor=0)':<44} {exact:10.3f} s"
          f"  (runs {', '.join(f'{t:.3f}' for t in exact_times)})")
    print(f"{'per-case loop, ' + str(args.loop_cases) + ' random cases':<44} {t_loop:10.3f} s"
          f"  ({per_case * 1e3:.3f} ms/case)")
    print(f"{'per-case loop extrapolated to the grid':<44} {extrapolated:10.1f} s")
    print(f"{'speed-up sweep vs loop':<44} {ratio:10.0f} x")
    print(f"loop vs sweep on the subset: max |d miss| {dmiss:.2e} m, max rel |d Pc| {dpc:.2e}"
          " (exact-Pc sweep)")
    print(f"pc_floor {s.pc_floor:g}: {n_floor:,} of {n_cases:,} points certified below it "
          f"(exact foster there all < floor: {floor_ok}; identical elsewhere: {same})")
    print("(shared 2-core machine: timings are noisy)")
    print(f"RESULT maneuver_sweep_s {best:.4f} s")
    print(f"RESULT maneuver_sweep_cpu_s {best_cpu:.4f} s")
    print(f"RESULT maneuver_sweep_exact_pc_s {exact:.4f} s")
    print(f"RESULT maneuver_speedup_vs_loop {ratio:.0f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
