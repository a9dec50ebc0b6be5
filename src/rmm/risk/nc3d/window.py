r"""Where in time to look: Coppola's linear conjunction bounds, the orbital periods, and the limits
of the encounter segment (CARA note §3.2; Coppola 2012b eqs 4–16).

Coppola's bounds (metres, the TCA relative state r = r2 − r1, v = v2 − v1, A = (C1 + C2)[pos]):
x̂ = v/|v|, ŷ ∝ r − x̂(x̂·r), ẑ = x̂ × ŷ; A_e = R A Rᵀ (R rows x̂, ŷ, ẑ); η² = A_e[0,0],
w = A_e[1:3, 0], P⊥ = A_e[1:3, 1:3], b = P⊥⁻¹ w, σ_v2 = √max(0, 2(η² − bᵀw)), q0 = bᵀ r_e[1:3],
d_min = −H|b|, d_max = H√(1 + |b|²), α = erfcinv(γ):
    τ0 = (q0 − d_max − α σ_v2)/|v|,   τ1 = (q0 − d_min + α σ_v2)/|v|     (|v| ≈ 0 → ∓∞).

Periods from vis-viva, P = 2πμ (2μ/r − v²)^(−3/2).

Encounter segment [T_A, T_B]: the two mean orbits' separation |r2 − r1|² (two-body motion)
sampled at 51 times over ±min(1.1 max(P1, P2), 2.2 min(P1, P2)); the interior local maxima nearest
below min(0, τ_m) and above max(0, τ_m) are refined by bisection on the sign of
d|r2 − r1|²/dt = 2 r·v (to P0/100, at most 100 halvings); T_A, T_B are those maxima. If either is
missing, T_A, T_B = ∓P0/2, P0 = min(P1, P2). (CARA's wording is "bisection to TolX = P0/100";
bisection on the derivative's sign is this module's reading of it.) `segment_search` is that search
for any two-body propagation of the pair; `segment_limits` runs it with the equinoctial λ-only
motion of nc3d's mean elements.

This module is the one home of the Coppola bounds and the segment search: the Monte Carlo's
window (rmm.risk.mc.window) uses both with its own Cartesian Kepler propagation.
"""

from __future__ import annotations

import math

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry import equinoctial as eq
from rmm.risk._ndtr import erfcinv  # scalar, without importing scipy (0.2-0.3 s)

__all__ = ["coppola_bounds", "period", "segment_limits", "segment_search"]

_EPS100 = 100.0 * np.finfo(float).eps


def coppola_bounds(r1, v1, cov1, r2, v2, cov2, hbr: float, gamma: float = 1e-16, *,
                   strict: bool = False):
    """(τ0, τ1) [s from TCA]: Coppola's linear-motion conjunction bounds for tolerance γ. States
    [m, m/s] at TCA, covariances (6, 6) or (3, 3) [m²]; (−inf, inf) when the relative velocity
    vanishes. strict: raise GeometryError when the bounds do not exist (P⊥ singular, not
    finite, τ0 >= τ1) instead of using P⊥'s pseudo-inverse (the Monte Carlo's window wants that)."""
    r = np.asarray(r2, float) - np.asarray(r1, float)
    v = np.asarray(v2, float) - np.asarray(v1, float)
    a = np.asarray(cov1, float)[:3, :3] + np.asarray(cov2, float)[:3, :3]
    speed = float(np.linalg.norm(v))
    if not speed >= _EPS100:
        return -math.inf, math.inf
    x = v / speed
    y = r - x * (x @ r)
    if np.linalg.norm(y) <= 0.0:                      # r ∥ v: any perpendicular axis
        y = np.cross(x, np.eye(3)[np.argmin(np.abs(x))])
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    rot = np.stack([x, y, z])
    a_e = rot @ a @ rot.T
    r_e = rot @ r
    eta2 = a_e[0, 0]
    w = a_e[1:, 0]
    try:
        b = np.linalg.solve(a_e[1:, 1:], w)
    except np.linalg.LinAlgError as exc:              # singular P⊥ (e.g. a zero covariance)
        if strict:
            raise GeometryError("Coppola bounds undefined: singular covariance across the "
                                "relative velocity") from exc
        b = np.linalg.pinv(a_e[1:, 1:]) @ w
    sigma = math.sqrt(max(0.0, 2.0 * (eta2 - b @ w)))
    q0 = b @ r_e[1:]
    d_min = -hbr * math.sqrt(b @ b)
    d_max = hbr * math.sqrt(1.0 + b @ b)
    alpha = float(erfcinv(gamma))
    tau0 = (q0 - d_max - alpha * sigma) / speed
    tau1 = (q0 - d_min + alpha * sigma) / speed
    if strict and not (math.isfinite(tau0) and math.isfinite(tau1) and tau0 < tau1):
        raise GeometryError(f"Coppola bounds undefined ({tau0}, {tau1})")
    return float(tau0), float(tau1)


