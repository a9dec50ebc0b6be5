"""Two-body (Kepler) propagation by universal variables, and its state-transition matrix.

Formulation (Vallado, *Fundamentals of Astrodynamics*, Alg. 8; Battin §4.5): with the universal
anomaly chi, alpha = 2/|r0| - |v0|^2/mu = 1/a, z = alpha chi^2, the Stumpff functions C(z), S(z)
and the universal functions U0 = 1 - zC, U1 = chi (1 - zS), U2 = chi^2 C, U3 = chi^3 S, Kepler's
equation is

    sqrt(mu) dt = |r0| U1 + sigma0 U2 + U3,        sigma0 = r0.v0 / sqrt(mu)

and its derivative is the radius r = |r0| U0 + sigma0 U1 + U2. The Lagrange coefficients give the
state: f = 1 - U2/|r0|, g = dt - U3/sqrt(mu), fdot = -sqrt(mu) U1 / (r |r0|), gdot = 1 - U2/r.

Only elliptic orbits (alpha > 0, any eccentricity < 1) are accepted, so z >= 0 always and the
motion is periodic: dt is first reduced modulo the period, which keeps z <= ~(pi + 2e)^2, makes one
revolution or a thousand cost the same, and keeps the iteration well conditioned. Hyperbolic and
parabolic states raise GeometryError.

The iteration is Laguerre-Conway (n = 5) on chi, started from a Kepler-equation starter in
eccentric anomaly (or from a caller's guess). All cases run a fixed number of steps as whole arrays;
a convergence mask then picks out the few that need more (high eccentricity), which continue on a
compressed subset. Work runs in chunks that fit the CPU cache.
"""

from __future__ import annotations

import math

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError

__all__ = ["propagate", "propagate_stm", "stm", "stumpff", "orbit_period", "orbit_terms", "delta_sma"]

_CHUNK = 8192          # elements per chunk (arrays of this length stay in L1/L2 cache)
_FIXED_STEPS = 2       # Laguerre steps every case takes
_MAX_STEPS = 40        # hard limit, then GeometryError (seen only for e > 1 - 1e-8, a ~ 1e15 m)
_TOL = 1e-7            # converged when the last step |d chi| <= _TOL * |chi| (cubic convergence:
#                        the remaining error is ~ tol^3; the U functions are moved by a 2nd-order
#                        Taylor step, error ~ tol^3 relative)
_SHORT_ARC = 0.02      # |n dt| below which the series starter is used (starter error ~ 1e-8)
_Z_SERIES = 0.5        # Stumpff functions by series below this z (no cancellation)
_TWO_PI = 2.0 * math.pi

# series coefficients: C(z) = sum_k (-z)^k / (2k+2)!, S(z) = sum_k (-z)^k / (2k+3)!
_C_COEF = [(-1.0) ** k / math.factorial(2 * k + 2) for k in range(12)]
_S_COEF = [(-1.0) ** k / math.factorial(2 * k + 3) for k in range(12)]


def _series_terms(zmax: float) -> int:
    """Terms of the Stumpff series needed for ~1e-18 relative accuracy up to |z| = zmax."""
    zmax = max(zmax, 1e-300)
    for k in range(1, 12):
        if zmax ** k / math.factorial(2 * k + 2) < 1e-18:
            return k
    return 12


def _horner(coef: list[float], z: np.ndarray, nterms: int) -> np.ndarray:
    out = np.full_like(z, coef[nterms - 1])
    for c in coef[nterms - 2::-1]:
        out *= z
        out += c
    return out


def _stumpff_series(z: np.ndarray, nterms: int) -> tuple[np.ndarray, np.ndarray]:
    return _horner(_C_COEF, z, nterms), _horner(_S_COEF, z, nterms)


