"""CPU of one report in a warm process (matplotlib imported, fonts and text bitmaps cached): the
cost every further alerting CDM adds to `rmm batch` (issue 15: <= 0.5 s).

In one process: each fixture is assessed once (geo_slow's slow-encounter Monte Carlo is its
assessment, ~6 s: done once and reused), one report is built to warm up, then --repeat reports of
it are built by `rmm.pipeline.reports.build_report` (serial figures, as a batch worker renders
them) and timed by process CPU time (time.process_time), split into:

  products   rmm.assess.products.report_products: the sweep (options × epochs), the 24 h trade
             space (`sweep`), the options re-checked with the 3-D Nc or Monte Carlo (`recheck`,
             events that are not short-term valid only)
  figures    each rmm.report.figures.plot_* (draw + PNG encoding)
  summaries  result.json, summary.txt, summary.html, summary.eml (rmm.report.summary)
  rest       the CDM read again, the report inputs, writing and fsyncing the files

The parts are timed inside the same build_report calls, by wrapping those public functions
for the duration of the run. Baseline in the same run: the 2-D assessment of leo_high_pc
(rmm.api.assess_file), whose ratio to the report cancels part of the machine's load. The table
shows min / median; the RESULT lines the median (the machine is shared: noisy).

    python bench/report_warm.py [--repeat N] [--no-geo] [--cdm FILE ...]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
HIGH_PC = FIXTURES / "leo_high_pc.kvn"
GEO_SLOW = FIXTURES / "geo_slow.kvn"
TARGET_S = 0.5

FIGURES = ("plot_bplane", "plot_maneuver_bplane", "plot_maneuver_epoch", "plot_tradespace",
           "plot_history")
SUMMARIES = ("result_json", "summary_text", "summary_html", "summary_eml")


def timed_parts(cpu: dict[str, float]):
    """(module, attribute, part) of the functions whose CPU is recorded in `cpu[part]`."""
    from rmm.assess import products
    from rmm.pipeline import reports
    from rmm.report import figures, summary

    parts = [(reports, "report_products", "products"),
             (products, "plan_maneuvers", "products: sweep"),
             (products, "recheck_maneuvers", "products: recheck")]
    parts += [(figures, n, n.removeprefix("plot_") + ".png") for n in FIGURES]
    parts += [(summary, n, "summaries") for n in SUMMARIES]
    return parts


@contextmanager
def recording(cpu: dict[str, float]):
    """Within the block, each function of `timed_parts` adds its process CPU time to cpu[part]."""
    saved = []

    def wrap(fn, part):
        def timed(*args, **kwargs):
            t = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                cpu[part] += time.process_time() - t
        return timed

    try:
        for mod, name, part in timed_parts(cpu):
            fn = getattr(mod, name)
            saved.append((mod, name, fn))
            setattr(mod, name, wrap(fn, part))
        yield cpu
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)


def one_report(a, out: Path, settings) -> dict[str, float]:
    """CPU [s] per part of one report of assessment `a` (built, then removed: never published)."""
    from rmm.pipeline.reports import build_report

    cpu: dict[str, float] = defaultdict(float)
    with recording(cpu):
        t = time.process_time()
        built = build_report(a, [a], out, settings)
        cpu["total"] = time.process_time() - t
    shutil.rmtree(built.tmp)
    named = sum(v for k, v in cpu.items() if k != "total" and not k.startswith("products:"))
    cpu["rest"] = cpu["total"] - named
    return dict(cpu)


def assess_cpu(cdm: Path, settings, repeat: int) -> list[float]:
    from rmm.api import assess_file

    times = []
    for _ in range(repeat):
        t = time.process_time()
        assess_file(cdm, settings)
        times.append(time.process_time() - t)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10, help="warm reports timed per fixture")
    ap.add_argument("--no-geo", action="store_true", help="leave out geo_slow (its ~6 s assessment)")
    ap.add_argument("--cdm", type=Path, nargs="+", help="fixtures (default: leo_high_pc, geo_slow)")
    args = ap.parse_args()
    from rmm.api import Settings, assess_file

    settings = Settings()
    cdms = args.cdm or [HIGH_PC, *([] if args.no_geo else [GEO_SLOW])]
    out = Path(tempfile.mkdtemp(prefix="rmm-bench-report-warm-"))
    base: list[float] = []
    runs: dict[Path, list[dict[str, float]]] = {}
    first: dict[Path, float] = {}
    try:
        assessed = {cdm: assess_file(cdm, settings) for cdm in cdms}
        for cdm, a in assessed.items():
            if not a.alert:
                sys.exit(f"bench: {cdm.name} does not alert (Pc {a.pc.recommended:g})")
            first[cdm] = one_report(a, out, settings)["total"]  # the warm-up
            runs[cdm] = []
        for _ in range(args.repeat):  # interleaved: the baseline and each fixture in turn
            base += assess_cpu(HIGH_PC, settings, 3)
            for cdm, a in assessed.items():
                runs[cdm].append(one_report(a, out, settings))
    finally:
        shutil.rmtree(out, ignore_errors=True)

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"warm reports: {args.repeat} per fixture after one warm-up report, interleaved; "
          f"process CPU time; load average at the end {load:.2f} on {os.cpu_count()} CPUs "
          f"(shared machine: noisy)")
    base_med = statistics.median(base)
    print(f"baseline: assess {HIGH_PC.name} (2-D), CPU min {min(base) * 1e3:.1f} ms, "
          f"median {base_med * 1e3:.1f} ms")
    results = []
    for cdm, rows in runs.items():
        keys = ["products", "products: sweep", "products: recheck",
                *[n.removeprefix("plot_") + ".png" for n in FIGURES], "summaries", "rest", "total"]
        keys = [k for k in keys if any(k in r for r in rows)]
        print()
        print(f"{cdm.name}: first report in the process {first[cdm]:.3f} s CPU")
        print(f"  {'part':<24}{'CPU min [ms]':>14}{'CPU median [ms]':>17}")
        for k in keys:
            v = [r.get(k, 0.0) for r in rows]
            label = "warm report (total)" if k == "total" else k
            print(f"  {label:<24}{min(v) * 1e3:14.1f}{statistics.median(v) * 1e3:17.1f}")
        tot = [r["total"] for r in rows]
        med = statistics.median(tot)
        figs = statistics.median(sum(r.get(n.removeprefix("plot_") + ".png", 0.0)
                                     for n in FIGURES) for r in rows)
        print(f"  figures together: median {figs * 1e3:.1f} ms; warm report / baseline "
              f"{med / base_med:.1f}x")
        print(f"  target: warm report CPU <= {TARGET_S:g} s: "
              f"{'met' if med <= TARGET_S else 'NOT met'} (median {med:.3f} s), "
              f"{'met' if min(tot) <= TARGET_S else 'NOT met'} (min {min(tot):.3f} s)")
        results.append((cdm, rows, med, figs))
    print()
    print(f"RESULT report_warm_baseline_assess_ms {base_med * 1e3:.1f} ms")
    for cdm, rows, med, figs in results:
        tag = cdm.stem
        print(f"RESULT report_warm_{tag}_cpu_s {med:.3f} s")
        print(f"RESULT report_warm_{tag}_figures_ms {figs * 1e3:.1f} ms")
        for n in FIGURES[:-1]:
            k = n.removeprefix("plot_")
            v = [r.get(k + ".png", 0.0) for r in rows]
            if any(v):
                print(f"RESULT report_warm_{tag}_{k}_ms {statistics.median(v) * 1e3:.1f} ms")
        print(f"RESULT report_warm_{tag}_over_baseline {med / base_med:.2f} x")


if __name__ == "__main__":
    main()
