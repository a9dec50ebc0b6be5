"""alfano_max (Aida eqs. 2-3, the exact maximum of Pc over a covariance scaling C -> k^2 C) against an
independent maximisation: a dense log-k grid, refined by scipy's bounded scalar minimiser, of a
Pc that does not come from rmm.risk.pc2d (no erf, no series): the 2-D Gaussian integrated over
the disk in polar coordinates around its mean after whitening, the radial integral in closed form
along each ray (`ray_pc`); frisbee_max likewise over the rank-one variance s^2 along the miss.
`ray_pc` itself is checked against the nested adaptive quadrature of
tests/pc2d_reference.py. Plus the special cases (inside the disk, R = 0, R = inf, singular
covariance, NaN, miss on the disk edge) and batch = one by one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmm.errors import CovarianceError, RmmError
from rmm.risk.maxpc import alfano_max
from support.pc2d_reference import rotated_encounter

_N_RAY = 1000
_PSI, _W = np.polynomial.legendre.leggauss(_N_RAY)
LD = np.longdouble  # the set-up in extended precision: thin ellipses are ill-conditioned
_PSI = (0.5 * np.pi * _PSI).astype(LD)
_W = (0.5 * np.pi * _W).astype(LD)


def ray_pc(miss, cov, hbr, k):
    """P(|miss + k L Z| <= R) for Z ~ N(0, I2), C = L L^T, at the scale factors k (array).

    In Z coordinates the disk is an ellipse E centred at z_c = -L^-1 miss/k. Along the ray at
    angle phi from the direction of z_c it is entered and left at distances rho1 < rho2, and
    the standard normal gives the ray exp(-rho1^2/2) - exp(-rho2^2/2) (radial integral exact);
    phi runs between the two tangent rays, with phi = mid + half sin(psi) (Gauss-Legendre in psi)
    removing the square-root end-point behaviour."""
    m0, m1 = (LD(v) for v in miss)
    a = LD(cov[0][0])
    b = (LD(cov[0][1]) + LD(cov[1][0])) / 2
    c = LD(cov[1][1])
    r = LD(hbr)
    l00 = np.sqrt(a)
    l10 = b / l00
    l11 = np.sqrt(c - l10 * l10)
    z0 = -m0 / l00
    z1 = -(m1 + l10 * z0) / l11  # centre of E at k = 1
    dc = np.hypot(z0, z1)
    c0, c1 = z0 / dc, z1 / dc
    p0, p1 = l00 * c0, l10 * c0 + l11 * c1  # L times the unit vector to the centre ...
    q0, q1 = -l00 * c1, -l10 * c1 + l11 * c0  # ... and times its normal
    pp, pq, qq = p0 * p0 + p1 * p1, p0 * q0 + p1 * q1, q0 * q0 + q1 * q1
    det = l00 * l11
    dm = np.hypot(m0, m1)
    cc = (dm - r) * (dm + r)
    # ray w = cos(phi) u + sin(phi) n hits E where R^2 |L w|^2 >= (dc sin(phi) det)^2; the
    # tangent rays: cot(phi) roots of R^2 pp u^2 + 2 R^2 pq u + R^2 qq - (dc det)^2 = 0
    big = -(r * pq + np.copysign(det * np.sqrt(cc), pq)) / (r * pp)
    other = (r * r * qq - (dc * det) ** 2) / (r * r * pp) / big
    lo = np.arctan2(LD(-1), -min(big, other))
    hi = np.arctan2(LD(1), max(big, other))
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    ph = mid + half * np.sin(_PSI)
    cs, sn = np.cos(ph), np.sin(ph)
    v2 = cs * cs * pp + 2 * cs * sn * pq + sn * sn * qq
    bp = dc * (cs * pp + sn * pq)
    disc = np.sqrt(np.maximum(r * r * v2 - (dc * sn * det) ** 2, LD(0)))
    rho1 = cc / (bp + disc)  # entry distance at k = 1 (cancellation-free)
    d21 = 4 * disc * bp / (v2 * v2)  # rho2^2 - rho1^2
    k = np.asarray(k, dtype=LD)[:, None]
    f = np.exp(-(rho1 / k) ** 2 / 2) * -np.expm1(-d21 / k**2 / 2)
    return np.asarray((f * (_W * half * np.cos(_PSI))).sum(axis=1) / (2 * np.pi), dtype=float)


def encounters(n, seed):
    """sigma_major 1-1e3 m, ratio 1-1e3, HBR 1e-3..10 sigma_minor, Mahalanobis 0-8, rotated."""
    rng = np.random.default_rng(seed)
    s1 = 10 ** rng.uniform(0, 3, n)
    s2 = s1 / 10 ** rng.uniform(0, 3, n)
    r = s2 * 10 ** rng.uniform(-3, 1, n)
    lm = rng.uniform(0, 8, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    ang = rng.uniform(0, np.pi, n)
    miss, cov = rotated_encounter(s1, s2, ang, lm, ph)
    return miss, cov, r


def reference_max(miss, cov, r):
    """(max Pc, its log k) over log k: a 300-point grid from a thousandth of the gap to the disk
    (in sigma_major) to ten times the far side of the disk (in sigma_minor), then scipy's bounded
    Brent minimiser between the neighbours of the best grid point."""
    from scipy.optimize import minimize_scalar

    lam = np.linalg.eigvalsh(cov)
    smaj, smin = math.sqrt(lam[1]), math.sqrt(lam[0])
    d = math.hypot(*miss)
    x = np.linspace(math.log(1e-3 * (d - r) / smaj), math.log(10 * (d + r) / smin), 300)
    p = ray_pc(miss, cov, r, np.exp(x))
    j = int(np.argmax(p))
    res = minimize_scalar(lambda t: -ray_pc(miss, cov, r, [math.exp(t)])[0],
                          bounds=(x[max(j - 1, 0)], x[min(j + 1, len(x) - 1)]),
                          method="bounded", options={"xatol": 1e-9})
    return max(-res.fun, p[j]), (res.x if -res.fun >= p[j] else x[j])


def test_ray_reference_against_nested_quadrature():
    from support.pc2d_reference import reference_pc

    miss, cov, r = encounters(40, 5)
    out = np.hypot(miss[:, 0], miss[:, 1]) > r
    for i in np.flatnonzero(out)[:6]:
        for k in (0.3, 1.0, 3.0):
            a, b = reference_pc(miss[i], cov[i] * k * k, r[i])
            ref = 0.5 * (a + b)
            if ref > 1e-280:
                assert ray_pc(miss[i], cov[i], r[i], [k])[0] == pytest.approx(ref, rel=1e-9)


def test_alfano_max_against_independent_maximisation():
    miss, cov, r = encounters(40, 7)
    # plus: near-centre miss with a large disk, thin ellipse with a far miss, tiny HBR
    miss = np.concatenate([miss, [[30.0, 0.0], [0.0, 4000.0], [350.0, -20.0]]])
    cov = np.concatenate([cov, [np.diag([100.0**2, 10.0**2]), np.diag([1e3**2, 1.0]),
                                np.diag([200.0**2, 50.0**2])]])
    r = np.concatenate([r, [25.0, 3.0, 0.01]])
    m = alfano_max(miss, cov, r)
    out = np.hypot(miss[:, 0], miss[:, 1]) > r
    assert np.all(m.pc[~out] == 1.0) and np.all(m.k2[~out] == 0.0)
    assert out.sum() >= 30
    for i in np.flatnonzero(out):
        ref, xref = reference_max(miss[i], cov[i], r[i])
        # the maximum agrees with the independent one (measured: 1.4e-13) ...
        assert m.pc[i] == pytest.approx(ref, rel=1e-11), (i, m.pc[i], ref)
        # ... and is reached at the k2 returned (Pc is flat there: k2 is looser; log k within
        # 1.4e-8 of the reference's measured)
        at = ray_pc(miss[i], cov[i], r[i], [math.sqrt(m.k2[i])])[0]
        assert at == pytest.approx(m.pc[i], rel=1e-11)
        assert abs(0.5 * math.log(m.k2[i]) - xref) < 1e-5
        assert bool(m.dilution_side[i]) == (m.k2[i] < 1.0)


def test_special_cases():
    cov = np.diag([4.0, 1.0])
    inside = alfano_max([1.0, 0.0], cov, 2.0)
    assert inside.pc == 1.0 and inside.k2 == 0.0 and bool(inside.dilution_side)
    zero = alfano_max([3.0, 4.0], cov, 0.0)
    assert zero.pc == 0.0 and zero.k2 == pytest.approx(0.5 * (9.0 / 4.0 + 16.0))  # Aida eq. 3
    inf = alfano_max([3.0, 4.0], cov, np.inf)
    assert inf.pc == 1.0 and inf.k2 == 0.0
    with pytest.raises(CovarianceError):
        alfano_max([3.0, 4.0], np.diag([4.0, 0.0]), 1.0)
    with pytest.raises(RmmError):
        alfano_max([np.nan, 4.0], cov, 1.0)
    # miss on the edge: the supremum 1/2 is approached as k -> 0 (a half-plane through the mean)
    edge = alfano_max([2.0 * (1 + 1e-9), 0.0], cov, 2.0)
    assert 0.49 < edge.pc <= 0.5 and edge.k2 < 1e-3
    # in a batch, invalid cases give NaN and do not disturb the others
    b = alfano_max([[3.0, 4.0], [3.0, 4.0], [np.nan, 4.0], [1.0, 0.0]],
                   [cov, np.diag([4.0, 0.0]), cov, cov], [1.0, 1.0, 1.0, 2.0])
    assert np.isnan(b.pc[1]) and np.isnan(b.pc[2]) and np.isnan(b.k2[1])
    assert not b.dilution_side[1] and not b.dilution_side[2]
    assert b.pc[3] == 1.0
    assert b.pc[0] == float(alfano_max([3.0, 4.0], cov, 1.0).pc)


def test_batch_equals_one_by_one():
    miss, cov, r = encounters(60, 9)
    m = alfano_max(miss, cov, r)
    for i in range(0, 60, 7):
        one = alfano_max(miss[i], cov[i], r[i])
        assert float(one.pc) == m.pc[i] and float(one.k2) == m.k2[i]


def test_frisbee_max_against_independent_maximisation():
    # the known covariance scaled down (the missing one dominates) and thin: the sums
    # C + s^2 u u^T are thin ellipses, where rounding them to doubles would move Pc by ~1e-8 (so
    # the reference forms them in extended precision)
    from scipy.optimize import minimize_scalar

    from rmm.risk.maxpc import frisbee_max
    from rmm.risk.pc2d import foster

    miss, cov, r = encounters(30, 11)
    cov = cov * (10 ** np.random.default_rng(12).uniform(-3, 0, 30))[:, None, None]
    p = frisbee_max(miss, cov, r)
    for i in range(30):
        d = math.hypot(*miss[i])
        if d <= r[i]:
            continue
        ml = miss[i].astype(LD)
        uu = np.outer(ml, ml) / (ml @ ml)

        def pc_at(t, i=i, uu=uu):
            return ray_pc(miss[i], cov[i].astype(LD) + LD(math.exp(2 * t)) * uu, r[i], [1.0])[0]

        smaj = math.sqrt(np.linalg.eigvalsh(cov[i])[1])
        x = np.linspace(math.log(1e-3 * (d - r[i])), math.log(10 * (d + r[i]) + 10 * smaj), 200)
        pg = np.array([pc_at(t) for t in x])
        j = int(np.argmax(pg))
        res = minimize_scalar(lambda t: -pc_at(t), bounds=(x[max(j - 1, 0)], x[min(j + 1, 199)]),
                              method="bounded", options={"xatol": 1e-9})
        ref = max(-res.fun, pg[j], float(foster(miss[i], cov[i], r[i])))
        assert p[i] == pytest.approx(ref, rel=1e-9), (i, p[i], ref)


def test_frisbee_special_cases_and_batch_equals_one_by_one():
    from rmm.risk.maxpc import frisbee_max
    from rmm.risk.pc2d import foster

    cov = np.array([[4.0, 1.0], [1.0, 2.0]])
    # zero miss: no direction to spread along (Anderson's inequality): foster of the known one
    assert frisbee_max([0.0, 0.0], cov, 1.0) == float(foster([0.0, 0.0], cov, 1.0))
    assert frisbee_max([3.0, 4.0], cov, 0.0) == 0.0
    assert frisbee_max([3.0, 4.0], cov, np.inf) == 1.0
    # inside the disk: s -> 0 (the known covariance alone) is the best
    assert frisbee_max([0.5, 0.0], 1e-4 * np.eye(2), 1.0) == pytest.approx(1.0, abs=1e-12)
    b = frisbee_max([[3.0, 4.0], [np.nan, 4.0]], [cov, cov], [1.0, 1.0])
    assert np.isnan(b[1]) and b[0] == float(frisbee_max([3.0, 4.0], cov, 1.0))
    miss, cov, r = encounters(40, 13)
    cov[::5] = 0.0  # no covariance at all for some: a line Gaussian along the miss
    p = frisbee_max(miss, cov, r)
    assert np.all(p >= foster(miss, cov, r))
    for i in range(0, 40, 3):
        assert float(frisbee_max(miss[i], cov[i], r[i])) == p[i]
