r"""Equinoctial orbital elements: conversions, Kepler's equation, the analytic Jacobian, and the
Gaussian in elements that a Cartesian state covariance stands for.

Element set (Vallado & Alfano 2015, AAS 15-537; Broucke & Cefola 1972), mean motion first, as NASA
CARA uses it for the curvilinear 3-D Pc (CARA note §1.3, /work/shared/research/curvilinear-nc.md):

    E = (n, a_f, a_g, χ, ψ, λ)
    n         mean motion [rad/s]
    a_f, a_g  eccentricity vector in the equinoctial frame (f̂, ĝ)
    χ, ψ      the node vector, tan(i/2)-like (retrograde factor f_r = +1 or -1)
    λ         mean longitude [rad], kept in [0, 2π)

Under two-body motion only λ moves: λ(t) = λ(0) + n t. So a Gaussian in E at TCA stays a
Gaussian exactly, and the curved "banana" of a long in-track uncertainty is represented as it is,
not by its tangent line (Hall 2021; Hall et al. 2018 on Cartesian sampling).

Units: SI (m, m/s, rad, s) with μ = 3.986004418e14 m³/s². CARA works in km with μ = 398600.4418
km³/s²: the same value, so n, a_f, a_g, χ, ψ, λ are identical and only lengths scale by 1000.

Shapes: states (..., 3), elements (..., 6), Jacobians (..., 6, 6); leading axes broadcast. A state
whose elements do not exist (not elliptic, a ≤ 1 cm, rectilinear, or equatorial retrograde for the
chosen f_r) gives NaN elements, never an exception: callers decide what that means.
"""

from __future__ import annotations

import numpy as np

from rmm.constants import MU_EARTH

__all__ = ["from_cartesian", "from_cartesian_with_jacobian", "to_cartesian",
           "to_cartesian_with_jacobian", "jacobian", "solve_kepler", "gaussian_from_cartesian",
           "near_retrograde", "REORIENT", "TWO_PI"]

