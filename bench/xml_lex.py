"""XML reader benchmark: where the µs of an XML CDM go (lxml parse, walk, builder, model).

    python bench/xml_lex.py [--runs N]

Inputs (bytes in memory, so no file read is timed): the XML files of tests/data/cdm and
fixtures/cdm, and the to_xml conversion of every KVN file there and of the CARA samples
(../shared/cdm-samples, when present) -- the XML set of bench/parse.py. Rows, CPU time per file:

    lxml fromstring, default parser    the baseline of bench/parse.py ("lxml alone")
    lxml fromstring, lexer's parser    the parse the lexer does (blank text dropped, safe options)
    parse + root checks                rmm.cdm.xml._parse: refusal scan, lxml parse, <cdm> checks
    lex_xml, Python walk / compiled    bytes -> tokens (the above, then the walk)
    builder loop                       tokens -> checked values (the Python builder minus finish())
    builder + model                    tokens -> Cdm (finish: mandatory keys, arrays, the model)
    parse_cdm XML, pure Python         bytes -> Cdm: Python walk, Python builder
    parse_cdm XML, compiled walk       compiled walk, Python builder (rmm.cdm._xmlwalk)
    parse_cdm XML, lxml + tree reader  lxml, then tree -> Cdm in C (rmm.cdm._xml_fast.read_tree)
    parse_cdm XML, scanner (default)   bytes -> Cdm in C without lxml (_xml_fast.read_plain), lxml
                                       and the tree reader for the documents it hands back

The rows run interleaved, so each sees the same machine load; the machine is shared and timings
are noisy, so the medians over many runs and the same-run ratios are the figures to quote.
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

from rmm.cdm import parse_cdm, read_cdm, to_xml  # noqa: E402
from rmm.cdm import xml as X  # noqa: E402
from rmm.cdm.builder import Builder, build  # noqa: E402


def inputs() -> list[tuple[bytes, bool]]:
    docs = []
    for folder in (ROOT / "tests" / "data" / "cdm", ROOT / "fixtures" / "cdm"):
        for p in sorted(folder.glob("*.xml")):
            docs.append((p.read_bytes(), False))
        for p in sorted(folder.glob("*.kvn")):
            docs.append((to_xml(read_cdm(p).cdm).encode(), False))
    for samples in (ROOT.parent / "shared" / "cdm-samples",
                    ROOT.parent.parent / "shared" / "cdm-samples"):
        if samples.is_dir():
            for p in sorted(samples.glob("*.cdm")):
                docs.append((to_xml(read_cdm(p, lenient=True).cdm).encode(), True))
            break
    return docs


class _LoopOnly(Builder):
    def finish(self):  # the builder's loop without the model at the end
        return None


def cases(docs, tokens):
    from lxml import etree

    parser = X._get_parser()

    def lxml_default():
        for d, _ in docs:
            etree.fromstring(d)

    def lxml_lexer_parser():
        for d, _ in docs:
            etree.fromstring(d, parser)

    def parse_checks():
        for d, _ in docs:
            X._parse(d, "f")

    def lex_python():
        for d, _ in docs:
            X.lex_xml(d, compiled=False)

    def lex_compiled():
        for d, _ in docs:
            X.lex_xml(d)

    def builder_loop():
        for t, lenient in tokens:
            _LoopOnly("f", lenient, [], True).run(t)

    def builder_model():
        for t, lenient in tokens:
            build(t, name="f", lenient=lenient, warnings=[], xml=True)

    def without(walk: bool, reader: bool, scan: bool):
        def run():
            saved = X._c_walk, X._c_reader, X._c_scan
            X._c_walk = X._c_walk if walk else None
            X._c_reader = X._c_reader if reader else None
            X._c_scan = X._c_scan if scan else None
            try:
                for d, lenient in docs:
                    parse_cdm(d, lenient=lenient)
            finally:
                X._c_walk, X._c_reader, X._c_scan = saved
        return run

    return [("lxml fromstring, default parser", lxml_default),
            ("lxml fromstring, lexer's parser", lxml_lexer_parser),
            ("parse + root checks", parse_checks),
            ("lex_xml, Python walk", lex_python),
            ("lex_xml, compiled walk", lex_compiled),
            ("builder loop (no model)", builder_loop),
            ("builder + model", builder_model),
            ("parse_cdm XML, pure Python", without(False, False, False)),
            ("parse_cdm XML, compiled walk", without(True, False, False)),
            ("parse_cdm XML, lxml + tree reader", without(True, True, False)),
            ("parse_cdm XML, scanner (default)", without(True, True, True))]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    args = ap.parse_args()
    docs = inputs()
    compiled = X._load_compiled_walk() is not None and X._load_compiled_reader() is not None
    scanned = 0
    if X._load_compiled_scan() is not None:
        scanned = sum(X._c_scan(d, "f", lenient, []) is not None for d, lenient in docs)
    tokens = [(X.lex_xml(d), lenient) for d, lenient in docs]
    rows = cases(docs, tokens)
    for _name, fn in rows:  # warm up
        fn()
    samples: list[list[float]] = [[] for _ in rows]
    for _ in range(args.runs):
        for k, (_name, fn) in enumerate(rows):
            c0 = time.process_time()
            fn()
            samples[k].append((time.process_time() - c0) / len(docs) * 1e6)
    med = {name: statistics.median(s) for (name, _), s in zip(rows, samples, strict=True)}
    low = {name: min(s) for (name, _), s in zip(rows, samples, strict=True)}
    size = sum(len(d) for d, _ in docs) / len(docs)
    print(f"{len(docs)} XML CDMs, {size / 1e3:.1f} kB on average; compiled walk and reader "
          f"{'built' if compiled else 'NOT built (the compiled rows are pure Python)'}")
    print(f"the scanner reads {scanned} of the {len(docs)} itself (the others: lxml)")
    print(f"{'what':<36}{'CPU median':>12}{'CPU min':>10}   (us per file)")
    for name, _ in rows:
        print(f"{name:<36}{med[name]:>12.1f}{low[name]:>10.1f}")
    lex, lex_py = med["lex_xml, compiled walk"], med["lex_xml, Python walk"]
    lxml_alone, checks = med["lxml fromstring, default parser"], med["parse + root checks"]
    pure, walk = med["parse_cdm XML, pure Python"], med["parse_cdm XML, compiled walk"]
    tree = med["parse_cdm XML, lxml + tree reader"]
    fast = med["parse_cdm XML, scanner (default)"]
    loop, model = med["builder loop (no model)"], med["builder + model"]
    print(f"walk beyond parse + checks: compiled {lex - checks:.1f} us, Python "
          f"{lex_py - checks:.1f} us")
    print(f"compiled walk + Python builder, split (CPU medians): lexer {lex:.1f} us "
          f"({lex / walk:.0%}), builder loop {loop:.1f} us ({loop / walk:.0%}), finish + model "
          f"{model - loop:.1f} us ({(model - loop) / walk:.0%}), rest {walk - lex - model:.1f} us "
          f"(parse_cdm's own checks, ~5 us, and lexer and builder back to back on fresh memory)")
    print(f"lxml + tree reader, split: parse + root checks {checks:.1f} us "
          f"({checks / tree:.0%}), tree -> Cdm {tree - checks:.1f} us ({(tree - checks) / tree:.0%})")
    print(f"same-run ratios to lxml alone: scanner {fast / lxml_alone:.2f}x, lxml + tree reader "
          f"{tree / lxml_alone:.2f}x, compiled "
          f"walk + Python builder {walk / lxml_alone:.2f}x, pure Python {pure / lxml_alone:.2f}x; "
          f"lexer {lex / lxml_alone:.2f}x (Python walk {lex_py / lxml_alone:.2f}x)")
    print(f"({args.runs} interleaved runs; shared machine, noisy; load average "
          f"{os.getloadavg()[0]:.1f})")
    print(f"RESULT xml_lex_us_per_file {lex:.1f} us")
    print(f"RESULT xml_lex_python_walk_us_per_file {lex_py:.1f} us")
    print(f"RESULT xml_lex_over_lxml_alone {lex / lxml_alone:.2f} x")
    print(f"RESULT xml_builder_model_us_per_file {model:.1f} us")
    print(f"RESULT xml_parse_cdm_pure_us_per_file {pure:.1f} us")
    print(f"RESULT xml_parse_cdm_walk_us_per_file {walk:.1f} us")
    print(f"RESULT xml_parse_cdm_tree_us_per_file {tree:.1f} us")
    print(f"RESULT xml_parse_cdm_us_per_file {fast:.1f} us")
    print(f"RESULT xml_parse_cdm_over_lxml_alone {fast / lxml_alone:.2f} x")


if __name__ == "__main__":
    main()
