r"""The peak-overlap position (POP) of the two objects at given times, and the relative Gaussian
linearised about it (CARA note §2.2–2.4, PeakOverlapPos; Hall 2021 eqs 39–56).

At time t, object i's position is the non-linear two-body image X_i(t) = X(E0_i, t) of its TCA
elements E0_i ~ N(Ē0_i, Q0_i). Linearised about an expansion centre E_s,i (a TCA element set):

    X_i(t) ≈ X_s,i(t) + J_s,i (E0 − E_s,i)   ⇒   X_i(t) ~ N(x_u,i, P_s,i),
    x_u,i = X_s,i(t) + J_s,i ΔE_i,  ΔE_i = Ē0_i − E_s,i (λ wrapped as asin(sin ·)),
    P_s,i = J_s,i Q0_i J_s,iᵀ,  J_s,i = ∂X(t)/∂E0 at E_s,i                    (CARA note §2.2)

The centre is the fixed point of: POP μp = mode of the product of the two linearised position
Gaussians, μp = Σp (A_1⁻¹ r_u,1 + A_2⁻¹ r_u,2), Σp⁻¹ = A_1⁻¹ + A_2⁻¹; each object's new centre
state is (μp, v_u,i + B_i A_i⁻¹ (μp − r_u,i)) (its conditional mean velocity there), reached by an
energy-limited step (orbital energy may change by at most 10 % per step), converted back to
elements and λ back-propagated to TCA with its own n (CARA note §2.3). The iteration starts at the
mean (its first iterate is Coppola's 2012 mean-centred linearisation) and stops when successive POPs
differ by a Mahalanobis distance² ≤ 1e-12 in Σp + H²I, with CARA's relaxed rules for slow or
oscillating cases (2-cycles after 15 iterations, tolerance 1e-12 → 1e-6 between 25 and 35,
damping after 35).

Vectorised: every time point of a call iterates at once (and both objects together); points that
converge or fail leave the active set. Units SI. The one quirk kept from CARA's km-based code: the
eigenvalue floor of Σp⁻¹ is the length² value (Fclip·H)² in km², i.e. (Fclip·H)²·1e-12 in m⁻²
(CARA note §9.5); the floors of A_i and A_s are (Fclip·H)² in m² as in CARA.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmm.geometry import equinoctial as eq
from rmm.risk.nc3d.params import DEFAULTS, Params
from rmm.risk.nc3d.pdf import PairPdf

__all__ = ["Pop", "RelativeGaussian", "peak_overlap", "relative_gaussian", "clipped_inverse",
           "FAIL_ENERGY", "FAIL_ELEMENTS"]

FAIL_ENERGY = 10       # CARA codes 10/01/11: a centre state with orbital energy >= 0
FAIL_ELEMENTS = 1000   # CARA codes 1000/100/1100 (>= 100): a centre whose elements are undefined
KM2_PER_M2 = 1e-6


def clipped_inverse(a: np.ndarray, floor: float):
    """Inverse and log-determinant of symmetric (..., 3, 3) matrices with their eigenvalues raised
    to at least `floor` (CARA's eigen-clipped inverse, note §2.3/§2.4)."""
    w, u = np.linalg.eigh(a)
    w = np.maximum(w, floor)
    inv = (u / w[..., None, :]) @ np.swapaxes(u, -1, -2)
    return inv, np.sum(np.log(w), axis=-1)


def _sym(m):
    return 0.5 * (m + np.swapaxes(m, -1, -2))


def _mv(m, x):
    return np.einsum("...ij,...j->...i", m, x)


def _wrapped_delta(e_bar, e_s):
    """Ē0 − E_s with the λ component as asin(sin(λ̄ − λ_s)) (CARA note §2.2)."""
    d = e_bar - e_s
    d[..., 5] = np.arcsin(np.sin(d[..., 5]))
    return d


@dataclass
class Pop:
    """The converged expansion centres at times t (N,); object axis first.

    xs (2, N, 6): centre states at t [m, m/s]; es (2, N, 6): centre elements at TCA;
    js (2, N, 6, 6): ∂X(t)/∂E0 at es; xu (2, N, 6): means of the linearised Gaussians;
    ps (2, N, 6, 6): their covariances; mu_p (N, 3): the POP [m];
    converged (N,) bool; iterations (N,) int (POP updates done); failure (N,) int: 0, FAIL_ENERGY
    or FAIL_ELEMENTS; two_cycle (N,) bool: converged on a 2-cycle (CARA flag 0.5).
    Entries of points that did not converge hold the last iterate."""

    t: np.ndarray
    xs: np.ndarray
    es: np.ndarray
    js: np.ndarray
    xu: np.ndarray
    ps: np.ndarray
    mu_p: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    failure: np.ndarray
    two_cycle: np.ndarray


def _energy(r, v, mu):
    return 0.5 * np.sum(v * v, axis=-1) - mu / np.linalg.norm(r, axis=-1)


def _energy_step(r_a, target, v_u, beta, r_u, mu, params: Params):
    """The energy-limited step from r_a toward the POP (CARA note §2.3, AdjustPOPCoL).

    Along r(x) = r_a + x (target − r_a), v(x) = v_u + β (r(x) − r_u): x = 1 unless the specific
    energy changes by more than 10 % (relative) or is already >= 0; then x minimises
    (|ε(x)/ε(0) − 1| − 0.1)² over 201 uniform samples of [0, 1] (refined by bisection when the
    minimiser is among the first 10), never 0. Arrays (..., 3), beta (..., 3, 3).
    Returns (r_s, v(r_s), shortened)."""
    step = target - r_a
    e0 = _energy(r_a, v_u + _mv(beta, r_a - r_u), mu)              # x = 0
    v1 = v_u + _mv(beta, target - r_u)                             # x = 1
    e1 = _energy(target, v1, mu)
    limit = params.pop_max_rel_energy_change
    full = (e0 >= 0.0) | (np.abs(e1 - e0) <= limit * np.abs(e0)) | ~np.isfinite(e1)
    x = np.ones(r_a.shape[:-1])
    if not np.all(full):
        sel = ~full
        m = params.pop_energy_samples
        grid = np.linspace(0.0, 1.0, m)
        rs, ts, vs, bs, us = r_a[sel], step[sel], v_u[sel], beta[sel], r_u[sel]
        sub_e0 = e0[sel]

        def energy_sel(xx):
            r = rs[:, None, :] + xx[..., None] * ts[:, None, :]
            v = vs[:, None, :] + np.einsum("kij,kmj->kmi", bs, r - us[:, None, :])
            return _energy(r, v, mu)

        def excess(xx):
            return np.abs(energy_sel(xx) / sub_e0[:, None] - 1.0) - limit

        g = excess(np.broadcast_to(grid, (rs.shape[0], m)))
        j = np.argmin(g * g, axis=1)
        xs = grid[j]
        low = j < 10
        if np.any(low):                               # bisection on the 10 % crossing
            lo = np.zeros(rs.shape[0])
            hi = grid[np.minimum(j + 1, m - 1)]
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                over = excess(mid[:, None])[:, 0] > 0.0
                hi = np.where(over, mid, hi)
                lo = np.where(over, lo, mid)
            xs = np.where(low, lo, xs)
        xs = np.where(xs <= 0.0, 1.0 / (m - 1), xs)
        x[sel] = xs
        r_s = r_a + x[..., None] * step
        return r_s, v_u + _mv(beta, r_s - r_u), x < 1.0
    return target, v1, x < 1.0


def _moments(js, q0, xs, dE):
    """x_u = X_s + J_s ΔE and P_s = sym(J_s Q0 J_sᵀ) (CARA note §2.2)."""
    xu = xs + _mv(js, dE)
    ps = _sym(js @ q0 @ np.swapaxes(js, -1, -2))
    return xu, ps


def _floors(hbr, params: Params):
    """(Fclip·H)² [m²], CARA's km² floor on Σp⁻¹ [m⁻²] and H² [m²]: floats for one HBR, (N, 1)
    arrays for one HBR per time point."""
    hbr = hbr if np.ndim(hbr) == 0 else np.asarray(hbr, dtype=float)[:, None]
    l_clip = (params.fclip * hbr) ** 2
    return l_clip, l_clip * KM2_PER_M2 * KM2_PER_M2, hbr * hbr


def peak_overlap(pdf: PairPdf, t, hbr, params: Params = DEFAULTS) -> Pop:
    """The POP iteration of CARA note §2.3 at every time of t (s from TCA), both objects at once.
    hbr: combined hard-body radius [m].

    pdf may also be a stack of pairs, one per time point (rmm.risk.nc3d.pdf.stack_pairs: e0
    (2, N, 6), q0 (2, N, 6, 6)), with hbr a scalar or (N,): each point then iterates with its own
    pair, so several events' points go through one vectorised call."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    n = t.size
    mu = pdf.mu
    per_point = pdf.e0.ndim == 3
    e_bar = pdf.e0 if per_point else pdf.e0[:, None, :]          # (2, N or 1, 6)
    q0_all = pdf.q0 if per_point else pdf.q0[:, None]            # (2, N or 1, 6, 6)
    floors = _floors(hbr, params)

    def at(x, a):                     # per-point arrays at the points a; broadcast ones as they are
        return x[:, a] if per_point else x

    def floor_at(f, a):
        return f if np.ndim(f) == 0 else f[a]
    es = np.broadcast_to(e_bar, (2, n, 6)).copy()
    rs, vs, js = eq.to_cartesian_with_jacobian(es, t, mu)
    xs = np.concatenate([rs, vs], axis=-1)
    xu = xs.copy()
    ps = np.empty((2, n, 6, 6))
    mu_p = np.full((n, 3), np.nan)
    mp_prev = np.full((n, 3), np.nan)
    mp_prev2 = np.full((n, 3), np.nan)
    converged = np.zeros(n, bool)
    two_cycle = np.zeros(n, bool)
    failure = np.zeros(n, int)
    iterations = np.zeros(n, int)
    iter_adj = np.full(n, -10**9)
    active = np.arange(n)
    tol, tol_hi = params.pop_md2_tol
    k = 0
    while active.size:
        a = active
        q0 = at(q0_all, a)
        l_clip, sp_floor, h2 = (floor_at(f, a) for f in floors)
        d_e = np.zeros((2, a.size, 6)) if k == 0 else _wrapped_delta(at(e_bar, a), es[:, a])
        xu_a, ps_a = _moments(js[:, a], q0, xs[:, a], d_e)
        xu[:, a], ps[:, a] = xu_a, ps_a
        r_u, v_u = xu_a[..., :3], xu_a[..., 3:]
        a_inv, _ = clipped_inverse(ps_a[..., :3, :3], l_clip)
        w_sp, u_sp = np.linalg.eigh(a_inv[0] + a_inv[1])
        w_sp = np.maximum(w_sp, sp_floor)                        # Σp = (Σp⁻¹, clipped)⁻¹
        sp = (u_sp / w_sp[:, None, :]) @ np.swapaxes(u_sp, -1, -2)
        mp = r_u[0] + _mv(sp, _mv(a_inv[1], r_u[1] - r_u[0]))
        if params.pop_maxiter <= 1:                              # mean-centred (Coppola 2012)
            mu_p[a] = mp
            converged[a] = True
            break
        damp = (k > params.pop_avg_iter) & (k > iter_adj[a] + 2)
        mp = np.where(damp[:, None], 0.5 * (mp + mp_prev[a]), mp)
        mu_p[a] = mp
        beta = ps_a[..., 3:, :3] @ a_inv                         # B_i A_i⁻¹
        r_s, v_s, short = _energy_step(xs[:, a, :3], np.broadcast_to(mp, r_u.shape), v_u, beta,
                                       r_u, mu, params)
        iter_adj[a] = np.where(short.any(axis=0), k, iter_adj[a])
        bad_energy = np.any(_energy(r_s, v_s, mu) >= 0.0, axis=0)
        xs[:, a] = np.concatenate([r_s, v_s], axis=-1)
        done = np.zeros(a.size, bool)
        stop = np.zeros(a.size, bool)
        if k > 0:
            # (Σp + H²I)⁻¹ from Σp's own eigenvectors
            srem_inv = (u_sp / (1.0 / w_sp + h2)[:, None, :]) @ np.swapaxes(u_sp, -1, -2)
            d = mp_prev[a] - mp
            dm2 = np.einsum("ni,nij,nj->n", d, srem_inv, d)
            done = (dm2 <= tol) & (k != iter_adj[a])
            stop = ~done & (k >= params.pop_maxiter)
            relaxed = ~done & ~stop & (k > params.pop_osc_iter) & (k > iter_adj[a] + 2)
            if np.any(relaxed):
                d2 = mp_prev2[a] - mp
                cyc = relaxed & (np.einsum("ni,nij,nj->n", d2, srem_inv, d2) <= tol)
                if k <= params.pop_acc_iter:
                    cut = tol
                elif k <= params.pop_avg_iter:
                    f = (k - params.pop_acc_iter) / (params.pop_avg_iter - params.pop_acc_iter)
                    cut = np.exp(np.log(tol) + f * (np.log(tol_hi) - np.log(tol)))
                else:
                    cut = tol_hi
                two_cycle[a] = cyc
                done = done | cyc | (relaxed & (dm2 <= cut))
        # the centre's elements, λ back to TCA with its own n (these run once more on exit)
        # J(t; E_s) = J_eq→cart(E_s(t), X_s(t)) Φ(t) (§2.1), from the centre state itself
        e_t, j_t = eq.from_cartesian_with_jacobian(r_s, v_s, mu)
        bad_el = ~np.all(np.isfinite(e_t), axis=(0, 2))
        e_new = e_t.copy()
        e_new[..., 5] = np.mod(e_t[..., 5] - e_t[..., 0] * t[a], eq.TWO_PI)
        j_t[..., :, 0] += t[a][None, :, None] * j_t[..., :, 5]          # Φ(t) = I + t e_λ e_nᵀ
        es[:, a] = np.where(bad_el[None, :, None], es[:, a], e_new)
        js[:, a] = np.where(bad_el[None, :, None, None], js[:, a], j_t)
        failed = bad_energy | bad_el
        # CARA tests the energy first and stops there: an unbound centre is FAIL_ENERGY
        failure[a] = np.where(bad_energy, FAIL_ENERGY, np.where(bad_el, FAIL_ELEMENTS, 0))
        iterations[a] = k + 1
        converged[a] = done & ~failed
        mp_prev2[a] = mp_prev[a]
        mp_prev[a] = mp
        active = a[~(done | stop | failed)]
        k += 1
    # final moments about the converged centres
    ok = np.flatnonzero(converged)
    if ok.size:
        xu[:, ok], ps[:, ok] = _moments(js[:, ok], at(q0_all, ok), xs[:, ok],
                                        _wrapped_delta(at(e_bar, ok), es[:, ok]))
    return Pop(t, xs, es, js, xu, ps, mu_p, converged, iterations, failure, two_cycle)


@dataclass
class RelativeGaussian:
    """The relative (object 2 − object 1) Cartesian Gaussian at times t (N,), linearised about
    the POP (CARA note §2.4), SI units.

    r_u, v_u (N, 3) [m, m/s]: relative mean position and velocity; a_s (N, 3, 3) [m²],
    b_s (N, 3, 3) [m²/s] (velocity rows, position columns), c_s (N, 3, 3) [m²/s²]: the blocks of
    P_s = P_s,1 + P_s,2; a_inv (N, 3, 3) [m⁻²] and logdet_a (N,) [ln m⁶]: A_s⁻¹ and ln det A_s with
    the eigenvalues floored at (Fclip·H)²; md2 (N,): the POP Mahalanobis distance²
    r_uᵀ A_s⁻¹ r_u (CARA's MD2eff); converged (N,) bool, iterations (N,), failure (N,): from Pop.
    For CARA's UsageViolationPc2D curvilinear part: Q_CL(t) = md2 + logdet_a (CARA takes ln det in
    km⁶, i.e. logdet_a − 6 ln 1000 — a constant that cancels in its differences)."""

    t: np.ndarray
    r_u: np.ndarray
    v_u: np.ndarray
    a_s: np.ndarray
    b_s: np.ndarray
    c_s: np.ndarray
    a_inv: np.ndarray
    logdet_a: np.ndarray
    md2: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    failure: np.ndarray
    pop: Pop


def relative_gaussian(pdf: PairPdf, t, hbr, params: Params = DEFAULTS) -> RelativeGaussian:
    """POP iteration (peak_overlap) at every time of t [s from TCA], then the relative Gaussian.
    Values at points whose POP did not converge are NaN. pdf and hbr may be per time point (see
    peak_overlap)."""
    pop = peak_overlap(pdf, t, hbr, params)
    return relative_from_pop(pop, hbr, params)


def relative_from_pop(pop: Pop, hbr, params: Params = DEFAULTS) -> RelativeGaussian:
    x = pop.xu[1] - pop.xu[0]
    p = pop.ps[0] + pop.ps[1]
    bad = ~pop.converged
    x[bad] = np.nan
    p[bad] = np.nan
    a_s = p[:, :3, :3]
    good = np.where(bad[:, None, None], np.eye(3), a_s)
    a_inv, logdet = clipped_inverse(good, _floors(hbr, params)[0])
    a_inv[bad] = np.nan
    logdet[bad] = np.nan
    r_u = x[:, :3]
    md2 = np.einsum("ni,nij,nj->n", r_u, a_inv, r_u)
    return RelativeGaussian(pop.t, r_u, x[:, 3:], a_s, p[:, 3:, :3], p[:, 3:, 3:], a_inv, logdet,
                            md2, pop.converged, pop.iterations, pop.failure, pop)
