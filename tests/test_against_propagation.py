"""rmm.geometry.kepler against numerical integration of the two-body equations (scipy solve_ivp, DOP853)."""

from __future__ import annotations

import numpy as np
import pytest

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry.kepler import orbit_period, propagate, stm, stumpff

MU = MU_EARTH
DAY = 86400.0


def _twobody(t, y):
    r = y[:3]
    return np.concatenate([y[3:], -MU * r / np.linalg.norm(r) ** 3])


def _integrate(r0, v0, times, rtol=1e-13, atol=1e-9):
    """solve_ivp DOP853 states at `times` (all of one sign)."""
    from scipy.integrate import solve_ivp

    times = np.asarray(times, dtype=float)
    sol = solve_ivp(_twobody, (0.0, times[np.argmax(np.abs(times))]), np.concatenate([r0, v0]),
                    method="DOP853", rtol=rtol, atol=atol, t_eval=times)
    assert sol.success
    return sol.y[:3].T, sol.y[3:].T


def _state(a, e, inc_deg, nu_deg, raan_deg=30.0, argp_deg=60.0):
    """Inertial state from classical elements (angles in degrees)."""
    inc, nu, raan, argp = np.radians([inc_deg, nu_deg, raan_deg, argp_deg])
    p = a * (1 - e * e)
    rp = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    vp = np.sqrt(MU / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])

    def rot(axis, ang):
        c, s = np.cos(ang), np.sin(ang)
        m = {2: [[c, -s, 0], [s, c, 0], [0, 0, 1]], 0: [[1, 0, 0], [0, c, -s], [0, s, c]]}[axis]
        return np.array(m)

    q = rot(2, raan) @ rot(0, inc) @ rot(2, argp)
    return q @ rp, q @ vp


ORBITS = {
    "leo_circular": (6778e3, 0.0, 51.6, 40.0),
    "leo_e0.1": (7800e3, 0.1, 98.0, 200.0),
    "geo": (42164e3, 2e-4, 0.05, 10.0),
    "heo_molniya_e0.74": (26600e3, 0.74, 63.4, 300.0),
    "heo_e0.9": (60000e3, 0.9, 30.0, 10.0),
}


def _ref_rtol(name):
    # at e = 0.9 DOP853 with rtol 1e-13 itself is ~2 mm off after a perigee pass (its error shrinks
    # with rtol while the Kepler result does not move), so that case uses the tightest usable rtol.
    return 3e-14 if name == "heo_e0.9" else 1e-13


@pytest.mark.parametrize("name", list(ORBITS))
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
def test_one_orbit_and_three_days(name, sign):
    r0, v0 = _state(*ORBITS[name])
    period = float(orbit_period(r0, v0))
    times = sign * np.array([0.37 * period, period, 3 * DAY])
    r_ref, v_ref = _integrate(r0, v0, times, rtol=_ref_rtol(name))
    r, v = propagate(r0, v0, times)
    err = np.linalg.norm(r - r_ref, axis=1)
    assert err[0] <= 1e-3 and err[1] <= 1e-3, f"{name}: one-orbit errors {err[:2]} m"
    assert err[2] <= 1.0, f"{name}: 3-day error {err[2]} m"
    verr = np.linalg.norm(v - v_ref, axis=1)
    assert verr[1] <= 1e-6 and verr[2] <= 1e-3


def test_batch_broadcasting_matches_single_calls():
    states = [_state(*el) for el in ORBITS.values()]
    r0 = np.array([s[0] for s in states])
    v0 = np.array([s[1] for s in states])
    dt = np.array([-7000.0, -1.0, 0.0, 0.5, 3600.0, 2 * DAY])[:, None]
    r, v = propagate(r0, v0, dt)
    assert r.shape == v.shape == (6, 5, 3)
    for i in range(6):
        for j in range(5):
            rs, vs = propagate(r0[j], v0[j], dt[i, 0])
            assert rs.shape == (3,)
            np.testing.assert_allclose(r[i, j], rs, rtol=0, atol=1e-9)
            np.testing.assert_allclose(v[i, j], vs, rtol=0, atol=1e-12)
    r2, _ = propagate(r0, v0, dt[3, 0] * np.ones(5))
    np.testing.assert_allclose(r2, r[3], rtol=0, atol=1e-9)
    assert propagate(r0[0], v0[0], 10.0)[0].shape == (3,)
    np.testing.assert_array_equal(propagate(r0, v0, 0.0)[0], r0 * 1.0)


