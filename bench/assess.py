"""Wall time of `rmm assess` on one CDM as a fresh process (table and --json), with baselines.

Runs each command N times (default 15) as a fresh `python` process, alternating the commands so
that load on the shared machine hits them alike, and prints the median and the quartiles. Baselines
in the same run: `python -c pass` (interpreter start) and `python -c "import numpy"`.

    python bench/assess.py [N]
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
FIXTURE = ROOT / "fixtures" / "cdm" / "leo_head_on.kvn"
PY = sys.executable


def commands() -> dict[str, list[str]]:
    return {
        "python -c pass": [PY, "-c", "pass"],
        'python -c "import numpy"': [PY, "-c", "import numpy"],
        "rmm assess FILE": [PY, "-m", "rmm", "assess", str(FIXTURE)],
        "rmm assess --json FILE": [PY, "-m", "rmm", "assess", "--json", str(FIXTURE)],
    }


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one fresh process; CPU time is far less sensitive to a loaded machine."""
    c0 = _child_cpu()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 1):  # 1 = alert, still a full assessment
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.decode()[-500:]}")
    return dt, _child_cpu() - c0


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 15
    if not FIXTURE.exists():
        sys.exit(f"{FIXTURE} not found")
    cmds = commands()
    times: dict[str, list[float]] = {k: [] for k in cmds}
    cpu: dict[str, list[float]] = {k: [] for k in cmds}
    for cmd in cmds.values():  # warm the file cache once
        run(cmd)
    for _ in range(n):
        for name, cmd in cmds.items():
            wall, used = run(cmd)
            times[name].append(wall)
            cpu[name].append(used)
    print(f"fresh-process wall time, {n} runs each (shared machine: noisy)")
    print(os.getloadavg() and f"load average at the end: {os.getloadavg()[0]:.1f} on "
          f"{os.cpu_count()} cores")
    print(f"{'command':30s} {'wall med s':>10s} {'q1 s':>7s} {'q3 s':>7s} {'- pass s':>9s} "
          f"{'CPU med s':>10s} {'CPU/numpy':>9s}")
    base = statistics.median(times["python -c pass"])
    np_cpu = statistics.median(cpu['python -c "import numpy"'])
    for name, ts in times.items():
        q1, _, q3 = statistics.quantiles(ts, n=4)
        med = statistics.median(ts)
        c = statistics.median(cpu[name])
        print(f"{name:30s} {med:10.3f} {q1:7.3f} {q3:7.3f} {med - base:9.3f} {c:10.3f} "
              f"{c / np_cpu:9.2f}")
    worst = max(statistics.median(times["rmm assess FILE"]),
                statistics.median(times["rmm assess --json FILE"]))
    worst_cpu = max(statistics.median(cpu["rmm assess FILE"]),
                    statistics.median(cpu["rmm assess --json FILE"]))
    print("target: <= 0.5 s wall on an idle machine; CPU time is the load-robust view")
    print(f"RESULT assess_fresh_process_cpu_s {worst_cpu:.3f} s")
    print(f"RESULT assess_fresh_process_s {worst:.3f} s")


if __name__ == "__main__":
    main()
