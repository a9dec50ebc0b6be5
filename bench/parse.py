"""Parse benchmark: µs per file, file read -> validated Cdm model, for KVN and XML.

    python bench/parse.py [--runs N]

    python bench/parse.py [--runs N] [--assess-runs M]

Inputs: the hand-written valid CDMs (tests/data/cdm), the generated fixtures (fixtures/cdm), NASA
CARA's samples (tests/data/cara, read with lenient=True), and the XML conversion of each KVN
input. Baselines measured in the same run: a plain `dict` split-parse of the same KVN text (no
validation, no model) and `lxml.etree.fromstring` alone on the same XML. The machine is shared:
numbers are noisy; the median over many runs is reported.

Also in the same run: the wall time of a fresh-process `rmm assess` of one fixture CDM
(subprocess, median of M runs, default 7), and reading one KVN / XML file as a percentage of it
(the issue 14 target: under 10 %).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rmm.cdm import read_cdm, to_xml  # noqa: E402


def inputs() -> tuple[list[tuple[Path, bool]], list[tuple[Path, bool]]]:
    kvn, xml = [], []
    folders = [ROOT / "tests" / "data" / "cdm", ROOT / "fixtures" / "cdm",
               ROOT / "tests" / "data" / "cara"]
    for folder in folders:
        lenient = folder.name == "cara"
        for p in sorted(folder.iterdir()):
            if p.suffix in (".kvn", ".cdm", ".txt"):
                kvn.append((p, lenient))
            elif p.suffix == ".xml":
                xml.append((p, lenient))
    return kvn, xml


def one_pass_us(files: list[tuple[Path, bool]], fn) -> tuple[float, float]:
    """(CPU, wall) µs per file of one pass over `files`.

    CPU time (time.process_time) is what this process used; on a machine shared with other jobs
    it is steadier than wall-clock time, which also counts the time others had the CPU."""
    c0, t0 = time.process_time(), time.perf_counter()
    for p, lenient in files:
        fn(p, lenient)
    c1, t1 = time.process_time(), time.perf_counter()
    n = len(files)
    return (c1 - c0) / n * 1e6, (t1 - t0) / n * 1e6


def dict_split(p: Path, _lenient: bool) -> dict:
    out = {}
    with open(p, "rb") as f:
        text = f.read().decode()
    for line in text.splitlines():
        k, _, v = line.partition("=")
        out[k.strip()] = v.strip()
    return out


def lxml_only(p: Path, _lenient: bool):
    from lxml import etree

    with open(p, "rb") as f:
        return etree.fromstring(f.read())


ASSESS_FIXTURE = ROOT / "fixtures" / "cdm" / "leo_head_on.kvn"


def fresh_assess_us(runs: int) -> list[float]:
    """Wall µs of each of `runs` fresh-process `rmm assess FIXTURE` (this tree's src/)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    cmd = [sys.executable, "-m", "rmm", "assess", str(ASSESS_FIXTURE)]
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, env=env)
        out.append((time.perf_counter() - t0) * 1e6)
        if proc.returncode not in (0, 1):  # 1: the fixture is an alert
            sys.exit(f"rmm assess failed: {proc.stderr.decode().strip()}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--assess-runs", type=int, default=7)
    args = ap.parse_args()
    kvn, xml = inputs()
    tmp = ROOT / "bench" / ".xml_cache"
    tmp.mkdir(exist_ok=True)
    for p, lenient in kvn:
        out = tmp / (p.stem + ".xml")
        out.write_text(to_xml(read_cdm(p, lenient=lenient).cdm))
        xml.append((out, False))

    def parse(p, lenient):
        return read_cdm(p, lenient=lenient)

    cases = [("KVN  read_cdm -> model", kvn, parse),
             ("KVN  baseline dict split", kvn, dict_split),
             ("XML  read_cdm -> model", xml, parse),
             ("XML  baseline lxml parse only", xml, lxml_only)]
    for _name, files, fn in cases:  # warm up (imports, caches)
        one_pass_us(files, fn)
    samples: list[list[tuple[float, float]]] = [[] for _ in cases]
    for _ in range(args.runs):  # interleaved, so each row sees the same machine load
        for k, (_name, files, fn) in enumerate(cases):
            samples[k].append(one_pass_us(files, fn))
    med = [(statistics.median(c for c, _ in s), statistics.median(w for _, w in s),
            min(c for c, _ in s)) for s in samples]
    print(f"{'what':<40}{'files':>6}{'CPU median':>12}{'CPU min':>10}{'wall median':>13}"
          "   (us per file)")
    for (name, files, _fn), (cpu, wall, low) in zip(cases, med, strict=True):
        print(f"{name:<40}{len(files):>6}{cpu:>12.1f}{low:>10.1f}{wall:>13.1f}")
    # the ratios to the same-run baselines are the load-robust figures on a shared machine
    print(f"model / baseline (CPU median): KVN {med[0][0] / med[1][0]:.2f}x dict split, "
          f"XML {med[2][0] / med[3][0]:.2f}x lxml alone")
    print(f"model / baseline (wall median): KVN {med[0][1] / med[1][1]:.2f}x dict split, "
          f"XML {med[2][1] / med[3][1]:.2f}x lxml alone")
    fresh = fresh_assess_us(args.assess_runs)
    assess_us = statistics.median(fresh)
    print(f"{'rmm assess ' + ASSESS_FIXTURE.name + ' (fresh process)':<40}{1:>6}"
          f"{'':>12}{min(fresh):>10.0f}{assess_us:>13.0f}   (us, min and median of "
          f"{len(fresh)} runs)")
    print(f"reading one file / fresh rmm assess (wall medians): KVN "
          f"{100 * med[0][1] / assess_us:.2f} %, XML {100 * med[2][1] / assess_us:.2f} %")
    print(f"({args.runs} interleaved runs; shared machine, noisy; load average "
          f"{os.getloadavg()[0]:.1f})")
    print(f"RESULT parse_kvn_wall_us_per_file {med[0][1]:.1f} us")
    print(f"RESULT parse_xml_wall_us_per_file {med[2][1]:.1f} us")
    print(f"RESULT parse_kvn_over_dict_split {med[0][0] / med[1][0]:.2f} x")
    print(f"RESULT parse_xml_over_lxml_alone {med[2][0] / med[3][0]:.2f} x")
    print(f"RESULT parse_kvn_us_per_file {med[0][0]:.1f} us")
    print(f"RESULT parse_xml_us_per_file {med[2][0]:.1f} us")
    print(f"RESULT fresh_assess_wall_ms {assess_us / 1e3:.0f} ms")
    print(f"RESULT parse_kvn_share_of_fresh_assess {100 * med[0][1] / assess_us:.2f} %")
    print(f"RESULT parse_xml_share_of_fresh_assess {100 * med[2][1] / assess_us:.2f} %")


if __name__ == "__main__":
    main()
