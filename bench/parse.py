"""Parse benchmark: µs per file, file read -> validated Cdm model, for KVN and XML.

    python bench/parse.py [--runs N]

Inputs: the hand-written valid CDMs (tests/data/cdm), the generated fixtures (fixtures/cdm, when
present), the CARA samples (../shared/cdm-samples, read with lenient=True, when present), and the
XML conversion of each KVN input. Baselines measured in the same run: a plain `dict` split-parse of
the same KVN text (no validation, no model) and `lxml.etree.fromstring` alone on the same XML. The
machine is shared: numbers are noisy; the median over many runs is reported.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rmm.cdm import read_cdm, to_xml  # noqa: E402


def inputs() -> tuple[list[tuple[Path, bool]], list[tuple[Path, bool]]]:
    kvn, xml = [], []
    folders = [ROOT / "tests" / "data" / "cdm", ROOT / "fixtures" / "cdm",
               ROOT.parent / "shared" / "cdm-samples",          # beside the clone (CI)
               ROOT.parent.parent / "shared" / "cdm-samples"]   # from a worktree /work/wt/<name>
    seen = set()
    for folder in folders:
        if not folder.is_dir() or folder.resolve() in seen:
            continue
        seen.add(folder.resolve())
        lenient = folder.name == "cdm-samples"
        for p in sorted(folder.iterdir()):
            if p.suffix in (".kvn", ".cdm", ".txt"):
                kvn.append((p, lenient))
            elif p.suffix == ".xml":
                xml.append((p, lenient))
    return kvn, xml


def per_file_us(files: list[tuple[Path, bool]], fn, runs: int) -> tuple[float, float]:
    """(CPU, wall) medians over `runs` of the mean time per file of one pass over all files.

    CPU time (time.process_time) is what this process used; on a machine shared with other jobs
    it is much steadier than wall-clock time, which also counts the time others had the CPU."""
    cpu, wall = [], []
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        for p, lenient in files:
            fn(p, lenient)
        cpu.append((time.process_time() - c0) / len(files) * 1e6)
        wall.append((time.perf_counter() - t0) / len(files) * 1e6)
    return statistics.median(cpu), statistics.median(wall)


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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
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

    for files in (kvn, xml):  # warm up (imports, caches)
        per_file_us(files, parse, 3)
    rows = [
        ("KVN  read_cdm -> model", len(kvn), per_file_us(kvn, parse, args.runs)),
        ("KVN  baseline dict split", len(kvn), per_file_us(kvn, dict_split, args.runs)),
        ("XML  read_cdm -> model", len(xml), per_file_us(xml, parse, args.runs)),
        ("XML  baseline lxml parse only", len(xml), per_file_us(xml, lxml_only, args.runs)),
    ]
    print(f"{'what':<32}{'files':>7}{'CPU us/file':>14}{'wall us/file':>14}")
    for name, n, (cpu, wall) in rows:
        print(f"{name:<32}{n:>7}{cpu:>14.1f}{wall:>14.1f}")
    print(f"KVN model / dict split: {rows[0][2][0] / rows[1][2][0]:.1f}x   "
          f"XML model / lxml only: {rows[2][2][0] / rows[3][2][0]:.1f}x   (CPU time, median of "
          f"{args.runs} runs; shared machine, noisy; load average {os.getloadavg()[0]:.1f})")
    print(f"RESULT parse_kvn_us_per_file {rows[0][2][0]:.1f} us")
    print(f"RESULT parse_xml_us_per_file {rows[2][2][0]:.1f} us")

if __name__ == "__main__":
    main()