def _random_states(rng, n):
    a = rng.uniform(6.7e6, 4.5e7, n)
    e = rng.uniform(0.0, 0.95, n)
    e = np.where(a * (1 - e) < 6.5e6, 1 - 6.5e6 / a, e)
    nu = rng.uniform(-np.pi, np.pi, n)
    p = a * (1 - e * e)
    rmag = p / (1 + e * np.cos(nu))
    rhat = rng.normal(size=(n, 3))
    rhat /= np.linalg.norm(rhat, axis=1)[:, None]
    h = rng.normal(size=(n, 3))
    h -= np.sum(h * rhat, axis=1)[:, None] * rhat
    that = h / np.linalg.norm(h, axis=1)[:, None]
    vr = np.sqrt(MU / p) * e * np.sin(nu)
    vt = np.sqrt(MU / p) * (1 + e * np.cos(nu))
    return rhat * rmag[:, None], rhat * vr[:, None] + that * vt[:, None]


def test_energy_and_angular_momentum_conserved_and_round_trip():
    rng = np.random.default_rng(7)
    r0, v0 = _random_states(rng, 200_000)
    dt = rng.uniform(-5 * DAY, 5 * DAY, r0.shape[0])
    r, v = propagate(r0, v0, dt)

    def energy(r, v):
        return 0.5 * np.sum(v * v, axis=-1) - MU / np.linalg.norm(r, axis=-1)

    e0 = energy(r0, v0)
    assert np.max(np.abs(energy(r, v) - e0) / np.abs(e0)) < 1e-11
    h0 = np.cross(r0, v0)
    dh = np.linalg.norm(np.cross(r, v) - h0, axis=-1) / np.linalg.norm(h0, axis=-1)
    assert np.max(dh) < 1e-11
    rb, vb = propagate(r, v, -dt)
    assert np.max(np.linalg.norm(rb - r0, axis=-1)) < 1e-3     # worst case over 2e5 x 5 days
    # a guess of the universal anomaly gives the same states
    _, _, chi = propagate(r0, v0, dt, return_chi=True)
    rg, _ = propagate(r0, v0, dt, chi0=chi * (1 + 1e-4))
    assert np.max(np.linalg.norm(rg - r, axis=-1)) < 1e-4


def test_stumpff_series_and_closed_forms_agree():
    z = np.array([-30.0, -1.0, -0.4999, -1e-8, 0.0, 1e-8, 0.4999, 0.5001, 1.0, 30.0, 400.0])
    c, s = stumpff(z)
    # independent: high-precision series with Python floats of sum_k (-z)^k/(2k+2)!, (2k+3)!
    from math import factorial

    for zi, ci, si in zip(z, c, s, strict=True):
        if abs(zi) <= 30:
            cr = sum((-zi) ** k / factorial(2 * k + 2) for k in range(60))
            sr = sum((-zi) ** k / factorial(2 * k + 3) for k in range(60))
            assert ci == pytest.approx(cr, rel=1e-12, abs=1e-15)
            assert si == pytest.approx(sr, rel=1e-12, abs=1e-15)
    assert c[4] == 0.5 and s[4] == pytest.approx(1 / 6)


