"""rmm.geometry.frames against hand-derived cases and properties (orthonormal, PSD kept, round trips)."""

import numpy as np
import pytest

from rmm.constants import MU_EARTH, OMEGA_EARTH
from rmm.errors import GeometryError
from rmm.geometry.frames import (
    cov_inertial_to_rtn,
    cov_rtn_to_inertial,
    inertial_to_itrf,
    itrf_to_inertial,
    pair_in_inertial,
    rtn_basis,
    state_in_inertial,
)

A = 7000e3
V = np.sqrt(MU_EARTH / A)


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(n, 3))
    r *= rng.uniform(6.6e6, 4.3e7, size=(n, 1)) / np.linalg.norm(r, axis=1, keepdims=True)
    v = rng.normal(size=(n, 3)) * 4000.0
    return r, v


def random_cov6(n, seed=1):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, 6, 6)) * np.array([30, 300, 10, 0.3, 0.03, 0.01])[:, None]
    return a @ np.swapaxes(a, -1, -2)


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 90.0, 200.0])
def test_circular_equatorial_rtn(theta_deg):
    th = np.radians(theta_deg)
    r = A * np.array([np.cos(th), np.sin(th), 0.0])
    v = V * np.array([-np.sin(th), np.cos(th), 0.0])
    m = rtn_basis(r, v)
    np.testing.assert_allclose(m[0], [np.cos(th), np.sin(th), 0.0], atol=1e-15)
    np.testing.assert_allclose(m[1], [-np.sin(th), np.cos(th), 0.0], atol=1e-15)
    np.testing.assert_allclose(m[2], [0.0, 0.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("inc_deg", [51.6, 98.2, 135.0])
def test_inclined_orbit_at_node(inc_deg):
    # at the ascending node: r along x, velocity (0, cos i, sin i); N = (0, -sin i, cos i)
    i = np.radians(inc_deg)
    m = rtn_basis([A, 0, 0], V * np.array([0.0, np.cos(i), np.sin(i)]))
    np.testing.assert_allclose(m[1], [0.0, np.cos(i), np.sin(i)], atol=1e-15)
    np.testing.assert_allclose(m[2], [0.0, -np.sin(i), np.cos(i)], atol=1e-15)


def test_radial_velocity_component_does_not_tilt_t():
    # an eccentric orbit off apsis: T is horizontal (⟂ R), not along v
    m = rtn_basis([A, 0, 0], [500.0, V, 0.0])
    np.testing.assert_allclose(m[1], [0, 1, 0], atol=1e-15)


def test_basis_orthonormal_right_handed():
    r, v = random_states(1000)
    m = rtn_basis(r, v)
    np.testing.assert_allclose(m @ np.swapaxes(m, -1, -2), np.broadcast_to(np.eye(3), m.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-13)
    # R along r, N along r x v
    np.testing.assert_allclose(np.sum(m[:, 0] * r, -1), np.linalg.norm(r, axis=-1), rtol=1e-14)
    assert np.all(np.sum(m[:, 2] * np.cross(r, v), -1) > 0)


def test_degenerate_basis_raises():
    with pytest.raises(GeometryError):
        rtn_basis([A, 0, 0], [1.0, 0, 0])
    with pytest.raises(GeometryError):
        rtn_basis([0, 0, 0], [0, V, 0])


def test_diagonal_rtn_covariance_hand_rotation():
    sr, st, sn = 10.0, 300.0, 5.0
    cov = np.diag([sr**2, st**2, sn**2, 0.1**2, 0.01**2, 0.02**2])
    # r along x, v along y: RTN = xyz
    np.testing.assert_allclose(cov_rtn_to_inertial(cov, [A, 0, 0], [0, V, 0]), cov, atol=1e-12)
    # r along y, v along -x: R = y, T = -x, N = z -> variances swap x<->y, no cross terms
    c = cov_rtn_to_inertial(cov, [0, A, 0], [-V, 0, 0])
    np.testing.assert_allclose(np.diag(c)[:3], [st**2, sr**2, sn**2], rtol=1e-14)
    np.testing.assert_allclose(c[0, 1], 0.0, atol=1e-9)
    # 45 degrees: R = (1,1,0)/√2, T = (-1,1,0)/√2: Cxx = (σR²+σT²)/2, Cxy = (σR²−σT²)/2
    s = 1 / np.sqrt(2)
    c = cov_rtn_to_inertial(cov, [A * s, A * s, 0], [-V * s, V * s, 0])
    np.testing.assert_allclose(c[0, 0], (sr**2 + st**2) / 2, rtol=1e-13)
    np.testing.assert_allclose(c[0, 1], (sr**2 - st**2) / 2, rtol=1e-13)
    np.testing.assert_allclose(c[3, 4], (0.1**2 - 0.01**2) / 2, rtol=1e-12)
    np.testing.assert_allclose(c[0, 3], 0.0, atol=1e-12)  # block diagonal: no pos-vel mixing
    np.testing.assert_allclose(cov_inertial_to_rtn(c, [A * s, A * s, 0], [-V * s, V * s, 0]), cov,
                               atol=1e-9)


def test_covariance_round_trip_and_psd():
    r, v = random_states(500)
    cov = random_cov6(500)
    c_in = cov_rtn_to_inertial(cov, r, v)
    np.testing.assert_allclose(cov_inertial_to_rtn(c_in, r, v), cov, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(c_in, np.swapaxes(c_in, -1, -2), rtol=1e-12, atol=1e-9)
    lam = np.linalg.eigvalsh(c_in)
    lam0 = np.linalg.eigvalsh(cov)
    np.testing.assert_allclose(np.sort(lam, -1), np.sort(lam0, -1), rtol=1e-8, atol=1e-9)
    assert np.all(lam > -1e-9 * lam.max(axis=-1, keepdims=True))


def test_position_only_covariance_and_broadcasting():
    r, v = random_states(4)
    cov6 = random_cov6(4)
    c3 = cov_rtn_to_inertial(cov6[:, :3, :3], r, v)
    np.testing.assert_allclose(c3, cov_rtn_to_inertial(cov6, r, v)[:, :3, :3], rtol=1e-12)
    one = cov_rtn_to_inertial(cov6[0], r, v)  # one covariance broadcast over four states
    assert one.shape == (4, 6, 6)
    with pytest.raises(GeometryError):
        cov_rtn_to_inertial(np.eye(4), r[0], v[0])


def test_itrf_geostationary_point():
    # a point fixed in ITRF on the GEO ring moves inertially with ω⊕ R eastwards ...
    r_geo = (MU_EARTH / OMEGA_EARTH**2) ** (1 / 3)
    r, v = itrf_to_inertial([r_geo, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(r, [r_geo, 0, 0])
    np.testing.assert_allclose(v, [0, OMEGA_EARTH * r_geo, 0], rtol=1e-15)
    # ... which is the circular orbital speed there (GEO: orbital period = sidereal day)
    np.testing.assert_allclose(np.linalg.norm(v), np.sqrt(MU_EARTH / r_geo), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v), 3074.66, atol=0.01)
    # at longitude 90°: r along y, eastward = -x
    _, v = itrf_to_inertial([0, r_geo, 0], [0, 0, 0])
    np.testing.assert_allclose(v, [-OMEGA_EARTH * r_geo, 0, 0], atol=1e-12)


@pytest.mark.parametrize("lat_deg,lon_deg", [(0, 0), (45, 30), (-60, 200), (90, 0)])
def test_itrf_stationary_point_speed(lat_deg, lon_deg):
    la, lo = np.radians(lat_deg), np.radians(lon_deg)
    rr = 6378137.0
    r = rr * np.array([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)])
    _, v = itrf_to_inertial(r, np.zeros(3))
    east = np.array([-np.sin(lo), np.cos(lo), 0.0])
    np.testing.assert_allclose(v, OMEGA_EARTH * rr * np.cos(la) * east, atol=1e-9)


def test_itrf_round_trip_vectorised():
    r, v = random_states(100)
    r2, v2 = inertial_to_itrf(*itrf_to_inertial(r, v))
    np.testing.assert_allclose(r2, r)
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-9)
    # the velocity change is horizontal-equatorial: ω⊕ × r has no z and is ⟂ r
    _, vi = itrf_to_inertial(r, v)
    d = vi - v
    np.testing.assert_allclose(d[:, 2], 0.0)
    np.testing.assert_allclose(np.sum(d * r, -1), 0.0, atol=1e-3)


@pytest.mark.parametrize("frame", ["EME2000", "GCRF", "ICRF", "eme2000 "])
def test_state_in_inertial_passthrough(frame):
    s = np.array([7e6, 1e3, 2e3, 1.0, 7.5e3, 2.0])
    r, v = state_in_inertial(s, frame)
    np.testing.assert_array_equal(r, s[:3])
    np.testing.assert_array_equal(v, s[3:])


@pytest.mark.parametrize("frame", ["ITRF", "ITRF93", "ITRF-93", "ITRF-97", "ITRF2000",
                                   "ITRF2005", "ITRF2008", "ITRF2014", "ITRF2020", "itrf"])
def test_state_in_inertial_itrf(frame):
    s = np.array([7e6, 0.0, 0.0, 0.0, 7.5e3, 0.0])
    r, v = state_in_inertial(s, frame)
    np.testing.assert_allclose(v, [0.0, 7.5e3 + OMEGA_EARTH * 7e6, 0.0])


def test_unsupported_frame_and_mixed_pair():
    s = np.array([7e6, 0.0, 0.0, 0.0, 7.5e3, 0.0])
    for frame in ("TOD", "TEME", "", "ITRF1999"):
        with pytest.raises(GeometryError, match="unsupported REF_FRAME"):
            state_in_inertial(s, frame)
    with pytest.raises(GeometryError, match="different kinds of frame"):
        pair_in_inertial(s, "ITRF", s, "EME2000")
    out = pair_in_inertial(s, "ITRF", s, "ITRF2014")
    np.testing.assert_allclose(out[1], out[3])
