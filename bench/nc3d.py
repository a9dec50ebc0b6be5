"""nc3d time per event (fast LEO, shallow, formation, GEO) against the 2-D Foster Pc of the same
events, and nc3d_many over a bench/batch.py-style mix, measured in the same run (the machine is
shared: read the numbers as noisy; CPU times are the cost of the work itself).

    python bench/nc3d.py [--repeat N] [--mix N]

First table: the median wall (and CPU) time of N calls of rmm.risk.nc3d.nc3d (automatic window,
default tolerances) and of encounter_geometry + foster for the same event, with nc3d's work (time
points evaluated x sphere nodes).

Second table: --mix events (default 1400) made as bench/batch.py makes its CDMs (the fixture
scenarios with object 2 moved by up to ±0.3 km), turned into nc3d inputs by rmm.assess itself
(tests/nc3d_events.py). Per scenario, CPU ms/event of: the per-event loop implementation
(_nc3d_one: one event at a time, exact Kepler moments at every point — the algorithm before
nc3d_many), nc3d called once per event, and one nc3d_many call over that scenario's events; then
one nc3d_many call over the whole mix (and the same call with the numpy sphere sum,
nc3d.numpy_kernel(), against the default compiled one when it is built), the share of events
integrated by adaptive panels (the rest by the pulse rule) and the largest relative difference
from the loop implementation. Columns "many" / "many np": nc3d_many with the default (compiled)
and the numpy thin-axis sphere sum, "x np" their ratio.
Last, the sphere rates alone: the sphere_rate calls of one nc3d_many over the mix, recorded and
replayed with the compiled and the numpy sphere code (CPU per event of the mix).
Ends with RESULT lines (nc3d_ms_per_event: first table; nc3d_many_*: the mix;
nc3d_many_ms_per_event is the default path, compiled when built, nc3d_many_pure_ms_per_event
the numpy one; nc3d_sphere_rate_*: the replayed sphere_rate calls).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from nc3d_events import event_mix  # noqa: E402
from nc3d_reference import case, fixture_case  # noqa: E402
from rmm.encounter import encounter_geometry  # noqa: E402
from rmm.risk import nc3d as nc3d_module  # noqa: E402
from rmm.risk.nc3d import nc3d, nc3d_many  # noqa: E402
from rmm.risk.pc2d import foster  # noqa: E402

EVENTS = [
    ("synthetic fast head-on LEO (14.9 km/s)", lambda: case("fast_head_on")),
    ("synthetic fast crossing LEO (10.7 km/s)", lambda: case("fast_crossing")),
    ("synthetic shallow LEO (6.6 m/s)", lambda: case("slow_shallow")),
    ("synthetic formation (0.3 m/s)", lambda: case("formation")),
    ("synthetic GEO (2 cm/s)", lambda: case("geo")),
]
for stem in ("leo_head_on", "leo_shallow_angle", "leo_long_along_track", "formation_pair",
             "geo_slow"):
    path = ROOT / "fixtures" / "cdm" / f"{stem}.kvn"
    if path.exists():
        EVENTS.append((f"fixture {stem}", lambda p=path: fixture_case(p)))


def timed(fn, repeat):
    """(result, median wall time, median CPU time of this process)."""
    out, wall, cpu = None, [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return out, statistics.median(wall), statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--mix", type=int, default=1400)
    args = ap.parse_args()
    c = case("fast_head_on")
    nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"])   # warm-up (imports)
    rows = []
    print(f"{'event':44s} {'nc3d ms':>8s} {'(cpu)':>7s} {'foster ms':>10s} {'(cpu)':>7s} "
          f"{'evals':>6s} {'nodes':>6s} {'Nc':>11s} {'foster':>11s}")
    for name, make in EVENTS:
        c = make()
        res, t3, c3 = timed(lambda c=c: nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"],
                                         c["hbr"]), args.repeat)

        def pc2(c=c):
            enc = encounter_geometry(c["r1"], c["v1"], c["c1"][:3, :3], c["r2"], c["v2"],
                                     c["c2"][:3, :3])
            return foster(enc.miss_xy, enc.cov_xy, c["hbr"])

        p2, t2, c2 = timed(pc2, args.repeat)
        rows.append((t3, c3, t2))
        print(f"{name:44s} {1e3 * t3:8.1f} {1e3 * c3:7.1f} {1e3 * t2:10.3f} {1e3 * c2:7.3f} "
              f"{res.n_rate_evals:6d} {res.sphere_nodes:6d} {res.nc:11.4e} "
              f"{float(np.asarray(p2)):11.4e}")
    wall = [r[0] for r in rows]
    cpu = [r[1] for r in rows]
    fast_cpu = statistics.mean(cpu[:2])
    print(f"\nnc3d per event (mean over events, median of {args.repeat} runs each): wall "
          f"{1e3 * statistics.mean(wall):.1f} ms, CPU {1e3 * statistics.mean(cpu):.1f} ms; fast "
          f"LEO CPU {1e3 * fast_cpu:.1f} ms. 2-D foster (same events) wall "
          f"{1e3 * statistics.mean(r[2] for r in rows):.3f} ms. The machine is shared: wall "
          f"times include waiting for a core; CPU time is the cost of the work itself.")
    many = mix_table(args.mix) if args.mix > 0 else None
    print(f"RESULT nc3d_fast_leo_cpu_ms_per_event {1e3 * fast_cpu:.2f} ms")
    print(f"RESULT nc3d_cpu_ms_per_event {1e3 * statistics.mean(cpu):.2f} ms")
    print(f"RESULT nc3d_ms_per_event {1e3 * statistics.mean(wall):.2f} ms")
    if many is not None:
        print(f"RESULT nc3d_many_ms_per_event {many['ms']:.3f} ms")
        print(f"RESULT nc3d_many_pure_ms_per_event {many['pure_ms']:.3f} ms")
        print(f"RESULT nc3d_many_compiled_speedup {many['compiled_speedup']:.2f} x")
        print(f"RESULT nc3d_many_max_rel_diff_vs_numpy {many['rel_np']:.1e}")
        print(f"RESULT nc3d_many_speedup {many['speedup']:.1f} x")
        print(f"RESULT nc3d_many_speedup_vs_loop {many['speedup_loop']:.1f} x")
        print(f"RESULT nc3d_many_adaptive_share {many['adaptive']:.3f}")
        print(f"RESULT nc3d_many_max_rel_diff_vs_loop {many['rel']:.1e}")
        print(f"RESULT nc3d_sphere_rate_ms_per_event {many['sphere_ms']:.3f} ms")
        print(f"RESULT nc3d_sphere_rate_pure_ms_per_event {many['sphere_pure_ms']:.3f} ms")
        print(f"RESULT nc3d_sphere_rate_max_rel_diff_vs_numpy {many['sphere_rel']:.1e}")


def cpu(fn):
    """(result, CPU seconds of this process)."""
    c0 = time.process_time()
    out = fn()
    return out, time.process_time() - c0


def loop_one(ev, i):
    """The per-event implementation (one event, exact moments at every point)."""
    a = [ev[k][i] for k in KEYS]
    return nc3d_module._nc3d_one(*a[:6], float(a[6]), None, 5.0, 1e-5, 1e-15, 4000,
                                 nc3d_module.MU_EARTH)


KEYS = ("r1", "v1", "c1", "r2", "v2", "c2", "hbr")


def adaptive_path(res) -> bool:
    """Integrated by adaptive panels (not accepted by a pulse rule: 20, 50 or 20 + 50 evals)."""
    return res.n_rate_evals not in (20, 50, 70)


def mix_table(n: int) -> dict:
    print(f"\nnc3d_many on {n} perturbed fixture events (inputs built by rmm.assess); CPU ms/event")
    names, ev = event_mix(n)
    names = np.array(names)
    nc3d_many(*(ev[k][:16] for k in KEYS))                      # warm-up (scipy import)
    print(f"{'scenario':24s} {'events':>6s} {'loop':>8s} {'nc3d':>8s} {'many':>8s} {'many np':>8s} "
          f"{'x np':>5s} {'x nc3d':>7s} {'evals':>6s} {'adapt':>6s} {'rel diff':>9s} {'vs np':>8s}")
    totals = np.zeros(4)
    for stem in sorted(set(names)):
        sel = np.flatnonzero(names == stem)
        sub = {k: ev[k][sel] for k in KEYS}
        loop, t_loop = cpu(lambda sub=sub, m=sel.size: [loop_one(sub, i) for i in range(m)])
        _, t_one = cpu(lambda sub=sub, m=sel.size: [nc3d(*(sub[k][i] for k in KEYS))
                                                    for i in range(m)])
        many, t_many = cpu(lambda sub=sub: nc3d_many(*(sub[k] for k in KEYS)))
        with nc3d_module.numpy_kernel():
            pure, t_pure = cpu(lambda sub=sub: nc3d_many(*(sub[k] for k in KEYS)))
        totals += (t_loop, t_one, t_many, t_pure)
        evals = np.mean([r.n_rate_evals for r in many])
        adaptive = np.mean([adaptive_path(r) for r in many])
        rel = max(abs(a.nc - b.nc) / max(b.nc, 1e-300) for a, b in zip(many, loop, strict=True))
        rel_np = max(abs(a.nc - b.nc) / max(b.nc, 1e-300) for a, b in zip(many, pure, strict=True))
        k = 1e3 / sel.size
        print(f"{stem:24s} {sel.size:6d} {k * t_loop:8.2f} {k * t_one:8.2f} {k * t_many:8.3f} "
              f"{k * t_pure:8.3f} {t_pure / t_many:5.2f} {t_one / t_many:7.1f} {evals:6.0f} "
              f"{adaptive:6.2f} {rel:9.1e} {rel_np:8.1e}")
    k = 1e3 / names.size
    print(f"{'sum of the rows':24s} {names.size:6d} {k * totals[0]:8.2f} {k * totals[1]:8.2f} "
          f"{k * totals[2]:8.3f} {k * totals[3]:8.3f} {totals[3] / totals[2]:5.2f} "
          f"{totals[1] / totals[2]:7.1f}")
    print(f"(many: nc3d_many with the {nc3d_module.kernel()} thin-axis sphere sum; many np: the numpy "
          f"sum, nc3d.numpy_kernel(); vs np: largest relative difference of Nc between the two)")
    t_all = t_all_pure = np.inf
    for _ in range(3):   # alternated, best of three: the machine is shared and CPU times drift
        many, t = cpu(lambda: nc3d_many(*(ev[k] for k in KEYS)))
        t_all = min(t_all, t)
        with nc3d_module.numpy_kernel():
            pure, t = cpu(lambda: nc3d_many(*(ev[k] for k in KEYS)))
        t_all_pure = min(t_all_pure, t)
    rel_np = max(abs(a.nc - b.nc) / max(b.nc, 1e-300) for a, b in zip(many, pure, strict=True))
    adaptive = float(np.mean([adaptive_path(r) for r in many]))
    fallback = 0.0   # no event leaves the vectorised path (the adaptive panels are vectorised too)
    rel = max(abs(a.nc - loop_one(ev, i).nc) / max(a.nc, 1e-300)
              for i, a in enumerate(many) if i % 7 == 0)
    print(f"one nc3d_many call over the whole mix (best of 3): {1e3 * t_all / names.size:.3f} ms/event CPU; "
          f"{adaptive:.1%} of events by adaptive panels, {fallback:.0%} by a per-event loop; "
          f"largest relative difference from the loop implementation (every 7th event) {rel:.1e}")
    print(f"the same call with the numpy sphere sum: {1e3 * t_all_pure / names.size:.3f} ms/event CPU "
          f"({t_all_pure / t_all:.2f} x the {nc3d_module.kernel()} one); largest relative "
          f"difference of Nc {rel_np:.1e}")
    sphere = sphere_rate_table(ev, names.size)
    return dict(ms=1e3 * t_all / names.size, speedup=totals[1] / t_all,
                speedup_loop=totals[0] / t_all, adaptive=adaptive, rel=rel,
                pure_ms=1e3 * t_all_pure / names.size, compiled_speedup=t_all_pure / t_all,
                rel_np=rel_np, **sphere)


def sphere_rate_table(ev: dict, n: int) -> dict:
    """CPU of the sphere rates alone: the sphere_rate calls of one nc3d_many over the mix,
    recorded and replayed (best of 3, compiled and numpy alternated), per event of the mix."""
    calls, real = [], nc3d_module.sphere_rate

    def record(rho, u, cov, hbr, nq, *, fast_ndtr=False):
        calls.append((rho.copy(), u.copy(), cov.copy(), np.array(hbr, dtype=float), nq, fast_ndtr))
        return real(rho, u, cov, hbr, nq, fast_ndtr=fast_ndtr)

    nc3d_module.sphere_rate = record
    try:
        nc3d_many(*(ev[k] for k in KEYS))
    finally:
        nc3d_module.sphere_rate = real

    def replay():
        return [real(*c[:5], fast_ndtr=c[5]) for c in calls]

    t_c = t_np = np.inf
    for _ in range(3):
        got, t = cpu(replay)
        t_c = min(t_c, t)
        with nc3d_module.numpy_kernel():
            ref, t = cpu(replay)
        t_np = min(t_np, t)
    rel = max(float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300 + 1e-30 * np.max(b))))
              for a, b in zip(got, ref, strict=True))
    points = sum(c[0].shape[0] for c in calls)
    print(f"sphere_rate alone ({len(calls)} calls, {points} time points of the mix's nc3d_many, "
          f"best of 3): {1e3 * t_c / n:.3f} ms/event {nc3d_module.kernel()}, {1e3 * t_np / n:.3f} "
          f"numpy ({t_np / t_c:.2f} x); largest relative difference of the rates {rel:.1e}")
    return dict(sphere_ms=1e3 * t_c / n, sphere_pure_ms=1e3 * t_np / n, sphere_rel=rel)


if __name__ == "__main__":
    main()
