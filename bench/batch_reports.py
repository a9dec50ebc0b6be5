"""Benchmark: `rmm batch` over 100 alerting CDMs with reports, 2 workers against 1, fresh processes.

The CDMs are the alerting fixture scenarios (KVN) with object 2's position moved by up to ±20 m and
a unique MESSAGE_ID, written to a temporary inbox (never into the repository); copies of one
fixture are CDMs of one event, so history.png grows as in a real stream. Every file must alert.

Measured in the same run, each a fresh `rmm batch` process on an empty output folder:
  - 2 workers with reports (the target: <= 30 s wall on 2 cores), 1 worker with reports (the
    ratio), and 2 workers with --no-reports (the assessment alone);
  - CPU is user + system of `rmm batch` and its workers; "CPU per report" is the CPU with reports
    minus the CPU of the --no-reports run, over the number of reports rendered (the "report
    written" lines), so it includes each worker's first matplotlib import.

    python bench/batch_reports.py [--n 100] [--jitter-m 20] [--repeat N] [--without-mc]

--without-mc leaves out the two scenarios whose decision runs the Monte Carlo (geo_slow,
formation_pair: slow encounters whose 2-D and 3-D indicators fire), so the run measures the
reports of the 7 others.

With --repeat N the three runs are repeated N times, interleaved, and the least disturbed (min)
wall time of each is used (the machine is shared: one busy neighbour doubles a run's wall time).
"""

from __future__ import annotations

import argparse
import os
import random
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/support: the one way bench reaches test helpers
from support.generators import FIXTURES, moved  # noqa: E402

# the fixtures whose Pc is at or above the default alert threshold with margin (not leo_event_2,
# 1.7e-5, or leo_long_along_track, 3.7e-5: a few metres move them below it)
ALERTING = ["cdm2_hbr", "formation_pair", "geo_slow", "leo_event_3", "leo_head_on",
            "leo_high_pc", "leo_itrf", "leo_no_secondary_cov", "leo_shallow_angle"]
# the scenarios whose PcMultiStep decision runs the equinoctial Monte Carlo (rmm.risk.multistep)
RUNS_MC = ["formation_pair", "geo_slow"]
TARGET_S = 30.0
TARGET_CPU_S = 0.5


def make_inbox(folder: Path, n: int, jitter_m: float, names: list[str]) -> None:
    rng = random.Random(2027)
    texts = [(FIXTURES / f"{name}.kvn").read_text() for name in names]
    folder.mkdir(parents=True)
    for i in range(n):
        jitter = [rng.uniform(-jitter_m / 1000, jitter_m / 1000) for _ in range(3)]  # X, Y, Z [km]
        text = moved(texts[i % len(texts)], f"BENCH-REPORT-{i:04d}", jitter)
        (folder / f"cdm_{i:04d}.kvn").write_text(text)


def children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def run(inbox: Path, out: Path, workers: int, reports: bool) -> dict:
    cmd = [sys.executable, "-m", "rmm", "batch", str(inbox), "--out", str(out),
           "--workers", str(workers)] + ([] if reports else ["--no-reports"])
    cpu = children_cpu()
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        sys.exit(f"rmm batch failed ({proc.returncode}): {proc.stderr.strip()[-800:]}")
    summary = proc.stdout.strip().splitlines()[-1]
    alerts = int(re.search(r"alerts (\d+)", summary).group(1))
    return {"wall": wall, "cpu": children_cpu() - cpu, "alerts": alerts,
            "reports": proc.stderr.count("rmm: report written to "),
            "folders": len([p for p in (out / "reports").iterdir()
                            if not p.name.startswith(".")]) if reports else 0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--jitter-m", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--without-mc", action="store_true",
                    help=f"leave out the scenarios that run the Monte Carlo ({', '.join(RUNS_MC)})")
    args = ap.parse_args()
    names = [k for k in ALERTING if not (args.without_mc and k in RUNS_MC)]
    with tempfile.TemporaryDirectory(prefix="rmm-bench-batch-reports-") as tmp:
        inbox = Path(tmp) / "inbox"
        make_inbox(inbox, args.n, args.jitter_m, names)
        runs: dict[str, dict] = {}
        for _ in range(args.repeat):
            for label, workers, reports in (("2 workers, reports", 2, True),
                                            ("1 worker, reports", 1, True),
                                            ("2 workers, --no-reports", 2, False)):
                r = run(inbox, Path(tmp) / f"out-{workers}-{reports}", workers, reports)
                shutil.rmtree(Path(tmp) / f"out-{workers}-{reports}")
                if label not in runs or r["wall"] < runs[label]["wall"]:
                    runs[label] = r
    two, one, base = (runs[k] for k in runs)
    if two["alerts"] != args.n:
        sys.exit(f"bench: only {two['alerts']} of {args.n} CDMs alert; lower --jitter-m")
    load = os.getloadavg()[0]
    print(f"{args.n} alerting CDMs ({len(names)} fixture events, object 2 moved by up to "
          f"±{args.jitter_m:g} m); load average at the end {load:.2f} on {os.cpu_count()} CPUs "
          f"(shared machine: noisy)")
    if args.repeat > 1:
        print(f"each run {args.repeat} times, interleaved: the fastest of each")
    print(f"{'run':<26}{'wall s':>9}{'CPU s':>9}{'reports':>9}{'folders':>9}")
    for label, r in runs.items():
        print(f"{label:<26}{r['wall']:>9.2f}{r['cpu']:>9.2f}{r['reports']:>9d}{r['folders']:>9d}")
    per2 = (two["cpu"] - base["cpu"]) / max(two["reports"], 1)
    per1 = (one["cpu"] - base["cpu"]) / max(one["reports"], 1)
    ratio = one["wall"] / two["wall"]
    print(f"CPU per report: {per2:.3f} s (2 workers), {per1:.3f} s (1 worker); "
          f"target <= {TARGET_CPU_S:g} s")
    print(f"1 worker / 2 workers wall: {ratio:.2f}x; target 2 workers <= {TARGET_S:g} s: "
          f"{'met' if two['wall'] <= TARGET_S else 'NOT met'}")
    tag = "_without_mc" if args.without_mc else ""
    print(f"RESULT batch_reports{tag}_100_2workers_s {two['wall'] * 100 / args.n:.2f} s"
          + ("" if args.n == 100 else f" (scaled from {args.n} CDMs)"))
    print(f"RESULT batch_reports{tag}_100_1worker_s {one['wall'] * 100 / args.n:.2f} s")
    print(f"RESULT batch_reports{tag}_speedup_2_over_1 {ratio:.2f} x")
    print(f"RESULT batch_reports{tag}_cpu_per_report_s {per2:.3f} s")
    print(f"RESULT batch_reports{tag}_rendered {two['reports']} reports")


if __name__ == "__main__":
    main()
