"""Maneuver sizing: the smallest in-track Δv per epoch for a target (refined on the propagated
sweep), Chan's in-track sizing (Chan eqs. 1–5), the minimum-Δv general direction (Chan eqs.
14–26), the radial-separation burn half an orbit before TCA (Aida eq. 9) and the replication of a
maneuver on a formation partner (Aida §4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmm.geometry.encounter import encounter_basis
from rmm.geometry.kepler import orbit_terms
from rmm.maneuver.gsoc import (
    Conjunction,
    Outcome,
    burn_states,
    direction_vectors,
    evaluate,
    forward_to_tca,
    project,
)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _metric_ok(out: Outcome, target_pc, target_miss):
    if target_miss is not None:
        return out.miss_distance >= target_miss
    return out.pc <= target_pc


# ----------------------------------------------------------------------------- in-track sizing


@dataclass
class MinDv:
    """Per epoch (m,): the smallest |Δv| on each side reaching the target (nan: none in the grid)."""

    epoch_offsets_s: np.ndarray
    dv_plus_mps: np.ndarray  # smallest Δv > 0 (along the direction)
    dv_minus_mps: np.ndarray  # smallest |Δv| with Δv < 0 (reported as a positive magnitude)
    best_mps: np.ndarray  # the signed Δv of the smaller of the two (nan if neither)
    pc_at_best: np.ndarray
    miss_at_best_m: np.ndarray


def min_dv_for_target(c: Conjunction, epoch_offsets, dv_grid, pc_grid, miss_grid, *,
                      target_pc: float | None = 1e-6, target_miss_m: float | None = None,
                      direction: str = "intrack", iterations: int = 30) -> MinDv:
    """Smallest |Δv| per epoch and sign reaching Pc <= target_pc (or miss >= target_miss_m).

    On each side of zero the first grid point (in |Δv|) that meets the target brackets the answer
    with its neighbour towards zero; the bracket is then bisected on the propagated Pc (or miss),
    all epochs and both signs at once.  Pc need not be monotonic in Δv: this is the *first*
    crossing going out from zero, i.e. the smallest burn on that side."""
    if (target_pc is None) == (target_miss_m is None):
        raise ValueError("give exactly one of target_pc, target_miss_m")
    offs = np.asarray(epoch_offsets, float)
    dv = np.asarray(dv_grid, float)
    ok_grid = (np.asarray(miss_grid) >= target_miss_m) if target_miss_m is not None else (
        np.asarray(pc_grid) <= target_pc)
    b = burn_states(c, offs)
    u = direction_vectors(b, direction)
    base = evaluate(c, b, np.zeros((offs.size, 1, 3)))
    ok0 = _metric_ok(base, target_pc, target_miss_m)[:, 0]
    lo = np.zeros((offs.size, 2))
    hi = np.full((offs.size, 2), np.nan)
    for j, sgn in enumerate((1.0, -1.0)):
        idx = np.flatnonzero(sgn * dv > 0)
        idx = idx[np.argsort(np.abs(dv[idx]))]
        if idx.size == 0:
            continue
        mags = np.abs(dv[idx])
        oks = ok_grid[:, idx]
        first = np.argmax(oks, axis=1)
        found = oks[np.arange(offs.size), first]
        hi[found, j] = mags[first[found]]
        lo[found, j] = np.where(first[found] > 0, mags[np.maximum(first[found] - 1, 0)], 0.0)
    have = np.isfinite(hi)
    hi_f = np.where(have, hi, 0.0)
    sign = np.array([1.0, -1.0])
    for _ in range(iterations):
        mid = 0.5 * (lo + hi_f)
        out = evaluate(c, b, (sign * mid)[..., None] * u[:, None, :])
        good = _metric_ok(out, target_pc, target_miss_m)
        hi_f = np.where(good, mid, hi_f)
        lo = np.where(good, lo, mid)
    res = np.where(have, hi_f, np.nan)
    res[ok0] = 0.0
    plus, minus = res[:, 0], res[:, 1]
    pick_minus = np.isfinite(minus) & (~np.isfinite(plus) | (minus < plus))
    best = np.where(pick_minus, -minus, plus)
    fin = np.isfinite(best)
    out = evaluate(c, b, np.where(fin, best, 0.0)[:, None, None] * u[:, None, :])
    return MinDv(offs, plus, minus, best, np.where(fin, out.pc[:, 0], np.nan),
                 np.where(fin, out.miss_distance[:, 0], np.nan))


# ----------------------------------------------------------------------------- Chan eqs. 1–5


def chan_required_mahalanobis(cov_xy, hbr, target_pc):
    """Invert Chan eq. 1, Pc = e^{−v/2}(1 − e^{−u/2}), for v = (x_e/σ*)² (Chan eqs. 2–3).

    u = (r_A/σ)², σ² = σ_x'σ_z' = √det C.  Chan's v equals the squared Mahalanobis distance
    mᵀC⁻¹m of the encounter-plane miss (expand σ*² of eq. 3).  Returns √v' (0 if any miss
    meets the target)."""
    det = np.linalg.det(cov_xy)
    with np.errstate(invalid="ignore", divide="ignore"):  # det <= 0 (not PD): NaN, no warning
        u = hbr**2 / np.sqrt(det)
        cap = -np.expm1(-0.5 * u)  # 1 − e^{−u/2}
        v = -2.0 * np.log(np.minimum(target_pc / cap, 1.0))
        return np.sqrt(v)


@dataclass
class ChanSizing:
    """Chan eqs. 4–5 per epoch (m,), for the two signs of the in-track displacement."""

    epoch_offsets_s: np.ndarray
    displacement_m: np.ndarray  # (m,2) L′ − L: required in-track shift of the primary at TCA
    delta_sma_m: np.ndarray  # (m,2) Chan eq. 4
    dv_mps: np.ndarray  # (m,2) signed in-track Δv, Δv = v·Δa/(2a) (Aida eq. 8)
    best_mps: np.ndarray  # (m,) the smaller |Δv| of the two, signed


def chan_intrack(c: Conjunction, epoch_offsets, target_pc: float = 1e-6) -> ChanSizing:
    """Chan's in-track sizing Δa_p = ±T(L′ − L)/D, T = √(a³/μ)/129600 (Chan eqs. 4–5).

    SI form: with D in seconds the factor is T·86400 = √(a³/μ)/1.5 [s], i.e. Δa = (L′−L)/(1.5·n·Δt)
    — the in-track drift of a SMA change, McKinley eqs. 2, 5.  L, L′ are along-track distances of
    the primary (Chan: measured in the plane of the two velocities); here L′ − L = δ is the shift of
    the primary along its T̂ at TCA that moves the encounter-plane miss m0 − δ·p (p = T̂ projected on
    the plane) to the Mahalanobis distance required by Chan eq. 1 for target_pc — a quadratic in δ
    with one root per sign.  A forward shift (δ > 0) needs a lower orbit: Δa = −T·δ/D."""
    offs = np.asarray(epoch_offsets, float)
    basis = encounter_basis(c.r1, c.v1, c.r2, c.v2)
    axes = (basis[0], basis[1])
    m0, cov_xy = project(axes, c.r2 - c.r1, c.cov_pos)
    that = np.cross(np.cross(c.r1, c.v1), c.r1)
    that /= np.linalg.norm(that)
    p = np.array([axes[0] @ that, axes[1] @ that])
    ci = np.linalg.inv(cov_xy)
    dreq = float(chan_required_mahalanobis(cov_xy, c.hbr, target_pc))
    qa, qb, qc = p @ ci @ p, p @ ci @ m0, m0 @ ci @ m0 - dreq**2
    if qc >= 0:
        disp = np.zeros(2)
    else:
        root = np.sqrt(qb * qb - qa * qc)
        disp = np.array([(qb + root) / qa, (qb - root) / qa])  # one > 0, one < 0
    rn, inv_a, n, _, _ = orbit_terms(c.r1, c.v1, c.mu)
    t_factor = np.sqrt(1.0 / (inv_a**3 * c.mu)) / 1.5  # Chan eq. 5 × 86400 s/day
    with np.errstate(divide="ignore", invalid="ignore"):
        d_a = -t_factor * disp[None, :] / offs[:, None]  # Chan eq. 4, D in seconds
    d_a = np.where(offs[:, None] > 0, d_a, np.nan)
    if qc >= 0:
        d_a = np.zeros_like(d_a)
    speed = np.linalg.norm(c.v1)
    dv = speed * d_a * inv_a / 2.0  # Aida eq. 8 inverted
    pick = np.argmin(np.where(np.isfinite(dv), np.abs(dv), np.inf), axis=1)
    best = dv[np.arange(offs.size), pick]
    return ChanSizing(offs, np.broadcast_to(disp, d_a.shape).copy(), d_a, dv, best)


# ----------------------------------------------------------------------------- Chan eqs. 14–26


@dataclass
class GeneralDirection:
    """Per epoch (m,): the minimum-Δv burn in any direction reaching the target Pc."""

    epoch_offsets_s: np.ndarray
    dv_rtn_mps: np.ndarray  # (m,3) radial, in-track (T̂), cross-track components at the burn
    dv_norm_mps: np.ndarray  # |Δv| after refinement on the propagated Pc (nan: not reachable)
    dv_norm_eq26_mps: np.ndarray  # the first-order magnitude of Chan eq. 26
    pc: np.ndarray  # Pc reached


def _grad(c, b, rtn, beta, h):
    """Central-difference gradient (m,3) of the Mahalanobis distance w.r.t. the RTN Δv at beta."""
    eye = np.eye(3) * h
    pert = np.concatenate([beta[:, None, :], beta[:, None, :] + eye, beta[:, None, :] - eye], 1)
    out = evaluate(c, b, np.einsum("mki,mij->mkj", pert, rtn), with_pc=False)
    d = out.mahalanobis
    return d[:, 0], (d[:, 1:4] - d[:, 4:7]) / (2.0 * h)


def _cap(beta, max_dv):
    norm = np.linalg.norm(beta, axis=1, keepdims=True)
    return beta * np.minimum(1.0, max_dv / np.maximum(norm, 1e-300))


def general_direction(c: Conjunction, epoch_offsets, target_pc: float = 1e-6, *, h: float = 1e-4,
                      relinearise: int = 3, iterations: int = 30,
                      max_dv: float = 10.0) -> GeneralDirection:
    """Minimum-Δv direction and magnitude (Chan eqs. 14–26), all epochs at once.

    The optimised function is the encounter-plane Mahalanobis distance d: Chan eqs. 16–18 give
    ln Pc = −f²/2σ*² + const = −d²/2 + const, so ∇ln Pc = −d·∇d and the thrust along +∇d lowers
    Pc fastest.  ∇d w.r.t. the Δv vector (Chan eq. 14's u1..u3 = T̂, R̂, N̂; stored here in R, T, N
    order) is
    taken by central differences through the Kepler propagation (step h).  Chan eq. 26 gives
    β = (d′ − d)/|∇d|²·∇d with d′ from inverting Chan eq. 1; it is then re-linearised at β
    (`relinearise` times: β ← (d′ − d(β) + ∇d·β)/|∇d|²·∇d, the same formula about the new point) and
    the magnitude along the final direction is bisected on the propagated Foster Pc."""
    offs = np.asarray(epoch_offsets, float)
    b = burn_states(c, offs)
    rtn = b.rtn  # rows R̂, T̂, N̂
    basis = encounter_basis(c.r1, c.v1, c.r2, c.v2)
    _, cov_xy = project((basis[0], basis[1]), c.r2 - c.r1, c.cov_pos)
    dreq = float(chan_required_mahalanobis(cov_xy, c.hbr, target_pc))
    beta = np.zeros((offs.size, 3))
    d0, g = _grad(c, b, rtn, beta, h)
    gg = np.maximum(_dot(g, g), 1e-300)
    beta = ((dreq - d0) / gg)[:, None] * g  # Chan eq. 26
    eq26 = np.linalg.norm(beta, axis=1)
    for _ in range(relinearise):
        beta = _cap(beta, max_dv)
        dk, g = _grad(c, b, rtn, beta, h)
        gg = np.maximum(_dot(g, g), 1e-300)
        beta = ((dreq - dk + _dot(g, beta)) / gg)[:, None] * g
    norm = np.linalg.norm(beta, axis=1)
    ehat = beta / np.maximum(norm, 1e-300)[:, None]
    base = evaluate(c, b, np.zeros((offs.size, 1, 3)))
    already = base.pc[:, 0] <= target_pc

    def pc_at(s):
        return evaluate(c, b, np.einsum("m,mi,mij->mj", s, ehat, rtn)[:, None, :]).pc[:, 0]

    hi = np.where(np.isfinite(norm), np.minimum(norm, max_dv), max_dv)
    for _ in range(6):  # make sure the upper end meets the target (Pc need not be monotone)
        bad = pc_at(hi) > target_pc
        hi = np.where(bad, np.minimum(2.0 * hi, max_dv), hi)
    reach = pc_at(hi) <= target_pc
    lo = np.zeros_like(hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        good = pc_at(mid) <= target_pc
        hi, lo = np.where(good, mid, hi), np.where(good, lo, mid)
    mag = np.where(reach, hi, np.nan)
    mag[already] = 0.0
    vec = ehat * np.nan_to_num(mag)[:, None]
    pc = np.where(np.isfinite(mag), pc_at(np.nan_to_num(mag)), np.nan)
    return GeneralDirection(offs, vec, mag, np.where(already, 0.0, eq26), pc)


# ----------------------------------------------------------------------------- Aida eq. 9


@dataclass
class RadialOption:
    """In-track burns at odd multiples of half an orbit before TCA (Aida eq. 9)."""

    epoch_offsets_s: np.ndarray  # (k,) (2j+1)·P/2
    half_orbits: np.ndarray  # (k,) 1, 3, 5, …
    predicted_radial_m: float  # ΔD_R = 2Δa ≈ 4·a·Δv/v (Aida eqs. 8–9)
    propagated_radial_m: np.ndarray  # the primary's radial displacement at the original TCA (Kepler)
    pc: np.ndarray
    miss_distance_m: np.ndarray


def radial_option(c: Conjunction, dv: float, max_offset_s: float) -> RadialOption:
    """The radial separation bought by an in-track dv at TCA − (2j+1)·P/2 (Aida eq. 9)."""
    rn, inv_a, n, _, _ = orbit_terms(c.r1, c.v1, c.mu)
    period = 2.0 * np.pi / float(n)
    k = max(int(np.floor((max_offset_s / (0.5 * period) - 1.0) / 2.0)) + 1, 1)
    half = 2 * np.arange(k) + 1
    offs = half * 0.5 * period
    b = burn_states(c, offs)
    u = direction_vectors(b, "intrack")
    dvs = np.array([0.0, dv])
    out = evaluate(c, b, dvs[None, :, None] * u[:, None, :])
    # the primary's own radial displacement at the original TCA (what Aida eq. 9 predicts; the
    # miss at the new TCA also moves along the relative velocity, which matters for slow encounters)
    r_burn, _ = forward_to_tca(c, b, (dv * u)[:, None, :])
    rhat = c.r1 / np.linalg.norm(c.r1)
    pred = 4.0 * dv / (float(inv_a) * np.linalg.norm(c.v1))  # ΔD_R = 2Δa, Δa = 2aΔv/v
    return RadialOption(offs, half, float(pred), (r_burn[:, 0, :] - c.r1) @ rhat,
                        out.pc[:, 1], out.miss_distance[:, 1])


# ----------------------------------------------------------------------------- Aida §4.2


def evaluate_options(c: Conjunction, epoch_offsets, dv, direction: str = "intrack") -> Outcome:
    """Outcome (k,1) of k single options (epoch offset [s], signed Δv [m/s]) on conjunction c —
    used for the recommendations table and for replicating a maneuver on a formation partner
    (Aida §4.2: same Δv, same epoch, the partner's own states and covariances)."""
    offs = np.asarray(epoch_offsets, float).ravel()
    dv = np.asarray(dv, float).ravel()
    b = burn_states(c, offs)
    u = direction_vectors(b, direction)
    return evaluate(c, b, (dv[:, None] * u)[:, None, :])
