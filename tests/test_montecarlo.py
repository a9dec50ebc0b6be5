"""rmm.risk.montecarlo against independent computations: a 2-D B-plane Pc by scipy dblquad,
brute-force dense-grid minimum distances, scipy's exact binomial interval and binomial coverage."""

from __future__ import annotations

import numpy as np
import pytest

from rmm.constants import MU_EARTH
from rmm.errors import CovarianceError, GeometryError
from rmm.geometry.kepler import propagate
from rmm.risk.montecarlo import clopper_pearson, min_distance, montecarlo_pc, sampling_factor
from support.mc_cases import cartesian_samples as _samples
from support.mc_cases import formation_leo as _formation_leo
from support.mc_cases import geo_slow as _geo_slow
from support.mc_cases import leo_crossing as _fast_leo

MU = MU_EARTH


def _pc2d_dblquad(r1, v1, c1, r2, v2, c2, hbr):
    """Independent 2-D Pc: the combined position Gaussian projected on the plane normal to the
    relative velocity, integrated over the HBR disk with scipy dblquad."""
    from scipy.integrate import dblquad

    z = (v2 - v1) / np.linalg.norm(v2 - v1)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    b = np.stack([x, y])
    miss = b @ (r2 - r1)
    cov = b @ (c1[:3, :3] + c2[:3, :3]) @ b.T
    inv = np.linalg.inv(cov)
    norm = 1.0 / (2 * np.pi * np.sqrt(np.linalg.det(cov)))

    def dens(yy, xx):
        d = np.array([xx, yy]) - miss
        return norm * np.exp(-0.5 * d @ inv @ d)

    val, _ = dblquad(dens, -hbr, hbr, lambda xx: -np.sqrt(hbr**2 - xx**2),
                     lambda xx: np.sqrt(hbr**2 - xx**2), epsabs=1e-12, epsrel=1e-9)
    return val


@pytest.mark.parametrize("sampling", ["equinoctial", "cartesian"])
def test_fast_encounter_interval_contains_dblquad_pc(sampling):
    # compact covariances (50-300 m): the curvature of the in-track spread is negligible and both
    # samplings give the straight-line 2-D Pc
    case = _fast_leo()
    ref = _pc2d_dblquad(*case, hbr=10.0)
    assert 1e-3 < ref < 1e-2
    res = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=400_000, seed=11,
                        sampling=sampling)
    assert res.sampling == sampling
    assert res.samples == 400_000 and res.hits == round(res.estimate * res.samples)
    assert res.ci95 == clopper_pearson(res.hits, res.samples)
    # checked with the 99.9 % interval: a fixed seed makes the 95 % one fail 1 run in 20 even
    # for an unbiased estimator; 99.9 % still catches a bias of ~10 % at ~1000 hits
    lo, hi = clopper_pearson(res.hits, res.samples, 0.999)
    assert lo <= ref <= hi, (ref, res)
    assert res.slow_path_pairs == 0
    assert res.cov_repaired == (False, False)


@pytest.mark.parametrize("sampling", ["equinoctial", "cartesian"])
def test_reproducible_with_seed_and_batch_size_invariant(sampling):
    case = _fast_leo(miss=(5.0, 5.0))
    kw = dict(hbr=10.0, window=(-2.0, 2.0), n_samples=60_000, sampling=sampling)
    a = montecarlo_pc(*case, seed=5, **kw)
    b = montecarlo_pc(*case, seed=5, batch=777, workers=1, **kw)
    c = montecarlo_pc(*case, seed=6, **kw)
    w = montecarlo_pc(*case, seed=5, workers=3, **kw)
    assert a.hits == b.hits == w.hits and a.min_distance_min == b.min_distance_min
    assert w.min_distance_min == a.min_distance_min
    assert a.seed == 5 and a.hits > 50
    assert c.hits != a.hits or c.min_distance_min != a.min_distance_min
    d = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=1000, seed=None,
                      sampling=sampling)
    e = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=1000, seed=d.seed,
                      sampling=sampling)
    assert d.hits == e.hits and d.min_distance_min == e.min_distance_min


