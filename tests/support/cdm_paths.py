"""Paths shared by the CDM tests."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "cdm"
BAD = ROOT / "fixtures" / "cdm" / "bad"
# NASA CARA's sample CDMs, in the repository (tests/data/cara/README.md: source and licence)
SAMPLES = ROOT / "tests" / "data" / "cara"
SKELETON_KVN = DATA / "skeleton_v1.kvn"
SKELETON_XML = DATA / "skeleton_v2.xml"

