"""The maneuver sweep and sizing against independent references: scipy solve_ivp two-body
integration per case, rmm.geometry.encounter at TCA, Clohessy–Wiltshire, Aida eqs. 8–9, Chan eqs. 4–5,
and the CLI's contract (ranges, JSON shape, exit codes)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rmm.cli import app
from rmm.constants import MU_EARTH
from rmm.errors import ConfigError, GeometryError
from rmm.geometry.encounter import encounter_basis, encounter_geometry
from rmm.geometry.frames import rtn_basis
from rmm.geometry.kepler import orbit_period
from rmm.maneuver import sweep
from rmm.maneuver.gsoc import Conjunction, burn_states, plane_axes
from rmm.maneuver.sizing import (
    chan_intrack,
    evaluate_options,
    general_direction,
    min_dv_for_target,
    radial_option,
)
from rmm.risk.pc2d import foster
from support.maneuver_cases import ROOT, write_cdm
from support.synthetic import leo_crossing

runner = CliRunner()


@pytest.fixture(scope="module")
def case():
    return leo_crossing(crossing_deg=70.0, miss_rtn=(20.0, 50.0, 5.0), sigma_rtn=(30.0, 200.0, 20.0))


@pytest.fixture(scope="module")
def eccentric():
    return leo_crossing(alt_m=450e3, ecc=0.03, crossing_deg=110.0, miss_rtn=(40.0, -120.0, 10.0))


# ----------------------------------------------------------------------------- solve_ivp reference


def _ivp_case(r1, v1, r2, v2, cov, hbr, offset, dv, direction):
    """One case computed independently: DOP853 two-body integration back to the burn, Δv, forward
    past TCA with dense output, closest approach by root finding of Δr·Δv, Pc on that plane."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def f(t, y):
        r = y[:3]
        return np.concatenate([y[3:], -MU_EARTH * r / np.linalg.norm(r) ** 3])

    kw = dict(method="DOP853", rtol=1e-13, atol=1e-7)
    back = solve_ivp(f, (0.0, -offset), np.concatenate([r1, v1]), **kw) if offset > 0 else None
    yb = back.y[:, -1] if back is not None else np.concatenate([r1, v1])
    rb, vb = yb[:3], yb[3:]
    h = np.cross(rb, vb)
    u = {"intrack": vb / np.linalg.norm(vb), "radial": rb / np.linalg.norm(rb),
         "crosstrack": h / np.linalg.norm(h)}[direction]
    win = 30.0
    prim = solve_ivp(f, (0.0, offset + win), np.concatenate([rb, vb + dv * u]), dense_output=True,
                     **kw)
    sec = solve_ivp(f, (0.0, win), np.concatenate([r2, v2]), dense_output=True, **kw)
    sec_b = solve_ivp(f, (0.0, -win), np.concatenate([r2, v2]), dense_output=True, **kw)

    def states(tau):
        p = prim.sol(offset + tau)
        s = sec.sol(tau) if tau >= 0 else sec_b.sol(tau)
        return p, s

    def g(tau):
        p, s = states(tau)
        return np.dot(s[:3] - p[:3], s[3:] - p[3:])

    taus = np.linspace(-win, win, 121)
    vals = [g(t) for t in taus]
    k = next(i for i in range(len(taus) - 1) if vals[i] <= 0 <= vals[i + 1])
    tau = brentq(g, taus[k], taus[k + 1], xtol=1e-12)
    p, s = states(tau)
    enc = encounter_geometry(p[:3], p[3:], cov, s[:3], s[3:], np.zeros((3, 3)))
    return tau, np.linalg.norm(s[:3] - p[:3]), float(foster(enc.miss_xy, enc.cov_xy, hbr))


@pytest.mark.parametrize("offset,dv,direction", [
    (3600.0, 0.02, "intrack"), (3 * 3600.0, -0.01, "intrack"), (6 * 3600.0, 0.005, "intrack"),
    (2 * 3600.0, 0.01, "radial"), (5000.0, -0.02, "crosstrack")])
