"""What a fresh `rmm assess` of a KVN CDM that needs no 3-D step imports: none of the heavy
packages (matplotlib, scipy.integrate, lxml), none of the 3-D Monte Carlo or the Cartesian 3-D
code, and not urllib.request (which xml.sax.saxutils, used only to write XML, pulls in). A
sys.modules check in a new process, not a timing (speed is measured by bench/assess.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "cdm" / "leo_head_on.kvn"
NOT_ON_THE_2D_PATH = ("matplotlib", "scipy.integrate", "scipy.stats", "scipy.special", "lxml",
                      "rmm.risk.montecarlo", "rmm.risk.mc", "rmm.risk.nc3d_cartesian",
                      "rmm.report.figures", "urllib.request", "sqlite3")

CODE = """
import json, sys
sys.argv = ['rmm', 'assess', *sys.argv[1:]]
from rmm.cli import main
try:
    main()
except SystemExit:
    pass
print('LOADED', json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in
      ('matplotlib', 'scipy', 'lxml', 'rmm', 'urllib', 'sqlite3'))), file=sys.stderr)
"""


def _loaded(*args: str) -> tuple[set[str], str]:
    p = subprocess.run([sys.executable, "-c", CODE, *args], capture_output=True, text=True,
                       timeout=120)
    line = [x for x in p.stderr.splitlines() if x.startswith("LOADED ")][-1]
    return set(json.loads(line[7:])), p.stdout


@pytest.mark.parametrize("mode", ["text", "json"])
def test_a_2d_only_kvn_assessment_imports_nothing_heavy(mode):
    loaded, out = _loaded(*(["--json"] if mode == "json" else []), str(FIXTURE))
    if mode == "json":
        result = json.loads(out.splitlines()[0])
        assert result["error"] is None and result["nc3d"] is None  # no 3-D step was needed
    else:
        assert "Pc foster" in out
    heavy = sorted(m for m in loaded
                   if any(m == h or m.startswith(h + ".") for h in NOT_ON_THE_2D_PATH))
    assert heavy == []
    assert "rmm.risk.usage" in loaded  # the check sees the modules the run did load
