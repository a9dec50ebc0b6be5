"""Reading defaults an operator would choose (issue 14, item 3): `rmm assess`, `rmm maneuver` and
`rmm batch` read recoverable deviations with a warning; `--strict` refuses them; `rmm validate`
stays strict and says for each refusal whether `rmm assess` reads the file.

The CARA samples are real CDMs of NASA CARA (tests/data/cara/README.md): 32 of the 34 bend the
standard (`RELATIVE_VELOCITY_*` in `[m]`, a unit written `[`), and every one must be assessed
with no flag.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SAMPLES = Path(__file__).parent / "data" / "cara"
FILES = sorted(SAMPLES.glob("*.cdm"))


def rmm(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rmm", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def test_every_cara_sample_is_assessed_with_no_flag():
    assert len(FILES) == 34
    proc = rmm("assess", "--json", *FILES)
    assert proc.returncode in (0, 1), proc.stderr  # 2 would mean a file was not assessed
    results = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["file"] for r in results] == [str(p) for p in FILES]
    bent = 0
    for r in results:
        assert r["error"] is None, r["error"]
        assert r["pc"]["recommended"] is not None, r["file"]
        reading = [w for w in r["warnings"] if w.startswith(f"{r['file']}:")]
        bent += bool(reading)
    assert bent == 32  # the two others are standard (Test07, Test08)


def test_strict_refuses_what_the_default_reads():
    path = SAMPLES / "AlfanoTestCase01.cdm"
    proc = rmm("assess", "--strict", path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"rmm: {path}:11: RELATIVE_VELOCITY_R: unit [m] is not a speed (standard m/s)"]
    proc = rmm("assess", path)
    assert proc.returncode == 1  # Pc 0.15: an alert
    assert f"Warning          {path}:11: RELATIVE_VELOCITY_R: unit [m] is not a speed" in proc.stdout


def test_validate_stays_strict_and_names_what_assess_does():
    ok, bad = SAMPLES / "OmitronTestCase_Test08_3DNc.cdm", SAMPLES / "AlfanoTestCase01.cdm"
    proc = rmm("validate", ok, bad)
    assert proc.returncode == 2
    assert proc.stdout.splitlines() == [f"{ok}: OK"]
    assert proc.stderr.splitlines() == [
        f"rmm: {bad}:11: RELATIVE_VELOCITY_R: unit [m] is not a speed (standard m/s) (rmm assess "
        "reads this file, with 3 warnings)"]


def test_maneuver_reads_by_default_and_strict_refuses():
    path = SAMPLES / "OmitronTestCase_Test05_MinMiss.cdm"
    grid = ("--dv", "-0.01:0.01:0.01", "--epochs", "0:1h:30min")
    proc = rmm("maneuver", path, *grid, "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert any("is not a speed" in w for w in result["warnings"])
    assert set(result["warnings"]) <= set(result["flags"])
    proc = rmm("maneuver", path, *grid, "--strict")
    assert proc.returncode == 2 and "is not a speed" in proc.stderr
    assert rmm("maneuver", path, *grid, "--lenient", "--json").returncode == 0
