"""rmm.geometry.encounter against brute-force minimisation, hand-derived bases and 3-D Gaussian sampling."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry.encounter import encounter_basis, encounter_geometry, principal_axes, refine_tca

A = 7000e3
V = np.sqrt(MU_EARTH / A)


def random_pairs(n, seed=0):
    rng = np.random.default_rng(seed)
    r1 = rng.normal(size=(n, 3))
    r1 *= A / np.linalg.norm(r1, axis=1, keepdims=True)
    t = np.cross(r1, rng.normal(size=(n, 3)))
    v1 = V * t / np.linalg.norm(t, axis=1, keepdims=True)
    r2 = r1 + rng.normal(size=(n, 3)) * rng.uniform(1, 3e3, size=(n, 1))
    v2 = rng.normal(size=(n, 3)) * rng.choice([0.05, 1.0, 5e3], size=(n, 1))
    return r1, v1, r2, v1 + v2


def random_cov3(n, seed=1, scale=(30, 300, 10)):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 3, 3)) * np.array(scale)[:, None]
    return a @ np.swapaxes(a, -1, -2) + np.eye(3)


def test_refine_tca_against_brute_force_minimisation():
    r1, v1, r2, v2 = random_pairs(40)
    dt, r1p, v1p, r2p, v2p = refine_tca(r1, v1, r2, v2)
    for k in range(len(dt)):
        dr, dv = r2[k] - r1[k], v2[k] - v1[k]
        width = 10 * np.linalg.norm(dr) / np.linalg.norm(dv)
        res = minimize_scalar(lambda t, dr=dr, dv=dv: np.sum((dr + dv * t) ** 2),
                              bounds=(-width, width), method="bounded",
                              options={"xatol": 1e-12 * width})
        assert dt[k] == pytest.approx(res.x, rel=1e-6, abs=1e-9 * width)
        d_min = np.linalg.norm(dr + dv * res.x)
        assert np.linalg.norm(r2p[k] - r1p[k]) <= d_min * (1 + 1e-9) + 1e-9
    # at the refined TCA the relative position is perpendicular to the relative velocity
    dr, dv = r2p - r1p, v2p - v1p
    cosang = np.sum(dr * dv, -1) / np.linalg.norm(dr, axis=-1) / np.linalg.norm(dv, axis=-1)
    np.testing.assert_allclose(cosang, 0.0, atol=1e-9)
    np.testing.assert_array_equal(v1p, v1)
    np.testing.assert_allclose(r1p, r1 + v1 * dt[:, None])


def test_refine_tca_hand_case():
    # object 2 100 m ahead of object 1 along x, closing at 10 m/s: TCA in 10 s
    dt, *_ = refine_tca([0, 0, 0], [0, 0, 0], [100.0, 5.0, 0], [-10.0, 0, 0])
    assert dt == pytest.approx(10.0)


def test_zero_relative_velocity_is_geometry_error():
    r1, v1 = np.array([A, 0, 0]), np.array([0, V, 0])
    with pytest.raises(GeometryError, match="relative velocity is zero"):
        refine_tca(r1, v1, r1 + [0, 100, 0], v1)
    with pytest.raises(GeometryError, match="relative velocity is zero"):
        encounter_geometry(r1, v1, np.eye(3), r1 + [0, 100, 0], v1, np.eye(3))


def test_hand_derived_basis():
    # object 1 on x moving +y; object 2 moving +z: Δv = V(0,-1,1)
    b = encounter_basis([A, 0, 0], [0, V, 0], [A, 0, 0], [0, 0, V])
    s = 1 / np.sqrt(2)
    np.testing.assert_allclose(b[2], [0, -s, s], atol=1e-15)
    np.testing.assert_allclose(b[0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(b[1], [0, s, s], atol=1e-15)


def test_hand_derived_encounter():
    # miss 50 m radial + 30 m along (0,1,1)/√2; covariances isotropic 100 m² and diag
    r1, v1 = np.array([A, 0, 0]), np.array([0, V, 0])
    s = 1 / np.sqrt(2)
    r2 = r1 + 50 * np.array([1, 0, 0]) + 30 * np.array([0, s, s])
    v2 = np.array([0, 0, V])
    c1 = np.diag([100.0, 400.0, 900.0])
    enc = encounter_geometry(r1, v1, c1, r2, v2, 100.0 * np.eye(3))
    np.testing.assert_allclose(enc.miss_xy, [50, 30], atol=1e-9)
    # y = (0,1,1)/√2: var = (400+900)/2 + 100, cov_xy = 0 (x is the pure x axis)
    np.testing.assert_allclose(enc.cov_xy, [[200, 0], [0, 750]], atol=1e-9)
    assert enc.sigma_major == pytest.approx(np.sqrt(750))
    assert enc.sigma_minor == pytest.approx(np.sqrt(200))
    assert enc.angle == pytest.approx(np.pi / 2)
    assert enc.mahalanobis == pytest.approx(np.sqrt(50**2 / 200 + 30**2 / 750))
    assert enc.miss_distance == pytest.approx(np.hypot(50, 30))
    assert enc.relative_speed == pytest.approx(V * np.sqrt(2))
    # object 1 RTN = x, y, z here
    np.testing.assert_allclose(enc.relative_position_rtn, r2 - r1, atol=1e-9)
    np.testing.assert_allclose(enc.relative_velocity_rtn, [0, -V, V], atol=1e-9)


def test_basis_properties():
    r1, v1, r2, v2 = random_pairs(2000, seed=3)
    b = encounter_basis(r1, v1, r2, v2)
    np.testing.assert_allclose(b @ np.swapaxes(b, -1, -2), np.broadcast_to(np.eye(3), b.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(b), 1.0, atol=1e-12)
    dv = v2 - v1
    np.testing.assert_allclose(np.sum(b[:, 2] * dv, -1), np.linalg.norm(dv, axis=-1), rtol=1e-12)
    r_hat = r1 / np.linalg.norm(r1, axis=-1, keepdims=True)
    # radial lies in the x-z plane with a non-negative x component: x is "as radial as possible"
    np.testing.assert_allclose(np.sum(b[:, 1] * r_hat, -1), 0.0, atol=1e-12)
    assert np.all(np.sum(b[:, 0] * r_hat, -1) >= 0)


def test_basis_fallback_when_relative_velocity_is_radial():
    b = encounter_basis([A, 0, 0], [0, V, 0], [A, 0, 0], [300.0, V, 0])
    np.testing.assert_allclose(b[2], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(b[0], [0, 1, 0], atol=1e-15)  # along-track of object 1
    np.testing.assert_allclose(b[1], [0, 0, 1], atol=1e-15)


def test_projection_against_sampled_gaussian():
    # sample the 3-D relative position of each object, project with an independent basis
    # (QR of [Δv, R̂1] gives ẑ and the radial part), compare the sample 2-D covariance
    rng = np.random.default_rng(7)
    r1, v1, r2, v2 = (x[0] for x in random_pairs(1, seed=11))
    c1, c2 = random_cov3(2, seed=5)
    enc = encounter_geometry(r1, v1, c1, r2, v2, c2)
    n = 400_000
    p1 = rng.multivariate_normal(r1, c1, size=n)
    p2 = rng.multivariate_normal(r2, c2, size=n)
    dv = v2 - v1
    q, _ = np.linalg.qr(np.column_stack([dv, r1]))
    z = q[:, 0] * np.sign(q[:, 0] @ dv)
    x = q[:, 1] * np.sign(q[:, 1] @ r1)
    y = np.cross(z, x)
    d = p2 - p1
    xy = np.column_stack([d @ x, d @ y])
    np.testing.assert_allclose(xy.mean(0), enc.miss_xy, atol=4 * np.sqrt(np.diag(enc.cov_xy)
                                                                        / n).max())
    sample = np.cov(xy.T)
    tol = 5 * np.sqrt(2.0 / n) * np.sqrt(np.outer(np.diag(sample), np.diag(sample)))
    assert np.all(np.abs(sample - enc.cov_xy) <= tol)


def test_principal_axes_against_eigh():
    cov = random_cov3(500, seed=9)[:, :2, :2]
    major, minor, angle = principal_axes(cov)
    lam, vec = np.linalg.eigh(cov)
    np.testing.assert_allclose(major, np.sqrt(lam[:, 1]), rtol=1e-10)
    np.testing.assert_allclose(minor, np.sqrt(lam[:, 0]), rtol=1e-7)
    axis = np.stack([np.cos(angle), np.sin(angle)], -1)
    np.testing.assert_allclose(np.abs(np.sum(axis * vec[:, :, 1], -1)), 1.0, atol=1e-9)
    assert np.all((angle > -np.pi / 2) & (angle <= np.pi / 2))


def test_mahalanobis_against_solve_and_chi2():
    rng = np.random.default_rng(4)
    cov = random_cov3(3000, seed=2)[:, :2, :2]
    m = rng.normal(size=(3000, 2)) * 100
    from rmm.geometry.encounter import mahalanobis_2d

    ref = np.sqrt(np.einsum("ni,ni->n", m, np.linalg.solve(cov, m[..., None])[..., 0]))
    np.testing.assert_allclose(mahalanobis_2d(m, cov), ref, rtol=1e-9)
    # distribution: for m ~ N(0, C), d² is chi-square with 2 dof, P(d <= 1) = 1 - e^(-1/2)
    c = np.array([[900.0, 250.0], [250.0, 100.0]])
    pts = rng.multivariate_normal([0, 0], c, size=200_000)
    frac = np.mean(mahalanobis_2d(pts, c) <= 1.0)
    assert frac == pytest.approx(1 - np.exp(-0.5), abs=0.004)
    assert np.isnan(mahalanobis_2d([1.0, 0.0], np.zeros((2, 2))))


def test_vectorised_equals_one_by_one():
    r1, v1, r2, v2 = random_pairs(20, seed=8)
    c1, c2 = random_cov3(20, seed=1), random_cov3(20, seed=2)
    enc = encounter_geometry(r1, v1, c1, r2, v2, c2)
    for k in (0, 7, 19):
        one = encounter_geometry(r1[k], v1[k], c1[k], r2[k], v2[k], c2[k])
        np.testing.assert_allclose(one.miss_xy, enc.miss_xy[k], rtol=1e-12)
        np.testing.assert_allclose(one.cov_xy, enc.cov_xy[k], rtol=1e-12)
        np.testing.assert_allclose(one.mahalanobis, enc.mahalanobis[k], rtol=1e-12)
    six = np.zeros((20, 6, 6))
    six[:, :3, :3] = c1
    enc6 = encounter_geometry(r1, v1, six, r2, v2, c2)
    np.testing.assert_allclose(enc6.cov_xy, enc.cov_xy)
