"""nc3d against independent references: a plain two-body Monte Carlo (samples propagated with
rmm.geometry.kepler, minimum distance along the sampled relative paths), the straight-line 2-D Pc by scipy
dblquad on fast encounters, and finite-difference (sampled) covariance propagation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rmm.geometry.kepler import propagate
from rmm.risk.nc3d_cartesian import _Event, nc3d, sphere_rate
from support.nc3d_reference import (
    CASES,
    case,
    clopper_pearson,
    montecarlo_entries,
    montecarlo_hits,
    pc2d_reference,
)


def run(c, **kw):
    return nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"], **kw)


@pytest.mark.parametrize("name", CASES)
def test_nc3d_inside_montecarlo_99(name):
    c = case(name)
    res = run(c)
    n = 100_000 if name == "geo" else 150_000
    hits = montecarlo_hits(c, n, seed=20260 + CASES.index(name))
    lo, hi = clopper_pearson(hits, n, 0.99)
    assert res.nc >= 1e-4 and hits > 100, (name, res.nc, hits)
    assert lo <= res.nc <= hi, f"{name}: nc3d {res.nc:.5g} outside MC 99% [{lo:.5g}, {hi:.5g}] ({hits}/{n})"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["slow_shallow"])
def test_nc3d_inside_montecarlo_99_large(name):
    c = case(name)
    res = run(c)
    n = 500_000
    hits = montecarlo_hits(c, n, seed=7 + CASES.index(name))
    lo, hi = clopper_pearson(hits, n, 0.99)
    assert lo <= res.nc <= hi, f"{name}: nc3d {res.nc:.5g} outside MC 99% [{lo:.5g}, {hi:.5g}] ({hits}/{n})"


@pytest.mark.parametrize("name", ["fast_head_on", "fast_crossing"])
@pytest.mark.parametrize("hbr", [0.2, 5.0, 20.0, 150.0, 600.0])
def test_fast_nc3d_matches_2d_dblquad(name, hbr):
    """Fast, short encounters: curvilinear Nc equals the straight-line 2-D Pc (within 1 %; the
    quadratures give ~1e-6). HBR from 1e-2 σ to ~10 σ covers both sphere-quadrature branches."""
    c = case(name)
    res = nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], hbr)
    ref = pc2d_reference(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], hbr)
    assert res.nc == pytest.approx(ref, rel=1e-2)
    assert res.nc == pytest.approx(ref, rel=1e-3)   # what the method actually delivers here


def test_static_sphere_flux_limits():
    """Deterministic velocity: the flux through a small sphere in a wide cloud is p(0)·πR²|u|, and a
    sphere far larger than the cloud, cloud on its surface moving inward, gets flux ½·|u_n|."""
    cov = np.zeros((1, 6, 6))
    cov[0, :3, :3] = np.diag([300.0**2, 200.0**2, 1000.0**2])
    cov[0, 3:, 3:] = np.eye(3) * 1e-12
    u = np.array([[3.0, -4.0, 12.0]])
    speed = 13.0
    R = 0.5
    got = sphere_rate(np.zeros((1, 3)), u, cov, R, (12, 16))
    p0 = 1 / np.sqrt((2 * np.pi) ** 3 * 300.0**2 * 200.0**2 * 1000.0**2)
    assert got[0] == pytest.approx(p0 * np.pi * R**2 * speed, rel=1e-6)
    # big sphere: a thin cloud (σ = 1 m) centred on the surface point R ẑ, moving along −ẑ at 7 m/s
    cov = np.zeros((1, 6, 6))
    cov[0, :3, :3] = np.eye(3)
    cov[0, 3:, 3:] = np.eye(3) * 1e-12
    R = 1000.0
    got = sphere_rate(np.array([[0.0, 0.0, R]]), np.array([[0.0, 0.0, -7.0]]), cov, R, (36, 64))
    # flat-surface limit: half the cloud is outside, the crossing flux is p-mass density × speed:
    # ∫ N(z; 0, 1) at z = 0 → 1/√(2π), times 7 m/s (curvature correction O(σ/R) = 1e-3)
    assert got[0] == pytest.approx(7.0 / np.sqrt(2 * np.pi), rel=3e-3)


@pytest.mark.parametrize("name", ["slow_shallow", "geo"])
def test_covariance_propagation_against_sampled_states(name):
    """C(t) = Φ₁C₁Φ₁ᵀ + Φ₂C₂Φ₂ᵀ (the relative covariance nc3d uses) against the sample covariance
    of relative states from 200 000 perturbed state pairs propagated by two-body motion."""
    c = case(name)
    ev = _Event(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"], 3.986004418e14)
    t = np.array([c["grid"][0], 0.37 * c["grid"][-1], c["grid"][-1]])
    rho, u, cov = ev.moments(t)
    rng = np.random.default_rng(11)
    n = 200_000
    x1 = np.concatenate([c["r1"], c["v1"]]) + rng.standard_normal((n, 6)) @ np.linalg.cholesky(c["c1"]).T
    x2 = np.concatenate([c["r2"], c["v2"]]) + rng.standard_normal((n, 6)) @ np.linalg.cholesky(c["c2"]).T
    for k, tk in enumerate(t):
        ra, va = propagate(x1[:, :3], x1[:, 3:], np.full(n, tk))
        rb, vb = propagate(x2[:, :3], x2[:, 3:], np.full(n, tk))
        rel = np.concatenate([rb - ra, vb - va], axis=1)
        sample = np.cov(rel, rowvar=False)
        scale = np.sqrt(np.outer(np.diag(cov[k]), np.diag(cov[k])))
        # sampling error of a covariance element ~ sqrt(2/n) · scale ≈ 0.3 %; allow 2 %
        np.testing.assert_array_less(np.abs(sample - cov[k]), 0.02 * scale)
        mean = rel.mean(axis=0)
        spread = np.sqrt(np.trace(cov[k, :3, :3]))
        np.testing.assert_allclose(mean[:3], rho[k], atol=0.02 * spread)


def test_window_and_rate_curve_reported():
    c = case("fast_head_on")
    res = run(c)
    lo, hi = res.window
    assert lo < 0 < hi
    assert np.all(np.diff(res.t) >= 0) and res.t[0] >= lo and res.t[-1] <= hi
    # the rate curve integrates to nc (trapezoid on the nodes, loose)
    assert np.trapezoid(res.rate, res.t) == pytest.approx(res.nc, rel=1e-2)
    assert res.pc == pytest.approx(-np.expm1(-res.nc))
    # widening the window changes nothing (the automatic one holds the whole encounter)
    wide = run(c, window=(3 * lo, 3 * hi))
    assert wide.nc == pytest.approx(res.nc, rel=1e-5)
    # a given window 10⁴ times wider than the rate peak still finds and resolves it
    very_wide = run(c, window=(-3000.0, 3000.0))
    assert very_wide.nc == pytest.approx(res.nc, rel=1e-5)


def test_npd_covariance_repaired_and_reported():
    c = case("fast_head_on")
    bad = c["c2"].copy()
    bad[0, 3] = bad[3, 0] = 2.0 * np.sqrt(bad[0, 0] * bad[3, 3])   # correlation 2: not PSD
    res = nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], bad, c["hbr"])
    assert res.cov_repaired == (False, True) and np.isfinite(res.nc) and res.nc > 0
    assert run(c).cov_repaired == (False, False)


def test_batch_matches_single():
    cs = [case(n) for n in ("fast_head_on", "slow_shallow")]
    stack = {k: np.stack([c[k] for c in cs]) for k in ("r1", "v1", "c1", "r2", "v2", "c2", "hbr")}
    res = nc3d(stack["r1"], stack["v1"], stack["c1"], stack["r2"], stack["v2"], stack["c2"], stack["hbr"])
    for i, c in enumerate(cs):
        assert res.nc[i] == pytest.approx(run(c).nc, rel=1e-12)


@pytest.mark.slow
def test_slow_formation_nc3d_counts_entries_where_2d_fails():
    """5 cm/s formation pair: the encounter spans the whole orbit and the 2-D Pc is ~16 % low.
    nc3d (expected number of entries over ±P/2) against a Monte Carlo count of entries."""
    c = case("formation_slow")
    res = run(c)
    foster_like = pc2d_reference(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"])
    mean, se = montecarlo_entries(c, 40_000, seed=5, window=np.linspace(*res.window, 60))
    print(f"formation_slow: nc3d {res.nc:.5f}, MC entries {mean:.5f} ± {se:.5f}, 2-D {foster_like:.5f}")
    assert abs(res.nc - mean) <= 2.58 * se, (res.nc, mean, se)
    assert abs(foster_like - mean) > 5 * se           # the straight-line value is clearly off


FIXTURES = Path(__file__).parents[1] / "fixtures" / "cdm"


def _fixture_mc(stem, n, points, seed):
    from support.nc3d_reference import fixture_case

    path = FIXTURES / f"{stem}.kvn"
    if not path.exists():
        pytest.skip(f"{path} not present")
    c = fixture_case(path)
    res = run(c)
    lo, hi = res.window
    pad = 0.25 * (hi - lo)
    c["grid"] = np.linspace(lo - pad, hi + pad, points)   # the MC looks wider than nc3d does
    hits = montecarlo_hits(c, n, seed=seed)
    ci = clopper_pearson(hits, n, 0.99)
    print(f"{stem}: nc3d {res.nc:.4e}, MC {hits}/{n} = {hits / n:.4e}, 99% [{ci[0]:.4e}, {ci[1]:.4e}]")
    return res, hits, ci


def test_fixture_leo_high_pc_nc3d_inside_montecarlo_99():
    res, hits, (lo, hi) = _fixture_mc("leo_high_pc", 200_000, 9, seed=31)
    assert lo <= res.nc <= hi


@pytest.mark.slow
@pytest.mark.parametrize("stem, n, points", [
    ("leo_head_on", 400_000, 9), ("formation_pair", 250_000, 20), ("geo_slow", 200_000, 16),
])
def test_fixture_nc3d_inside_montecarlo_99(stem, n, points):
    res, hits, (lo, hi) = _fixture_mc(stem, n, points, seed=41)
    assert lo <= res.nc <= hi


def _adaptive_only(monkeypatch):
    import rmm.risk.nc3d_cartesian as mod

    monkeypatch.setattr(mod, "_compact", lambda *a: False)


@pytest.mark.parametrize("name, rule, evals", [
    ("fast_crossing", "gauss", 20),          # σ_min > 3R: a wide cloud
    ("fast_head_on", "legendre", 50),
    ("fast_crossing", "legendre", 50),
])
def test_pulse_rule_matches_tight_adaptive_reference(name, rule, evals, monkeypatch):
    """The fixed pulse rules for compact encounters (the 8/12-node Gaussian-pulse rule of wide
    clouds, and the 20/30-node Gauss–Legendre rule) against the adaptive G7/K15 integration of
    the same rate at rtol = 1e-11 (an independent rule, far tighter)."""
    import rmm.risk.nc3d_cartesian as mod

    c = case(name)
    if rule == "legendre":
        monkeypatch.setattr(mod, "_WIDE_CLOUD", np.inf)          # no Gaussian-pulse rule
    fast = run(c)
    assert fast.n_rate_evals == evals                   # that pulse rule was used
    assert fast.error <= 1e-7 * fast.nc
    _adaptive_only(monkeypatch)
    ref = nc3d(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"], rtol=1e-11)
    assert ref.n_rate_evals > 50
    assert fast.nc == pytest.approx(ref.nc, rel=1e-9)
    # the peak time (log-parabola vertex) lies within a few percent of the window of the peak
    # found by a dense scan of the rate
    ev = mod._Event(c["r1"], c["v1"], c["c1"], c["r2"], c["v2"], c["c2"], c["hbr"], mod.MU_EARTH)
    t = np.linspace(*fast.window, 2001)
    dense = mod.rate_at(ev, t, mod._sphere_counts(ev, *fast.window))
    span = fast.window[1] - fast.window[0]
    assert abs(fast.rate_peak_time - t[np.argmax(dense)]) < 0.02 * span


def test_pulse_rule_rejected_falls_back_to_adaptive(monkeypatch):
    """A pulse estimate that fails its error check must not be returned: the adaptive result is."""
    import rmm.risk.nc3d_cartesian as mod

    c = case("fast_head_on")
    monkeypatch.setattr(mod, "_PULSE_ACCEPT", 0.0)      # never accept
    res = run(c)
    assert res.n_rate_evals > 50 + 15                   # rejected pulse + adaptive panels
    _adaptive_only(monkeypatch)
    assert res.nc == run(c).nc
