"""Maximum Pc (covariance scaling, missing covariance), covariance repair, small-HBR forms.

Frame:  the encounter plane (B-plane) at TCA, any orthonormal 2-D basis; miss, covariance and
        HBR in that same basis. Units: m, m^2; Pc dimensionless; scale factors dimensionless.
Model:  the short-term-encounter 2-D Pc of `rmm.risk.pc2d.foster` (Aida eq. 1). The maximum Pc
        answers "how large could Pc be if the covariance were wrong": over a scaling C -> k^2 C
        (Aida eqs. 2-3, Alfano), or, when one object has no covariance at all, over the
        worst-case rank-one covariance s^2 m m^T along the miss direction (Frisbee).

Inputs broadcast over leading batch axes exactly as in `foster`; invalid cases give NaN (a
single invalid case raises `GeometryError`/`CovarianceError`).

Maximisations are vectorised: a 1-D search over log k (or log s) on a fixed 20-point grid
spanning every plausible optimum, then 9 zoom rounds of 10 points each inside the bracket around
the best point (bracket ~2e-7 of the grid bracket in log k, so Pc at the maximum is exact to
~1e-12 relative beyond the accuracy of `foster`, as Pc is flat there). Pc(k) is unimodal in
practice; the grid protects against a poor bracket. Cost: ~110 `foster` evaluations per case in 10
vectorised calls: for a chunk of events (rmm batch) the point count dominates, for one event the
per-call overhead (~0.1 ms a call).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rmm.errors import CovarianceError
from rmm.risk.pc2d import _as_inputs, _prepare, _principal, foster, negative_variance

__all__ = [
    "MaxPc",
    "alfano_max",
    "frisbee_max",
    "repair_cov2",
    "negative_variance",
    "pc_small_hbr",
    "pc_max_small_hbr",
    "l2",
]

_N_GRID = 20
_N_ZOOM = 9           # zoom rounds after the grid (see _maximise)
_N_ZOOM_POINTS = 10


class MaxPc(NamedTuple):
    """Result of `alfano_max` (arrays of the batch shape).

    pc:            exact maximum of foster(miss, k^2 cov, hbr) over k > 0 (1 when the miss is
                   inside the disk: the supremum for k -> 0).
    k2:            the maximising k^2 (0 when the miss is inside the disk).
    dilution_side: True when the actual covariance (k = 1) is larger than the maximising one
                   (k2 < 1): increasing the covariance would lower Pc, so a low Pc may be an
                   artefact of poor knowledge ("dilution region") rather than a safe event.
    pc_approx:     Aida eq. 2, the small-HBR maximum R^2 / (e sqrt(det C) l^2) (clipped to 1).
    k2_approx:     Aida eq. 3, l^2 / 2.

    Eq. 2/3 assume the density is constant over the disk at the optimum, i.e. HBR << k sigma_minor
    = l sigma_minor / sqrt(2); for misses close to the ellipse centre (small l) that fails even for
    small HBR/sigma: measured pc / pc_approx from 0.17 to 8.5 on the bench/pc2d.py encounters with
    HBR < 0.1 sigma_minor (and any value up to 1/pc_approx when the miss is inside the disk).
    """

    pc: np.ndarray
    k2: np.ndarray
    dilution_side: np.ndarray
    pc_approx: np.ndarray
    k2_approx: np.ndarray


def _maximise(fun, lo, hi, log_bound=None):
    """Vectorised maximisation of fun(x) (n, m) -> (n, m) over x in [lo, hi] (n,).

    fun(x, rows) evaluates the cases `rows` at the flat points x (k,); `log_bound(x)` (n, m), when
    given, is the log of an upper bound of fun (see _grid_values).
    Returns (x_best, f_best). Grid search, then vectorised zoom rounds around the best point."""
    t = np.linspace(0.0, 1.0, _N_GRID)
    xg = lo[:, None] + (hi - lo)[:, None] * t
    fg = _grid_values(fun, xg, log_bound)
    fg = np.where(np.isnan(fg), -np.inf, fg)
    j = np.argmax(fg, axis=1)
    rows = np.arange(len(lo))
    a = xg[rows, np.maximum(j - 1, 0)]
    b = xg[rows, np.minimum(j + 1, _N_GRID - 1)]
    best_x = xg[rows, j]
    best_f = fg[rows, j]
    # zoom: _N_ZOOM rounds, each evaluating _N_ZOOM_POINTS interior points of the bracket in one
    # vectorised call and keeping the two neighbours of the best one (the bracket shrinks by
    # 2/(_N_ZOOM_POINTS+1) per round: 2.2e-7 of the grid bracket after 9 rounds; Pc is flat at
    # the maximum, so its error is ~(1e-7)^2 relative. Measured against 12 rounds of 30 on 4000
    # random encounters (sigma ratio 1-1e3, HBR 1e-3..10 sigma_minor, Mahalanobis 0-8): Pc within
    # 1.4e-11 (3 rounds of 200: 2.1e-11), at a quarter of the cost (90 points instead of 600:
    # chunks of events pay per point, one event pays per call)
    s = np.linspace(0.0, 1.0, _N_ZOOM_POINTS + 2)[1:-1]
    for _ in range(_N_ZOOM):
        xz = a[:, None] + (b - a)[:, None] * s
        fz = fun(xz)
        fz = np.where(np.isnan(fz), -np.inf, fz)
        jz = np.argmax(fz, axis=1)
        better = fz[rows, jz] > best_f
        best_x = np.where(better, xz[rows, jz], best_x)
        best_f = np.where(better, fz[rows, jz], best_f)
        h = (b - a) / (_N_ZOOM_POINTS + 1)
        a, b = np.maximum(best_x - h, a), np.minimum(best_x + h, b)
    return best_x, best_f


_NEGLIGIBLE = 1e-250
_LOG_NEGLIGIBLE = math.log(_NEGLIGIBLE)


def _grid_values(fun, xg, log_bound):
    """fun on the grid xg (n, m). With a bound, a point whose bound is below _NEGLIGIBLE is not
    evaluated (-inf) when another grid point of its case exceeds 2 _NEGLIGIBLE: it cannot be the
    maximum (nor tie with it), so the argmax and the result are those of the full grid. These are
    the small scale factors where the Gaussian sits far inside the gap to the disk, the costly
    quadrature cases of `foster`, and three quarters of them on the fixture scenarios."""
    if log_bound is None:
        return fun(xg)
    fg = np.full(xg.shape, -np.inf)
    skip = log_bound(xg) < _LOG_NEGLIGIBLE
    rows, cols = np.nonzero(~skip)
    fg[rows, cols] = fun(xg[rows, cols], rows)
    with np.errstate(invalid="ignore"):
        unsure = np.max(np.where(np.isnan(fg), -np.inf, fg), axis=1) <= 2 * _NEGLIGIBLE
    rows, cols = np.nonzero(skip & unsure[:, None])
    if rows.size:
        fg[rows, cols] = fun(xg[rows, cols], rows)
    return fg


def _eq2_eq3(s1, s2, mx, my, r):
    with np.errstate(divide="ignore", invalid="ignore"):
        l2v = (mx / s1) ** 2 + (my / s2) ** 2
        pca = np.minimum(r * r / (math.e * s1 * s2 * l2v), 1.0)  # Aida eq. 2
    pca = np.where(r == 0, 0.0, pca)
    return pca, 0.5 * l2v  # Aida eq. 3


def alfano_max(miss_xy, cov_xy, hbr) -> MaxPc:
    """Maximum Pc over covariance scaling C -> k^2 C (Aida eqs. 2-3), exact and eq. 2.

    miss (..., 2) [m], cov (..., 2, 2) [m^2] positive definite, hbr (...) [m], B-plane (module
    docstring). The exact maximum maximises `foster` over log k numerically; eq. 2/3 are the
    small-HBR closed forms, off by large factors either way when HBR is not small against the
    scaled sigmas at the optimum (see `MaxPc`). Miss inside the disk: pc = 1 (k -> 0), k2 = 0.
    A singular covariance gives NaN (scaling cannot fix a missing dimension: use `frisbee_max`).
    """
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_xy, hbr)
    miss, cov, rr, _ = _as_inputs(miss_xy, cov_xy, hbr)
    n = r.size
    pc = np.full(n, np.nan)
    k2 = np.full(n, np.nan)
    ok = (code == 0) & (s2 > 0)
    pca, k2a = _eq2_eq3(s1, s2, mx, my, r)
    dist = np.hypot(mx, my)
    inside = ok & (dist < r)
    pc[inside] = 1.0
    k2[inside] = 0.0
    zero = ok & ~inside & (r == 0)
    pc[zero] = 0.0
    k2[zero] = k2a[zero]
    infr = ok & np.isposinf(r)
    pc[infr] = 1.0
    k2[infr] = 0.0
    work = np.flatnonzero(ok & ~inside & ~zero & ~infr)
    if work.size:
        m = miss[work]
        cv = cov[work]
        rw = r[work]
        gap = np.maximum(dist[work] - rw, 1e-9 * dist[work])  # miss on the edge: sup -> 1/2
        # optimum Gaussian size lies between the gap to the disk and the far side of the disk
        lo = np.log(1e-3 * gap / s1[work])
        hi = np.log(10.0 * (dist[work] + rw) / s2[work])

        def fun(x, rows=None):
            k2x = np.exp(2.0 * x)
            if rows is not None:
                return foster(m[rows], cv[rows] * k2x[:, None, None], rw[rows])
            return foster(m[:, None, :], cv[:, None] * k2x[..., None, None], rw[:, None])

        def log_bound(x):
            # every disk point is at least dist - R from the mean, and for X ~ N(0, k^2 C) in
            # 2-D, P(|X| >= g) <= P(chi2_2 >= g^2 / (k^2 s1^2)) = exp(-g^2 / (2 k^2 s1^2))
            g = (dist[work] - rw)[:, None]
            return -0.5 * (g * g) / (np.exp(2.0 * x) * (s1[work] ** 2)[:, None])

        x, f = _maximise(fun, lo, hi, log_bound)
        p1 = foster(m, cv, rw)
        pc[work] = np.maximum(f, p1)
        k2[work] = np.where(f >= p1, np.exp(2.0 * x), 1.0)
    if shape == () and not ok[0]:
        raise CovarianceError("alfano_max needs a positive definite covariance")
    dil = np.where(np.isnan(k2), False, k2 < 1.0)
    return MaxPc(
        pc.reshape(shape), k2.reshape(shape), dil.reshape(shape),
        np.where(ok, pca, np.nan).reshape(shape), np.where(ok, k2a, np.nan).reshape(shape),
    )


def frisbee_max(miss_xy, cov_known_xy, hbr):
    """Maximum Pc when one object has no covariance (Frisbee's method).

    The missing covariance is replaced by the worst-case rank-one covariance s^2 m m^T along the
    unit miss direction m, with s >= 0 chosen to maximise foster(miss, cov_known + s^2 m m^T, hbr).
    miss (..., 2) [m], cov_known (..., 2, 2) [m^2] (the covariance of the object that has one;
    may be singular, even zero), hbr (...) [m]; B-plane. Returns the maximum Pc (...).
    Zero miss: no direction to spread along, and adding covariance to a centred Gaussian only
    lowers the Pc of the centred disk (Anderson's inequality), so the result is foster(cov_known).
    """
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_known_xy, hbr)
    miss, cov, rr, _ = _as_inputs(miss_xy, cov_known_xy, hbr)
    n = r.size
    pc = np.full(n, np.nan)
    ok = code == 0
    p0 = np.full(n, np.nan)
    if ok.any():
        p0[ok] = foster(miss[ok], cov[ok], r[ok])
    dist = np.hypot(miss[:, 0], miss[:, 1])
    simple = ok & ((dist == 0) | (r == 0) | np.isposinf(r))
    pc[simple] = p0[simple]
    work = np.flatnonzero(ok & ~simple)
    if work.size:
        m = miss[work]
        cv = cov[work]
        rw = r[work]
        dw = dist[work]
        u = m / dw[:, None]
        uu = u[:, :, None] * u[:, None, :]
        gap = np.maximum(np.abs(dw - rw), 1e-6 * rw)
        lo = np.log(1e-3 * gap)
        hi = np.log(10.0 * (dw + rw) + 10.0 * s1[work])

        def fun(x):
            s2x = np.exp(2.0 * x)
            return foster(m[:, None, :], cv[:, None] + s2x[..., None, None] * uu[:, None],
                          rw[:, None])

        _, f = _maximise(fun, lo, hi)
        pc[work] = np.maximum(f, p0[work])
    return pc.reshape(shape)


def repair_cov2(cov_xy, hbr):
    """Repair non-positive-definite 2x2 covariances by eigenvalue clipping.

    cov (..., 2, 2) [m^2] in the B-plane, hbr (...) [m]. Eigenvalues below the floor (1e-4 HBR)^2
    are raised to the floor (the eigenvectors are kept); cases that needed no repair are returned
    unchanged, bit for bit. Returns (cov_repaired (..., 2, 2), repaired (...) bool).
    A negative variance on the diagonal is repaired like any other case, but callers should refuse
    it instead (`negative_variance`): it means a corrupt covariance, not a rounding problem.
    Non-finite input stays non-finite and is not marked repaired; asymmetric input is symmetrised.
    """
    cov = np.asarray(cov_xy, dtype=float)
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise CovarianceError(f"cov_xy must have shape (..., 2, 2), got {cov.shape}")
    h = np.asarray(hbr, dtype=float)
    shape = np.broadcast_shapes(cov.shape[:-2], h.shape)
    cv = np.broadcast_to(cov, shape + (2, 2)).reshape(-1, 2, 2)
    hv = np.broadcast_to(h, shape).reshape(-1)
    floor = (1e-4 * np.abs(hv)) ** 2
    with np.errstate(invalid="ignore"):
        lam1, lam2, c, s = _principal(cv)
        c12 = 0.5 * (cv[:, 0, 1] + cv[:, 1, 0])
    finite = np.isfinite(cv).all((-1, -2))
    repaired = finite & ((lam2 < floor) | (lam1 < floor))
    l1 = np.maximum(lam1, floor)
    l2c = np.maximum(lam2, floor)
    rep = np.empty_like(cv)
    rep[:, 0, 0] = l1 * c * c + l2c * s * s
    rep[:, 1, 1] = l1 * s * s + l2c * c * c
    rep[:, 0, 1] = rep[:, 1, 0] = (l1 - l2c) * c * s
    out = np.where(repaired[:, None, None], rep, cv)
    sym = ~repaired
    out = out.copy()
    out[sym, 0, 1] = out[sym, 1, 0] = c12[sym]
    return out.reshape(shape + (2, 2)), repaired.reshape(shape)


# ---------------------------------------------------------------------------------------------
# small-HBR forms (Aida eqs. 4-6), for B-plane contour plots; principal axes x, y of the ellipse


def l2(x_m, y_m, sigma_x, sigma_y):
    """Aida eq. 6: squared Mahalanobis distance (x_m/sigma_x)^2 + (y_m/sigma_y)^2 of a B-plane
    point (x_m, y_m) [m] in the principal axes of the covariance (sigma_x, sigma_y [m])."""
    return (np.asarray(x_m) / sigma_x) ** 2 + (np.asarray(y_m) / sigma_y) ** 2


def pc_small_hbr(l2_value, hbr, sigma_x, sigma_y):
    """Aida eq. 4: Pc ~ R^2 / (2 sigma_x sigma_y) exp(-l^2/2), the density at the miss point times
    the disk area (valid for HBR << sigma_y; overestimates otherwise). Units m."""
    return np.asarray(hbr) ** 2 / (2.0 * sigma_x * sigma_y) * np.exp(-0.5 * np.asarray(l2_value))


def pc_max_small_hbr(l2_value, hbr, sigma_x, sigma_y):
    """Aida eq. 5: maximum over covariance scaling of eq. 4, R^2 / (e sigma_x sigma_y l^2),
    reached at k^2 = l^2/2 (eq. 3). Infinite at l = 0. Units m."""
    with np.errstate(divide="ignore"):
        return np.asarray(hbr) ** 2 / (math.e * sigma_x * sigma_y * np.asarray(l2_value))