def _stumpff_trig(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C, S for z > 0 by the closed forms (1 - cos s)/z, (s - sin s)/s^3, s = sqrt(z)."""
    s = np.sqrt(z)
    c = (1.0 - np.cos(s)) / z
    sS = (s - np.sin(s)) / (z * s)
    return c, sS


def stumpff(z) -> tuple[np.ndarray, np.ndarray]:
    """Stumpff functions C(z) = (1 - cos sqrt z)/z and S(z) = (sqrt z - sin sqrt z)/sqrt(z)^3 for
    any real z (cosh/sinh forms for z < 0), by series near zero."""
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < _Z_SERIES
    cs, ss = _stumpff_series(np.where(small, z, 0.0), _series_terms(_Z_SERIES))
    zp = np.where(small | (z < 0), 1.0, z)
    ct, st = _stumpff_trig(zp)
    zn = np.where(small | (z > 0), -1.0, z)
    sn = np.sqrt(-zn)
    ch = (np.cosh(sn) - 1.0) / (-zn)
    sh = (np.sinh(sn) - sn) / (-zn * sn)
    c = np.where(small, cs, np.where(z > 0, ct, ch))
    s = np.where(small, ss, np.where(z > 0, st, sh))
    return c, s


# ------------------------------------------------------------------------------------------------
# input handling


def _as_states(r0, v0, dt):
    try:
        r0 = np.asarray(r0, dtype=float)
        v0 = np.asarray(v0, dtype=float)
        dt = np.asarray(dt, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GeometryError(f"propagate: states and times must be numeric arrays ({exc})") from None
    if r0.ndim < 1 or r0.shape[-1] != 3 or v0.ndim < 1 or v0.shape[-1] != 3:
        raise GeometryError(
            f"propagate: r0 and v0 must have shape (...,3), got {r0.shape} and {v0.shape}")
    try:
        shape = np.broadcast_shapes(r0.shape[:-1], v0.shape[:-1], dt.shape)
    except ValueError:
        raise GeometryError(
            f"propagate: cannot broadcast states {r0.shape[:-1]}, {v0.shape[:-1]} "
            f"with times {dt.shape}") from None
    return r0, v0, dt, shape


class _BadStates(Exception):
    """A chunk holds states that _orbit_scalars refuses (internal signal)."""


def _orbit_scalars(r0, v0, mu, check=True):
    """|r0|, sigma0 = r0.v0/sqrt(mu), alpha = 1/a; refuses non-finite and non-elliptic states."""
    rn = np.sqrt(np.einsum("...i,...i->...", r0, r0))
    v2 = np.einsum("...i,...i->...", v0, v0)
    rv = np.einsum("...i,...i->...", r0, v0)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = 2.0 / rn - v2 / mu
    if not check:
        return rn, rv / math.sqrt(mu), alpha
    bad = ~np.isfinite(alpha) | ~np.isfinite(rv) | (rn <= 0.0)
    if np.any(bad):
        raise GeometryError(
            f"propagate: {int(np.count_nonzero(bad))} state(s) are not finite or at the origin")
    if np.any(alpha <= 0.0):
        n = int(np.count_nonzero(alpha <= 0.0))
        raise GeometryError(
            f"propagate: {n} state(s) are hyperbolic or parabolic (specific energy >= 0, "
            f"v^2 >= 2 mu/r); only elliptic orbits are supported")
    return rn, rv / math.sqrt(mu), alpha


def orbit_period(r0, v0, mu=MU_EARTH, *, open_orbits: str = "raise") -> np.ndarray:
    """Orbital period [s] of elliptic states (...,3), 2π/(√μ α^1.5) with α = 1/a: rmm's one
    orbital period. Non-elliptic (or non-finite) states raise GeometryError, or give NaN with
    `open_orbits="nan"` (for callers that refuse such events one by one)."""
    r0 = np.asarray(r0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    if open_orbits == "nan":
        _, _, alpha = _orbit_scalars(r0, v0, mu, check=False)
        with np.errstate(invalid="ignore"):
            return np.where(alpha > 0.0, _TWO_PI / (math.sqrt(mu) * alpha * np.sqrt(alpha)), np.nan)
    _, _, alpha = _orbit_scalars(r0, v0, mu)
    return _TWO_PI / (math.sqrt(mu) * alpha * np.sqrt(alpha))


# ------------------------------------------------------------------------------------------------
# the solver


def _universal(chi, alpha, sa):
    """U0..U3 at chi. Closed forms U0 = cos x, U1 = sin x / sqrt(alpha), U2 = (1 - U0)/alpha,
    U3 = (chi - U1)/alpha with x = sqrt(alpha) chi; where z = x^2 < _Z_SERIES the Stumpff series
    U2 = chi^2 C(z), U3 = chi^3 S(z) replace them (the closed forms lose relative accuracy
    there)."""
    x = sa * chi
    z = x * x
    zmax = float(z.max()) if z.size else 0.0
    if zmax < _Z_SERIES:
        c, s = _stumpff_series(z, _series_terms(zmax))
        chi2 = chi * chi
        u2 = chi2 * c
        u3 = chi2 * chi * s
        return 1.0 - alpha * u2, chi - alpha * u3, u2, u3
    u0 = np.cos(x)
    u1 = np.sin(x) / sa
    u2 = (1.0 - u0) / alpha
    u3 = (chi - u1) / alpha
    small = z < _Z_SERIES
    if np.any(small):
        i = np.flatnonzero(small)
        ci = chi[i]
        c, s = _stumpff_series(z[i], _series_terms(_Z_SERIES))
        u2[i] = ci * ci * c
        u3[i] = ci * ci * ci * s
        u1[i] = ci - alpha[i] * u3[i]
        u0[i] = 1.0 - alpha[i] * u2[i]
    return u0, u1, u2, u3


def _laguerre(chi, alpha, sa, rn, sig, beta, tau):
    """One Laguerre-Conway step (n = 5) on F(chi) = rn U1 + sig U2 + U3 - tau.

    Returns the new chi, the step, and U0..U3 and r moved to the new chi by a 2nd-order Taylor step
    (dU_n/dchi = U_{n-1}, dU0/dchi = -alpha U1)."""
    u0, u1, u2, u3 = _universal(chi, alpha, sa)
    f = rn * u1 + sig * u2 + u3 - tau         # universal Kepler equation residual
    fp = rn * u0 + sig * u1 + u2              # = r(chi) > 0
    fpp = sig * u0 + beta * u1                # beta = 1 - alpha rn
    disc = np.sqrt(np.abs(16.0 * fp * fp - 20.0 * f * fpp))
    d = 5.0 * f / (fp + disc)                 # Laguerre, sign(F') = +1
    h = 0.5 * d * d
    u3 = u3 - u2 * d + u1 * h
    u2 = u2 - u1 * d + u0 * h
    u1n = u1 - u0 * d - alpha * u1 * h
    u0 = u0 + alpha * u1 * d - alpha * u0 * h
    chi = chi - d
    r = rn * u0 + sig * u1n + u2
    return chi, d, u0, u1n, u2, u3, r


def _starter(sa, dm, sig, beta, rn, tau):
    """(chi guess, short). Short arcs (|n dt| < _SHORT_ARC everywhere in the chunk): Kepler's
    equation to 3rd order, rn chi + sig chi^2 / 2 + beta chi^3 / 6 = tau. Otherwise Kepler's
    equation in eccentric anomaly: e sin E0 = sig sqrt(alpha), e cos E0 = beta; M1 = M0 + n dt,
    E1 from the starter
    E = M + e sin M / (1 - sin(M+e) + sin M)."""
    if dm.size and float(np.max(np.abs(dm))) < _SHORT_ARC:
        # series reversion of y = x + a2 x^2 + a3 x^3 (x = chi, y = tau/rn): relative error
        # ~ (n dt)^3, so one Laguerre step converges
        y = tau / rn
        a2 = 0.5 * sig / rn
        a3 = beta / (6.0 * rn)
        return y * (1.0 - y * (a2 - y * (2.0 * a2 * a2 - a3))), True
    es = sig * sa
    e0 = np.arctan2(es, beta)
    m1 = e0 - es + dm
    m1 -= _TWO_PI * np.rint(m1 / _TWO_PI)
    e = np.hypot(es, beta)
    sm = np.sin(m1)
    ecorr = e * sm / (1.0 - np.sin(m1 + e) + sm)
    return (dm + ecorr - es) / sa, False      # dE = dM + (E1 - M1) - (E0 - M0)


def _solve_chunk(r0, v0, dt, mu, chi0, r_out, v_out, chi_out):
    """r0, v0 (n,3); dt (n,); chi0 (n,) or None -> fills r_out, v_out (n,3), chi_out (n,) (chi for
    the full dt)."""
    sqmu = math.sqrt(mu)
    rn, sig, alpha = _orbit_scalars(r0, v0, mu, check=False)
    if not np.all((alpha > 0.0) & (alpha < np.inf)):     # NaN, origin, non-elliptic
        raise _BadStates
    sa = np.sqrt(alpha)
    nmot = sqmu * alpha * sa                  # mean motion
    dm = nmot * dt                            # mean-anomaly change
    reduce = bool(dm.size) and float(np.max(np.abs(dm))) > math.pi
    if reduce:                                # reduce dt modulo the period: |dtr| <= T/2
        chi_period = _TWO_PI / sa             # chi advances 2 pi sqrt(a) per revolution
        k = np.rint(dm / _TWO_PI)
        dtr = dt - k * (_TWO_PI / nmot)
        dm = nmot * dtr
    else:
        dtr = dt
    tau = sqmu * dtr
    beta = 1.0 - alpha * rn
    steps = _FIXED_STEPS
    if chi0 is None:
        chi, short = _starter(sa, dm, sig, beta, rn, tau)
        steps = 1 if short else _FIXED_STEPS
    else:
        chi = chi0 - k * chi_period if reduce else np.array(chi0, dtype=float)
    for _ in range(steps):
        chi, d, u0, u1, u2, u3, r = _laguerre(chi, alpha, sa, rn, sig, beta, tau)
    todo = np.abs(d) > _TOL * np.abs(chi)
    if np.any(todo):
        idx = np.flatnonzero(todo)
        sub = [a[idx] for a in (chi, alpha, sa, rn, sig, beta, tau)]
        for _ in range(_MAX_STEPS):
            out = _laguerre(*sub)
            ok = np.abs(out[1]) <= _TOL * np.abs(out[0])
            done = idx[ok]
            chi[done], u0[done], u1[done], u2[done], u3[done], r[done] = (
                out[0][ok], out[2][ok], out[3][ok], out[4][ok], out[5][ok], out[6][ok])
            if ok.all():
                break
            keep = ~ok
            idx = idx[keep]
            sub = [out[0][keep]] + [a[keep] for a in sub[1:]]
        else:
            raise GeometryError(
                f"propagate: Kepler iteration did not converge for {idx.size} state(s) "
                "(eccentricity too close to 1?)")
    f = 1.0 - u2 / rn
    g = dtr - u3 / sqmu
    fd = -sqmu * u1 / (r * rn)
    gd = 1.0 - u2 / r
    np.multiply(f[:, None], r0, out=r_out)
    r_out += g[:, None] * v0
    np.multiply(fd[:, None], r0, out=v_out)
    v_out += gd[:, None] * v0
    if reduce:
        np.add(chi, k * chi_period, out=chi_out)
    else:
        chi_out[...] = chi


def propagate(r0, v0, dt, mu: float = MU_EARTH, *, chi0=None, return_chi: bool = False):
    """Two-body state after dt seconds (negative = backward) by universal variables.

    r0, v0: (...,3) [m, m/s] inertial; dt: (...) [s]; the batch shapes broadcast (e.g. r0 (n,3)
    with dt (m,1) gives (m,n,3)). chi0: optional guess of the universal anomaly [sqrt(m)] for the
    full dt, broadcastable to the batch (e.g. from a previous call with return_chi=True for nearby
    states and the same dt). Returns (r, v) with shapes (batch..., 3), plus chi (batch...) if
    return_chi.
    Raises GeometryError for hyperbolic/parabolic or non-finite states."""
    r0, v0, dt, shape = _as_states(r0, v0, dt)
    n = math.prod(shape)
    r0f = np.broadcast_to(r0, shape + (3,)).reshape(n, 3)
    v0f = np.broadcast_to(v0, shape + (3,)).reshape(n, 3)
    dtf = np.broadcast_to(dt, shape).reshape(n)
    if not np.all(np.isfinite(dt)):
        raise GeometryError("propagate: time offsets must be finite")
    chif = None
    if chi0 is not None:
        try:
            chif = np.broadcast_to(np.asarray(chi0, dtype=float), shape).reshape(n)
        except ValueError:
            raise GeometryError(f"propagate: chi0 does not broadcast to {shape}") from None
    r = np.empty((n, 3))
    v = np.empty((n, 3))
    chi = np.empty(n)
    try:
        for s in range(0, n, _CHUNK):
            sl = slice(s, s + _CHUNK)
            _solve_chunk(r0f[sl], v0f[sl], dtf[sl], mu, None if chif is None else chif[sl],
                         r[sl], v[sl], chi[sl])
    except _BadStates:
        _orbit_scalars(r0, v0, mu)            # raises GeometryError naming the count
        raise GeometryError("propagate: invalid states") from None
    r = r.reshape(shape + (3,))
    v = v.reshape(shape + (3,))
    if return_chi:
        return r, v, chi.reshape(shape)
    return r, v


# ------------------------------------------------------------------------------------------------
# state-transition matrix


# c4, c5 series coefficients: c_n(z) = sum_k (-z)^k / (n+2k)!; for z < 1, 9 terms leave
# < 1/22! ~ 9e-22 relative (the terms alternate and decrease)
_C4_COEF = [(-1.0) ** k / math.factorial(4 + 2 * k) for k in range(9)]
_C5_COEF = [(-1.0) ** k / math.factorial(5 + 2 * k) for k in range(9)]


def _stumpff_all(z: np.ndarray) -> list[np.ndarray]:
    """c0..c5(z), z >= 0, c_n = sum_k (-z)^k / (n+2k)!.

    z < 1: c4 and c5 by a fixed 9-term Horner series (whole-array operations, no per-term work
    on the small set), then the exact recurrence c_n = 1/n! - z c_{n+2} downwards (stable for
    z < 1: each step multiplies the error by z). z >= 1: closed forms from cos, sin. One pass
    over the arrays; no Python loop over cases."""
    small = z < 1.0
    zs = np.where(small, z, 0.0)
    c4s = _horner(_C4_COEF, zs, len(_C4_COEF))
    c5s = _horner(_C5_COEF, zs, len(_C5_COEF))
    c2s = 0.5 - zs * c4s
    c3s = 1.0 / 6.0 - zs * c5s
    ser = (1.0 - zs * c2s, 1.0 - zs * c3s, c2s, c3s, c4s, c5s)
    if small.all():
        return list(ser)
    zc = np.where(small, 1.0, z)
    s = np.sqrt(zc)
    c0, c1 = np.cos(s), np.sin(s) / s
    c2 = (1.0 - c0) / zc
    c3 = (1.0 - c1) / zc
    c4 = (0.5 - c2) / zc
    c5 = (1.0 / 6.0 - c3) / zc
    return [np.where(small, a, b) for a, b in zip(ser, (c0, c1, c2, c3, c4, c5), strict=True)]


def _col(a):
    return a[:, None]


def stm(r0, v0, dt, mu: float = MU_EARTH) -> np.ndarray:
    """Two-body state-transition matrix d(r, v)(dt) / d(r0, v0), shape (batch..., 6, 6).

    Exact (analytic) differentiation of the universal-variable solution used by `propagate`: the
    Lagrange coefficients f, g, fdot, gdot are functions of |r0|, sigma0, alpha and chi, where chi
    depends on the state through Kepler's equation (implicit-function theorem, dchi = -(U1 d|r0| +
    U2 dsigma0 + dF/dalpha dalpha) / r). Universal-function derivatives (Battin §4.5):
    dU_n/dchi = U_{n-1}, dU_n/dalpha = -(chi U_{n+1} - n U_{n+2}) / 2. The full (unreduced) chi is
    used so the secular along-track growth of multi-revolution arcs is included."""
    return propagate_stm(r0, v0, dt, mu)[2]


def propagate_stm(r0, v0, dt, mu: float = MU_EARTH):
    """(r, v, phi): `propagate` and `stm` of the same states and times in one call (one Kepler
    solve instead of two); r, v (batch..., 3) are exactly those of `propagate`, phi (batch..., 6,
    6) exactly that of `stm`."""
    r0, v0, dt, shape = _as_states(r0, v0, dt)
    n = math.prod(shape)
    rv0 = np.broadcast_to(r0, shape + (3,)).reshape(n, 3)
    vv0 = np.broadcast_to(v0, shape + (3,)).reshape(n, 3)
    rt, vt, chi = propagate(rv0, vv0, np.broadcast_to(dt, shape).reshape(n), mu, return_chi=True)
    sqmu = math.sqrt(mu)
    rn, sig, alpha = _orbit_scalars(rv0, vv0, mu, check=False)
    c = _stumpff_all(alpha * chi * chi)
    u = [chi ** k * c[k] for k in range(6)]
    ua = [-0.5 * (chi * u[k + 1] - k * u[k + 2]) for k in range(4)]   # dU_k/dalpha
    r = rn * u[0] + sig * u[1] + u[2]
    zero = np.zeros((n, 3))
    g_rn = np.concatenate([rv0 / rn[:, None], zero], axis=1)            # gradients, (n, 6)
    g_sig = np.concatenate([vv0, rv0], axis=1) / sqmu
    g_al = np.concatenate([-2.0 * rv0 / rn[:, None] ** 3, -2.0 * vv0 / mu], axis=1)
    f_al = rn * ua[1] + sig * ua[2] + ua[3]
    g_chi = -(u[1][:, None] * g_rn + u[2][:, None] * g_sig + f_al[:, None] * g_al) / r[:, None]
    d = [None] * 4
    d[0] = (-alpha * u[1])[:, None] * g_chi + ua[0][:, None] * g_al
    for k in (1, 2, 3):
        d[k] = u[k - 1][:, None] * g_chi + ua[k][:, None] * g_al
    g_r = (u[0][:, None] * g_rn + rn[:, None] * d[0] + u[1][:, None] * g_sig
           + sig[:, None] * d[1] + d[2])
    grad_f = -d[2] / _col(rn) + _col(u[2] / rn**2) * g_rn
    grad_g = (_col(u[1]) * g_rn + _col(rn) * d[1] + _col(u[2]) * g_sig + _col(sig) * d[2]) / sqmu
    grad_fd = -sqmu * (d[1] / _col(r * rn)
                       - _col(u[1]) * (g_r / _col(r * r * rn) + g_rn / _col(r * rn * rn)))
    grad_gd = -d[2] / _col(r) + _col(u[2] / r**2) * g_r
    f = 1.0 - u[2] / rn
    g = (rn * u[1] + sig * u[2]) / sqmu
    fd = -sqmu * u[1] / (r * rn)
    gd = 1.0 - u[2] / r
    eye = np.eye(3)
    phi = np.empty((n, 6, 6))
    phi[:, :3, :3] = f[:, None, None] * eye
    phi[:, :3, 3:] = g[:, None, None] * eye
    phi[:, 3:, :3] = fd[:, None, None] * eye
    phi[:, 3:, 3:] = gd[:, None, None] * eye
    phi[:, :3, :] += rv0[:, :, None] * grad_f[:, None, :] + vv0[:, :, None] * grad_g[:, None, :]
    phi[:, 3:, :] += rv0[:, :, None] * grad_fd[:, None, :] + vv0[:, :, None] * grad_gd[:, None, :]
    return rt.reshape(shape + (3,)), vt.reshape(shape + (3,)), phi.reshape(shape + (6, 6))


# ------------------------------------------------------------------------------------------------
# Orbit quantities the maneuver sweep needs besides `propagate`: the terms of Kepler's equation
# in eccentric-anomaly-difference form (for the warm start of the forward propagation) and ΔSMA.
#
#     n·Δt = ΔE + e·sinE0·(1 − cos ΔE) − e·cosE0·sin ΔE,   e·sinE0 = r0·v0/√(μa),  e·cosE0 = 1 − r0/a
# and, differenced from Kepler's equation M = E − e·sinE, ΔE = n·Δt + e·sinE1 − e·sinE0, which gives
# the anomaly change of a post-burn arc to ~1e-5 rad from the unperturbed end point.  The universal
# anomaly of `propagate` is χ = √a·ΔE for elliptic orbits.


def orbit_terms(r0: np.ndarray, v0: np.ndarray, mu: float = MU_EARTH):
    """(|r0|, 1/a, n, e·sinE0, e·cosE0) of the state(s); GeometryError if not elliptic."""
    rn = np.linalg.norm(r0, axis=-1)
    inv_a = 2.0 / rn - np.einsum("...i,...i->...", v0, v0) / mu
    if np.any(~(inv_a > 0.0)):
        raise GeometryError("orbit is not elliptic (energy >= 0): two-body propagation refused")
    n = np.sqrt(mu * inv_a**3)
    esin = np.einsum("...i,...i->...", r0, v0) * np.sqrt(inv_a / mu)
    ecos = 1.0 - rn * inv_a
    return rn, inv_a, n, esin, ecos


def delta_sma(v: np.ndarray, dv_vec: np.ndarray, r: np.ndarray, mu: float = MU_EARTH):
    """Change of semi-major axis from adding dv_vec to v at position r (vis-viva, McKinley eq. 3).

    Written as Δ(1/a) = −(2 v·Δv + |Δv|²)/μ so that a 1 mm/s burn is not lost in rounding.
    """
    rn = np.linalg.norm(r, axis=-1)
    inv_a = 2.0 / rn - np.einsum("...i,...i->...", v, v) / mu
    d_inv_a = -(2.0 * np.einsum("...i,...i->...", v, dv_vec)
                + np.einsum("...i,...i->...", dv_vec, dv_vec)) / mu
    a = 1.0 / inv_a
    return -a * a * d_inv_a / (1.0 + a * d_inv_a)
