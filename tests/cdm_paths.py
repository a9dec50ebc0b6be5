"""Paths shared by the CDM tests (a plain module, not a conftest, to keep merges simple)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "cdm"
BAD = ROOT / "fixtures" / "cdm" / "bad"
SAMPLES = ROOT.parent / "shared" / "cdm-samples"
SKELETON_KVN = DATA / "skeleton_v1.kvn"
SKELETON_XML = DATA / "skeleton_v2.xml"
