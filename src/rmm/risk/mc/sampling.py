r"""Drawing the two objects' states at TCA: in equinoctial elements (default) or Cartesian.

Equinoctial (CARA note §6.1, Pc_MC_Kep2body; Hall et al. 2018, AAS 18-244; Hall et al. 2023,
AAS 23-398): the CDM's Cartesian Gaussian N(X̄, P) at TCA is read as the linear image of a
Gaussian in equinoctial elements, Ē = E(X̄), Q = K P Kᵀ with K = ∂E/∂X at X̄ (CARA note §1.5).
K is taken here by central differences of rmm.geometry.equinoctial.from_cartesian (steps
6e-6 |r| and 6e-6 |v|, λ differences unwrapped), not from the analytic Jacobian, so that this
Monte Carlo shares no linearisation code with the 3-D Nc; tests/test_montecarlo_equinoctial.py
checks that K agrees with the inverse of the analytic ∂X/∂E. Q is eigen-decomposed, negative
eigenvalues are set to 0 (CARA's clip for sampling, CARA note §4), and E = Ē + V diag(√λ) z with z
standard normal (only the columns with λ > 0 are drawn). The retrograde factor is f_r = −1 when
the mean orbit's inclination lies in (0.95π, 1.05π), else +1 (CARA SDK). A sample whose elements
are not those of an ellipse (n ≤ 0 or a_f² + a_g² ≥ 1: the Gaussian's tails) is invalid: it is
counted and left out of the trials.

Cartesian (for comparison; what Hall et al. 2018 warn against): X = X̄ + F z with F Fᵀ = P
eigen-clipped in correlation form (`sampling_factor`); each sample is then converted to elements
exactly (from_cartesian) and moved by the same two-body code; hyperbolic samples are invalid.

Units SI: m, m/s, rad, rad/s; μ = 3.986004418e14 m³/s².
"""

from __future__ import annotations

import math

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import CovarianceError, GeometryError
from rmm.geometry.equinoctial import from_cartesian, solve_kepler
from rmm.risk.mc.orbits import Orbits

__all__ = ["CartesianSampler", "EquinoctialSampler", "element_jacobian_fd", "retrograde_factor",
           "sampling_factor"]

_EIG_RTOL = 1e-12      # negative eigenvalues above -this x the largest are rounding
_FD_STEP = 6e-6        # relative central-difference step (~ eps^(1/3))