def test_sweep_against_solve_ivp(eccentric, offset, dv, direction):
    r1, v1, r2, v2, cov, hbr = eccentric
    s = sweep(r1, v1, r2, v2, cov, hbr, [dv], [offset], direction)
    tau, miss, pc = _ivp_case(r1, v1, r2, v2, cov, hbr, offset, dv, direction)
    assert abs(s.miss_distance_m[0, 0] - miss) < 1e-3  # measured ≤ 2e-6 m
    assert abs(s.tca_shift_s[0, 0] - tau) < 1e-7
    assert s.pc[0, 0] == pytest.approx(pc, rel=1e-6)


def test_zero_dv_reproduces_the_encounter_at_tca(case):
    r1, v1, r2, v2, cov, hbr = case
    ep = np.arange(0.0, 12 * 3600.0 + 1, 600.0)
    s = sweep(r1, v1, r2, v2, cov, hbr, [-0.01, 0.0, 0.01], ep)
    enc = encounter_geometry(r1, v1, cov, r2, v2, np.zeros((3, 3)))
    pc = float(foster(enc.miss_xy, enc.cov_xy, hbr))
    assert np.allclose(s.miss_distance_m[:, 1], np.linalg.norm(r2 - r1), atol=1e-4)
    assert np.allclose(s.pc[:, 1], pc, rtol=1e-7)
    assert np.allclose(s.tca_shift_s[:, 1], 0.0, atol=1e-7)
    assert np.all(s.delta_sma_m[:, 1] == 0.0)
    assert s.pc0 == pytest.approx(pc, rel=1e-9)


def test_pc_floor_is_certified(case):
    """Points skipped by the floor have an exact Pc below it; all others are foster's exactly."""
    r1, v1, r2, v2, cov, hbr = case
    dv = np.linspace(-0.1, 0.1, 21)
    ep = np.arange(0.0, 12 * 3600.0 + 1, 1800.0)
    fl = sweep(r1, v1, r2, v2, cov, hbr, dv, ep, pc_floor=1e-12)
    ex = sweep(r1, v1, r2, v2, cov, hbr, dv, ep, pc_floor=0.0)
    below = fl.pc_below_floor
    assert below.any() and (~below).any() and not ex.pc_below_floor.any()
    assert np.all(ex.pc[below] < 1e-12) and np.all(fl.pc[below] == 0.0)
    assert np.array_equal(fl.pc[~below], ex.pc[~below])


def test_plane_axes_are_the_encounter_basis(eccentric):
    r1, v1, r2, v2, _, _ = eccentric
    rng = np.random.default_rng(1)
    r1s = r1 + rng.normal(0, 1e3, (50, 3))
    v1s = v1 + rng.normal(0, 1.0, (50, 3))
    x, y = plane_axes(r1s, v1s, r2, v2)
    basis = encounter_basis(r1s, v1s, np.broadcast_to(r2, r1s.shape), np.broadcast_to(v2, v1s.shape))
    assert np.allclose(x, basis[:, 0], atol=1e-12) and np.allclose(y, basis[:, 1], atol=1e-12)


# ----------------------------------------------------------------------------- sign conventions


def test_intrack_sign_and_sma(case):
    """A posigrade burn k whole orbits before TCA: the primary falls behind by 3·Δv·Δt (CW secular
    term, exact at whole orbits), so secondary − primary grows by that along T, less its component
    along the relative velocity (new TCA); ΔSMA = 2aΔv/v (Aida eq. 8)."""
    r1, v1, r2, v2, cov, hbr = case
    p = float(orbit_period(r1, v1))
    offs = np.array([4 * p, 10 * p])
    s = sweep(r1, v1, r2, v2, cov, hbr, [0.0, 0.01], offs)
    m = rtn_basis(r1, v1)
    z = m @ (v2 - v1)
    z /= np.linalg.norm(z)
    for k, off in enumerate(offs):
        delta = np.array([0.0, -3 * 0.01 * off, 0.0])  # the primary's displacement (RTN)
        expected = -(delta - (delta @ z) * z)
        change = s.miss_rtn_m[k, 1] - s.miss_rtn_m[k, 0]
        assert np.linalg.norm(change - expected) < 0.01 * np.linalg.norm(delta)
        assert change[1] > 0
    a = 1.0 / (2 / np.linalg.norm(r1) - v1 @ v1 / MU_EARTH)
    assert np.allclose(s.delta_sma_m[:, 1], 2 * 0.01 * a / np.linalg.norm(v1), rtol=2e-3)
    assert np.all(s.delta_sma_m[:, 1] > 0)