def _fd_stm(r0, v0, dt):
    """Central differences of propagate; steps scaled to the state so rounding stays ~1e-6."""
    hr = 3e-7 * np.linalg.norm(r0)
    hv = 3e-6 * np.linalg.norm(v0)
    x = np.concatenate([r0, v0])
    jac = np.zeros((6, 6))
    for j in range(6):
        h = np.zeros(6)
        h[j] = hr if j < 3 else hv
        rp, vp = propagate((x + h)[:3], (x + h)[3:], dt)
        rm, vm = propagate((x - h)[:3], (x - h)[3:], dt)
        jac[:, j] = (np.concatenate([rp, vp]) - np.concatenate([rm, vm])) / (2 * h[j])
    return jac


def _block_rel_err(a, b):
    out = []
    for i in (slice(0, 3), slice(3, 6)):
        for j in (slice(0, 3), slice(3, 6)):
            out.append(np.max(np.abs(a[i, j] - b[i, j])) / np.max(np.abs(b[i, j])))
    return max(out)


@pytest.mark.parametrize("name", list(ORBITS))
def test_stm_against_finite_differences(name):
    r0, v0 = _state(*ORBITS[name])
    period = float(orbit_period(r0, v0))
    dts = np.array([1.0, 0.3 * period, -0.45 * period, -2.3 * period])
    phi = stm(r0, v0, dts)
    assert phi.shape == (4, 6, 6)
    for k, dt in enumerate(dts):
        assert _block_rel_err(phi[k], _fd_stm(r0, v0, dt)) < 1e-5, (name, dt)
    assert np.allclose(stm(r0, v0, 0.0), np.eye(6), atol=1e-15)
    # symplectic: Phi^T J Phi = J
    jm = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.eye(3), np.zeros((3, 3))]])
    for p in phi:
        scale = np.max(np.abs(p)) ** 2
        assert np.max(np.abs(p.T @ jm @ p - jm)) < 1e-9 * scale


def _variational(t, y):
    r = y[:3]
    rn = np.linalg.norm(r)
    phi = y[6:].reshape(6, 6)
    grav = MU / rn**3 * (3 * np.outer(r, r) / rn**2 - np.eye(3))
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [grav, np.zeros((3, 3))]])
    return np.concatenate([y[3:6], -MU * r / rn**3, (a @ phi).ravel()])


@pytest.mark.parametrize("name", ["leo_e0.1", "geo", "heo_molniya_e0.74"])
def test_stm_against_variational_equations(name):
    from scipy.integrate import solve_ivp

    r0, v0 = _state(*ORBITS[name])
    period = float(orbit_period(r0, v0))
    for dt in (0.6 * period, -1.7 * period):
        y0 = np.concatenate([r0, v0, np.eye(6).ravel()])
        sol = solve_ivp(_variational, (0, dt), y0, method="DOP853", rtol=1e-12, atol=1e-12)
        ref = sol.y[6:, -1].reshape(6, 6)
        assert _block_rel_err(stm(r0, v0, dt), ref) < 1e-8, (name, dt)


@pytest.mark.parametrize("vfac", [1.0, 1.2, 3.0])
def test_hyperbolic_and_parabolic_refused(vfac):
    r0 = np.array([7e6, 0.0, 0.0])
    v0 = np.array([0.0, np.sqrt(2 * MU / 7e6) * vfac, 0.0])
    with pytest.raises(GeometryError, match="hyperbolic or parabolic"):
        propagate(r0, v0, 60.0)
    with pytest.raises(GeometryError, match="hyperbolic or parabolic"):
        stm(r0, v0, 60.0)
    # one bad state in a batch refuses the batch
    rb = np.stack([r0, r0])
    vb = np.stack([v0 * 0.6 / vfac, v0])
    with pytest.raises(GeometryError, match="1 state"):
        propagate(rb, vb, 1.0)


def test_bad_input_is_a_geometry_error():
    r0, v0 = _state(*ORBITS["geo"])
    for args in ((r0 * np.nan, v0, 1.0), (r0 * 0, v0, 1.0), (r0, v0, np.inf),
                 (r0[:2], v0, 1.0), (np.ones((2, 3)) * r0, v0, np.ones(3)), ("x", v0, 1.0)):
        with pytest.raises(GeometryError):
            propagate(*args)
