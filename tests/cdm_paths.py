"""Paths shared by the CDM tests (a plain module, not a conftest, to keep merges simple)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "cdm"
BAD = ROOT / "fixtures" / "cdm" / "bad"
# ../shared/cdm-samples beside the clone (CI, /work/main); worktrees in /work/wt/<name> look one
# level higher
SAMPLES = next((p for p in (ROOT.parent / "shared" / "cdm-samples",
                            ROOT.parent.parent / "shared" / "cdm-samples") if p.is_dir()),
               ROOT.parent / "shared" / "cdm-samples")
SKELETON_KVN = DATA / "skeleton_v1.kvn"
SKELETON_XML = DATA / "skeleton_v2.xml"
