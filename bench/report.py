"""Wall time of `rmm assess FILE --out DIR` as a fresh process on a high-Pc fixture.

It includes the interpreter start, reading and assessing the CDM, the maneuver sweeps (options ×
epochs and the 24 h trade space), every figure and the summaries. Baseline in the same run:
`rmm assess FILE` without --out (no report, matplotlib never imported). Several repetitions of
each, interleaved; the table shows min / median, the RESULT line the median (the machine is
shared: timings are noisy; the min is the least disturbed run).

    python bench/report.py [--repeat N] [--cdm FILE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CDM = ROOT / "fixtures" / "cdm" / "leo_high_pc.kvn"
TARGET_S = 2.0


def rmm_cmd() -> list[str]:
    exe = shutil.which("rmm", path=str(Path(sys.executable).parent)) or shutil.which("rmm")
    return [exe] if exe else [sys.executable, "-m", "rmm"]


CPU: dict[str, list[float]] = {"base": [], "report": []}


def cpu_children() -> float:
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def run(cmd: list[str], kind: str | None = None) -> float:
    c0 = cpu_children()
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if kind:
        CPU[kind].append(cpu_children() - c0)  # includes the figure worker processes
    if proc.returncode not in (0, 1):  # 1 = alert, expected for a high-Pc fixture
        sys.exit(f"bench: {' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cdm", type=Path, default=DEFAULT_CDM)
    args = ap.parse_args()
    base_cmd = [*rmm_cmd(), "assess", str(args.cdm)]
    out = Path(tempfile.mkdtemp(prefix="rmm-bench-report-"))
    try:
        run(base_cmd)  # warm the file cache / .pyc files once
        run([*base_cmd, "--out", str(out)])
        base, report = [], []
        for _ in range(args.repeat):
            base.append(run(base_cmd, "base"))
            report.append(run([*base_cmd, "--out", str(out)], "report"))
        folders = [p for p in out.iterdir() if not p.name.startswith(".")]
        files = sorted(os.listdir(folders[0])) if folders else []
    finally:
        shutil.rmtree(out, ignore_errors=True)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"fixture: {args.cdm.relative_to(ROOT) if args.cdm.is_relative_to(ROOT) else args.cdm}")
    print(f"repetitions: {args.repeat} each, interleaved; load average at the end {load:.2f} "
          f"on {os.cpu_count()} CPUs (shared machine: noisy)")
    print(f"report files: {', '.join(files)}")
    print()
    print(f"{'command':<32} {'wall min [s]':>12} {'wall median [s]':>16} {'CPU median [s]':>15}")
    print(f"{'rmm assess FILE (baseline)':<32} {min(base):12.3f} {statistics.median(base):16.3f} "
          f"{statistics.median(CPU['base']):15.3f}")
    print(f"{'rmm assess FILE --out DIR':<32} {min(report):12.3f} "
          f"{statistics.median(report):16.3f} {statistics.median(CPU['report']):15.3f}")
    extra = statistics.median(report) - statistics.median(base)
    print(f"{'report cost (median difference)':<32} {'':12} {extra:16.3f}")
    print(f"target: --out <= {TARGET_S:.1f} s: "
          f"{'met' if statistics.median(report) <= TARGET_S else 'NOT met'} (median), "
          f"{'met' if min(report) <= TARGET_S else 'NOT met'} (min)")
    print(f"RESULT report_baseline_assess_s {statistics.median(base):.3f} s")
    print(f"RESULT report_fresh_process_cpu_s {statistics.median(CPU['report']):.3f} s")
    print(f"RESULT report_fresh_process_s {statistics.median(report):.3f} s")


if __name__ == "__main__":
    main()