@pytest.mark.parametrize("direction,cw", [("radial", (1.0, -2.0, 0.0)), ("crosstrack", (0.0, 0.0, 1.0))])
def test_radial_and_crosstrack_signs(case, direction, cw):
    """CW a quarter orbit after +Δv radial (outward): the primary is +Δv/ω up and 2Δv/ω behind;
    after +Δv cross-track (along h): +Δv/ω along N.  At the new TCA the miss (secondary − primary)
    changes by minus that displacement with its component along the relative velocity removed."""
    r1, v1, r2, v2, cov, hbr = case
    p = float(orbit_period(r1, v1))
    s = sweep(r1, v1, r2, v2, cov, hbr, [0.0, 0.01], [p / 4], direction)
    change = s.miss_rtn_m[0, 1] - s.miss_rtn_m[0, 0]
    m = rtn_basis(r1, v1)
    z = m @ (v2 - v1)
    z /= np.linalg.norm(z)
    delta = 0.01 * p / (2 * np.pi) * np.asarray(cw)
    expected = -(delta - (delta @ z) * z)
    assert np.linalg.norm(change - expected) < 0.03 * np.linalg.norm(delta)


def test_bplane_flags_large_dv_far_back(case):
    r1, v1, r2, v2, cov, hbr = case
    p = float(orbit_period(r1, v1))
    s = sweep(r1, v1, r2, v2, cov, hbr, [-0.1, -0.01, 0.01, 0.1], [0.5 * p, 1.5 * p, 6 * p])
    assert not s.bplane_flag[:2, 1:3].any()  # GSOC nominal: ≤ 2 cm/s, 0.5-1.5 orbits (Aida §3.4)
    assert s.bplane_flag[2, [0, 3]].all()
    assert np.all(s.bplane_error_m[2, [0, 3]] > s.bplane_error_m[0, [1, 2]])


def test_bad_inputs_are_geometry_errors(case):
    r1, v1, r2, v2, cov, hbr = case
    with pytest.raises(GeometryError):
        sweep(r1, v1, r2, v2, cov, hbr, [0.01], [-10.0])
    with pytest.raises(GeometryError):
        sweep(r1, v1, r2, v2, cov, hbr, [0.01], [10.0], "sideways")
    with pytest.raises(GeometryError):
        sweep(r1, v1, r2, v1, cov, hbr, [0.01], [10.0])
    with pytest.raises(GeometryError):
        sweep(r1, v1, r2, v2, cov, -1.0, [0.01], [10.0])


# ----------------------------------------------------------------------------- sizing


@pytest.fixture(scope="module")
def sized(case):
    r1, v1, r2, v2, cov, hbr = case
    c = Conjunction.make(r1, v1, r2, v2, cov, hbr)
    p = float(orbit_period(r1, v1))
    ep = np.array([p, 3 * p, 4 * p, 6 * p, 9 * p])
    dv = np.linspace(-0.02, 0.02, 41)
    s = sweep(r1, v1, r2, v2, cov, hbr, dv, ep)
    md = min_dv_for_target(c, ep, dv, s.pc, s.miss_distance_m, target_pc=1e-6)
    return c, ep, dv, s, md


def test_min_dv_reaches_the_target(sized):
    c, ep, dv, s, md = sized
    found = np.isfinite(md.best_mps)
    assert found[1:].all() and not found[0]  # one orbit: not within ±2 cm/s
    b = burn_states(c, ep[found])
    out = evaluate_options(c, ep[found], md.best_mps[found])
    assert np.all(out.pc[:, 0] <= 1e-6)
    shy = evaluate_options(c, ep[found], 0.999 * md.best_mps[found])
    assert np.all(shy.pc[:, 0] > 1e-6)
    assert b.r.shape == (found.sum(), 3)
    # the grid agrees: no grid point with smaller |Δv| on the same side meets the target
    for k in np.flatnonzero(found):
        side = np.sign(md.best_mps[k]) * dv > 0
        smaller = side & (np.abs(dv) < abs(md.best_mps[k]))
        assert np.all(s.pc[k, smaller] > 1e-6)


def test_min_dv_for_miss_target(sized):
    c, ep, dv, s, md = sized
    mm = min_dv_for_target(c, ep, dv, s.pc, s.miss_distance_m, target_pc=None, target_miss_m=2000.0)
    ok = np.isfinite(mm.best_mps)
    assert ok.any()
    assert np.all(mm.miss_at_best_m[ok] >= 2000.0 - 1e-6)
    assert np.all(mm.miss_at_best_m[ok] < 2000.0 + 1.0)


