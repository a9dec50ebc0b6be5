"""Orbit quantities the sweep needs besides rmm.kepler.propagate: the terms of Kepler's equation
in eccentric-anomaly-difference form (for the warm start of the forward propagation) and ΔSMA.

    n·Δt = ΔE + e·sinE0·(1 − cos ΔE) − e·cosE0·sin ΔE,   e·sinE0 = r0·v0/√(μa),  e·cosE0 = 1 − r0/a
and, differenced from Kepler's equation M = E − e·sinE, ΔE = n·Δt + e·sinE1 − e·sinE0, which gives
the anomaly change of a post-burn arc to ~1e-5 rad from the unperturbed end point.  The universal
anomaly of rmm.kepler is χ = √a·ΔE for elliptic orbits.
"""
from __future__ import annotations

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError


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
