"""rmm.geometry.equinoctial against independent references: round trips, rmm.geometry.kepler's universal-
variable propagation and scipy's solve_ivp integration of two-body motion (for the λ-only motion),
central finite differences (for the analytic Jacobian), closed-form elements of simple orbits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rmm.constants import MU_EARTH
from rmm.geometry import equinoctial as eq
from rmm.geometry.kepler import propagate


def random_states(n: int, seed: int = 0, retrograde: bool = False):
    """Elliptic orbits from LEO to GEO and HEO (e up to 0.9), all inclinations (or only
    retrograde ones), built from classical elements."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(6.7e6, 4.3e7, n)
    e = np.concatenate([rng.uniform(0, 0.05, n // 2), rng.uniform(0, 0.9, n - n // 2)])
    i = rng.uniform(np.pi / 2 + 0.01, np.pi - 0.01, n) if retrograde else rng.uniform(0, 0.999 * np.pi, n)
    raan, argp, nu = (rng.uniform(0, 2 * np.pi, n) for _ in range(3))
    p = a * (1 - e * e)
    rad = p / (1 + e * np.cos(nu))
    r_pf = np.stack([rad * np.cos(nu), rad * np.sin(nu), 0 * nu], -1)
    v_pf = np.sqrt(MU_EARTH / p)[:, None] * np.stack([-np.sin(nu), e + np.cos(nu), 0 * nu], -1)
    rot = _rot3(raan) @ _rot1(i) @ _rot3(argp)
    return (rot @ r_pf[..., None])[..., 0], (rot @ v_pf[..., None])[..., 0]


def _rot3(x):
    c, s, z, o = np.cos(x), np.sin(x), np.zeros_like(x), np.ones_like(x)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _rot1(x):
    c, s, z, o = np.cos(x), np.sin(x), np.zeros_like(x), np.ones_like(x)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


@pytest.mark.parametrize("fr, retro", [(1.0, False), (-1.0, True)])
def test_round_trip(fr, retro):
    r, v = random_states(400, seed=1, retrograde=retro)
    el = eq.from_cartesian(r, v, fr=fr)
    assert np.all(np.isfinite(el))
    assert np.all((el[:, 5] >= 0) & (el[:, 5] < 2 * np.pi))
    r2, v2 = eq.to_cartesian(el, fr=fr)
    assert np.max(np.linalg.norm(r2 - r, axis=-1) / np.linalg.norm(r, axis=-1)) < 1e-12
    assert np.max(np.linalg.norm(v2 - v, axis=-1) / np.linalg.norm(v, axis=-1)) < 1e-11


def test_closed_form_circular_equatorial():
    """A circular equatorial orbit: a_f = a_g = χ = ψ = 0, λ the polar angle, n = √(μ/a³)."""
    a, phase = 7.0e6, 2.0
    speed = np.sqrt(MU_EARTH / a)
    r = np.array([a * np.cos(phase), a * np.sin(phase), 0.0])
    v = np.array([-speed * np.sin(phase), speed * np.cos(phase), 0.0])
    el = eq.from_cartesian(r, v)
    np.testing.assert_allclose(el, [np.sqrt(MU_EARTH / a**3), 0, 0, 0, 0, phase], atol=1e-15)


def test_undefined_elements_are_nan():
    r = np.array([[7e6, 0, 0], [7e6, 0, 0], [7e6, 0, 0], [7e6, 0, 0]])
    v = np.array([[0, 11e3, 0],      # hyperbolic
                  [7.5e3, 0, 0],     # rectilinear (r × v = 0)
                  [0, -7.5e3, 0],    # retrograde equatorial: singular for f_r = +1
                  [0, 7.5e3, 0]])    # fine
    el = eq.from_cartesian(r, v)
    assert np.isnan(el[:3]).all(axis=-1).all()
    assert np.isfinite(el[3]).all()
    assert eq.near_retrograde(r[2], v[2]) and not eq.near_retrograde(r[3], v[3])
    assert np.isfinite(eq.from_cartesian(r[2], v[2], fr=-1.0)).all()


def test_propagation_against_universal_variables():
    """λ-only motion against rmm.geometry.kepler.propagate (universal variables, a different algorithm)."""
    r, v = random_states(200, seed=2)
    el = eq.from_cartesian(r, v)
    dt = np.linspace(-86400.0, 86400.0, 200)
    r_eq, v_eq = eq.to_cartesian(el, dt)
    r_uv, v_uv = propagate(r, v, dt)
    assert np.max(np.linalg.norm(r_eq - r_uv, axis=-1) / np.linalg.norm(r, axis=-1)) < 1e-9
    assert np.max(np.linalg.norm(v_eq - v_uv, axis=-1) / np.linalg.norm(v, axis=-1)) < 1e-9


def test_propagation_against_numerical_integration():
    r, v = random_states(3, seed=3)

    def rhs(_t, y):
        return np.concatenate([y[3:], -MU_EARTH * y[:3] / np.linalg.norm(y[:3]) ** 3])

    for k in range(3):
        sol = solve_ivp(rhs, (0, 20000.0), np.concatenate([r[k], v[k]]), rtol=1e-12, atol=1e-6,
                        method="DOP853")
        rr, vv = eq.to_cartesian(eq.from_cartesian(r[k], v[k]), 20000.0)
        assert np.linalg.norm(rr - sol.y[:3, -1]) < 1e-3  # 1 mm after ~3 LEO orbits
        assert np.linalg.norm(vv - sol.y[3:, -1]) < 1e-6


def test_kepler_solution_residual_and_high_eccentricity():
    rng = np.random.default_rng(4)
    lam = rng.uniform(0, 2 * np.pi, 5000)
    ecc = rng.uniform(0, 0.99, 5000)
    ang = rng.uniform(0, 2 * np.pi, 5000)
    af, ag = ecc * np.cos(ang), ecc * np.sin(ang)
    f = eq.solve_kepler(lam, af, ag)
    assert np.max(np.abs(f + ag * np.cos(f) - af * np.sin(f) - lam)) < 1e-12


@pytest.mark.parametrize("dt", [0.0, 350.0, -5000.0])
@pytest.mark.parametrize("fr, retro", [(1.0, False), (-1.0, True)])
def test_jacobian_against_central_differences(dt, fr, retro):
    """∂(r(dt), v(dt))/∂E(0), analytic, against central differences of to_cartesian."""
    r, v = random_states(40, seed=5, retrograde=retro)
    el = eq.from_cartesian(r, v, fr=fr)
    _, _, jac = eq.to_cartesian_with_jacobian(el, dt, fr=fr)
    num = np.empty_like(jac)
    for k in range(6):
        hk = 1e-6 * np.maximum(np.abs(el[:, k]), 1e-2 if k else 0.0)   # relative steps
        up, dn = el.copy(), el.copy()
        up[:, k] += hk
        dn[:, k] -= hk
        (ru, vu), (rd, vd) = eq.to_cartesian(up, dt, fr=fr), eq.to_cartesian(dn, dt, fr=fr)
        num[:, :3, k] = (ru - rd) / (2 * hk)[..., None]
        num[:, 3:, k] = (vu - vd) / (2 * hk)[..., None]
    scale = np.max(np.abs(num), axis=-2, keepdims=True)  # per column
    assert np.max(np.abs(jac - num) / scale) < 1e-6


def test_gaussian_from_cartesian_inverts():
    """Q = K P Kᵀ with K = J⁻¹: mapping Q back with J gives P again."""
    r, v = random_states(30, seed=6)
    rng = np.random.default_rng(7)
    m = rng.normal(size=(30, 6, 6)) * np.array([100, 300, 50, 0.1, 0.3, 0.05])[:, None]
    cov = m @ np.swapaxes(m, -1, -2)
    el, q, jac = eq.gaussian_from_cartesian(r, v, cov)
    back = jac @ q @ np.swapaxes(jac, -1, -2)
    assert np.max(np.abs(back - cov) / np.sqrt(np.einsum("nii,njj->nij", cov, cov))) < 1e-8
    np.testing.assert_allclose(el, eq.from_cartesian(r, v))


@pytest.mark.parametrize("fr, retro", [(1.0, False), (-1.0, True)])
def test_jacobian_from_the_state_itself(fr, retro):
    """from_cartesian_with_jacobian (in-plane coordinates of the state, no Kepler solve) against
    jacobian(from_cartesian(...)) (Kepler solve from λ)."""
    r, v = random_states(200, seed=8, retrograde=retro)
    el, jac = eq.from_cartesian_with_jacobian(r, v, fr=fr)
    np.testing.assert_array_equal(el, eq.from_cartesian(r, v, fr=fr))
    ref = eq.jacobian(el, fr=fr)
    scale = np.max(np.abs(ref), axis=-2, keepdims=True)
    assert np.max(np.abs(jac - ref) / scale) < 1e-9
