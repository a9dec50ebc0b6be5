"""`rmm assess` end to end: the PcMultiStep decision (rmm.risk.multistep) on real inputs, the
JSON an analyst checks, and the rule that no event whose 2-D Pc and equinoctial Monte Carlo are
both at or above the alert threshold is ever GREEN.

The Monte Carlo inside assess is sized by the decision (~400 hits at the larger value, capped at
montecarlo.max_samples = 1e7); where a test does not need that, it lowers the cap and says so."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rmm.assess import assess_file
from rmm.config import Settings
from rmm.risk.montecarlo import montecarlo_pc
from support.cdm_paths import SAMPLES

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
S = Settings()


def _capped(n: int) -> Settings:
    return S.model_copy(update={"montecarlo": S.montecarlo.model_copy(update={"max_samples": n})})


def _rmm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rmm", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


# ----------------------------------------------------------------------------- the cases


def test_geo_slow_with_a_huge_hbr_is_red():
    """HBR 5 km over a 93 m miss: foster 1.0. rmm 0.1 recommended a Cartesian nc3d of 5e-18
    (GREEN); now the decision cannot go below the 2-D Pc without a Monte Carlo confirming it, and
    this Monte Carlo (every pair already in contact at the window start) confirms nothing."""
    p = _rmm("assess", "fixtures/cdm/geo_slow.kvn", "--hbr", "5000", "--json")
    assert p.returncode == 1, p.stderr                    # alert
    d = json.loads(p.stdout)
    assert d["pc"]["foster"] == 1.0
    assert d["risk"] == "RED" and d["alert"] is True
    assert d["pc"]["recommended"] >= d["pc"]["foster"] * (1 - 1e-12)
    assert d["pc"]["recommended_reason"]


def test_debris_400km_is_not_green():
    """The issue's failure: in-track sigma 400 km. rmm 0.1's Cartesian nc3d gave 0 (GREEN) where
    the 2-D Pc and the equinoctial Monte Carlo give 4e-5; the indicators pass, the 2-D Pc stays."""
    a = assess_file(FIXTURES / "leo_debris_400km.kvn", S)
    assert a.short_term_valid is True and a.pc.recommended_method == "foster"
    assert a.risk == "YELLOW" and a.alert


def test_test08_3d_nc_confirmed_by_the_monte_carlo():
    """CARA's OmitronTestCase_Test08_3DNc at HBR 20 m: CARA expects Pc3D_Hall = 1.9271201e-05
    (rel 1e-3) and Pc2D 2.2660816e-20. The indicators fire (Inaccurate); the 3-D Nc is 1e15 times
    the 2-D Pc, so the Monte Carlo decides; capped at 2e6 samples here (~40 hits, enough to
    exclude 2e-20 and keep the YELLOW level; the default 1e7 gives ~200)."""
    a = assess_file(SAMPLES / "OmitronTestCase_Test08_3DNc.cdm", _capped(2_000_000),
                    hbr_override=20.0, lenient=True)
    assert a.pc.foster == pytest.approx(2.2660816e-20, rel=1e-3)
    assert a.short_term_valid is False and "inaccurate" in a.violations
    assert a.nc3d.converged and a.nc3d.window == "coppola"
    assert a.pc.nc3d == pytest.approx(1.9271201e-05, rel=1e-3)
    m = a.montecarlo
    assert m.sampling == "equinoctial" and m.capped and m.trials == 2_000_000
    assert m.ci95[0] <= a.pc.nc3d <= m.ci95[1] and m.ci95[0] > 1e-10
    assert a.pc.recommended_method == "nc3d" and a.pc.recommended == a.pc.nc3d
    assert "confirmed" in a.pc.recommended_reason
    assert a.risk == "YELLOW" and a.alert


@pytest.mark.parametrize("name", ["FrisbeeMaxPcTestCase_Test01.cdm",
                                  "OmitronTestCase_Test01_HighPc.cdm"])
def test_zero_velocity_covariance_keeps_the_2d_pc_without_3d(name):
    a = assess_file(SAMPLES / name, S, lenient=True)
    assert a.error is None, a.error
    assert a.pc.recommended_method == "foster" and a.pc.recommended == a.pc.foster
    assert a.nc3d is None and a.montecarlo is None and a.indicators == {}
    assert a.short_term_valid is None
    assert "velocity" in a.pc.recommended_reason
    assert any("velocity" in n and "PcMultiStep" in n for n in a.covariance_notes)


def test_a_valid_event_stays_2d_and_says_why():
    a = assess_file(FIXTURES / "leo_head_on.kvn", S)
    assert a.short_term_valid is True and a.violations == [] and a.indicators_converged
    assert set(a.indicators) == {"npd_primary", "npd_secondary", "npd_combined", "extended",
                                 "offset", "inaccurate"}
    assert a.indicator_cutoffs == {"extended": 0.02, "offset": 0.01, "inaccurate": 0.02}
    assert all(isinstance(a.indicators[k], bool) for k in ("npd_primary", "npd_secondary",
                                                            "npd_combined"))
    assert a.nc3d is None and a.montecarlo is None
    assert a.pc.recommended_method == "foster" and "no usage-violation" in a.pc.recommended_reason
    assert a.orbital_period_s == pytest.approx(a.usage["period_min_s"])


def test_json_carries_what_an_analyst_checks():
    """geo_slow: the indicators fire, nc3d runs on the whole segment, its own indicators fire,
    the Monte Carlo runs on the segment (SDMC's rule after 3-D violations). Capped at 3e5 pairs
    here (the slow encounter takes the MC's grid path, ~20x slower per pair)."""
    p = _rmm("assess", "fixtures/cdm/geo_slow.kvn", "--json", "--config",
             str(_toml({"montecarlo": {"max_samples": 300_000}})))
    assert p.returncode == 1, p.stderr
    d = json.loads(p.stdout)
    assert d["short_term_valid"] is False and {"extended", "offset"} <= set(d["violations"])
    assert set(d["usage"]) >= {"t_rl", "sigma_rl", "t_cl", "sigma_cl", "log_pc_correction",
                               "nc2d_small_hbr", "nc2d_lo", "nc2d_hi", "period_min_s"}
    n = d["nc3d"]
    assert n["window"] == "segment" and n["converged"] is True and n["reason"] is None
    for key in ("peak_s", "pop_iterations_max", "pop_iterations_mean", "avg_leb_numb"):
        assert n[key] is not None, key
    ta, tb = n["conjunction_s"]
    sa, sb = n["segment_s"]
    assert sa <= ta < n["peak_s"] < tb <= sb
    assert set(n["indicators"]) == {"extended", "offset", "inaccurate"}
    assert n["indicators"]["extended"] == pytest.approx((tb - ta) / (sb - sa))
    assert n["indicator_cutoffs"]["extended"] == 0.5 and n["violations"]
    m = d["montecarlo"]
    assert m["sampling"] == "equinoctial" and m["window_s"] == [sa, sb]
    assert m["trials"] == 300_000 and m["capped"] is True and m["hits"] > 0
    assert m["ci95"][0] <= m["estimate"] <= m["ci95"][1]
    assert {"window_widened", "window_covers", "hits_near_edges", "why"} <= set(m)
    assert d["pc"]["montecarlo"] == m["estimate"]
    assert d["pc"]["recommended_reason"] and d["risk"] == "RED"


def _toml(sections: dict) -> Path:
    import tempfile

    lines = []
    for name, keys in sections.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in keys.items()]
    f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    f.write("\n".join(lines) + "\n")
    f.close()
    return Path(f.name)


def test_text_states_the_reason():
    p = _rmm("assess", "fixtures/cdm/leo_debris_400km.kvn")
    assert p.returncode == 1
    assert "Why" in p.stdout and "no usage-violation indicator fired" in p.stdout
    assert "Indicators" in p.stdout and "CARA usage violations" in p.stdout


def test_mc_sampling_option():
    p = _rmm("assess", "fixtures/cdm/leo_debris_10km.kvn", "--mc", "--mc-samples", "20000",
             "--mc-sampling", "cartesian", "--json")
    d = json.loads(p.stdout)
    assert d["montecarlo"]["sampling"] == "cartesian" and d["montecarlo"]["why"] == "--mc"
    assert d["montecarlo"]["trials"] == 20000
    p = _rmm("assess", "fixtures/cdm/leo_debris_10km.kvn", "--mc-sampling", "polar")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--mc-sampling" in p.stderr


def test_old_validity_keys_are_refused_naming_the_replacement(tmp_path):
    for key, value, words in (("offset_cutoff", 1.0, "usage_offset"),
                              ("sigma_k", 5.0, "no k-sigma"),
                              ("nc3d_rtol", 1e-5, "curvilinear")):
        cfg = tmp_path / f"{key}.toml"
        cfg.write_text(f"[validity]\n{key} = {value}\n")
        p = _rmm("assess", "fixtures/cdm/leo_head_on.kvn", "--config", str(cfg))
        assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
        assert key in p.stderr and words in p.stderr


# ----------------------------------------------------------------------------- the invariant


ALL = sorted(FIXTURES.glob("*.kvn")) + sorted(SAMPLES.glob("*.cdm"))


@pytest.mark.slow
def test_no_event_with_2d_and_monte_carlo_at_the_alert_is_green():
    """Over every fixture and CARA sample (default settings: the decision's own Monte Carlo at
    full size) and the constructed cases: wherever the 2-D Pc is at or above the alert threshold
    and the event does not alert, an independent equinoctial Monte Carlo (another seed, over the
    encounter segment) must find the Pc below the threshold. A Frisbee event (one covariance) is
    judged by its 2-D Pc alone: it must alert."""
    alert = S.risk.alert_pc
    cleared = []
    for path in ALL:
        a = assess_file(path, S, lenient=True)
        if a.error is not None or a.pc.foster is None:
            continue
        if a.pc.recommended_method == "frisbee_max":
            assert a.alert or a.pc.foster < alert, path.name
            continue
        if a.pc.foster >= alert and not a.alert:
            cleared.append((path, a))
            assert a.risk != "GREEN" or a.montecarlo is not None, path.name
    from test_debris_fixtures import _inputs

    for path, _ in cleared:               # an independent look at each cleared alert
        x, _ = _inputs(path)
        mc = montecarlo_pc(*x, n_samples=2_000_000, seed=99, workers=2)
        assert mc.ci95[1] < alert, (path.name, mc.estimate, mc.ci95)
    print(f"{len(ALL)} files, {len(cleared)} alerts cleared by a confirming Monte Carlo")
