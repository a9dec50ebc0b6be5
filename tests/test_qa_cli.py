"""New-user QA: CLI behaviour found wrong on real and fixture CDMs (each checked against the input)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rmm.cli import app
from support.cdm_paths import SAMPLES

ROOT = Path(__file__).parents[1]
FIX = ROOT / "fixtures" / "cdm"
runner = CliRunner()


def _non_pd_copy(tmp_path: Path) -> Path:
    """leo_high_pc.kvn with OBJECT2's CT_R beyond sqrt(CR_R * CT_T): a non-PD covariance."""
    lines = (FIX / "leo_high_pc.kvn").read_text().splitlines()
    idx = [i for i, line in enumerate(lines) if line.startswith("CT_R ")]
    cr_r = [float(line.split("=")[1].split()[0]) for line in lines if line.startswith("CR_R ")]
    ct_t = [float(line.split("=")[1].split()[0]) for line in lines if line.startswith("CT_T ")]
    bad = -3.0 * np.sqrt(cr_r[1] * ct_t[1])
    lines[idx[1]] = f"CT_R = {bad:.6e} [m**2]"
    out = tmp_path / "non_pd.kvn"
    out.write_text("\n".join(lines) + "\n")
    return out


def test_maneuver_on_non_pd_covariance_is_repaired_not_a_crash(tmp_path):
    f = _non_pd_copy(tmp_path)
    r = runner.invoke(app, ["maneuver", str(f), "--epochs", "0:2h:20min", "--dv", "-0.02:0.02:0.01",
                            "--json"])
    assert r.exit_code == 0, r.output
    assert "RuntimeWarning" not in r.output
    d = json.loads(r.stdout)
    assert any("combined position covariance not positive definite" in x for x in d["flags"])
    pc = np.array(d["pc"], dtype=float)
    assert np.isfinite(pc).all() and (pc >= 0).all() and (pc <= 1).all()


def _cdm_with(tmp_path: Path, replace: dict[str, str]) -> Path:
    """tests/data/cdm/skeleton_v1.kvn with the first line of each keyword replaced."""
    lines = (ROOT / "tests" / "data" / "cdm" / "skeleton_v1.kvn").read_text().splitlines()
    for key, value in replace.items():
        i = next(i for i, line in enumerate(lines) if line.split("=")[0].strip() == key)
        lines[i] = f"{key} = {value}"
    out = tmp_path / "edited.kvn"
    out.write_text("\n".join(lines) + "\n")
    return out


def test_show_small_relative_speed_keeps_its_digits(tmp_path):
    f = _cdm_with(tmp_path, {"RELATIVE_SPEED": "0.0008989 [m/s]"})
    r = runner.invoke(app, ["show", str(f)])
    assert r.exit_code == 0, r.output
    speed = next(line for line in r.stdout.splitlines() if "relative speed" in line)
    assert float(speed.split()[2]) == pytest.approx(0.0008989, rel=1e-4)


def test_show_nan_designator_and_negative_zero(tmp_path):
    f = _cdm_with(tmp_path, {"INTERNATIONAL_DESIGNATOR": "NaN", "Z_DOT": "-0.0000000001 [km/s]"})
    r = runner.invoke(app, ["show", str(f)])
    assert r.exit_code == 0, r.output
    assert "NaN" not in r.stdout
    assert "not stated" in r.stdout
    assert "-0.000000" not in r.stdout


def test_batch_error_line_names_the_file_once(tmp_path):
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "empty.kvn").write_bytes(b"")
    r = runner.invoke(app, ["batch", str(inbox), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    line = next(x for x in r.stderr.splitlines() if x.startswith("error"))
    assert line.count("empty.kvn") == 1, line
    assert line == f"error  {inbox / 'empty.kvn'}:1: FILE: empty file"


def test_maneuver_errors_name_the_file_once(tmp_path):
    r = runner.invoke(app, ["maneuver", str(FIX / "leo_high_pc.kvn"), "--partner",
                            str(tmp_path / "nonexist.kvn")])
    assert r.exit_code == 2
    assert r.stderr.strip() == f"rmm: {tmp_path / 'nonexist.kvn'}: FILE: no such file"


def test_maneuver_planning_error_names_the_cdm(monkeypatch):
    import rmm.maneuver.plan as plan_module
    from rmm.errors import GeometryError

    def boom(*a, **k):
        raise GeometryError("orbit is not elliptic (energy >= 0): two-body propagation refused")

    monkeypatch.setattr(plan_module, "plan", boom)
    f = FIX / "leo_high_pc.kvn"
    r = runner.invoke(app, ["maneuver", str(f), "--epochs", "0:1h:30min"])
    assert r.exit_code == 2
    assert r.stderr.strip() == (f"rmm: {f}: maneuver planning: orbit is not elliptic (energy >= 0): "
                                "two-body propagation refused")


def test_maneuver_out_on_a_file_says_not_a_directory(tmp_path):
    target = tmp_path / "afile"
    target.write_text("keep me")
    r = runner.invoke(app, ["maneuver", str(FIX / "leo_high_pc.kvn"), "--epochs", "0:1h:30min",
                            "--dv", "-0.01:0.01:0.01", "--out", str(target)])
    assert r.exit_code == 2
    assert r.stderr.strip() == f"rmm: {target}: output folder: is a file, not a folder"
    assert target.read_text() == "keep me"


def test_maneuver_table_columns_stay_aligned():
    """CARA's MaxIntrackSigma case needs a Chan in-track Δv of -116.6 m/s 10 min before TCA."""
    f = SAMPLES / "OmitronTestCase_Test03_MaxIntrackSigma.cdm"
    if not f.exists():
        pytest.skip(f"CARA samples not found at {SAMPLES}")
    r = runner.invoke(app, ["maneuver", "--lenient", str(f), "--epochs", "0:2h:10min"])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    i = next(k for k, x in enumerate(lines) if "Chan m/s" in x)
    rows = [x for x in lines[i + 1:] if x.strip().startswith("TCA-")]
    assert rows and len({len(x) for x in rows + [lines[i]]}) == 1


@pytest.mark.parametrize(("sec", "text"), [(0, "TCA-0:00:00.0"), (119.98, "TCA-0:02:00.0"),
                                           (3599.96, "TCA-1:00:00.0"), (21600, "TCA-6:00:00.0"),
                                           (61.25, "TCA-0:01:01.2"), (5025.5, "TCA-1:23:45.5")])
def test_maneuver_epoch_labels_never_show_60_seconds(sec, text):
    from rmm.fmt import epoch as _hms

    assert _hms(sec) == text