def check_covariance(cov, name: str) -> np.ndarray:
    try:
        c = np.array(cov, dtype=float)
    except (TypeError, ValueError):
        raise CovarianceError(f"{name}: covariance is not numeric") from None
    if c.shape != (6, 6):
        raise CovarianceError(f"{name}: covariance must be 6x6, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise CovarianceError(f"{name}: covariance has non-finite entries")
    scale = max(float(np.max(np.abs(c))), 1e-300)
    if np.max(np.abs(c - c.T)) > 1e-8 * scale:
        raise CovarianceError(f"{name}: covariance is not symmetric")
    if np.any(np.diag(c) < 0):
        raise CovarianceError(f"{name}: covariance has negative variances")
    return 0.5 * (c + c.T)


def sampling_factor(cov, name: str) -> tuple[np.ndarray, bool, float]:
    """A (6,6) factor F with F F^T = the covariance (eigen-clipped to PSD in correlation form).

    Returns (F, repaired, min_eig) where min_eig is the smallest eigenvalue of the correlation
    matrix before clipping."""
    c = check_covariance(cov, name)
    diag = np.diag(c).copy()
    if np.all(diag == 0):
        return np.zeros((6, 6)), False, 0.0
    sd = np.sqrt(diag)
    inv = np.where(sd > 0, 1.0 / np.where(sd > 0, sd, 1.0), 0.0)
    corr = c * inv[:, None] * inv[None, :]
    w, q = np.linalg.eigh(corr)
    min_eig = float(w[0])
    repaired = min_eig < -_EIG_RTOL * max(float(w[-1]), 1.0)
    w = np.clip(w, 0.0, None)
    f = sd[:, None] * (q * np.sqrt(w)[None, :])
    return f, bool(repaired), min_eig


def retrograde_factor(r, v) -> float:
    """f_r = −1 when the inclination lies in (0.95π, 1.05π) (CARA SDK's Monte Carlo), else +1."""
    h = np.cross(r, v)
    inc = math.acos(max(-1.0, min(1.0, float(h[2] / np.linalg.norm(h)))))
    return -1.0 if 0.95 * math.pi < inc < 1.05 * math.pi else 1.0


def element_jacobian_fd(r, v, mu: float = MU_EARTH, fr: float = 1.0) -> np.ndarray:
    """K = ∂E/∂X (6x6) at (r, v) by central differences of from_cartesian."""
    x = np.concatenate([np.asarray(r, float), np.asarray(v, float)])
    h = np.empty(6)
    h[:3] = _FD_STEP * np.linalg.norm(x[:3])
    h[3:] = _FD_STEP * np.linalg.norm(x[3:])
    steps = np.eye(6) * h
    xp = x + steps
    xm = x - steps
    ep = from_cartesian(xp[:, :3], xp[:, 3:], mu, fr)      # (6 steps, 6 elements)
    em = from_cartesian(xm[:, :3], xm[:, 3:], mu, fr)
    diff = ep - em
    diff[:, 5] = np.mod(diff[:, 5] + math.pi, 2.0 * math.pi) - math.pi   # λ is an angle
    return (diff / (2.0 * h[:, None])).T


def _f_ref(el):
    f = float(solve_kepler(el[5], el[1], el[2]))
    return f, math.sin(f), math.cos(f)


def _a_ref(el, mu):
    return float(el[0]), float(np.cbrt(mu / el[0] ** 2))


class EquinoctialSampler:
    """Samples of one object in equinoctial elements at TCA (module docstring)."""

    def __init__(self, r, v, cov, name: str, mu: float = MU_EARTH):
        p = check_covariance(cov, name)
        self.mu = mu
        self.fr = retrograde_factor(r, v)
        self.mean = from_cartesian(r, v, mu, self.fr)
        if not np.all(np.isfinite(self.mean)):
            raise GeometryError(f"{name}: state is not on an ellipse (hyperbolic, parabolic or "
                                "rectilinear): no equinoctial elements")
        k = element_jacobian_fd(r, v, mu, self.fr)
        q = k @ p @ k.T
        self.q = 0.5 * (q + q.T)
        w, vec = np.linalg.eigh(self.q)
        top = max(float(w[-1]), 0.0)
        self.repaired = bool(w[0] < -_EIG_RTOL * top)
        d = np.sqrt(np.clip(np.diag(self.q), 0.0, None))
        inv = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 0.0)
        self.min_eig = float(np.linalg.eigvalsh(self.q * inv[:, None] * inv[None, :])[0]) \
            if top > 0 else 0.0
        keep = w > 0
        self.factor = np.ascontiguousarray(vec[:, keep] * np.sqrt(w[keep]))   # (6, k)
        self.f_ref = _f_ref(self.mean)
        self.a_ref = _a_ref(self.mean, mu)

    def elements(self, rng, nb: int) -> np.ndarray:
        """nb samples of the elements at TCA, (6, nb)."""
        return _combine(self.mean, self.factor, rng, nb)

    def orbits(self, el) -> Orbits:
        """Orbits at TCA of valid element samples (6, m)."""
        return Orbits.from_elements(el, self.fr, self.mu, self.f_ref, self.a_ref, self.mean)


class CartesianSampler:
    """Samples of one object as a Gaussian in Cartesian position and velocity at TCA."""

    def __init__(self, r, v, cov, name: str, mu: float = MU_EARTH):
        self.mu = mu
        self.fr = retrograde_factor(r, v)
        self.x = np.concatenate([np.asarray(r, float), np.asarray(v, float)])
        self.mean = mean = from_cartesian(r, v, mu, self.fr)
        if not np.all(np.isfinite(mean)):
            raise GeometryError(f"{name}: state is not on an ellipse (hyperbolic, parabolic or "
                                "rectilinear): no equinoctial elements")
        f, self.repaired, self.min_eig = sampling_factor(cov, name)
        keep = np.any(f != 0, axis=0)
        self.factor = np.ascontiguousarray(f[:, keep])
        self.f_ref = _f_ref(mean)
        self.a_ref = _a_ref(mean, mu)

    def elements(self, rng, nb: int) -> np.ndarray:
        """nb Cartesian samples converted to elements at TCA, (6, nb) (NaN: not an ellipse)."""
        x = _combine(self.x, self.factor, rng, nb)
        return np.ascontiguousarray(from_cartesian(x[:3].T, x[3:].T, self.mu, self.fr).T)

    def orbits(self, el) -> Orbits:
        return Orbits.from_elements(el, self.fr, self.mu, self.f_ref, self.a_ref, self.mean)


def _combine(mean, factor, rng, nb):
    """mean[:, None] + factor @ z for z standard normal (k, nb): rows of the result are the six
    components (structure of arrays). Plain multiply-adds: a BLAS call here leaves OpenBLAS
    threads spinning, which slows everything after it on a 2-core machine."""
    k = factor.shape[1]
    out = np.empty((6, nb))
    if k == 0:
        out[:] = mean[:, None]
        return out
    z = rng.standard_normal((k, nb))
    for i in range(6):
        row = out[i]
        np.multiply(z[0], factor[i, 0], out=row)
        for j in range(1, k):
            row += factor[i, j] * z[j]
        row += mean[i]
    return out