TWO_PI = 2.0 * np.pi
A_MIN = 1e-2  # m: CARA refuses a <= 1e-5 km
# CARA note §1.2: the inertial axes re-labelled x' = y, y' = z, z' = x when an orbit is near
# retrograde (equinoctial elements with f_r = +1 are singular at i = 180 deg)
REORIENT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a * b).sum(axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (np.cross without its axis handling: the POP calls this per
    iteration on a handful of states)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _basis(chi: np.ndarray, psi: np.ndarray, fr: float) -> tuple[np.ndarray, ...]:
    """The equinoctial frame f̂, ĝ, ŵ (..., 3) of the node vector (CARA note §1.3)."""
    c2, p2 = chi * chi, psi * psi
    big_c = 1.0 + c2 + p2
    fgw = np.stack([1.0 - c2 + p2, 2.0 * chi * psi, -2.0 * fr * chi,
                    2.0 * fr * chi * psi, fr * (1.0 + c2 - p2), 2.0 * psi,
                    2.0 * chi, -2.0 * psi, fr * (1.0 - c2 - p2)], axis=-1)
    fgw = fgw.reshape(chi.shape + (3, 3)) / big_c[..., None, None]
    return fgw[..., 0, :], fgw[..., 1, :], fgw[..., 2, :]


def near_retrograde(r, v) -> np.ndarray:
    """True where the orbit is within ~0.08 deg of retrograde equatorial: 1 + h_z/|h| < 1e-6
    (CARA note §1.2), where the f_r = +1 elements are singular."""
    h = np.cross(np.asarray(r, float), np.asarray(v, float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return 1.0 + h[..., 2] / np.linalg.norm(h, axis=-1) < 1e-6


def _from_cartesian(r, v, mu: float, fr: float):
    """Elements (NaN where undefined) and the in-plane quantities a, B, X, Y, Ẋ, Ẏ and the basis
    f̂, ĝ, ŵ of the state itself (CARA note §1.3)."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        rn = np.sqrt(_dot(r, r))
        v2 = _dot(v, v)
        a = mu * rn / (2.0 * mu - v2 * rn)                               # vis-viva
        n = np.sqrt(mu / a**3)
        rv = _dot(r, v)
        e = ((v2 - mu / rn)[..., None] * r - rv[..., None] * v) / mu      # eccentricity vector
        h = _cross(r, v)
        w = h / np.sqrt(_dot(h, h))[..., None]
        den = 1.0 + fr * w[..., 2]
        chi = w[..., 0] / den
        psi = -w[..., 1] / den
        f, g, w_hat = _basis(chi, psi, fr)
        af, ag = _dot(f, e), _dot(g, e)
        x, y = _dot(f, r), _dot(g, r)
        big_b = np.sqrt(1.0 - af * af - ag * ag)
        b = 1.0 / (1.0 + big_b)
        sin_f = ag + ((1.0 - ag * ag * b) * y - b * ag * af * x) / (a * big_b)
        cos_f = af + ((1.0 - af * af * b) * x - b * ag * af * y) / (a * big_b)
        ecc_lon = np.arctan2(sin_f, cos_f)                                # eccentric longitude F
        lam = np.mod(ecc_lon + ag * np.cos(ecc_lon) - af * np.sin(ecc_lon), TWO_PI)
        ok = ((a > A_MIN) & np.isfinite(a) & (_dot(e, e) < 1.0) & (den > 1e-10)
              & (af * af + ag * ag < 1.0) & np.isfinite(lam))
    out = np.stack([n, af, ag, chi, psi, lam], axis=-1)
    out = np.where(ok[..., None], out, np.nan)
    return out, (a, big_b, x, y, _dot(f, v), _dot(g, v), (f, g, w_hat))


def from_cartesian(r, v, mu: float = MU_EARTH, fr: float = 1.0) -> np.ndarray:
    """Equinoctial elements (..., 6) of inertial states r, v (..., 3) [m, m/s]; NaN where the
    elements are undefined (CARA note §1.3, convert_cartesian_to_equinoctial)."""
    return _from_cartesian(r, v, mu, fr)[0]


def from_cartesian_with_jacobian(r, v, mu: float = MU_EARTH, fr: float = 1.0):
    """The elements E of r, v and J = ∂(r, v)/∂E (..., 6, 6) at that same epoch, from the state's
    own in-plane coordinates (no Kepler solve): what jacobian(from_cartesian(r, v)) gives, for a
    caller that has the state (rmm.risk.nc3d's peak-overlap iteration)."""
    el, (a, big_b, x, y, xd, yd, basis) = _from_cartesian(r, v, mu, fr)
    with np.errstate(invalid="ignore", divide="ignore"):
        jac = _jacobian_at(el, a, big_b, x, y, xd, yd, fr, basis)
    return el, jac


def solve_kepler(lam, af, ag, tol: float = 1e-14, max_iter: int = 60) -> np.ndarray:
    """The eccentric longitude F with F + a_g cos F − a_f sin F = λ (the equinoctial form of
    Kepler's equation, CARA note §1.3).

    The left side minus F lies in [−e, e] and its derivative 1 − a_g sin F − a_f cos F ≥ 1 − e > 0,
    so the root is bracketed by [λ − e, λ + e]: Newton from F = λ, each step kept inside the
    bracket (bisection otherwise), converges for every e < 1. NaN in gives NaN out."""
    lam, af, ag = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (lam, af, ag)))
    ecc = np.hypot(af, ag)
    lo, hi = lam - ecc, lam + ecc
    f = lam.copy()
    active = np.isfinite(f) & np.isfinite(ecc)
    idx = np.flatnonzero(active.ravel())
    flat_f, flat_lo, flat_hi = f.ravel(), lo.ravel(), hi.ravel()
    flat_lam, flat_af, flat_ag = lam.ravel(), af.ravel(), ag.ravel()
    for _ in range(max_iter):
        if idx.size == 0:
            break
        x = flat_f[idx]
        s, c = np.sin(x), np.cos(x)
        res = x + flat_ag[idx] * c - flat_af[idx] * s - flat_lam[idx]
        deriv = 1.0 - flat_ag[idx] * s - flat_af[idx] * c
        # the bracket shrinks on the side the residual says
        flat_lo[idx] = np.where(res < 0, x, flat_lo[idx])
        flat_hi[idx] = np.where(res > 0, x, flat_hi[idx])
        step = res / deriv
        new = x - step
        outside = (new <= flat_lo[idx]) | (new >= flat_hi[idx])
        new = np.where(outside, 0.5 * (flat_lo[idx] + flat_hi[idx]), new)
        flat_f[idx] = new
        done = np.abs(new - x) <= tol * np.maximum(1.0, np.abs(x))
        idx = idx[~done]
    return flat_f.reshape(lam.shape)


def _in_plane(elements: np.ndarray, dt, mu: float):
    """a, F, the in-plane position X, Y and velocity Ẋ, Ẏ at dt from the elements' epoch."""
    el = np.asarray(elements, dtype=float)
    n, af, ag = el[..., 0], el[..., 1], el[..., 2]
    dt = np.asarray(dt, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.cbrt(mu / (n * n))
        lam = np.mod(el[..., 5] + n * dt, TWO_PI)                           # two-body: λ only
        ecc_lon = solve_kepler(lam, af, ag)
        s, c = np.sin(ecc_lon), np.cos(ecc_lon)
        big_b = np.sqrt(1.0 - af * af - ag * ag)
        b = 1.0 / (1.0 + big_b)
        x = a * ((1.0 - ag * ag * b) * c + af * ag * b * s - af)
        y = a * ((1.0 - af * af * b) * s + af * ag * b * c - ag)
        k = n * a / (1.0 - af * c - ag * s)                                # n a² / r
        xd = k * (af * ag * b * c - (1.0 - ag * ag * b) * s)
        yd = k * ((1.0 - af * af * b) * c - af * ag * b * s)
    return a, big_b, x, y, xd, yd


def to_cartesian(elements, dt=0.0, mu: float = MU_EARTH, fr: float = 1.0):
    """Inertial r, v (..., 3) [m, m/s] at dt [s] after the epoch of the elements (..., 6),
    two-body motion (CARA note §1.3, convert_equinoctial_to_cartesian); dt broadcasts."""
    el = np.asarray(elements, dtype=float)
    _, _, x, y, xd, yd = _in_plane(el, dt, mu)
    f, g, _ = _basis(el[..., 3], el[..., 4], fr)
    f, g = np.broadcast_arrays(f, g)
    shape = np.broadcast_shapes(x.shape, f.shape[:-1])
    f, g = np.broadcast_to(f, shape + (3,)), np.broadcast_to(g, shape + (3,))
    r = x[..., None] * f + y[..., None] * g
    v = xd[..., None] * f + yd[..., None] * g
    return r, v


def _jacobian_at(el: np.ndarray, a, big_b, x, y, xd, yd, fr: float, basis=None) -> np.ndarray:
    """∂(r, v)/∂E at the elements' own epoch (Vallado & Alfano 2015 p. 23; CARA note §1.4).

    The ψ column's ŵ term carries f_r (∂ĝ/∂ψ = (2/C)(f_r ŵ − f_r χ f̂)): the note states it for
    f_r = +1, the only factor CARA's 3-D path uses; tests/test_equinoctial.py checks both signs
    against central differences."""
    n, af, ag, chi, psi = (el[..., k] for k in range(5))
    f, g, w = _basis(chi, psi, fr) if basis is None else basis
    big_a = n * a * a
    r_mag = np.hypot(x, y)
    r3 = r_mag**3
    beta = n * (1.0 + big_b)
    ab = big_a * big_b
    opb = 1.0 + big_b
    dx_daf = ag * xd / beta + a * (y * xd / ab - 1.0)
    dy_daf = ag * yd / beta - a * x * xd / ab
    dx_dag = -af * xd / beta + a * y * yd / ab
    dy_dag = -af * yd / beta - a * (x * yd / ab + 1.0)
    dxd_daf = a * xd * yd / ab - (big_a / r3) * (a * ag * x / opb + x * y / big_b)
    dyd_daf = -a * xd * xd / ab - (big_a / r3) * (a * ag * y / opb - x * x / big_b)
    dxd_dag = a * yd * yd / ab + (big_a / r3) * (a * af * x / opb - y * y / big_b)
    dyd_dag = -a * xd * yd / ab + (big_a / r3) * (a * af * y / opb + x * y / big_b)

    # each column is p f̂ + q ĝ + s ŵ: the (p, q, s) of the r rows and of the v rows, then one
    # product with the basis [f̂ ĝ ŵ]
    k = 2.0 / (1.0 + chi * chi + psi * psi)
    kpsi, kchi = k * fr * psi, k * fr * chi
    zero = np.zeros_like(x)
    c_n, c_l, c_ll = -2.0 / (3.0 * n), 1.0 / n, -n * a**3 / r3
    coef = np.stack([
        # n            a_f      a_g      χ            ψ            λ
        c_n * x,       dx_daf,  dx_dag,  kpsi * y,    -kchi * y,   c_l * xd,     # along f̂ (r)
        c_n * y,       dy_daf,  dy_dag,  -kpsi * x,   kchi * x,    c_l * yd,     # along ĝ (r)
        zero,          zero,    zero,    -k * x,      k * fr * y,  zero,         # along ŵ (r)
        -0.5 * c_n * xd, dxd_daf, dxd_dag, kpsi * yd, -kchi * yd,  c_ll * x,     # along f̂ (v)
        -0.5 * c_n * yd, dyd_daf, dyd_dag, -kpsi * xd, kchi * xd,  c_ll * y,     # along ĝ (v)
        zero,          zero,    zero,    -k * xd,     k * fr * yd, zero,         # along ŵ (v)
    ], axis=-1).reshape(x.shape + (2, 3, 6))
    basis_m = np.stack([f, g, w], axis=-1)[..., None, :, :]        # (..., 1, 3, 3)
    return (basis_m @ coef).reshape(x.shape + (6, 6))


def to_cartesian_with_jacobian(elements, dt=0.0, mu: float = MU_EARTH, fr: float = 1.0):
    """r, v at dt after the epoch, and J = ∂(r(dt), v(dt))/∂E(epoch) (..., 6, 6).

    Two-body motion moves λ only, so the element transition matrix is Φ(dt) = I + dt e_λ e_nᵀ
    and J = J_eq→cart(E(dt)) Φ(dt): the n column gains dt times the λ column (CARA note §2.1,
    jacobian_E0_to_Xt)."""
    el = np.asarray(elements, dtype=float)
    dt = np.asarray(dt, dtype=float)
    shape = np.broadcast_shapes(el.shape[:-1], dt.shape)
    el = np.broadcast_to(el, shape + (6,))
    dt = np.broadcast_to(dt, shape)
    a, big_b, x, y, xd, yd = _in_plane(el, dt, mu)
    now = el.copy()
    now[..., 5] = np.mod(el[..., 5] + el[..., 0] * dt, TWO_PI)
    f, g, w = _basis(el[..., 3], el[..., 4], fr)
    with np.errstate(invalid="ignore", divide="ignore"):
        jac = _jacobian_at(now, a, big_b, x, y, xd, yd, fr, (f, g, w))
    jac[..., :, 0] += dt[..., None] * jac[..., :, 5]
    r = x[..., None] * f + y[..., None] * g
    v = xd[..., None] * f + yd[..., None] * g
    return r, v, jac


def jacobian(elements, mu: float = MU_EARTH, fr: float = 1.0) -> np.ndarray:
    """∂(r, v)/∂E (..., 6, 6) at the elements' epoch [m, m/s per element unit]."""
    return to_cartesian_with_jacobian(elements, 0.0, mu, fr)[2]


def gaussian_from_cartesian(r, v, cov, mu: float = MU_EARTH, fr: float = 1.0):
    """The Gaussian in elements a Cartesian state Gaussian N((r, v), cov) stands for at first
    order: mean Ē = E(r, v) and Q = K cov Kᵀ with K = J⁻¹, J = ∂X/∂E at Ē (CARA note §1.5,
    EquinoctialMatrices). cov (..., 6, 6) [m², m²/s, m²/s²]. Returns (Ē, Q, J); NaN where the
    elements are undefined. Q is symmetrised and not remediated (CARA's default): it may be
    slightly non-positive-definite when cov is."""
    el = from_cartesian(r, v, mu, fr)
    jac = jacobian(el, mu, fr)
    cov = np.asarray(cov, dtype=float)
    ok = np.all(np.isfinite(jac), axis=(-2, -1))
    safe = np.where(ok[..., None, None], jac, np.eye(6))
    k = np.linalg.solve(safe, np.broadcast_to(np.eye(6), safe.shape))
    q = k @ cov @ np.swapaxes(k, -1, -2)
    q = 0.5 * (q + np.swapaxes(q, -1, -2))
    q = np.where(ok[..., None, None], q, np.nan)
    return el, q, jac
