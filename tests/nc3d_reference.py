"""Independent references for the nc3d tests: numerically integrated two-body motion (scipy
solve_ivp, DOP853, with the variational equations for the state-transition matrix), encounter
builders, and a plain 2-D Pc by scipy quadrature. Nothing here calls rmm.risk.nc3d."""

from __future__ import annotations

import types

import numpy as np

from rmm.constants import MU_EARTH


def _rhs(_t, y, mu):
    r = y[:3]
    v = y[3:6]
    rn = np.linalg.norm(r)
    a = -mu * r / rn**3
    g = mu / rn**3 * (3 * np.outer(r, r) / rn**2 - np.eye(3))   # ∂a/∂r
    phi = y[6:].reshape(6, 6)
    jac = np.zeros((6, 6))
    jac[:3, 3:] = np.eye(3)
    jac[3:, :3] = g
    return np.concatenate([v, a, (jac @ phi).ravel()])


def twobody(r0, v0, t, mu=MU_EARTH):
    """(r (N,3), v (N,3), Φ (N,6,6)) at times t (N,) by numerical integration (rtol 1e-12)."""
    from scipy.integrate import solve_ivp

    t = np.atleast_1d(np.asarray(t, float))
    y0 = np.concatenate([r0, v0, np.eye(6).ravel()])
    out = np.empty((t.size, 42))
    for sign in (1.0, -1.0):
        sel = (t * sign) > 0
        if not sel.any():
            continue
        tt = t[sel]
        sol = solve_ivp(_rhs, (0.0, sign * np.max(np.abs(tt))), y0, method="DOP853",
                        rtol=1e-12, atol=1e-12, dense_output=True, args=(mu,))
        out[sel] = sol.sol(tt).T
    out[t == 0] = y0
    return out[:, :3], out[:, 3:6], out[:, 6:].reshape(-1, 6, 6)


def _rows(r0, v0, dt):
    r0, v0, dt = np.asarray(r0, float), np.asarray(v0, float), np.asarray(dt, float)
    shape = np.broadcast_shapes(r0.shape[:-1], v0.shape[:-1], dt.shape)
    r0 = np.broadcast_to(r0, shape + (3,)).reshape(-1, 3)
    v0 = np.broadcast_to(v0, shape + (3,)).reshape(-1, 3)
    return shape, r0, v0, np.broadcast_to(dt, shape).ravel()


def _by_state(r0, v0, dt, mu):
    shape, r0, v0, dt = _rows(r0, v0, dt)
    key = np.concatenate([r0, v0], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    r = np.empty((dt.size, 3))
    v = np.empty((dt.size, 3))
    phi = np.empty((dt.size, 6, 6))
    for j, row in enumerate(uniq):
        sel = inv.ravel() == j
        r[sel], v[sel], phi[sel] = twobody(row[:3], row[3:], dt[sel], mu)
    return shape, r, v, phi


def reference_kepler_module():
    """A stand-in for rmm.kepler (same contract) built on the numerical integrator above."""

    def propagate(r0, v0, dt, mu=MU_EARTH):
        shape, r, v, _ = _by_state(r0, v0, dt, mu)
        return r.reshape(shape + (3,)), v.reshape(shape + (3,))

    def stm(r0, v0, dt, mu=MU_EARTH):
        shape, _, _, phi = _by_state(r0, v0, dt, mu)
        return phi.reshape(shape + (6, 6))

    mod = types.ModuleType("rmm.kepler")
    mod.propagate, mod.stm = propagate, stm
    return mod


# ------------------------------------------------------------------------------------------
# Encounters
# ------------------------------------------------------------------------------------------

def circular(radius, inc, raan=0.0, u=0.0, mu=MU_EARTH):
    """Inertial state on a circular orbit (argument of latitude u)."""
    speed = np.sqrt(mu / radius)
    p = np.array([np.cos(u), np.sin(u), 0.0])
    q = np.array([-np.sin(u), np.cos(u), 0.0])
    ci, si, co, so = np.cos(inc), np.sin(inc), np.cos(raan), np.sin(raan)
    rot = np.array([[co, -so * ci, so * si], [so, co * ci, -co * si], [0, si, ci]])
    return radius * rot @ p, speed * rot @ q


def rtn_cov(r, v, sig_pos, sig_vel, corr=None):
    """Inertial 6×6 from RTN sigmas (optionally an RTN position correlation matrix)."""
    rh = r / np.linalg.norm(r)
    nh = np.cross(r, v)
    nh /= np.linalg.norm(nh)
    th = np.cross(nh, rh)
    m = np.array([rh, th, nh])
    cp = np.diag(np.square(sig_pos))
    if corr is not None:
        s = np.asarray(sig_pos)
        cp = np.asarray(corr) * np.outer(s, s)
    cv = np.diag(np.square(sig_vel))
    c = np.zeros((6, 6))
    c[:3, :3] = m.T @ cp @ m
    c[3:, 3:] = m.T @ cv @ m
    return c


def pc2d_reference(r1, v1, cov1, r2, v2, cov2, hbr):
    """Straight-line 2-D Pc: the combined position Gaussian projected on the plane normal to the
    relative velocity, integrated over the disk with scipy dblquad (polar coordinates)."""
    from scipy.integrate import dblquad

    u = v2 - v1
    z = u / np.linalg.norm(u)
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-3:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    p = np.array([x, y])
    d = r2 - r1
    d = d - (d @ z) * z
    m = p @ d
    c = p @ (cov1[:3, :3] + cov2[:3, :3]) @ p.T
    ci = np.linalg.inv(c)
    norm = 1.0 / (2 * np.pi * np.sqrt(np.linalg.det(c)))

    def f(rr, th):
        e = np.array([rr * np.cos(th), rr * np.sin(th)]) - m
        return rr * norm * np.exp(-0.5 * e @ ci @ e)

    val, _ = dblquad(f, 0.0, 2 * np.pi, 0.0, hbr, epsabs=1e-14, epsrel=1e-10)
    return val
