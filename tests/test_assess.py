"""rmm.assess and `rmm assess` end to end, checked against an independent route (assess_reference:
RTN-frame geometry + scipy dblquad), against the fixture CDMs and against the CARA samples."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import Assessment, assess_cdm, assess_file, resolve_hbr
from rmm.config import Settings
from support.assess_reference import (
    crossing_states,
    dblquad_pc,
    fake_cdm,
    reference_geometry,
    reference_pc_for_cdm,
    rtn_cov,
)

ROOT = Path(__file__).parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
SAMPLES = Path(__file__).parent / "data" / "cara"  # NASA CARA samples (README there)
SETTINGS = Settings()
# the 2-D numbers only (the 3-D step, with its Monte Carlo of up to ~30 s on a slow encounter, is
# tests/test_assess_decision.py's)
_NO_3D = SETTINGS.model_copy(update={"validity": SETTINGS.validity.model_copy(
    update={"nc3d": False})})

JSON_KEYS = {"file", "message_id", "tca", "tca_shift_s", "miss_distance_m", "relative_speed_mps",
             "hbr_m", "hbr_source", "pc", "pc_reported", "covariance_repaired", "risk", "error",
             "short_term_valid", "violations", "indicators"}
PC_KEYS = {"foster", "chan", "max", "recommended", "recommended_method", "nc3d", "montecarlo"}


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def _synthetic(**kw):
    s1, s2 = crossing_states(**{k: kw.pop(k) for k in list(kw) if k in
                                ("miss_r", "miss_n", "angle_deg", "dt_off")})
    cov1 = kw.pop("cov1", rtn_cov(20.0, 300.0, 15.0, corr_rt=-0.3))
    cov2 = kw.pop("cov2", rtn_cov(40.0, 800.0, 30.0, corr_rt=0.5))
    return fake_cdm(s1, s2, cov1, cov2, **kw), s1, s2, cov1, cov2


# ----------------------------------------------------------------------------- synthetic encounters


@pytest.mark.parametrize("miss_r, miss_n, angle_deg, dt_off", [
    (30.0, 60.0, 150.0, 0.0), (5.0, -2.0, 170.0, 0.002), (-200.0, 150.0, 60.0, -0.01),
    (0.0, 400.0, 20.0, 0.0), (1.0, 1.0, 120.0, 0.0),
])
def test_synthetic_pc_against_rtn_route_and_dblquad(miss_r, miss_n, angle_deg, dt_off):
    cdm, s1, s2, c1, c2 = _synthetic(miss_r=miss_r, miss_n=miss_n, angle_deg=angle_deg,
                                     dt_off=dt_off, comment_hbr=15.0)
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error is None, a.error
    miss, cov, dist, speed = reference_geometry(s1, "EME2000", c1, s2, "EME2000", c2)
    ref = dblquad_pc(miss, cov, 15.0)
    assert a.hbr_m == 15.0 and a.hbr_source == "cdm_comment"
    assert _rel(a.pc.foster, ref) < 1e-6
    assert _rel(a.miss_distance_m, dist) < 1e-9
    assert _rel(a.relative_speed_mps, speed) < 1e-12
    # the plane's axes differ between the two routes; invariants must agree
    assert _rel(np.linalg.det(a.encounter.cov_xy_m2), np.linalg.det(cov)) < 1e-9
    maha = math.sqrt(miss @ np.linalg.solve(cov, miss))
    assert abs(a.encounter.mahalanobis - maha) < 1e-7 * max(maha, 1.0)
    assert a.pc.recommended == a.pc.foster and a.pc.recommended_method == "foster"
    # Chan: a cross-check within the bias bound documented by rmm.risk.pc2d.chan
    ratio, l2 = 15.0 / a.encounter.sigma_minor_m, maha**2
    if ratio <= 0.3:
        assert _rel(a.pc.chan, ref) <= 0.15 * ratio**2 * (1 + l2) + 1e-6
    assert a.pc.max >= a.pc.foster * (1 - 1e-9)
    dr, dv = s2[:3] - s1[:3], s2[3:] - s1[3:]
    assert a.tca_shift_s == pytest.approx(-dr @ dv / (dv @ dv), rel=1e-9, abs=1e-12)
    assert a.risk == SETTINGS.risk.level_for(a.pc.recommended)
    assert np.linalg.norm(a.miss_rtn_m) == pytest.approx(dist, rel=1e-12)


def test_itrf_and_eme2000_versions_of_one_encounter_give_the_same_pc():
    s1, s2 = crossing_states(miss_r=20.0, miss_n=-35.0, angle_deg=140.0)
    c1, c2 = rtn_cov(25.0, 400.0, 20.0, 0.2), rtn_cov(60.0, 900.0, 40.0, -0.4)
    w = 7.2921158553e-5

    def to_itrf(s):  # the same inertial state seen in a frame aligned with ITRF at TCA
        r, v = s[:3], s[3:]
        return np.r_[r, v - np.array([-w * r[1], w * r[0], 0.0])]

    eme = assess_cdm(fake_cdm(s1, s2, c1, c2), settings=SETTINGS)
    itrf = assess_cdm(fake_cdm(to_itrf(s1), to_itrf(s2), c1, c2, frame="ITRF"), settings=SETTINGS)
    assert eme.error is None and itrf.error is None
    assert itrf.frame.startswith("ITRF")
    assert _rel(itrf.pc.foster, eme.pc.foster) < 1e-9
    assert _rel(itrf.miss_distance_m, eme.miss_distance_m) < 1e-9
    # and ITRF read as if it were inertial would be wrong (RTN frames turn by ~ω⊕r/v ≈ 4°)
    wrong = assess_cdm(fake_cdm(to_itrf(s1), to_itrf(s2), c1, c2), settings=SETTINGS)
    assert _rel(wrong.pc.foster, eme.pc.foster) > 1e-3


def test_mixed_rotating_and_inertial_frames_refused():
    cdm, *_ = _synthetic()
    cdm.object2.metadata.ref_frame = "ITRF"
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error and "frame" in a.error and "\n" not in a.error
    assert a.message_id == "SYNTH-1"  # a refused CDM still says what it was


def test_hbr_precedence():
    r = SETTINGS.risk
    cdm, *_ = _synthetic(hbr1=3.0, hbr2=4.0, comment_hbr=20.0)
    assert resolve_hbr(cdm, r, 1.5) == (1.5, "cli")
    assert resolve_hbr(cdm, r) == (7.0, "cdm_hbr")
    cdm.object2.data.hbr = None  # one object only: its HBR plus the other's config default
    assert resolve_hbr(cdm, r) == (3.0 + r.secondary_radius_m, "cdm_hbr")
    cdm.object1.data.hbr = None
    assert resolve_hbr(cdm, r) == (20.0, "cdm_comment")
    cdm.comment_hbr = None
    assert resolve_hbr(cdm, r) == (r.primary_radius_m + r.secondary_radius_m, "config")
    a = assess_cdm(cdm, settings=SETTINGS, hbr_override=12.0)
    assert (a.hbr_m, a.hbr_source) == (12.0, "cli")


def test_hbr_changes_pc_as_the_reference_does():
    cdm, s1, s2, c1, c2 = _synthetic()
    miss, cov, *_ = reference_geometry(s1, "EME2000", c1, s2, "EME2000", c2)
    for hbr in (0.5, 10.0, 300.0):
        a = assess_cdm(cdm, settings=SETTINGS, hbr_override=hbr)
        assert _rel(a.pc.foster, dblquad_pc(miss, cov, hbr)) < 1e-6


def test_default_covariance_refused():
    cdm, *_ = _synthetic(method2="DEFAULT")
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error and "OBJECT2" in a.error and "DEFAULT" in a.error
    assert a.pc.recommended is None and not a.assessed


def test_negative_variance_refused():
    c2 = rtn_cov(40.0, 800.0, 30.0)
    c2[2, 2] = -5.0
    cdm, *_ = _synthetic(cov2=c2)
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error and "negative variance" in a.error and "CN_N" in a.error


def test_npd_combined_covariance_repaired_and_reported():
    # both covariances nearly singular and |correlation| > 1 in the plane: not positive definite
    # (head-on: the encounter plane is R-N; an R-N correlation of 1.05 is not positive definite;
    # object 2 flies retrograde, so its N axis is object 1's -N: the correlation's sign flips)
    c1 = rtn_cov(20.0, 300.0, 30.0)
    c1[0, 2] = c1[2, 0] = 1.05 * 20.0 * 30.0
    c2 = c1.copy()
    c2[0, 2] = c2[2, 0] = -c1[0, 2]
    cdm, *_ = _synthetic(cov1=c1, cov2=c2, angle_deg=180.0)
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error is None, a.error
    assert a.covariance_repaired is True
    assert any("repaired" in n for n in a.covariance_notes)
    ev = np.linalg.eigvalsh(np.array(a.encounter.cov_xy_m2))
    assert ev[0] > 0
    assert 0.0 <= a.pc.foster <= 1.0
    assert a.to_json()["covariance_repaired"] is True


def test_object_without_covariance_takes_the_frisbee_path():
    cdm, s1, s2, c1, _ = _synthetic(cov2=np.zeros((6, 6)))
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.error is None, a.error
    assert a.objects[1].has_covariance is False
    miss, cov, *_ = reference_geometry(s1, "EME2000", c1, s2, "EME2000", None)
    assert _rel(a.pc.foster, dblquad_pc(miss, cov, a.hbr_m)) < 1e-6
    assert a.pc.max_method == "frisbee" and a.pc.frisbee_max is not None
    assert a.pc.recommended_method == "frisbee_max" and a.pc.recommended == a.pc.frisbee_max
    assert a.pc.frisbee_max >= a.pc.foster
    assert any("no covariance" in n for n in a.covariance_notes)
    cdm.object1.data.covariance_rtn = None
    b = assess_cdm(cdm, settings=SETTINGS)
    assert b.error and "neither object" in b.error


def test_zero_relative_velocity_gives_no_pc_and_a_reason():
    s1, _ = crossing_states()
    s2 = s1.copy()
    s2[:3] += [10.0, 0.0, 5.0]
    a = assess_cdm(fake_cdm(s1, s2, rtn_cov(10, 100, 10), rtn_cov(10, 100, 10)), settings=SETTINGS)
    assert a.error is None
    assert a.pc.foster is None
    assert "relative speed" in a.pc.unavailable_reason
    # no 2-D Pc, but the 3-D checks still give one (nc3d), flagged as not short-term valid
    assert a.short_term_valid is False and "extended" in a.violations
    assert a.pc.recommended_method == "nc3d" and a.pc.recommended == a.pc.nc3d
    assert a.risk is not None and a.assessed


def test_zero_miss_distance():
    s1, _ = crossing_states()
    _, s2 = crossing_states(miss_r=0.0, miss_n=0.0)
    c1, c2 = rtn_cov(20.0, 300.0, 15.0), rtn_cov(40.0, 800.0, 30.0)
    a = assess_cdm(fake_cdm(s1, s2, c1, c2), settings=SETTINGS)
    assert a.error is None, a.error
    assert a.miss_distance_m == pytest.approx(0.0, abs=1e-6)
    miss, cov, *_ = reference_geometry(s1, "EME2000", c1, s2, "EME2000", c2)
    assert _rel(a.pc.foster, dblquad_pc(miss, cov, a.hbr_m)) < 1e-6
    assert a.pc.max is not None and a.pc.foster <= a.pc.max <= 1.0
    json.dumps(a.to_json(), allow_nan=False)


def test_reported_pc_compared():
    cdm, s1, s2, c1, c2 = _synthetic(comment_hbr=10.0)
    miss, cov, *_ = reference_geometry(s1, "EME2000", c1, s2, "EME2000", c2)
    ref = dblquad_pc(miss, cov, 10.0)
    cdm.relative.collision_probability = ref * 1.1
    a = assess_cdm(cdm, settings=SETTINGS)
    assert a.pc_reported == ref * 1.1
    assert a.pc_relative_difference == pytest.approx(1 / 1.1 - 1, rel=1e-5)


def test_json_structure_is_complete_and_strict_json():
    cdm, *_ = _synthetic()
    d = assess_cdm(cdm, settings=SETTINGS, source="x.kvn").to_json()
    assert JSON_KEYS <= set(d)
    assert PC_KEYS <= set(d["pc"])
    assert d["error"] is None and d["file"] == "x.kvn"
    assert isinstance(d["risk"], str)
    json.dumps(d, allow_nan=False)


def test_bad_file_never_raises(tmp_path):
    p = tmp_path / "broken.kvn"
    p.write_text("CCSDS_CDM_VERS = 1.0\nthis is not a CDM\n")
    a = assess_file(p, SETTINGS)
    assert isinstance(a, Assessment) and a.error and "\n" not in a.error
    m = assess_file(tmp_path / "missing.kvn", SETTINGS)
    assert m.error


# ----------------------------------------------------------------------------- fixture CDMs

FIXTURE_FILES = sorted(FIXTURES.glob("*.kvn")) + sorted(FIXTURES.glob("*.xml"))
needs_fixtures = pytest.mark.skipif(not FIXTURE_FILES, reason="fixtures/cdm/ not present yet")


def _read(path):
    from rmm.cdm import read_cdm

    return read_cdm(path, lenient=True).cdm


@needs_fixtures
@pytest.mark.parametrize("path", FIXTURE_FILES, ids=lambda p: p.name)
def test_fixture_pc_against_independent_route(path):
    a = assess_file(path, _NO_3D)
    cdm = _read(path)
    if a.error is not None:
        pytest.skip(f"{path.name} is refused by design? {a.error}")
    if a.pc.foster is None:
        assert a.pc.unavailable_reason
        return
    ref, miss, cov, dist, speed = reference_pc_for_cdm(cdm, a.hbr_m)
    assert _rel(a.pc.foster, ref) < 1e-5 or abs(a.pc.foster - ref) < 1e-300
    assert _rel(a.miss_distance_m, dist) < 1e-8
    assert _rel(a.relative_speed_mps, speed) < 1e-10
    # plane axes differ between the routes; the invariants of miss and covariance must not
    cov_ours = np.array(a.encounter.cov_xy_m2)
    assert _rel(np.linalg.det(cov_ours), np.linalg.det(cov)) < 1e-8
    assert _rel(np.trace(cov_ours), np.trace(cov)) < 1e-9
    assert _rel(np.hypot(*a.encounter.miss_xy_m), np.hypot(*miss)) < 1e-9
    maha = math.sqrt(miss @ np.linalg.solve(cov, miss))
    assert abs(a.encounter.mahalanobis - maha) < 1e-7 * max(maha, 1.0)
    d = a.to_json()
    assert JSON_KEYS <= set(d) and PC_KEYS <= set(d["pc"])
    json.dumps(d, allow_nan=False)
    # the CDM's own relative geometry, reproduced
    if cdm.relative.miss_distance is not None:
        assert abs(a.miss_distance_m - cdm.relative.miss_distance) < 1.0 + 1e-3 * a.miss_distance_m


def _sender_hbr(cdm):
    """The sender's HBR when a fixture's header comment names it ("... hard-body radius 10.0 m")."""
    for c in list(cdm.header.comment) + list(cdm.relative.comment):
        m = re.search(r"hard-body radius ([0-9.]+) m", c)
        if m:
            return float(m.group(1))
    return None


@needs_fixtures
def test_fixture_reported_pc_agrees_where_same_hbr():
    rows = []
    for path in FIXTURE_FILES:
        a = assess_file(path, _NO_3D)
        if a.error or a.pc_reported is None or a.pc.foster is None:
            continue
        sender = _sender_hbr(_read(path))
        rows.append((path.name, a.hbr_m, a.hbr_source, sender, a.pc.foster, a.pc_reported))
        if sender is not None and abs(sender - a.hbr_m) < 1e-9 and a.pc_reported > 1e-12:
            # the sender refined the TCA and integrated with dblquad; 5 significant digits written
            assert _rel(a.pc.foster, a.pc_reported) < 0.01, (path.name, a.pc.foster, a.pc_reported)
    print("\nfixture                     hbr  source       sender hbr  foster      reported")
    for r in rows:
        print(f"{r[0]:27s} {r[1]:4g} {r[2]:12s} {r[3]!s:11s} {r[4]:.4e}  {r[5]:.4e}")
    assert rows


@needs_fixtures
def test_fixture_itrf_and_its_eme2000_twin_agree():
    """leo_itrf read as given, and the same encounter with both states converted by hand to the
    (pseudo-)inertial frame and labelled EME2000: the same Pc and geometry."""
    path = FIXTURES / "leo_itrf.kvn"
    if not path.exists():
        pytest.skip("leo_itrf fixture not present")
    itrf = _read(path)
    twin = itrf.model_copy(deep=True)
    w = 7.2921158553e-5
    for seg in (twin.object1, twin.object2):
        x = np.array(seg.data.state, float)
        x[3:] += np.array([-w * x[1], w * x[0], 0.0])
        seg.data.state = x
        seg.metadata.ref_frame = "EME2000"
    a = assess_cdm(itrf, settings=SETTINGS)
    b = assess_cdm(twin, settings=SETTINGS)
    assert a.error is None and b.error is None, (a.error, b.error)
    assert a.frame.startswith("ITRF") and b.frame == "EME2000"
    assert _rel(a.pc.foster, b.pc.foster) < 1e-9
    assert _rel(a.miss_distance_m, b.miss_distance_m) < 1e-9
    assert a.pc_reported and _rel(a.pc.foster, a.pc_reported) < 0.01


# ----------------------------------------------------------------------------- CLI


def _rmm(*args):
    return subprocess.run([sys.executable, "-m", "rmm", "assess", *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_cli_bad_files_isolated_with_exit_2(tmp_path):
    bad = tmp_path / "bad.kvn"
    bad.write_text("garbage\n")
    good = tmp_path / "good.kvn"
    files = [bad, tmp_path / "missing.kvn"]
    if FIXTURE_FILES:
        good = FIXTURES / "leo_head_on.kvn"
        files.insert(1, good)
    p = _rmm(*files)
    assert p.returncode == 2, p.stderr
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(err) == 2 and all(ln.startswith("rmm: ") for ln in err), p.stderr
    assert "bad.kvn" in err[0] and "missing.kvn" in err[1]
    if FIXTURE_FILES:
        assert "Pc foster" in p.stdout and "Risk" in p.stdout
    j = _rmm("--json", *files)
    assert j.returncode == 2
    lines = [json.loads(x) for x in j.stdout.splitlines()]
    assert len(lines) == len(files)
    assert lines[0]["error"] and lines[-1]["error"]
    if FIXTURE_FILES:
        assert lines[1]["error"] is None and lines[1]["pc"]["foster"] is not None


def test_cli_bad_config_one_line(tmp_path):
    c = tmp_path / "c.toml"
    c.write_text("[risk]\nalert_pc = 5\n")
    p = _rmm("--config", c, tmp_path / "x.kvn")
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "risk.alert_pc" in p.stderr


@needs_fixtures
def test_cli_exit_codes_and_json_fields(tmp_path):
    high, zero = FIXTURES / "leo_high_pc.kvn", FIXTURES / "leo_zero_pc.kvn"
    if not (high.exists() and zero.exists()):
        pytest.skip("leo_high_pc/leo_zero_pc fixtures not present")
    j = _rmm("--json", high, zero)
    rows = [json.loads(x) for x in j.stdout.splitlines()]
    assert all(r["error"] is None for r in rows), rows
    alert = [r["pc"]["recommended"] >= SETTINGS.risk.alert_pc for r in rows]
    assert j.returncode == (1 if any(alert) else 0)
    assert _rmm(zero).returncode == (1 if alert[1] else 0)
    # --hbr overrides, and a huge radius makes every encounter alert (2-D only: nc3d with a
    # 1000 km sphere takes seconds, and is not what this checks)
    cfg = []
    if hasattr(SETTINGS, "validity"):
        no3d = tmp_path / "no3d.toml"
        no3d.write_text("[validity]\nnc3d = false\n")
        cfg = ["--config", no3d]
    big = _rmm("--json", *cfg, "--hbr", "1e6", zero)
    r = json.loads(big.stdout)
    assert r["hbr_source"] == "cli" and r["hbr_m"] == 1e6 and big.returncode == 1


# ----------------------------------------------------------------------------- CARA samples

SAMPLE_FILES = sorted(SAMPLES.glob("*.cdm")) if SAMPLES.is_dir() else []


# The SingleCov samples give no HBR; every one of their 12 non-zero COLLISION_PROBABILITY values
# is reproduced by a hard-body radius of 69.9-70.2 m (found by solving foster = reported per file,
# the spread being the rounding of the states to 0.1 m and 0.1 mm/s): CARA used 70 m.
SINGLECOV_SENDER_HBR = 70.0


@pytest.mark.skipif(not SAMPLE_FILES, reason=f"CARA samples not found at {SAMPLES}")
def test_cara_samples_never_crash_and_compare_with_reported_pc():
    rows = []
    # 2-D path only: the 3-D checks on these samples (up to ~6 s each for the slow GEO cases) are
    # exercised by tests/test_assess_decision.py
    for path in SAMPLE_FILES:
        a = assess_file(path, _NO_3D, lenient=True)
        assert a.error is None or not a.error.startswith("internal error"), (path.name, a.error)
        json.dumps(a.to_json(), allow_nan=False)
        if a.error is None and a.pc.foster is not None:
            ref = reference_pc_for_cdm(_read_lenient(path), a.hbr_m)[0]
            # our 2-D Pc against the independent route, whatever the sender said
            assert _rel(a.pc.foster, ref) < 1e-5 or abs(a.pc.foster - ref) < 1e-200, path.name
        s = None
        if path.name.startswith("SingleCov"):
            s = assess_file(path, _NO_3D, hbr_override=SINGLECOV_SENDER_HBR, lenient=True)
            if s.pc_reported:
                # loose: the states are rounded, and Pc ~ 1e-99 amplifies that
                assert abs(s.pc_relative_difference) < 0.1, (path.name, s.pc.foster, s.pc_reported)
            elif s.pc_reported == 0.0:
                assert s.pc.foster < 1e-300
        rows.append((path.name, a, s))
    print("\nCARA sample                          HBR m (source)     foster     reported   rel.diff"
          "   foster@70m  rel.diff  risk    notes")
    for name, a, s in rows:
        notes = "; ".join(filter(None, [a.error, a.pc.unavailable_reason,
                                        "repaired" if a.covariance_repaired else None,
                                        *(n[:40] for n in a.covariance_notes)]))
        hbr = "-" if a.hbr_m is None else f"{a.hbr_m:g} ({a.hbr_source})"
        print(f"{name[:36]:36s} {hbr:18s} {_e(a.pc.foster)} {_e(a.pc_reported)} "
              f"{_pct(a.pc_relative_difference)} {_e(s.pc.foster if s else None)} "
              f"{_pct(s.pc_relative_difference if s else None)}  {a.risk or '-':7s} {notes}")


def _pct(x):
    return f"{'-':>9s}" if x is None else f"{x:+9.2%}"


def _read_lenient(path):
    from rmm.cdm import read_cdm

    return read_cdm(path, lenient=True).cdm


def _e(x):
    return f"{'-':>10s}" if x is None else f"{x:.4e}"


def test_exit_code_rules():
    from rmm.assess import PcResult
    from rmm.cli.assess import exit_code

    ok = Assessment(pc=PcResult(recommended=1e-7), alert=False)
    alert = Assessment(pc=PcResult(recommended=1e-3), alert=True)
    bad = Assessment(error="x: broken")
    no_pc = Assessment(pc=PcResult(unavailable_reason="zero relative speed"))
    assert exit_code([ok]) == 0
    assert exit_code([ok, alert]) == 1
    assert exit_code([alert, bad]) == 2  # "could not assess" wins over "alert"
    assert exit_code([ok, no_pc]) == 2


@needs_fixtures
def test_assess_path_keeps_heavy_modules_off():
    code = (
        "import sys\n"
        "sys.argv = ['rmm', 'assess', '--json', sys.argv[1]]\n"
        "from rmm.cli import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        # scipy.special too: its import alone costs ~0.2 s (rmm.risk._ndtr avoids it)
        "heavy = [m for m in ('matplotlib', 'scipy.integrate', 'scipy.stats', 'lxml',\n"
        "                     'scipy.special') if m in sys.modules]\n"
        "print('HEAVY', heavy, file=sys.stderr)\n"
    )
    p = subprocess.run([sys.executable, "-c", code, str(FIXTURES / "leo_head_on.kvn")],
                       capture_output=True, text=True, timeout=60)
    assert "HEAVY []" in p.stderr, p.stderr
    assert json.loads(p.stdout.splitlines()[0])["error"] is None


def test_cli_reads_leniently_by_default_and_strict_refuses(tmp_path):
    if not SAMPLE_FILES:
        pytest.skip(f"CARA samples not found at {SAMPLES}")
    # the SingleCov samples carry an unterminated unit bracket: read by default, with a warning
    # in the result; refused with --strict; --lenient (the former spelling) changes nothing
    path = SAMPLES / "SingleCovTestCase1-12.cdm"
    default = json.loads(_rmm("--json", path).stdout)
    assert default["error"] is None
    assert any("unterminated unit bracket" in w for w in default["warnings"])
    strict = _rmm("--json", "--strict", path)
    assert strict.returncode == 2 and "unterminated unit bracket" in json.loads(strict.stdout)[
        "error"]
    assert json.loads(_rmm("--json", "--lenient", path).stdout) == default
    both = _rmm("--strict", "--lenient", path)
    assert both.returncode == 2 and both.stderr.strip().splitlines() == [
        "rmm: --strict and --lenient contradict each other: give one"]
    text = _rmm(path).stdout
    assert "Warning" in text and "unterminated unit bracket" in text


BAD_FILES = sorted(p for p in (FIXTURES / "bad").glob("*") if p.name != "expected.json")


@pytest.mark.skipif(not BAD_FILES, reason="fixtures/cdm/bad/ not present")
def test_every_bad_fixture_is_one_error_line_never_a_crash():
    for path in BAD_FILES:
        a = assess_file(path, SETTINGS)
        assert a.error, path.name
        assert "\n" not in a.error and not a.error.startswith("internal error"), (path, a.error)
        assert a.risk is None and a.pc.recommended is None
        json.dumps(a.to_json(), allow_nan=False)


@needs_fixtures
def test_cli_refuses_a_default_covariance_file(tmp_path):
    text = (FIXTURES / "leo_head_on.kvn").read_text().splitlines(keepends=True)
    idx = [i for i, ln in enumerate(text) if ln.startswith("COVARIANCE_METHOD")]
    text[idx[1]] = text[idx[1]].replace("CALCULATED", "DEFAULT")
    bad = tmp_path / "default_cov.kvn"
    bad.write_text("".join(text))
    p = _rmm(bad, FIXTURES / "leo_head_on.kvn")
    assert p.returncode == 2
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "OBJECT2" in err[0] and "DEFAULT" in err[0]
    assert "Pc foster" in p.stdout  # the good file is still assessed
