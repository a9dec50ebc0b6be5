"""Paths shared by the CDM tests (a plain module, not a conftest, to keep merges simple)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "cdm"
BAD = ROOT / "fixtures" / "cdm" / "bad"
# NASA CARA's sample CDMs, in the repository (tests/data/cara/README.md: source and licence)
SAMPLES = ROOT / "tests" / "data" / "cara"
SKELETON_KVN = DATA / "skeleton_v1.kvn"
SKELETON_XML = DATA / "skeleton_v2.xml"


def bench_batch():
    """bench/batch.py as a module: its generator of perturbed fixture CDMs (`perturbed`,
    `make_inbox`) is what the tests feed assess_many and nc3d_many (benchmarks do not import tests;
    tests may use the benchmark's generator)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_batch", ROOT / "bench" / "batch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
