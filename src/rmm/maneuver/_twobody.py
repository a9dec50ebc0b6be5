"""Two-body propagation with a caller-supplied initial guess for the anomaly change.

The maneuver sweep propagates ~3e5 states that differ from one known orbit by a Δv of a few cm/s.
For these the change of eccentric anomaly over the arc is known to ~1e-5 rad from the unperturbed
orbit, so Newton's method on Kepler's equation (in eccentric-anomaly-difference form, valid for any
elliptic orbit and any number of revolutions) converges in 2–3 iterations instead of ~10.  The
method is still full two-body propagation: the loop runs until the last Newton step is below
1e-11 rad (≈ 0.1 mm at LEO), then positions and velocities come from the exact Lagrange f, g.

Formulation (Battin §4.4 / Vallado alg. 8 in ΔE form; x = ΔE):
    n·Δt = x + σ0/√a·(1 − cos x) − (1 − r0/a)·sin x,   σ0 = r0·v0/√μ
    f = 1 − (a/r0)(1 − cos x),   g = Δt − (x − sin x)/n
    ḟ = −√(μa)·sin x/(r·r0),     ġ = 1 − (a/r)(1 − cos x),   r = a(1 + σ0/√a·sin x − (1 − r0/a)cos x)
"""

from __future__ import annotations

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError

_STEP_TOL = 1e-11  # rad
_MAX_ITER = 60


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


def propagate_guess(r0, v0, dt, x0=None, mu: float = MU_EARTH):
    """Propagate (r0, v0) by dt (broadcasting).  x0: initial guess of ΔE (default n·dt·a/r0).

    Returns (r, v, x) with x the converged eccentric-anomaly change.
    """
    r0 = np.asarray(r0, float)
    v0 = np.asarray(v0, float)
    dt = np.asarray(dt, float)
    rn, inv_a, n, esin, ecos = orbit_terms(r0, v0, mu)
    m = n * dt
    x = m / (rn * inv_a) if x0 is None else np.asarray(x0, float)
    x = np.array(np.broadcast_to(x, np.broadcast_shapes(x.shape, m.shape)), dtype=float)
    for _ in range(_MAX_ITER):
        s, c = np.sin(x), np.cos(x)
        step = (x + esin * (1.0 - c) - ecos * s - m) / (1.0 + esin * s - ecos * c)
        np.clip(step, -1.0, 1.0, out=step)
        x -= step
        if np.max(np.abs(step), initial=0.0) < _STEP_TOL:
            break
    else:  # pragma: no cover - only for pathological eccentricities
        raise GeometryError("Kepler's equation did not converge")
    # sin, cos at the final x from the last ones (|step| < 1e-11: error ~1e-22)
    s, c = s - c * step, c + s * step
    omc = 1.0 - c  # absolute error ~1e-16: < 1e-9 m in position
    a = 1.0 / inv_a
    r = a * (1.0 + esin * s - ecos * c)
    f = 1.0 - (a / rn) * omc
    g = dt - (x - s) / n
    fdot = -np.sqrt(mu * a) * s / (r * rn)
    gdot = 1.0 - (a / r) * omc
    rv = f[..., None] * r0 + g[..., None] * v0
    vv = fdot[..., None] * r0 + gdot[..., None] * v0
    return rv, vv, x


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
