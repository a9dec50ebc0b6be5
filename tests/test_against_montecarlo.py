"""2-D Pc checks against plain sampling of the same 2-D integral (random points from the 2x2
Gaussian, counted inside the circle) with Clopper-Pearson 99 % intervals; plus the properties of
chan / alfano_max / frisbee_max / repair_cov2 that follow from their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rmm.errors import CovarianceError, GeometryError
from rmm.risk import alfano_max, chan, foster, frisbee_max, repair_cov2
from rmm.risk.maxpc import l2, pc_max_small_hbr, pc_small_hbr
from rmm.risk.pc2d import invalid_reason, negative_variance
from support.pc2d_reference import rotated_encounter


def _cov(s1, s2, ang):
    c, s = math.cos(ang), math.sin(ang)
    u = np.array([[c, -s], [s, c]])
    m = u @ np.diag([s1 * s1, s2 * s2]) @ u.T
    return 0.5 * (m + m.T)


def _clopper_pearson(k, n, conf=0.99):
    a = 1.0 - conf
    lo = stats.beta.ppf(a / 2, k, n - k + 1) if k > 0 else 0.0
    hi = stats.beta.ppf(1 - a / 2, k + 1, n - k) if k < n else 1.0
    return lo, hi


def _mc_pc(miss, cov, r, n, rng):
    """Plain sampling: draw positions from N(miss, cov), count those inside the disk."""
    chol = np.linalg.cholesky(cov)
    hits = 0
    left = n
    while left:
        k = min(left, 2_000_000)
        x = miss + rng.standard_normal((k, 2)) @ chol.T
        hits += int(np.count_nonzero((x * x).sum(1) < r * r))
        left -= k
    return hits


MC_CASES = [  # miss [m], (s_major, s_minor, angle), HBR [m]  -- all with Pc >= 1e-4
    ((30.0, 40.0), (30.0, 20.0, 0.4), 10.0),
    ((0.0, 0.0), (5.0, 5.0, 0.0), 3.0),
    ((130.0, 260.0), (500.0, 30.0, 1.1), 20.0),
    ((15.0, 0.0), (10.0, 1.0, 0.0), 12.0),   # miss outside, big HBR against sigma_minor
    ((5.0, 5.0), (8.0, 0.5, 2.0), 9.0),      # miss inside the disk
    ((1000.0, 800.0), (3000.0, 100.0, 0.7), 15.0),
    ((2.0, 1.0), (1.0, 1.0, 0.0), 2.5),      # miss just outside, HBR > sigma
    ((60.0, 10.0), (40.0, 0.4, 0.1), 5.0),   # thin ellipse ratio 100
]


@pytest.mark.parametrize("i", range(len(MC_CASES)))
def test_foster_inside_mc_interval(i):
    miss, (s1, s2, ang), r = MC_CASES[i]
    miss = np.array(miss)
    cov = _cov(s1, s2, ang)
    pc = float(foster(miss, cov, r))
    assert pc >= 1e-4
    n = int(min(2e7, max(2e6, 400 / pc)))
    k = _mc_pc(miss, cov, r, n, np.random.default_rng(100 + i))
    lo, hi = _clopper_pearson(k, n)
    assert lo <= pc <= hi, (pc, k / n, lo, hi)


def test_chan_within_documented_bias():
    """chan vs foster within the documented bias |chan/foster - 1| <= 0.15 (R/s_minor)^2 (1 + l^2)
    for R/s_minor <= 0.3 (three digits for R/s_minor <= 0.03, l <= 3)."""
    rng = np.random.default_rng(5)
    n = 4000
    s1 = 10 ** rng.uniform(1, 4, n)
    s2 = s1 / 10 ** rng.uniform(0, 4, n)
    r = s2 * 10 ** rng.uniform(-3, np.log10(0.3), n)
    lm = rng.uniform(0, 5, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    ang = rng.uniform(0, np.pi, n)
    miss, cov = rotated_encounter(s1, s2, ang, lm, ph)
    rel = np.abs(chan(miss, cov, r) / foster(miss, cov, r) - 1)
    bound = 0.15 * (r / s2) ** 2 * (1 + lm**2)
    assert np.all(rel <= bound), (rel / bound).max()
    assert rel[(r / s2 <= 0.03) & (lm <= 3)].max() <= 1e-3
    # outside the regime the bias is real (Chan's equal-area circle)
    big = float(chan([0.0, 30.0], _cov(100.0, 10.0, 0.0), 10.0))
    exact = float(foster([0.0, 30.0], _cov(100.0, 10.0, 0.0), 10.0))
    assert abs(big / exact - 1) > 0.05


def test_chan_against_mc():
    miss, cov, r = np.array([30.0, 40.0]), _cov(30.0, 20.0, 0.4), 2.0
    n = 20_000_000
    k = _mc_pc(miss, cov, r, n, np.random.default_rng(9))
    assert abs(float(chan(miss, cov, r)) / (k / n) - 1) < 0.05


def _cases_for_max(n, seed):
    rng = np.random.default_rng(seed)
    s1 = 10 ** rng.uniform(0, 3, n)
    s2 = s1 / 10 ** rng.uniform(0, 2, n)
    r = s2 * 10 ** rng.uniform(-2, 1.5, n)
    lm = rng.uniform(0.2, 8, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    cov = np.zeros((n, 2, 2))
    cov[:, 0, 0], cov[:, 1, 1] = s1**2, s2**2
    miss = np.stack([lm * s1 * np.cos(ph), lm * s2 * np.sin(ph)], -1)
    return miss, cov, r


def test_alfano_max_bounds_foster_and_is_the_maximum():
    miss, cov, r = _cases_for_max(200, 3)
    mx = alfano_max(miss, cov, r)
    pc = foster(miss, cov, r)
    assert np.all(mx.pc >= pc * (1 - 1e-12))
    # equal to foster at the maximising scale ...
    at = foster(miss, cov * np.where(mx.k2 > 0, mx.k2, 1.0)[:, None, None], r)
    finite = mx.k2 > 0
    assert np.allclose(at[finite], mx.pc[finite], rtol=1e-9, atol=0)
    # ... and no point of a dense independent grid of scales beats it
    k2g = np.exp(np.linspace(np.log(1e-6), np.log(1e6), 400))
    grid = foster(miss[:, None], cov[:, None] * k2g[:, None, None], r[:, None])
    assert np.all(grid.max(1) <= mx.pc * (1 + 1e-9))
    # dilution side: increasing the covariance from the actual one lowers Pc
    up = foster(miss, cov * 1.01, r)
    moved = np.abs(up - pc) > 1e-13 * pc  # Pc = 1 saturated cases cannot tell
    assert np.all((up < pc)[moved] == mx.dilution_side[moved])


def test_alfano_eq2_eq3_small_hbr_limit():
    miss, cov, r = np.array([300.0, 400.0]), np.diag([200.0**2, 100.0**2]), 0.01
    mx = alfano_max(miss, cov, r)
    assert abs(mx.pc / mx.pc_approx - 1) < 1e-6
    assert abs(mx.k2 / mx.k2_approx - 1) < 1e-4
    lv = l2(300.0, 400.0, 200.0, 100.0)
    assert lv == pytest.approx(2 * mx.k2_approx)
    assert pc_max_small_hbr(lv, r, 200.0, 100.0) == pytest.approx(mx.pc_approx)
    assert pc_small_hbr(lv, r, 200.0, 100.0) == pytest.approx(float(foster(miss, cov, r)), rel=1e-6)


def test_alfano_miss_inside_disk():
    mx = alfano_max([1.0, 0.0], np.eye(2), 2.0)
    assert mx.pc == 1.0 and mx.k2 == 0.0 and bool(mx.dilution_side)


def test_frisbee_max_bounds_any_rank_one():
    miss, cov, r = _cases_for_max(100, 8)
    fm = frisbee_max(miss, cov, r)
    u = miss / np.linalg.norm(miss, axis=1)[:, None]
    uu = u[:, :, None] * u[:, None, :]
    s2g = np.exp(np.linspace(np.log(1e-4), np.log(1e12), 300))
    grid = foster(miss[:, None], cov[:, None] + s2g[None, :, None, None] * uu[:, None], r[:, None])
    assert np.all(grid.max(1) <= fm * (1 + 1e-9))
    assert np.all(fm >= foster(miss, cov, r))
    # the grid gets close to the maximum (the maximiser is real)
    assert np.all(grid.max(1) >= fm * (1 - 1e-3))


def test_frisbee_zero_known_covariance():
    # no covariance at all except the rank-one one: 1-D Gaussian along the miss line
    p = frisbee_max([100.0, 0.0], np.zeros((2, 2)), 5.0)
    assert 0 < p < 1
    s = np.exp(np.linspace(np.log(1.0), np.log(1e5), 20000))
    from scipy.special import ndtr
    line = ndtr((5.0 - 100.0) / s) - ndtr((-5.0 - 100.0) / s)
    assert p == pytest.approx(line.max(), rel=1e-6)


def test_repair_cov2():
    cov = np.array([[[4.0, 0.0], [0.0, 9.0]],      # fine
                    [[1.0, 2.0], [2.0, 1.0]],      # eigenvalues 3, -1
                    [[1.0, 1.0], [1.0, 1.0]]])     # singular
    rep, done = repair_cov2(cov, 10.0)
    assert done.tolist() == [False, True, True]
    assert np.array_equal(rep[0], cov[0])
    w = np.linalg.eigvalsh(rep[1:])
    assert np.allclose(w[:, 0], (1e-4 * 10.0) ** 2, rtol=1e-6)
    assert np.allclose(w[:, 1], [3.0, 2.0])
    # eigenvectors kept
    v = np.linalg.eigh(rep[1])[1][:, 1]
    assert abs(abs(v @ np.array([1, 1]) / math.sqrt(2)) - 1) < 1e-12
    assert negative_variance(np.array([[-1.0, 0], [0, 1]]))
    assert not negative_variance(cov).any()


def test_edge_cases_and_shapes():
    cov = _cov(10.0, 3.0, 0.2)
    assert foster([5.0, 1.0], cov, 0.0) == 0.0
    assert foster([5.0, 1.0], cov, np.inf) == 1.0
    assert foster([5.0, 1.0], cov, 1e6) == 1.0
    assert np.shape(foster([0.0, 0.0], cov, 1.0)) == ()
    assert foster(np.zeros((7, 2)), cov, 1.0).shape == (7,)
    assert foster(np.zeros((3, 4, 2)), cov, np.ones((3, 4))).shape == (3, 4)
    # zero miss, circular: 1 - exp(-R^2 / 2 s^2)
    assert float(foster([0.0, 0.0], np.eye(2) * 4.0, 3.0)) == pytest.approx(
        -math.expm1(-9.0 / 8.0), rel=1e-14)
    # invalid cases: NaN in a batch, raise for a single case
    out = foster([[1.0, 1.0], [1.0, 1.0], [np.nan, 1.0]], cov, [1.0, -1.0, 1.0])
    assert np.isfinite(out[0]) and np.isnan(out[1]) and np.isnan(out[2])
    why = invalid_reason([[1.0, 1.0], [1.0, 1.0], [np.nan, 1.0]], cov, [1.0, -1.0, 1.0])
    assert why[0] == "" and "negative" in why[1] and "non-finite" in why[2]
    with pytest.raises(GeometryError):
        foster([1.0, 1.0], cov, -1.0)
    with pytest.raises(CovarianceError):
        foster([1.0, 1.0], np.array([[1.0, 2.0], [2.0, 1.0]]), 1.0)
    with pytest.raises(GeometryError):
        foster([1.0, 1.0, 1.0], cov, 1.0)
    with pytest.raises(CovarianceError):
        chan([1.0, 1.0], np.array([[-1.0, 0.0], [0.0, 1.0]]), 1.0)


def test_batch_independent_of_chunks(monkeypatch):
    """A case gets the same Pc alone, in a large batch, and with another chunk size."""
    import rmm.risk.pc2d as pc2d

    miss, cov, r = _cases_for_max(60000, 12)
    full = foster(miss, cov, r)
    monkeypatch.setattr(pc2d, "_CHUNK", 1000)
    assert np.array_equal(foster(miss, cov, r), full)
    for i in range(0, 60000, 6007):
        assert foster(miss[i], cov[i], r[i]) == full[i]