def test_chan_intrack_sizing_against_sweep(sized):
    """At whole orbits (CW periodic terms vanish) Chan eqs. 4–5 match the propagated sizing."""
    c, ep, dv, s, md = sized
    ch = chan_intrack(c, ep, 1e-6)
    k = np.isfinite(md.dv_plus_mps) & np.isfinite(md.dv_minus_mps)
    assert k.sum() >= 3
    assert np.allclose(ch.dv_mps[k, 1], md.dv_plus_mps[k], rtol=0.01)
    assert np.allclose(-ch.dv_mps[k, 0], md.dv_minus_mps[k], rtol=0.01)


def test_general_direction_not_worse_than_intrack(sized):
    c, ep, dv, s, md = sized
    gd = general_direction(c, ep, 1e-6)
    k = np.isfinite(md.best_mps)
    assert np.all(gd.dv_norm_mps[k] <= np.abs(md.best_mps[k]) * (1 + 1e-6))
    assert np.all(gd.pc[k] <= 1e-6)
    # the general burn at one orbit reaches the target with < 2.5 cm/s where in-track can't in 2
    assert np.isfinite(gd.dv_norm_mps[0]) and gd.pc[0] <= 1e-6
    # Chan eq. 26 alone is first order (it is then re-linearised and refined): finite, positive
    assert np.all(np.isfinite(gd.dv_norm_eq26_mps) & (gd.dv_norm_eq26_mps > 0))


def test_radial_option_against_aida_eq9(case):
    r1, v1, r2, v2, cov, hbr = case
    c = Conjunction.make(r1, v1, r2, v2, cov, hbr)
    ro = radial_option(c, 0.01, 6 * 3600.0)
    assert list(ro.half_orbits[:3]) == [1, 3, 5]
    assert np.allclose(ro.propagated_radial_m, ro.predicted_radial_m, rtol=0.01)


# ----------------------------------------------------------------------------- CLI


def test_parse_range():
    from rmm.cli.maneuver import parse_range

    assert parse_range("0:6h:1min", time=True).size == 361
    ep = parse_range("30s:2min:30", time=True)
    assert ep.tolist() == [30.0, 60.0, 90.0, 120.0]
    dv = parse_range("-0.02:0.02:0.001")
    assert dv.size == 41 and dv[0] == -0.02 and dv[-1] == 0.02 and 0.0 in dv
    assert parse_range("0.01:0.01:1").tolist() == [0.01]
    for bad in ("1:2", "a:1:1", "0:1:0", "2:1:1", "0:10:3", "0:1:-1", "nan:1:1"):
        with pytest.raises(ConfigError):
            parse_range(bad)
    for bad in ("-1min:1h:1min", "0:5d:1h", "0:1x:1"):
        with pytest.raises(ConfigError):
            parse_range(bad, time=True)


@pytest.fixture()
def cdm_file(tmp_path, case):
    r1, v1, r2, v2, _, _ = case
    return write_cdm(tmp_path / "event.kvn", r1, v1, r2, v2)