def period(r, v, mu: float = MU_EARTH) -> float:
    """Orbital period [s] from vis-viva; NaN if not elliptic."""
    r, v = np.asarray(r, float), np.asarray(v, float)
    e = 2.0 * mu / np.linalg.norm(r) - v @ v
    return float(2.0 * math.pi * mu * e ** -1.5) if e > 0 else math.nan


def _separation(e0, t, mu):
    """|r2 − r1|² and its time derivative at times t for the mean elements e0 (2, 6)."""
    r, v = eq.to_cartesian(e0[:, None, :], np.asarray(t, float)[None, :], mu)
    dr, dv = r[1] - r[0], v[1] - v[0]
    return np.sum(dr * dr, axis=-1), 2.0 * np.sum(dr * dv, axis=-1)


def _refine_max(separation, lo, hi, tol):
    """A maximum of the separation between lo and hi (derivative + at lo, − at hi): bisection."""
    for _ in range(100):
        if hi - lo <= tol:
            break
        mid = 0.5 * (lo + hi)
        if separation(np.array([mid]))[1][0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def segment_search(separation, p1: float, p2: float, tau_m: float, rel_tol: float = 0.01):
    """(T_A, T_B, found) [s from TCA] of the module doc for a pair whose separation(t) → (|r2 −
    r1|², d|r2 − r1|²/dt) at times t (1-D array) comes from any two-body propagation; the maxima
    are refined to rel_tol·P0 (CARA: P0/100). found is False when CARA's fallback ∓P0/2 was used."""
    p0 = min(p1, p2)
    half = min(1.10 * max(p1, p2), 2.20 * p0)
    t = np.linspace(-half, half, 51)
    d2, _ = separation(t)
    interior = np.flatnonzero((d2[1:-1] > d2[:-2]) & (d2[1:-1] >= d2[2:])) + 1
    tm = tau_m if math.isfinite(tau_m) else 0.0
    below = interior[t[interior] < min(0.0, tm)]
    above = interior[t[interior] > max(0.0, tm)]
    if below.size == 0 or above.size == 0:
        return -0.5 * p0, 0.5 * p0, False
    tol = rel_tol * p0
    ja, jb = below[-1], above[0]
    t_a = _refine_max(separation, t[ja - 1], t[ja + 1], tol)
    t_b = _refine_max(separation, t[jb - 1], t[jb + 1], tol)
    if not t_a < t_b:
        return -0.5 * p0, 0.5 * p0, False
    return float(t_a), float(t_b), True


def segment_limits(e0, p1: float, p2: float, tau_m: float, mu: float = MU_EARTH):
    """(T_A, T_B, found) [s from TCA]: the encounter segment of the mean elements e0 (2, 6)
    between the separation maxima around TCA and τ_m (segment_search, CARA's P0/100)."""
    return segment_search(lambda t: _separation(e0, t, mu), p1, p2, tau_m)