def test_clopper_pearson_against_scipy_and_coverage():
    from scipy.stats import binomtest

    for k, n in [(0, 100), (1, 100), (37, 1000), (999, 1000), (1000, 1000), (5, 10**7)]:
        ref = binomtest(k, n).proportion_ci(0.95, method="exact")
        lo, hi = clopper_pearson(k, n)
        assert lo == pytest.approx(ref.low, rel=1e-6, abs=1e-300)   # binomtest root-finds
        assert hi == pytest.approx(ref.high, rel=1e-6)
    rng = np.random.default_rng(1)
    for p, n in [(0.003, 2000), (0.05, 400)]:
        ks = rng.binomial(n, p, size=3000)
        cover = np.mean([clopper_pearson(int(k), n)[0] <= p <= clopper_pearson(int(k), n)[1]
                         for k in ks])
        assert 0.94 <= cover <= 0.995, (p, n, cover)


def _brute_min(r1, v1, r2, v2, window, n_grid):
    """Dense-grid minimum of |r2 - r1| by Kepler propagation, polished by bounded Brent search
    (scipy.optimize.minimize_scalar) around the best grid point."""
    from scipy.optimize import minimize_scalar

    tg = np.linspace(window[0], window[1], n_grid)
    ra, _ = propagate(r1, v1, tg[:, None])
    rb, _ = propagate(r2, v2, tg[:, None])
    dg = np.linalg.norm(rb - ra, axis=-1)
    k = np.argmin(dg, axis=0)
    out = dg[k, np.arange(r1.shape[0])]
    h = tg[1] - tg[0]
    for j in range(r1.shape[0]):
        lo = max(window[0], tg[k[j]] - h)
        hi = min(window[1], tg[k[j]] + h)

        def dist(t, j=j):
            return float(np.linalg.norm(propagate(r2[j], v2[j], t)[0] - propagate(r1[j], v1[j],
                                                                                   t)[0]))

        res = minimize_scalar(dist, bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-9 * max(1.0, hi - lo)})
        out[j] = min(out[j], res.fun)
    return out


@pytest.mark.parametrize("kind", ["fast", "fast_offset_window", "geo_slow", "formation"])
def test_min_distance_against_dense_grid(kind):
    if kind == "geo_slow":
        case, window, n_grid, hbr = _geo_slow(), (-7200.0, 7200.0), 4001, 20.0
    elif kind == "formation":        # two orbits: several local minima of the distance
        case, window, n_grid, hbr = _formation_leo(), (-5800.0, 5800.0), 8001, 20.0
    elif kind == "fast":
        case, window, n_grid, hbr = _fast_leo(), (-2.0, 2.0), 4001, 10.0
    else:       # the closest approach lies before the window: the minimum is at its edge
        case, window, n_grid, hbr = _fast_leo(), (0.05, 3.0), 4001, 10.0
    s = _samples(case, 60, seed=2)
    d = min_distance(*s, window, hbr=hbr)
    ref = _brute_min(*s, window, n_grid)
    # d is a distance at some time in the window, so d >= true min: it must not exceed the
    # brute-force minimum (a missed local minimum would) and must be close to it
    assert np.all(d <= ref + 1e-4), np.max(d - ref)
    assert np.all(d >= ref - 1e-3), np.min(d - ref)


def test_slow_geo_encounter_runs_and_classifies_like_brute_force():
    case = _geo_slow()
    res = montecarlo_pc(*case, hbr=20.0, window=(-7200.0, 7200.0), n_samples=10_000, seed=3)
    assert res.slow_path_pairs == res.samples
    assert 0.005 < res.estimate < 0.1
    assert res.ci95[0] < res.estimate < res.ci95[1]
    # the same hit decisions as the brute-force search on a sample subset with hits
    s = _samples(case, 160, seed=9)
    d = min_distance(*s, (-7200.0, 7200.0), hbr=20.0)
    ref = _brute_min(*s, (-7200.0, 7200.0), 2001)
    near = np.abs(ref - 20.0) > 1e-3
    assert np.array_equal((d < 20.0)[near], (ref < 20.0)[near])
    assert np.count_nonzero(ref < 20.0) > 0