def test_cli_json_shape(cdm_file, tmp_path):
    res = runner.invoke(app, ["maneuver", str(cdm_file), "--dv", "-0.02:0.02:0.01", "--epochs",
                              "0:3h:30min", "--json", "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["dv_mps"] == [-0.02, -0.01, 0.0, 0.01, 0.02]
    assert d["epoch_offsets_s"] == [0.0, 1800.0, 3600.0, 5400.0, 7200.0, 9000.0, 10800.0]
    assert np.asarray(d["pc"]).shape == (7, 5) and np.asarray(d["miss_distance_m"]).shape == (7, 5)
    assert d["direction"] == "intrack" and d["hbr_m"] == 10.0
    assert len(d["recommendations"]) == 4
    for r in d["recommendations"]:
        assert {"epoch_offset_s", "dv_mps", "pc", "miss_distance_m", "delta_sma_m"} <= set(r)
    assert len(d["min_dv_for_target"]) == 7
    for e in d["min_dv_for_target"]:
        assert e is None or (e["dv_abs_mps"] >= 0 and e["sign"] in (1, -1))
    assert isinstance(d["flags"], list)
    grid = np.load(tmp_path / "out" / "maneuver_grid.npz")
    assert grid["pc"].shape == (7, 5)
    np.testing.assert_allclose(grid["pc"], d["pc"], rtol=1e-12)
    csv = (tmp_path / "out" / "maneuver_grid.csv").read_text().splitlines()
    assert csv[0].startswith("epoch_offset_s,dv_mps,pc,") and len(csv) == 1 + 35


def test_cli_text_and_partner(cdm_file, tmp_path, case):
    r1, v1, r2, v2, _, _ = case
    # the partner 300 m behind along-track (TanDEM-X style), same secondary
    that = np.cross(np.cross(r1, v1), r1)
    that /= np.linalg.norm(that)
    partner = write_cdm(tmp_path / "partner.kvn", r1 - 300.0 * that, v1, r2, v2)
    res = runner.invoke(app, ["maneuver", str(cdm_file), "--epochs", "0:2h:10min", "--partner",
                              str(partner)])
    assert res.exit_code == 0, res.output
    assert "Recommended options" in res.stdout and "Formation partner" in res.stdout
    res = runner.invoke(app, ["maneuver", str(cdm_file), "--epochs", "0:2h:10min", "--json",
                              "--partner", str(partner)])
    d = json.loads(res.stdout)
    f = d["formation"]
    assert len(f["options"]) == 4
    assert abs(f["miss_distance_no_maneuver_m"] - np.linalg.norm(r2 - r1 + 300.0 * that)) < 300
    for opt, rec in zip(f["options"], d["recommendations"], strict=True):
        assert (opt["epoch_offset_s"], opt["dv_mps"]) == (rec["epoch_offset_s"], rec["dv_mps"])
        assert 0.0 <= opt["pc"] <= 1.0 and opt["pc"] != f["pc_no_maneuver"]


@pytest.mark.parametrize("args,msg", [
    (["--dv", "0:1"], "--dv"), (["--epochs", "0:6d:1h"], "--epochs"), (["--dv", "1:0:0.1"], "MAX"),
    (["--direction", "up"], "--direction"), (["--target-pc", "2"], "--target-pc")])
def test_cli_bad_options_exit_2(cdm_file, args, msg):
    res = runner.invoke(app, ["maneuver", str(cdm_file), *args])
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0]


def test_cli_config_ground_track_and_miss_target(cdm_file, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[maneuver]\nground_track = true\ntarget_miss_m = 1000.0\noptions_mps = [0.01]\n")
    res = runner.invoke(app, ["maneuver", str(cdm_file), "--epochs", "0:6h:30min", "--json",
                              "--config", str(cfg)])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    (rec,) = d["recommendations"]
    assert rec["ground_track_error_m"] < -3200.0 and rec["ground_track_t_max_s"] > 0
    assert d["target_miss_m"] == 1000.0 and d["target_pc"] is None
    hits = [e for e in d["min_dv_for_target"] if e is not None]
    assert hits and all(e["miss_distance_m"] >= 1000.0 - 1e-6 for e in hits)
    text = runner.invoke(app, ["maneuver", str(cdm_file), "--epochs", "0:6h:30min", "--config",
                               str(cfg)])
    assert "ground-track m" in text.stdout


@pytest.mark.parametrize("name", ["leo_high_pc", "formation_pair"])
def test_cli_on_fixture_matches_assess(name):
    """Δv = 0 through rmm maneuver equals rmm assess's Pc and miss for the same CDM."""
    from rmm.assess import assess_file
    from rmm.config import Settings

    path = ROOT / "fixtures" / "cdm" / f"{name}.kvn"
    if not path.exists():
        pytest.skip(f"{path} not present")
    a = assess_file(path, Settings())
    res = runner.invoke(app, ["maneuver", str(path), "--dv", "-0.01:0.01:0.01", "--epochs",
                              "0:1h:30min", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["pc_no_maneuver"] == pytest.approx(a.pc.foster, rel=1e-6)
    assert d["miss_distance_no_maneuver_m"] == pytest.approx(a.miss_distance_m, abs=1e-3)
    assert d["hbr_m"] == a.hbr_m


def test_cli_missing_file_exit_2(tmp_path):
    res = runner.invoke(app, ["maneuver", str(tmp_path / "nope.kvn")])
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1
