r"""The collision rate Ṅc(t): Hall's flux of the relative Gaussian into the hard-body sphere,
integrated over the 5810-point Lebedev rule (CARA note §3.1; Coppola 2012a eqs 31/36–39, Hall
2021 eqs 51–52).

For a unit vector r̂ (sphere point H r̂, outward normal r̂) and the relative Gaussian of
rmm.risk.nc3d.pop at time t:

    d = H r̂ − r_u,  M²(r̂) = dᵀ A_s⁻¹ d,  N0 = (2π)^(−3/2) (det A_s)^(−1/2),
    m = r̂·(v_u + b_s d), s² = r̂ᵀ C_s' r̂,  b_s = B_s A_s⁻¹,  C_s' = C_s − b_s B_sᵀ,
    ν(r̂) = E[max(0, −r̂·v) | position] = s/√(2π) [exp(−z²) − √π z erfc(z)],  z = m/(√2 s)
           (= max(0, −v_u·r̂) when s² <= 0: CARA's unconditional v_u, kept),
    Ṅc(t) = H² ∮ ν N0 exp(−M²/2) dΩ ≈ H² Σ_k w_k ν_k N0 exp(−M_k²/2)   (Σ w_k = 4π).

Shortcuts (§3.1): the small-HBR rate Ṅc_SH = π H² N0 exp(−MD2eff/2) |v_u|, MD2eff = r_uᵀA_s⁻¹r_u;
MS2eff = MD2eff − 2H|A_s⁻¹ r_u| (first-order minimum of M² on the sphere): above 1491 the rate is
0 without quadrature. Ṅc <= 1e-300 is 0; a point whose POP did not converge has Ṅc = NaN.
LebNumb = the number of sphere points whose integrand exceeds 1e-3 of its maximum.

Vectorised over time points × sphere points: M², m and s² are quadratic forms in r̂, so the three
are one (3N × 10) @ (10 × 5810) product; ν uses erfcx (exp(−z²) − √π z erfc(z) =
exp(−z²)(1 − √π z erfcx(z)) without the cancellation of the direct form at large z).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import numpy as np

from rmm.risk.nc3d.params import DEFAULTS, Params
from rmm.risk.nc3d.pop import RelativeGaussian

__all__ = ["Rate", "collision_rate", "lebedev", "LEBEDEV_ORDER"]

LEBEDEV_ORDER = 131          # 5810 points (CARA's deg_Lebedev = 5810)
_CHUNK = 24 * 5810            # time points × sphere points per evaluation block (cache-sized)
_LOCAL = threading.local()   # per-thread work arrays of _sphere_sum


@functools.lru_cache(maxsize=4)
def lebedev(order: int = LEBEDEV_ORDER):
    """(r̂ (K, 3), w (K,)) of scipy's Lebedev rule; weights sum to 4π; and the monomial basis
    (K, 10): x², y², z², 2xy, 2xz, 2yz, x, y, z, 1 for the quadratic forms."""
    from scipy.integrate import lebedev_rule

    x, w = lebedev_rule(order)
    x = np.ascontiguousarray(x.T)
    px, py, pz = x.T
    basis = np.stack([px * px, py * py, pz * pz, 2 * px * py, 2 * px * pz, 2 * py * pz,
                      px, py, pz, np.ones_like(px)], axis=-1)
    return x, w, basis


@dataclass
class Rate:
    """Ṅc at times t (N,): ncdot [1/s] (NaN where the POP did not converge), ncdot_small_hbr
    [1/s], md2eff, ms2eff, leb_numb (int; 0 where not integrated)."""

    t: np.ndarray
    ncdot: np.ndarray
    ncdot_small_hbr: np.ndarray
    md2eff: np.ndarray
    ms2eff: np.ndarray
    leb_numb: np.ndarray


def _quad_coeffs(s: np.ndarray) -> np.ndarray:
    """Coefficients (..., 6) of r̂ᵀ S r̂ on the first six basis rows (S symmetrised)."""
    return np.stack([s[..., 0, 0], s[..., 1, 1], s[..., 2, 2], 0.5 * (s[..., 0, 1] + s[..., 1, 0]),
                     0.5 * (s[..., 0, 2] + s[..., 2, 0]), 0.5 * (s[..., 1, 2] + s[..., 2, 1])],
                    axis=-1)


def collision_rate(rel: RelativeGaussian, hbr: float, params: Params = DEFAULTS) -> Rate:
    """Ṅc(t) of CARA note §3.1 at the times of `rel`; hbr: combined hard-body radius [m]."""
    h = float(hbr)
    n = rel.t.size
    a_inv = rel.a_inv
    ainv_r = np.einsum("nij,nj->ni", a_inv, rel.r_u)
    md2 = rel.md2
    ms2 = md2 - 2.0 * h * np.linalg.norm(ainv_r, axis=-1)
    n0 = (2.0 * np.pi) ** -1.5 * np.exp(-0.5 * rel.logdet_a)
    with np.errstate(under="ignore"):
        small = np.pi * h * h * n0 * np.exp(-0.5 * md2) * np.linalg.norm(rel.v_u, axis=-1)
    ncdot = np.where(rel.converged, 0.0, np.nan)
    leb = np.zeros(n, int)
    todo = np.flatnonzero(rel.converged & (ms2 <= params.md2_cut))
    if todo.size:
        pts, w, basis = lebedev()
        per = max(1, _CHUNK // w.size)
        for s in range(0, todo.size, per):
            ix = todo[s:s + per]
            ncdot[ix], leb[ix] = _sphere_sum(rel, ix, a_inv[ix], ainv_r[ix], md2[ix], n0[ix], h,
                                             pts, w, basis, params)
    ncdot = np.where(ncdot <= params.rate_tiny, 0.0, ncdot)
    small = np.where(small <= params.rate_tiny, 0.0, small)
    return Rate(rel.t, ncdot, small, md2, ms2, leb)


def _buffers(k: int, m: int):
    """Work arrays for a block of m time points, kept per thread: allocating them afresh for every
    block made glibc map and unmap megabytes each time, and the page faults doubled the cost of
    the sum (bench/nc3d.py: 88 ms → 39 ms for one event's 146 time points)."""
    cache = getattr(_LOCAL, "cache", None)
    if cache is None:
        cache = _LOCAL.cache = {}
    buf = cache.get((k, m))
    if buf is None:
        if len(cache) >= 4:
            cache.clear()
        buf = cache[(k, m)] = (np.empty((k, 3 * m)), np.empty((k, m)), np.empty((k, m)),
                               np.empty((k, m)), np.empty((k, m), bool))
    return buf


def _sphere_sum(rel, ix, a_inv, ainv_r, md2, n0, h, pts, w, basis, params):
    """Ṅc and LebNumb of the time points ix; arrays are (sphere points K, time points m)."""
    b = np.einsum("nij,njk->nik", rel.b_s[ix], a_inv)                    # b_s = B_s A_s⁻¹
    c_cond = rel.c_s[ix] - b @ np.swapaxes(rel.b_s[ix], -1, -2)          # C_s − b_s B_sᵀ
    r_u, v_u = rel.r_u[ix], rel.v_u[ix]
    m = ix.size
    coef = np.zeros((10, 3, m))
    # M² = H² r̂ᵀA⁻¹r̂ − 2H r̂·A⁻¹r_u + r_uᵀA⁻¹r_u
    coef[:6, 0] = (h * h * _quad_coeffs(a_inv)).T
    coef[6:9, 0] = (-2.0 * h * ainv_r).T
    coef[9, 0] = md2
    # m = r̂·(v_u − b_s r_u) + H r̂ᵀ b_s r̂
    coef[:6, 1] = (h * _quad_coeffs(b)).T
    coef[6:9, 1] = (v_u - np.einsum("nij,nj->ni", b, r_u)).T
    coef[:6, 2] = _quad_coeffs(c_cond).T                                 # s² = r̂ᵀC'r̂
    forms, nu, tmp, tmp2, mask = _buffers(w.size, m)
    np.matmul(basis, coef.reshape(10, 3 * m), out=forms)                 # (K, 3m)
    m2, mean, var = forms[:, :m], forms[:, m:2 * m], forms[:, 2 * m:]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        # ν: where |z| >= 8 it is max(0, −m) to 1e-28 relative (erfc(±8) ~ 1e-29); erfcx only
        # in the band |z| < 8 around the sphere's grazing circle
        np.negative(mean, out=nu)
        np.maximum(nu, 0.0, out=nu)
        np.square(mean, out=tmp)
        np.multiply(var, 128.0, out=tmp2)
        band = np.less(tmp, tmp2, out=mask)                               # |z| < 8
        if band.any():
            # scipy only here: `rmm assess` of an event that needs no 3-D Nc never imports it
            # (rmm.risk.usage uses the POP machinery of this package, not the rate)
            from scipy.special import erfcx

            sb = np.sqrt(var[band])
            zb = mean[band] / (math.sqrt(2.0) * sb)
            nu[band] = (sb / math.sqrt(2.0 * math.pi)) * np.exp(-zb * zb) * (
                1.0 - math.sqrt(math.pi) * zb * erfcx(zb))
        if not var.min() > 0.0:                                          # deterministic limit
            det = ~(var > 0.0)
            flux = np.maximum(0.0, -(pts @ v_u.T))                       # unconditional v_u
            nu[det] = flux[det]
        np.multiply(m2, -0.5, out=m2)
        dens = np.exp(m2, out=m2)
    f = np.multiply(dens, nu, out=nu)
    rate = (h * h) * (w @ f) * n0
    fmax = f.max(axis=0)
    leb = np.count_nonzero(np.greater(f, params.leb_rel * fmax, out=mask), axis=0)
    return rate, leb
