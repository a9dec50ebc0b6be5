"""Usage-violation indicators against encounters whose physics is known: the fixture CDMs (slow GEO,
formation pair, 30 km along-track sigma, missing covariance; fast compact LEO events), synthetic
non-positive-definite covariances, a slow formation where the 2-D Pc is measurably wrong, and the
recommendation rules (never silently the 2-D value when the short-term assumptions fail)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nc3d_reference import case, pc2d_reference
from rmm.assess import assess_file
from rmm.config import Settings
from rmm.risk.nc3d_cartesian import nc3d
from rmm.risk.validity import INDICATORS, ValidityCutoffs, check, encounter_duration, recommend

FIXTURES = Path(__file__).parents[1] / "fixtures" / "cdm"
SETTINGS = Settings()

# the indicators each fixture must raise (and no others)
EXPECTED = {
    "geo_slow": {"extended"},                 # cm/s drift: lasts hours
    "formation_pair": {"extended"},           # 1 m/s, 300 m apart
    "leo_long_along_track": {"extended"},     # 30 km along-track sigma: ~20 s encounter
    "leo_no_secondary_cov": {"npd_secondary"},
    "leo_head_on": set(), "leo_high_pc": set(), "leo_shallow_angle": set(), "leo_itrf": set(),
    "leo_eme2000": set(), "cdm2_hbr": set(), "leo_event_1": set(), "leo_event_2": set(),
    "leo_event_3": set(), "leo_zero_pc": set(),
}


def _assess(stem):
    path = FIXTURES / f"{stem}.kvn"
    if not path.exists():
        pytest.skip(f"{path} not present")
    a = assess_file(path, SETTINGS)
    assert a.error is None, a.error
    return a


@pytest.mark.parametrize("stem", sorted(EXPECTED))
def test_fixture_indicators(stem):
    a = _assess(stem)
    assert set(a.violations) == EXPECTED[stem], (stem, a.violations, a.indicators)
    assert a.short_term_valid == (not EXPECTED[stem])
    assert set(a.indicators) == set(INDICATORS)
    if a.short_term_valid:
        assert a.pc.recommended_method == "foster" and a.pc.recommended == a.pc.foster
    elif "npd_secondary" in EXPECTED[stem]:
        assert a.pc.recommended_method == "frisbee_max"     # no covariance: the worst case stays
    else:
        assert a.pc.recommended_method == "nc3d" and a.pc.recommended == a.pc.nc3d


@pytest.mark.parametrize("stem", ["leo_head_on", "leo_high_pc", "leo_shallow_angle", "cdm2_hbr",
                                  "leo_itrf", "leo_event_3"])
def test_fast_fixtures_nc3d_agrees_with_foster_within_1_percent(stem):
    a = _assess(stem)
    assert a.pc.nc3d == pytest.approx(a.pc.foster, rel=1e-2)


def test_extended_duration_against_hand_computation():
    """Δt = 2kσ_z/|u| by hand for an axis-aligned case; period of a circular 7000 km orbit."""
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([100.0**2, 3000.0**2, 50.0**2])
    v1, v2 = np.array([0.0, 7000.0, 0.0]), np.array([0.0, -7000.0, 0.0])
    assert encounter_duration(v1, c, v2, c, 5.0) == pytest.approx(2 * 5 * 3000 * np.sqrt(2) / 14000)
    r = np.array([7000e3, 0.0, 0.0])
    v = np.array([0.0, np.sqrt(3.986004418e14 / 7000e3), 0.0])
    val = check(r, v, c, r + [30.0, 0, 0], -v, c)
    period = 2 * np.pi * np.sqrt(7000e3**3 / 3.986004418e14)
    assert val.period_s == pytest.approx(period, rel=1e-9)
    assert val.indicators["extended"] == pytest.approx(val.duration_s / period)
    assert val.short_term_valid and val.violations == []
    assert np.isnan(val.indicators["offset"]) and np.isnan(val.indicators["inaccurate"])


def test_npd_indicators():
    c = case("fast_head_on")
    bad = c["c1"].copy()
    w, q = np.linalg.eigh(bad[:3, :3])
    w[0] = -1.0                                  # one negative eigenvalue
    bad[:3, :3] = q @ np.diag(w) @ q.T
    v = check(c["r1"], c["v1"], bad, c["r2"], c["v2"], c["c2"])
    assert "npd_primary" in v.violations and "npd_secondary" not in v.violations
    assert v.indicators["npd_primary"] < 0 and not v.short_term_valid
    # both objects degenerate along the same direction: the sum is not positive definite either
    flat = np.zeros((6, 6))
    flat[:3, :3] = np.diag([0.0, 100.0, 100.0])
    v = check(c["r1"], c["v1"], flat, c["r2"], c["v2"], flat)
    assert {"npd_primary", "npd_secondary", "npd_combined"} <= set(v.violations)


def test_inaccurate_fires_on_slow_formation_where_2d_is_wrong():
    """5 cm/s formation: nc3d exceeds the straight-line 2-D Pc by ~19 % (the Monte Carlo of sphere
    entries in test_nc3d_against_montecarlo confirms nc3d); 'inaccurate' and 'extended' fire."""
    c = case("formation_slow")
    res = nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"])
    p2 = pc2d_reference(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"])
    v = check(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], pc2d=p2, nc3d=res.nc,
              rate_peak_time=res.rate_peak_time)
    assert v.indicators["inaccurate"] == pytest.approx(abs(np.log10(res.nc / p2)))
    assert {"inaccurate", "extended"} <= set(v.violations)
    pc, method = recommend(p2, res.nc, short_term_valid=v.short_term_valid)
    assert method == "nc3d" and pc == pytest.approx(res.nc)


def test_offset_fires_for_a_peak_outside_the_encounter():
    c = case("fast_head_on")
    dur = encounter_duration(c["v1"], c["c1"], c["v2"], c["c2"])
    common = dict(pc2d=1e-3, nc3d=1e-3)
    assert "offset" in check(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"],
                             rate_peak_time=0.6 * dur, **common).violations
    assert "offset" not in check(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"],
                                 rate_peak_time=0.4 * dur, **common).violations
    # a negligible Nc has no meaningful peak: no offset alarm
    assert "offset" not in check(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"],
                                 rate_peak_time=10 * dur, pc2d=0.0, nc3d=0.0).violations


def test_batch_indicators_match_single():
    cs = [case(n) for n in ("fast_head_on", "geo", "formation")]
    st = {k: np.stack([c[k] for c in cs]) for k in ("r1", "v1", "c1", "r2", "v2", "c2")}
    v = check(st["r1"], st["v1"], st["c1"], st["r2"], st["v2"], st["c2"])
    for i, c in enumerate(cs):
        one = check(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"])
        assert v.violations[i] == one.violations
        assert bool(v.short_term_valid[i]) == one.short_term_valid


def test_recommend_rules():
    cut = ValidityCutoffs()
    assert recommend(1e-4, 1.1e-4, short_term_valid=True) == (1e-4, "foster")
    assert recommend(1e-4, 2e-4, short_term_valid=False) == (2e-4, "nc3d")
    # a tight Monte Carlo wins when the short-term assumptions fail
    assert recommend(1e-4, 2e-4, 2.2e-4, short_term_valid=False,
                     mc_ci95=(2.0e-4, 2.4e-4)) == (2.2e-4, "montecarlo")
    # a loose one does not (95 % half-width above mc_max_rel_halfwidth of the estimate)
    assert recommend(1e-4, 2e-4, 2.2e-4, short_term_valid=False,
                     mc_ci95=(0.5e-4, 5e-4), cutoffs=cut) == (2e-4, "nc3d")
    # Nc above one is a count, not a probability: the recommendation is capped
    assert recommend(0.9, 1.7, short_term_valid=False) == (1.0, "nc3d")
    # no 3-D result: the 2-D value is never passed off as validated
    assert recommend(1e-4, None, short_term_valid=False) == (1e-4, "foster_unvalidated")
    assert recommend(None, 3e-4, short_term_valid=True) == (3e-4, "nc3d")
    assert recommend(None, None, short_term_valid=False) == (None, None)


def test_cli_json_fields_and_mc_on_request():
    import json

    from typer.testing import CliRunner

    from rmm.cli import app

    path = FIXTURES / "formation_pair.kvn"
    if not path.exists():
        pytest.skip(f"{path} not present")
    out = CliRunner().invoke(app, ["assess", "--json", "--mc", "--mc-samples", "20000", str(path)])
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["short_term_valid"] is False and d["violations"] == ["extended"]
    assert set(d["indicators"]) == set(INDICATORS)
    p = d["pc"]
    assert p["nc3d"] is not None and p["montecarlo"] is not None
    lo, hi = p["montecarlo_ci95"]
    assert lo <= p["montecarlo"] <= hi and p["montecarlo_samples"] == 20000
    # 20 000 samples are too few for a tight interval: the recommendation stays nc3d
    assert p["recommended_method"] == "nc3d" and p["recommended"] == p["nc3d"]
    assert d["risk"] == SETTINGS.risk.level_for(p["recommended"])
    # without --mc the Monte Carlo is not run
    out = CliRunner().invoke(app, ["assess", "--json", str(path)])
    assert json.loads(out.stdout.strip().splitlines()[-1])["pc"]["montecarlo"] is None


CARA = Path(__file__).parent / "data" / "cara"  # NASA CARA samples (README there)


def test_cara_samples_get_indicators_and_never_silently_2d():
    """The 34 real-format CARA CDMs (slow GEO Alfano cases, NPD covariances, a 3-D Nc case):
    every assessable one gets all indicators; an invalid one is never recommended as 'foster'."""
    files = sorted(CARA.glob("*.cdm"))
    assert len(files) == 34, CARA
    for path in files:
        a = assess_file(path, SETTINGS, lenient=True)
        if a.error is not None:
            continue
        assert set(a.indicators) == set(INDICATORS), path.name
        assert a.short_term_valid is not None
        if not a.short_term_valid:
            assert a.pc.recommended_method != "foster", path.name
        if path.name == "OmitronTestCase_Test08_3DNc.cdm":   # "3-D differs greatly from 2-D"
            assert "inaccurate" in a.violations and a.pc.nc3d > 1e6 * a.pc.foster
