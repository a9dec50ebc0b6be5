"""nc3d time per event (fast LEO, shallow, formation, GEO) against the 2-D Foster Pc of the same
events, measured in the same run (the machine is shared: read the numbers as noisy).

    python bench/nc3d.py [--repeat N]

Each row: the median wall time of N calls of rmm.risk.nc3d.nc3d (automatic window, default
tolerances) and of encounter_geometry + foster for the same event, with nc3d's work (time points
evaluated x sphere nodes). Ends with `RESULT nc3d_ms_per_event <mean over the events> ms`.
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

from nc3d_reference import case, fixture_case  # noqa: E402
from rmm.encounter import encounter_geometry  # noqa: E402
from rmm.risk.nc3d import nc3d  # noqa: E402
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
    print(f"RESULT nc3d_fast_leo_cpu_ms_per_event {1e3 * fast_cpu:.2f} ms")
    print(f"RESULT nc3d_cpu_ms_per_event {1e3 * statistics.mean(cpu):.2f} ms")
    print(f"RESULT nc3d_ms_per_event {1e3 * statistics.mean(wall):.2f} ms")


if __name__ == "__main__":
    main()
