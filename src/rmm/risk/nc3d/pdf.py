"""The two objects' Gaussians in equinoctial elements at TCA (CARA note §1, Hall 2021).

Each object's inertial state and 6×6 Cartesian covariance at TCA is read as the first-order image
of a Gaussian in equinoctial elements E = (n, a_f, a_g, χ, ψ, λ): mean Ē = E(r, v), covariance
Q = K P Kᵀ with K = (∂X/∂E)⁻¹ (CARA note §1.5, rmm.geometry.equinoctial.gaussian_from_cartesian).
That Gaussian moves exactly under two-body motion (only λ changes, §2.1), which is what keeps the
curvature of a long in-track uncertainty.

Retrograde re-orientation (§1.2): the elements with f_r = +1 are singular for a retrograde
equatorial orbit, so when either object is near it (1 + h_z/|h| < 1e-6) both states and
covariances are re-expressed in the inertial frame with axes x' = ŷ, y' = ẑ, z' = x̂. Nc is
invariant under that rotation, so nothing is rotated back.

Units SI (m, m/s, m², m²/s, m²/s²; μ = 3.986004418e14 m³/s², the same value as CARA's km-based
398600.4418 km³/s², so the elements are identical). Q is not remediated (CARA's default
remediate_NPD_TCA_eq_covariances = false): it may be non-positive-definite when P is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmm.constants import MU_EARTH
from rmm.geometry import equinoctial as eq

__all__ = ["PairPdf", "pair_pdf", "stack_pairs", "UndefinedElements"]


class UndefinedElements(ValueError):
    """A state whose equinoctial elements do not exist (not elliptic, rectilinear, ...): no Nc."""


@dataclass(frozen=True)
class PairPdf:
    """Both objects at TCA, index 0 = object 1 (primary), 1 = object 2 (secondary).

    r, v (2, 3) [m, m/s] and cov (2, 6, 6) in the frame used (rotated if `reoriented`);
    e0 (2, 6) mean elements, q0 (2, 6, 6) their covariance; j0 (2, 6, 6) = ∂X/∂E at the mean."""

    r: np.ndarray
    v: np.ndarray
    cov: np.ndarray
    e0: np.ndarray
    q0: np.ndarray
    j0: np.ndarray
    reoriented: bool = False
    mu: float = MU_EARTH


def _reorient(r, v, cov, m3):
    m6 = np.zeros((6, 6))
    m6[:3, :3] = m3
    m6[3:, 3:] = m3
    return r @ m3.T, v @ m3.T, m6 @ cov @ m6.T


def pair_pdf(r1, v1, cov1, r2, v2, cov2, *, mu: float = MU_EARTH,
             reorient: bool = True) -> PairPdf:
    """The PairPdf of two inertial states at TCA; UndefinedElements (with the reason) when an
    object's elements do not exist (CARA: E = NaN and Pc = NaN)."""
    r = np.stack([np.asarray(r1, float), np.asarray(r2, float)])
    v = np.stack([np.asarray(v1, float), np.asarray(v2, float)])
    cov = np.stack([np.asarray(cov1, float), np.asarray(cov2, float)])
    rotated = False
    if reorient and np.any(eq.near_retrograde(r, v)):
        # CARA's x' = y, y' = z, z' = x; if that makes the other orbit retrograde (its h along
        # −x), the second cyclic permutation: two orbits cannot block all three axes
        for m3 in (eq.REORIENT, eq.REORIENT @ eq.REORIENT):
            rr, vv, cc = _reorient(r, v, cov, m3)
            if not np.any(eq.near_retrograde(rr, vv)):
                break
        r, v, cov, rotated = rr, vv, cc, True
    e0, q0, j0 = eq.gaussian_from_cartesian(r, v, cov, mu)
    for k, label in enumerate(("object 1", "object 2")):
        if not np.all(np.isfinite(e0[k])):
            raise UndefinedElements(f"{label}: equinoctial elements undefined ({_why(r[k], v[k], mu)})")
        if not np.all(np.isfinite(q0[k])):
            raise UndefinedElements(f"{label}: element covariance not finite")
    return PairPdf(r, v, cov, e0, q0, j0, rotated, mu)


def stack_pairs(pdfs, index) -> PairPdf:
    """One PairPdf whose arrays carry a point axis after the object axis (r, v (2, N, 3), cov, q0,
    j0 (2, N, 6, 6), e0 (2, N, 6)): point k is pair pdfs[index[k]]. peak_overlap and
    relative_gaussian evaluate such a stack point by point, so points of several events go
    through one vectorised call. All pairs must share μ."""
    index = np.asarray(index, dtype=int)
    mus = {p.mu for p in pdfs}
    if len(mus) != 1:
        raise ValueError("stack_pairs: the pairs use different μ")

    def stack(name):
        return np.stack([getattr(p, name) for p in pdfs], axis=1)[:, index]

    return PairPdf(stack("r"), stack("v"), stack("cov"), stack("e0"), stack("q0"), stack("j0"),
                   any(pdfs[i].reoriented for i in set(index.tolist())), mus.pop())


def _why(r, v, mu) -> str:
    rn, v2 = np.linalg.norm(r), float(v @ v)
    if not (2.0 * mu / rn - v2 > 0.0):
        return "orbit not elliptic: v² >= 2μ/r"
    if np.linalg.norm(np.cross(r, v)) <= 0.0:
        return "rectilinear orbit: r × v = 0"
    return "degenerate orbit (a too small, e >= 1, or equatorial retrograde)"
