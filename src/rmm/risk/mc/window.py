"""The Monte Carlo's time window and sample count.

* `coppola_bounds`: Coppola (2012b, AAS 12-248) linear-encounter bounds (τ0, τ1) for tolerance γ,
  as CARA computes them (CARA note §3.2, conj_bounds_Coppola); the one implementation is
  rmm.risk.nc3d.window's, here with an error when the bounds do not exist.
* `default_window`: the standalone window: the Coppola bounds (γ = 1e-16) clipped to ±P_min/4,
  or ±P_min/4 (CARA's Pc_MC_Kep2body default span) when the bounds do not exist (no relative
  velocity).
* `encounter_segment`: CARA's encounter-segment limits [T_A, T_B] (CARA note §3.2): the maxima
  of the mean orbits' distance nearest before and after TCA (rmm.risk.nc3d.window's search, with
  Kepler propagation). The Monte Carlo never widens its window beyond them: the next minimum of
  the distance is another encounter.
* `sdmc_window`: the window PcMultiStepWithSDMC gives SDMC from the 3-D Nc's conjunction interval
  (CARA note §6.2).
* `required_samples`: CARA's EstimateRequiredSamples(Pc, 0.1, 0.95)-style count for ~400 hits.
Times in seconds from TCA.
"""

from __future__ import annotations

import math

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry.kepler import orbit_period
from rmm.risk.nc3d import window as nc3d_window

__all__ = ["coppola_bounds", "default_window", "encounter_segment", "required_samples",
           "sdmc_window"]

CARA_MAX_SAMPLES = 37_000_000     # Pc_SDMC's max_num_trials (CARA note §6.2)


def coppola_bounds(r1, v1, cov1, r2, v2, cov2, hbr: float, gamma: float = 1e-16):
    """(τ0, τ1): the times outside which the linear-motion collision rate holds less than γ of
    the Pc (Coppola 2012b eqs 4–16; CARA note §3.2), computed by rmm.risk.nc3d.window. States
    [m, m/s] at TCA, covariances (6,6) or (3,3) [m²]. Returns (−inf, inf) when the relative
    velocity vanishes; GeometryError when the bounds do not exist."""
    return nc3d_window.coppola_bounds(r1, v1, cov1, r2, v2, cov2, hbr, gamma, strict=True)


def min_period(r1, v1, r2, v2, mu: float = MU_EARTH) -> float:
    """The shorter of the two orbital periods [s] (GeometryError if not elliptic)."""
    return float(np.min(orbit_period(np.stack([r1, r2]), np.stack([v1, v2]), mu)))


def default_window(r1, v1, cov1, r2, v2, cov2, hbr: float, mu: float = MU_EARTH):
    """Coppola bounds (γ = 1e-16) clipped to ±P_min/4; ±P_min/4 when they do not exist."""
    quarter = 0.25 * min_period(r1, v1, r2, v2, mu)
    try:
        t0, t1 = coppola_bounds(r1, v1, cov1, r2, v2, cov2, hbr)
    except (GeometryError, np.linalg.LinAlgError):
        return -quarter, quarter
    t0, t1 = max(t0, -quarter), min(t1, quarter)
    return (t0, t1) if t0 < t1 else (-quarter, quarter)


def sdmc_window(ta_conj: float, tb_conj: float, t_a: float | None = None,
                t_b: float | None = None, violations: bool = False):
    """The SDMC window PcMultiStepWithSDMC derives from the 3-D Nc (CARA note §6.2).

    ta_conj, tb_conj: the 3-D Nc's conjunction interval (TaConj, TbConj); t_a, t_b: the encounter
    segment (T_A, T_B). The window is centred on tmid = (TaConj + TbConj)/2 with half-width
    max(3 (TbConj − TaConj), 180 s)/2, clipped to [T_A, T_B]; the whole segment when the 3-D Nc
    had usage violations. Without a segment (the 2-D Nc fallback) nothing is clipped."""
    if violations:
        if t_a is None or t_b is None:
            raise GeometryError("sdmc_window: the whole segment needs t_a and t_b")
        return float(t_a), float(t_b)
    ta_conj, tb_conj = float(ta_conj), float(tb_conj)
    if not (math.isfinite(ta_conj) and math.isfinite(tb_conj) and ta_conj <= tb_conj):
        raise GeometryError(f"sdmc_window: bad conjunction interval ({ta_conj}, {tb_conj})")
    mid = 0.5 * (ta_conj + tb_conj)
    half = 0.5 * max(3.0 * (tb_conj - ta_conj), 180.0)
    lo, hi = mid - half, mid + half
    if t_a is not None:
        lo = max(lo, float(t_a))
    if t_b is not None:
        hi = min(hi, float(t_b))
    if not lo < hi:
        raise GeometryError(f"sdmc_window: empty window ({lo}, {hi})")
    return lo, hi


def required_samples(pc: float | None, rel: float = 0.1, confidence: float = 0.95,
                     minimum: int = 10_000, maximum: int = CARA_MAX_SAMPLES) -> int:
    """Sample pairs for a relative 'confidence' half-width 'rel' of the estimate at Pc = pc by
    the normal approximation, N = (z/rel)² (1 − pc)/pc, z = Φ⁻¹((1 + confidence)/2): ≈ 384 hits
    for (0.1, 0.95), the count CARA's EstimateRequiredSamples(Pc, 0.1, 0.95) aims at. Clipped
    to [minimum, maximum]; `maximum` when pc is None, not finite or <= 0 (CARA uses its cap,
    3.7e7, when there is no usable Pc)."""
    from scipy.special import ndtri

    if pc is None or not math.isfinite(pc) or pc <= 0:
        return int(maximum)
    pc = min(float(pc), 1.0)
    z = float(ndtri(0.5 * (1.0 + confidence)))
    n = (z / rel) ** 2 * (1.0 - pc) / pc
    return int(min(max(math.ceil(n), minimum), maximum))


def encounter_segment(r1, v1, r2, v2, tau_m: float = 0.0, mu: float = MU_EARTH):
    """[T_A, T_B]: the local maxima of |r2 − r1| along the two mean two-body orbits nearest before
    min(0, τ_m) and after max(0, τ_m): CARA's search (CARA note §3.2,
    rmm.risk.nc3d.window.segment_search) with the Cartesian Kepler propagation of the states
    (no element singularity near retrograde equatorial orbits), the maxima refined to P0·1e-5
    (finer than CARA's P0/100); ∓P0/2 when a bracketing maximum is missing (P0 = min(P1, P2))."""
    from rmm.geometry.kepler import propagate

    r1, v1, r2, v2 = (np.asarray(x, float) for x in (r1, v1, r2, v2))
    p1, p2 = orbit_period(np.stack([r1, r2]), np.stack([v1, v2]), mu)

    def separation(tt):                     # |dr|², d|dr|²/dt = 2 dr·dv
        a, va = propagate(r1, v1, tt[:, None], mu)
        b, vb = propagate(r2, v2, tt[:, None], mu)
        d = b - a
        return np.einsum("...i,...i->...", d, d), 2.0 * np.einsum("...i,...i->...", d, vb - va)

    t_a, t_b, _ = nc3d_window.segment_search(separation, float(p1), float(p2), tau_m,
                                             rel_tol=1e-5)
    return t_a, t_b
