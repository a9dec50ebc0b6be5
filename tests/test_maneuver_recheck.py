"""Issue 13 item 6: the maneuver options of an event that is not short-term valid are re-evaluated
with the method `rmm assess` recommends (rmm.maneuver.recheck), in `rmm maneuver` and in the
report; a short-term-valid event keeps the sweep's 2-D Pc; the tables say which method each Pc
comes from.

The post-maneuver states are checked against a propagation written here from rmm.geometry.kepler (burn
epoch reached backwards, Δv added along the velocity, forward again to TCA); the re-evaluated Pc
against nc3d called directly on those states."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import assess_file
from rmm.assess.conjunction import conjunction_from_cdm
from rmm.geometry.kepler import propagate
from rmm.maneuver.recheck import post_maneuver_primary, recheck_method, recheck_options
from rmm.risk.nc3d import nc3d
from support.quick_settings import QUICK_MC_TOML, quick_mc

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
S = quick_mc()      # geo_slow's decision Monte Carlo (slow encounter) kept small: nc3d is kept


def test_post_maneuver_state_against_direct_propagation():
    cc = conjunction_from_cdm(FIXTURES / "leo_high_pc.kvn", S)
    c = cc.conjunction
    for epoch, dv in ((600.0, 0.02), (3600.0, -0.01), (0.0, 0.005)):
        r, v = post_maneuver_primary(c, epoch, dv, "intrack")
        rb, vb = propagate(c.r1, c.v1, -epoch, c.mu)
        rb, vb = np.asarray(rb), np.asarray(vb)
        vn = vb + dv * vb / np.linalg.norm(vb)
        ra, va = propagate(rb, vn, epoch, c.mu)
        assert np.allclose(r, ra, rtol=0, atol=1e-4) and np.allclose(v, va, rtol=0, atol=1e-7)


def test_only_invalid_events_with_a_3d_recommendation_are_rechecked():
    valid = assess_file(FIXTURES / "leo_high_pc.kvn", S)
    assert valid.short_term_valid and recheck_method(valid) is None
    slow = assess_file(FIXTURES / "geo_slow.kvn", S)
    assert slow.short_term_valid is False
    assert recheck_method(slow) == slow.pc.recommended_method == "nc3d"


def test_options_rechecked_with_nc3d_equal_nc3d_on_the_post_maneuver_states():
    cc = conjunction_from_cdm(FIXTURES / "geo_slow.kvn", S)
    c = cc.conjunction
    rows = [{"epoch_offset_s": 6420.0, "dv_mps": -0.02, "pc": 1e-7, "meets_target": True},
            {"epoch_offset_s": 18060.0, "dv_mps": 0.01, "pc": 1e-7, "meets_target": True}]
    notes = recheck_options(c, cc.cov6, rows, "intrack", "nc3d", S, target_pc=1e-6)
    assert notes and "2-D" in notes[0]
    for row in rows:
        r1, v1 = post_maneuver_primary(c, row["epoch_offset_s"], row["dv_mps"], "intrack")
        ref = nc3d(r1, v1, cc.cov6[0], c.r2, c.v2, cc.cov6[1], c.hbr)
        assert row["pc_method"] == "nc3d" and row["pc_2d"] == 1e-7
        assert row["pc"] == pytest.approx(ref.pc, rel=1e-12)
        assert row["meets_target"] == (ref.pc <= 1e-6)


def test_montecarlo_rows_meet_a_target_only_with_their_whole_interval():
    cc = conjunction_from_cdm(FIXTURES / "leo_high_pc.kvn", S)
    rows = [{"epoch_offset_s": 2220.0, "dv_mps": -0.02, "pc": 8e-7, "meets_target": True}]
    small = S.model_copy(update={"montecarlo": S.montecarlo.model_copy(update={"samples": 20_000})})
    recheck_options(cc.conjunction, cc.cov6, rows, "intrack", "montecarlo", small,
                    target_pc=1e-6)
    row = rows[0]
    assert row["pc_method"] == "montecarlo" and row["pc_ci95"][1] > 1e-6
    assert row["meets_target"] is False     # 20,000 pairs cannot show Pc <= 1e-6


def _rmm(*args):
    return subprocess.run([sys.executable, "-m", "rmm", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_rmm_maneuver_table_says_where_each_pc_comes_from(tmp_path):
    cfg = tmp_path / "quick.toml"
    cfg.write_text(QUICK_MC_TOML)
    p = _rmm("maneuver", "fixtures/cdm/geo_slow.kvn", "--json", "--config", cfg)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["pc_method"] == "nc3d" and r["assessment"]["short_term_valid"] is False
    assert all(x["pc_method"] == "nc3d" and "pc_2d" in x for x in r["recommendations"])
    assert any("re-evaluated with nc3d" in f for f in r["flags"])
    text = _rmm("maneuver", "fixtures/cdm/geo_slow.kvn", "--config", cfg).stdout
    assert "Pc from" in text and "3-D Nc" in text
    valid = json.loads(_rmm("maneuver", "fixtures/cdm/leo_high_pc.kvn", "--json").stdout)
    assert valid["pc_method"] == "foster"
    assert all("pc_method" not in x for x in valid["recommendations"])


def test_report_options_table_says_where_each_pc_comes_from(tmp_path):
    cfg = tmp_path / "quick.toml"
    cfg.write_text(QUICK_MC_TOML)
    p = _rmm("assess", "fixtures/cdm/geo_slow.kvn", "--out", tmp_path / "r", "--config", cfg)
    assert p.returncode == 1, p.stderr
    summary = next((tmp_path / "r").rglob("summary.txt")).read_text()
    assert "Pc from" in summary and "3-D Nc" in summary
    assert "re-evaluated with nc3d" in summary
    result = json.loads(next((tmp_path / "r").rglob("result.json")).read_text())
    assert result["maneuver"]["pc_method"] == "nc3d"
