"""Benchmark: `rmm batch` over 10,000 CDMs (assess only), fresh processes, 1 and 2 workers.

The CDMs are made from the fixture scenarios (KVN) with object 2's position perturbed by up to a
few hundred metres across the relative velocity (so the written TCA stays the closest approach, as
in a real CDM) and a unique MESSAGE_ID, so every file is new to the state store.

    python bench/batch.py [--n 10000] [--config FILE]

CPU ms/CDM is the user + system time of the `rmm batch` process and its workers together (the
load-robust view on a shared machine); "parent" is the `rmm batch` process alone (scan, hashing,
results files, state store, log lines: it shares the 2 cores with the workers, so it counts in
full). `Assessment.to_json` (worker side) is timed in-process on the first 512 CDMs, against the
plain reference conversion (dataclasses.asdict + NaN->None) in the same run. `--config` passes
a TOML file to rmm batch (e.g. one with `[validity] nc3d = false` shows what the rest of the
pipeline costs; `[batch] chunk_size`).
"""

from __future__ import annotations

import argparse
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
from support.generators import make_inbox  # noqa: E402

FIXTURES = ROOT / "fixtures" / "cdm"
# `python -m rmm` that also reports its own CPU time (not its workers') on stderr at exit
PARENT_CPU = ("import atexit, resource, runpy, sys\n"
              "def report():\n"
              "    use = resource.getrusage(resource.RUSAGE_SELF)\n"
              "    print(f'RMM_PARENT_CPU {use.ru_utime + use.ru_stime}', file=sys.stderr)\n"
              "atexit.register(report)\n"
              "runpy.run_module('rmm', run_name='__main__', alter_sys=True)\n")


def _children_cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def run(inbox: Path, out: Path, workers: int,
        config: str | None = None) -> tuple[float, float, float]:
    """(wall s, CPU s, parent CPU s) of one fresh `rmm batch --no-reports` run."""
    shutil.rmtree(out, ignore_errors=True)
    extra = ["--config", config] if config else []
    cpu = _children_cpu()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", PARENT_CPU, "batch", str(inbox), "--out",
                           str(out), "--workers", str(workers), "--no-reports", *extra],
                          capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        sys.exit(f"rmm batch failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    parent = float(re.findall(r"^RMM_PARENT_CPU (\S+)$", proc.stderr, re.M)[-1])
    return elapsed, _children_cpu() - cpu, parent


def to_json_cost(inbox: Path, config: str | None, n: int = 512) -> tuple[float, float]:
    """(to_json, reference asdict + NaN->None) CPU us per CDM on the first `n` CDMs, best of 5."""
    import dataclasses
    import math

    from rmm.assess import assess_files
    from rmm.config import load_config

    def plain(x):
        if isinstance(x, dict):
            return {k: plain(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [plain(v) for v in x]
        return None if isinstance(x, float) and not math.isfinite(x) else x

    done = assess_files(sorted(inbox.rglob("*.kvn"))[:n], load_config(config))
    assert all(a.to_json() == plain(dataclasses.asdict(a)) for a in done)

    def best(convert) -> float:
        times = []
        for _ in range(5):
            start = time.process_time()
            for a in done:
                convert(a)
            times.append(time.process_time() - start)
        return 1e6 * min(times) / len(done)

    return best(lambda a: a.to_json()), best(lambda a: plain(dataclasses.asdict(a)))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=10_000)
    parser.add_argument("--config", help="TOML config file passed to rmm batch")
    args = parser.parse_args()
    n = args.n
    with tempfile.TemporaryDirectory() as tmp:
        inbox, out = Path(tmp) / "inbox", Path(tmp) / "out"
        make_inbox(inbox, n)
        serial, serial_cpu, serial_parent = run(inbox, out, 1, args.config)
        parallel, parallel_cpu, parallel_parent = run(inbox, out, 2, args.config)
        to_json_us, reference_us = to_json_cost(inbox, args.config)
        extra = ["--config", args.config] if args.config else []
        rerun_start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rmm", "batch", str(inbox), "--out", str(out),
                        *extra], capture_output=True)
        rerun = time.perf_counter() - rerun_start
    print(f"{n} CDMs{' with ' + args.config if args.config else ''} (machine shared: noisy)")
    print(f"{'case':<34}{'wall s':>10}{'files/s':>12}{'CPU ms/CDM':>12}{'parent':>10}")
    print(f"{'batch, 1 worker (baseline)':<34}{serial:>10.2f}{n / serial:>12.0f}"
          f"{1e3 * serial_cpu / n:>12.2f}{1e3 * serial_parent / n:>10.3f}")
    print(f"{'batch, 2 workers':<34}{parallel:>10.2f}{n / parallel:>12.0f}"
          f"{1e3 * parallel_cpu / n:>12.2f}{1e3 * parallel_parent / n:>10.3f}")
    print(f"{'rerun, all skipped':<34}{rerun:>10.2f}{n / rerun:>12.0f}")
    print(f"speed-up of 2 workers over 1: {serial / parallel:.2f}x")
    print(f"Assessment.to_json {to_json_us:.1f} us/CDM; reference asdict + NaN->None "
          f"{reference_us:.1f} us/CDM (same run): {reference_us / to_json_us:.1f}x")
    scaled = parallel * 10_000 / n
    print(f"RESULT batch_10k_2workers_s {scaled:.2f} s" + ("" if n == 10_000 else
                                                          f" (scaled from {n} CDMs)"))
    print(f"RESULT batch_files_per_s {n / parallel:.0f} 1/s")
    print(f"RESULT batch_files_per_s_1worker {n / serial:.0f} 1/s")
    print(f"RESULT batch_cpu_ms_per_cdm {1e3 * parallel_cpu / n:.2f} ms")
    print(f"RESULT batch_parent_cpu_ms_per_cdm {1e3 * parallel_parent / n:.3f} ms")
    print(f"RESULT to_json_us_per_cdm {to_json_us:.1f} us")


if __name__ == "__main__":
    main()