def test_grid_path_agrees_with_certified_path():
    # a +-900 s window fails the convexity certificate in LEO (grid path with the Lipschitz
    # check); the +-2 s window passes it; every closest approach is within +-0.1 s of TCA here,
    # so both must find the same hits on the same samples
    case = _fast_leo(miss=(5.0, 5.0), sig=(10.0, 40.0, 10.0))
    a = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=6000, seed=4)
    b = montecarlo_pc(*case, hbr=10.0, window=(-900.0, 900.0), n_samples=6000, seed=4)
    assert a.slow_path_pairs == 0 and b.slow_path_pairs == 6000
    assert a.hits == b.hits > 100
    assert b.min_distance_min == pytest.approx(a.min_distance_min, abs=1e-4)


@pytest.mark.parametrize("sampling", ["equinoctial", "cartesian"])
def test_zero_covariance_is_a_point_and_npd_is_repaired(sampling):
    r1, v1, c1, r2, v2, c2 = _fast_leo(miss=(3.0, 4.0))
    z = np.zeros((6, 6))
    kw = dict(n_samples=500, seed=1, sampling=sampling)
    hit = montecarlo_pc(r1, v1, z, r2, v2, z, hbr=10.0, window=(-1.0, 1.0), **kw)
    assert hit.hits == 500 and hit.ci95[1] == 1.0
    assert hit.min_distance_min == pytest.approx(5.0, abs=1e-3)
    miss = montecarlo_pc(r1, v1, z, r2, v2, z, hbr=4.0, window=(-1.0, 1.0), **kw)
    assert miss.hits == 0 and miss.ci95[0] == 0.0
    bad = c1.copy()
    bad[0, 1] = bad[1, 0] = 1.5 * np.sqrt(bad[0, 0] * bad[1, 1])     # correlation 1.5
    res = montecarlo_pc(r1, v1, bad, r2, v2, c2, hbr=10.0, window=(-2.0, 2.0), n_samples=2000,
                        seed=1, sampling=sampling)
    assert res.cov_repaired == (True, False) and res.cov_min_eig[0] < 0
    f, rep, _ = sampling_factor(bad, "x")
    assert rep and np.all(np.linalg.eigvalsh(f @ f.T) > -1e-9 * np.max(bad))


def test_bad_inputs_are_rmm_errors():
    r1, v1, c1, r2, v2, c2 = _fast_leo()
    ok = dict(hbr=10.0, window=(-1.0, 1.0), n_samples=10, seed=1)
    asym = c1.copy()
    asym[0, 1] = 1.0
    for cov in (c1[:3, :3], asym, c1 * np.nan, -c1):
        with pytest.raises(CovarianceError):
            montecarlo_pc(r1, v1, cov, r2, v2, c2, **ok)
    for kw in (dict(hbr=0.0), dict(hbr=-1.0), dict(window=(1.0, -1.0)), dict(n_samples=0)):
        with pytest.raises(GeometryError):
            montecarlo_pc(r1, v1, c1, r2, v2, c2, **{**ok, **kw})
    with pytest.raises(GeometryError, match="hyperbolic"):
        montecarlo_pc(r1, v1 * 1.5, c1, r2, v2, c2, **ok)


@pytest.mark.slow
def test_fast_encounter_large_sample():
    case = _fast_leo(miss=(60.0, -20.0), sig=(80.0, 300.0, 60.0))
    ref = _pc2d_dblquad(*case, hbr=15.0)
    res = montecarlo_pc(*case, hbr=15.0, window=(-3.0, 3.0), n_samples=1_500_000, seed=21)
    lo, hi = clopper_pearson(res.hits, res.samples, 0.999)
    assert lo <= ref <= hi, (ref, res)
    assert abs(res.estimate / ref - 1) < 0.1
