"""Two-dimensional probability of collision (short-term encounter), pure functions of arrays.

Frame:  the encounter plane (B-plane) at TCA, any orthonormal 2-D basis (x, y) in it; the miss
        vector, the covariance and the hard-body radius must all be given in that same basis.
Units:  metres for `miss_xy` and `hbr`, m^2 for `cov_xy`; Pc is dimensionless.
Model:  Aida eq. 1: the relative position at TCA in the B-plane is Gaussian with mean `miss_xy` and
        covariance `cov_xy` (combined covariance of both objects, uncorrelated), and the objects
        collide when it falls inside the hard-body disk of radius `hbr` centred at the origin
        (straight-line relative motion, constant covariance during the encounter: the
        short-term-encounter assumptions; whether they hold is not checked here).

Every function broadcasts over leading batch axes: miss (..., 2), cov (..., 2, 2), hbr (...)
(a scalar hbr broadcasts). Invalid cases (non-finite values, negative HBR, a covariance that is not
symmetric positive semi-definite) give NaN in the result; `invalid_reason` says why. When every
input is a single case (0-d result) an invalid case raises instead (`GeometryError` for the
geometry, `CovarianceError` for the covariance), so scalar misuse cannot pass silently. Inputs
with wrong trailing shapes always raise `GeometryError`.

Numerics of `foster` (target: 1e-10 relative or better, including Pc down to ~1e-300):
  * principal axes of the 2x2 covariance from a closed form whose determinant is computed with an
    error-free product (so thin ellipses, sigma ratio 1e4, keep their small eigenvalue);
  * common case (HBR small against the minor sigma): an exact series of positive terms,
        Pc = exp(-l^2/2) R^2/(2 s1 s2) * sum_n D_n K_n(z),
    from factoring exp(-r^2/(2 s2^2)) out of the integrand (Serra et al. 2016 / Garcia-Pelayo
    style); D_n are the circle-averaged Taylor coefficients of the remaining (positive) factor,
    obtained from a three-term recurrence of their generating function
        sum C_n t^n = (1 - u t)^(-1/2) exp(a^2 t / (4 (1 - u t)) + b^2 t / 4),  D_n = C_n / n!,
    and K_n(z) = int_0^1 t^n exp(-z t) dt (stable downward recurrence). The number of terms is
    chosen per case from the a-priori bound  rel. truncation error <= sum_{k>N} w^k / k!,
    w = u + sqrt(a^2 + b^2) (scaled by R);
  * all other cases: a 1-D integral along the minor axis of Gaussian x [Phi(upper chord) -
    Phi(lower chord)] (exact inner integral), restricted to where the integrand has mass (two
    zoom passes that use the log-concavity of the marginal, Prekopa), with y = R sin(theta)
    removing the square-root end-point singularity, and Gauss-Legendre in theta; evaluated in log
    space so tiny Pc keep their relative accuracy.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from scipy import special

from rmm.errors import CovarianceError, GeometryError

__all__ = ["foster", "chan", "invalid_reason", "principal_axes", "negative_variance"]

_CHUNK = 8192
_SQRT2PI = math.sqrt(2.0 * math.pi)

# ---------------------------------------------------------------------------------------------
# input handling


def _as_inputs(miss_xy, cov_xy, hbr):
    """Broadcast to (n,2), (n,2,2), (n,) float arrays plus the batch shape."""
    miss = np.asarray(miss_xy, dtype=float)
    cov = np.asarray(cov_xy, dtype=float)
    r = np.asarray(hbr, dtype=float)
    if miss.ndim < 1 or miss.shape[-1] != 2:
        raise GeometryError(f"miss_xy must have shape (..., 2), got {miss.shape}")
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise CovarianceError(f"cov_xy must have shape (..., 2, 2), got {cov.shape}")
    try:
        shape = np.broadcast_shapes(miss.shape[:-1], cov.shape[:-2], r.shape)
    except ValueError:
        raise GeometryError(
            f"batch shapes do not broadcast: miss {miss.shape}, cov {cov.shape}, hbr {r.shape}"
        ) from None
    miss = np.broadcast_to(miss, shape + (2,)).reshape(-1, 2)
    cov = np.broadcast_to(cov, shape + (2, 2)).reshape(-1, 2, 2)
    r = np.broadcast_to(r, shape).reshape(-1)
    return miss, cov, r, shape


def _two_prod(a, b):
    """Error-free product a*b = p + e (Dekker, no FMA needed)."""
    p = a * b
    f = 134217729.0  # 2^27 + 1
    ca = f * a
    ah = ca - (ca - a)
    al = a - ah
    cb = f * b
    bh = cb - (cb - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


def _principal(cov):
    """Eigen-decomposition of symmetric 2x2 arrays (n,2,2): (lam1 >= lam2, cos, sin) of the
    major axis. lam2 = det/lam1 with an error-free determinant, so it keeps full relative accuracy
    for thin ellipses (the input matrix is taken as exact)."""
    c11 = cov[:, 0, 0]
    c22 = cov[:, 1, 1]
    c12 = 0.5 * (cov[:, 0, 1] + cov[:, 1, 0])
    p1, e1 = _two_prod(c11, c22)
    p2, e2 = _two_prod(c12, c12)
    det = (p1 - p2) + (e1 - e2)
    half_diff = 0.5 * (c11 - c22)
    rad = np.hypot(half_diff, c12)
    mean = 0.5 * (c11 + c22)
    lam1 = mean + rad
    with np.errstate(divide="ignore", invalid="ignore"):
        lam2 = np.where(lam1 > 0, det / np.where(lam1 > 0, lam1, 1.0), mean - rad)
    ang = 0.5 * np.arctan2(c12, half_diff)
    return lam1, lam2, np.cos(ang), np.sin(ang)


def principal_axes(cov_xy):
    """Principal axes of (..., 2, 2) covariances: (sigma_major, sigma_minor, angle) with angle [rad]
    from the x axis to the major axis; sigma_minor is NaN for a negative eigenvalue."""
    cov = np.asarray(cov_xy, dtype=float)
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise CovarianceError(f"cov_xy must have shape (..., 2, 2), got {cov.shape}")
    shape = cov.shape[:-2]
    lam1, lam2, c, s = _principal(cov.reshape(-1, 2, 2))
    with np.errstate(invalid="ignore"):
        s1 = np.sqrt(lam1)
        s2 = np.sqrt(lam2)
    return s1.reshape(shape), s2.reshape(shape), np.arctan2(s, c).reshape(shape)


def negative_variance(cov_xy):
    """True where a (..., 2, 2) covariance has a negative variance on its diagonal (the caller
    should refuse such a covariance rather than repair it)."""
    cov = np.asarray(cov_xy, dtype=float)
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise CovarianceError(f"cov_xy must have shape (..., 2, 2), got {cov.shape}")
    return (cov[..., 0, 0] < 0) | (cov[..., 1, 1] < 0)


def _reasons(miss, cov, r, lam2, lam1):
    """Per case: 0 valid, 1 non-finite, 2 negative HBR, 3 bad covariance."""
    code = np.zeros(r.shape, dtype=np.int8)
    finite = np.isfinite(miss).all(-1) & np.isfinite(cov).all((-1, -2)) & ~np.isnan(r)
    scale = np.abs(cov).max((-1, -2))
    asym = np.abs(cov[:, 0, 1] - cov[:, 1, 0]) > 1e-9 * scale
    badcov = asym | ~(lam2 >= -1e-14 * np.abs(lam1)) | (cov[:, 0, 0] < 0) | (cov[:, 1, 1] < 0)
    code[badcov] = 3
    code[r < 0] = 2
    code[~finite] = 1
    return code


_REASON_TEXT = {
    1: "non-finite miss, covariance or HBR",
    2: "negative hard-body radius",
    3: "covariance is not symmetric positive semi-definite",
}


def invalid_reason(miss_xy, cov_xy, hbr):
    """Array of str ('' when valid) saying why a case gives NaN in `foster`/`chan`."""
    miss, cov, r, shape = _as_inputs(miss_xy, cov_xy, hbr)
    lam1, lam2, _, _ = _principal(cov)
    code = _reasons(miss, cov, r, lam2, lam1)
    out = np.array([_REASON_TEXT.get(int(k), "") for k in code], dtype=object)
    return out.reshape(shape)


def _raise_scalar(code):
    k = int(code[0])
    if k == 3:
        raise CovarianceError(_REASON_TEXT[3])
    raise GeometryError(_REASON_TEXT[k])


def _prepare(miss_xy, cov_xy, hbr):
    """Validated principal-frame quantities for all cases (flat arrays)."""
    miss, cov, r, shape = _as_inputs(miss_xy, cov_xy, hbr)
    lam1, lam2, c, s = _principal(cov)
    code = _reasons(miss, cov, r, lam2, lam1)
    if shape == () and code[0] != 0:
        _raise_scalar(code)
    lam2 = np.maximum(lam2, 0.0)
    s1 = np.sqrt(np.maximum(lam1, 0.0))
    s2 = np.sqrt(lam2)
    # miss in principal axes; signs do not matter (the disk is symmetric)
    mx = np.abs(c * miss[:, 0] + s * miss[:, 1])
    my = np.abs(-s * miss[:, 0] + c * miss[:, 1])
    return s1, s2, mx, my, r, code, shape


# ---------------------------------------------------------------------------------------------
# series (small HBR / sigma_minor)

_SERIES_TOL = 1e-14
_SERIES_ORDERS = (8, 14, 22, 32, 44)
_Z_MAX = 12.0


def _w_limit(n, tol=_SERIES_TOL):
    """Largest w with sum_{k>n} w^k/k! <= tol (bisection on the tail bound)."""
    lo, hi = 0.0, float(n)
    for _ in range(200):
        w = 0.5 * (lo + hi)
        term = math.exp((n + 1) * math.log(w) - math.lgamma(n + 2)) if w > 0 else 0.0
        tail = term / max(1e-300, 1.0 - w / (n + 2))
        if tail <= tol and w < n + 2:
            lo = w
        else:
            hi = w
    return lo


_W_LIMITS = tuple(_w_limit(n) for n in _SERIES_ORDERS)


def _kn_top(n, z):
    """K_n(z) = int_0^1 t^n exp(-z t) dt for z >= 0 (top of the downward recurrence)."""
    out = np.empty_like(z)
    small = z <= 0.5
    zs = z[small]
    term = np.full_like(zs, 1.0 / (n + 1))
    acc = term.copy()
    for k in range(1, 14):  # ratio <= 0.5/(n+2): ample
        term = term * zs / (n + 1 + k)
        acc += term
    out[small] = np.exp(-zs) * acc
    zb = z[~small]
    out[~small] = np.exp(special.gammaln(n + 1) - (n + 1) * np.log(zb)) * special.gammainc(
        n + 1, zb
    )
    return out


def _series(n, s1, s2, mx, my, r):
    """log Pc by the positive series with n+1 terms (module docstring)."""
    inv1 = 1.0 / (s1 * s1)
    inv2 = 1.0 / (s2 * s2)
    r2 = r * r
    z = 0.5 * r2 * inv2
    u = z - 0.5 * r2 * inv1
    a2 = r2 * (mx * inv1) ** 2
    b2 = r2 * (my * inv2) ** 2
    c0 = 0.5 * u + 0.25 * (a2 + b2)
    beta = 0.25 * b2
    c1 = -0.5 * u * u - 2.0 * u * beta
    c2 = beta * u * u
    uu = u * u
    # K_n downward
    kn = [None] * (n + 1)
    kn[n] = _kn_top(n, z)
    ez = np.exp(-z)
    for k in range(n, 0, -1):
        kn[k - 1] = (z * kn[k] + ez) / k
    # D_n upward: (n+1)^2 D_{n+1} = (2un + c0) D_n + (c1 - u^2 (n-1)) D_{n-1}/n + c2 D_{n-2}/(n(n-1))
    d_prev2 = np.zeros_like(z)
    d_prev = np.zeros_like(z)
    d = np.ones_like(z)
    total = kn[0].copy()
    for k in range(0, n):
        nxt = (2.0 * u * k + c0) * d
        if k >= 1:
            nxt += (c1 - uu * (k - 1)) * d_prev / k
        if k >= 2:
            nxt += c2 * d_prev2 / (k * (k - 1))
        nxt /= (k + 1) ** 2
        d_prev2, d_prev, d = d_prev, d, nxt
        total += d * kn[k + 1]
    l2 = (mx * mx) * inv1 + (my * my) * inv2
    return -0.5 * l2 + np.log(0.5 * r2 / (s1 * s2)) + np.log(total)


# ---------------------------------------------------------------------------------------------
# quadrature (general case)

_K_WINDOW = 39.0  # Gaussian window half-width in sigma_minor: cut mass < e^-760
_L_LEVEL = 36.0  # keep the e^-L superlevel set of the (log-concave) marginal
_N_ZOOM = 16
_N_GL = 64


@cache
def _gl(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w


def _log_f(c, mx, s1):
    """log[Phi((c-mx)/s1) - Phi((-c-mx)/s1)] for c >= 0, mx >= 0 (inner integral across the chord)."""
    t1 = (c - mx) / s1
    t2 = (-c - mx) / s1
    with np.errstate(divide="ignore", invalid="ignore"):
        f = special.ndtr(t1) - special.ndtr(t2)
        out = np.log(f)
        deep = t1 < -30.0
        if deep.any():
            a = special.log_ndtr(t1[deep])
            b = special.log_ndtr(t2[deep])
            out[deep] = a + np.log(-np.expm1(b - a))
    return out


def _log_marginal(y, s1, s2, mx, my, r):
    """log of the y-marginal g(y) (up to the constant 1/(sqrt(2 pi) s2))."""
    c = np.sqrt(np.maximum((r - y) * (r + y), 0.0))
    return -0.5 * ((y - my) / s2) ** 2 + _log_f(c, mx, s1)


def _zoom(ya, yb, s1, s2, mx, my, r):
    """Shrink [ya, yb] to a node-bracketed interval that contains the e^-L superlevel set."""
    t = np.linspace(0.0, 1.0, _N_ZOOM)
    y = ya[:, None] + (yb - ya)[:, None] * t
    lg = _log_marginal(y, s1[:, None], s2[:, None], mx[:, None], my[:, None], r[:, None])
    top = lg.max(axis=1)
    keep = lg >= (top - _L_LEVEL)[:, None]
    ilo = np.argmax(keep, axis=1)
    ihi = _N_ZOOM - 1 - np.argmax(keep[:, ::-1], axis=1)
    ilo = np.maximum(ilo - 1, 0)
    ihi = np.minimum(ihi + 1, _N_ZOOM - 1)
    rows = np.arange(len(ya))
    return y[rows, ilo], y[rows, ihi]


def _quad(s1, s2, mx, my, r):
    """log Pc by windowed Gauss-Legendre in theta (y = R sin theta)."""
    ystar = np.minimum(my, r)
    half = np.sqrt((ystar - my) ** 2 + (_K_WINDOW * s2) ** 2)
    ya = np.maximum(-r, my - half)
    yb = np.minimum(r, my + half)
    ya, yb = _zoom(ya, yb, s1, s2, mx, my, r)
    ya, yb = _zoom(ya, yb, s1, s2, mx, my, r)
    tha = np.arcsin(np.clip(ya / r, -1.0, 1.0))
    thb = np.arcsin(np.clip(yb / r, -1.0, 1.0))
    x, w = _gl(_N_GL)
    mid = 0.5 * (tha + thb)
    hw = 0.5 * (thb - tha)
    th = mid[:, None] + hw[:, None] * x
    rc = r[:, None]
    y = rc * np.sin(th)
    c = rc * np.cos(th)
    with np.errstate(divide="ignore"):
        lh = (-0.5 * ((y - my[:, None]) / s2[:, None]) ** 2
              + _log_f(c, mx[:, None], s1[:, None]) + np.log(c))
    top = lh.max(axis=1)
    top = np.where(np.isfinite(top), top, 0.0)
    acc = (np.exp(lh - top[:, None]) * w).sum(axis=1)
    with np.errstate(divide="ignore"):
        return top + np.log(acc * hw) - np.log(_SQRT2PI * s2)


# ---------------------------------------------------------------------------------------------
# foster


def _degenerate(s1, s2, mx, my, r):
    """Pc for a singular covariance (s2 = 0): the Gaussian lives on the line y = my."""
    inside = my < r
    c = np.sqrt(np.maximum((r - my) * (r + my), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        line = np.exp(_log_f(c, mx, np.where(s1 > 0, s1, 1.0)))
    point = (mx * mx + my * my) < r * r
    return np.where(inside, np.where(s1 > 0, line, point.astype(float)), 0.0)


def _classify(s1, s2, mx, my, r):
    """Series order index per case (len(_SERIES_ORDERS) = quadrature)."""
    inv1 = 1.0 / (s1 * s1)
    inv2 = 1.0 / (s2 * s2)
    z = 0.5 * r * r * inv2
    u = z - 0.5 * r * r * inv1
    w = u + r * np.hypot(mx * inv1, my * inv2)
    cls = np.full(r.shape, len(_SERIES_ORDERS), dtype=np.int8)
    for i in range(len(_SERIES_ORDERS) - 1, -1, -1):
        cls[(w <= _W_LIMITS[i]) & (z <= _Z_MAX)] = i
    return cls


def _foster_flat(s1, s2, mx, my, r, code):
    pc = np.full(r.shape, np.nan)
    ok = code == 0
    zero = ok & (r == 0)
    pc[zero] = 0.0
    inf = ok & np.isposinf(r)
    pc[inf] = 1.0
    degen = ok & ~zero & ~inf & ~(s2 > 0)
    if degen.any():
        pc[degen] = _degenerate(s1[degen], s2[degen], mx[degen], my[degen], r[degen])
    work = np.flatnonzero(ok & ~zero & ~inf & ~degen)
    if work.size == 0:
        return pc
    with np.errstate(over="ignore", under="ignore"):
        cls = _classify(s1[work], s2[work], mx[work], my[work], r[work])
        for i in range(len(_SERIES_ORDERS) + 1):
            idx = work[cls == i]
            for start in range(0, idx.size, _CHUNK):
                j = idx[start:start + _CHUNK]
                if i < len(_SERIES_ORDERS):
                    lp = _series(_SERIES_ORDERS[i], s1[j], s2[j], mx[j], my[j], r[j])
                else:
                    lp = _quad(s1[j], s2[j], mx[j], my[j], r[j])
                pc[j] = np.minimum(np.exp(lp), 1.0)
    return pc


def foster(miss_xy, cov_xy, hbr):
    """Exact 2-D Pc (Aida eq. 1): the bivariate Gaussian N(miss_xy, cov_xy) integrated over the
    disk of radius `hbr` centred at the origin of the encounter plane.

    Frame/units/assumptions: see the module docstring (B-plane, metres, m^2; short-term encounter).
    miss (..., 2) [m], cov (..., 2, 2) [m^2] symmetric positive semi-definite (repair it first with
    `rmm.risk.maxpc.repair_cov2` if needed), hbr (...) [m] >= 0. Returns Pc (...), in [0, 1];
    HBR = 0 gives 0, HBR = inf gives 1; NaN for invalid cases (raises for a single invalid case).
    Accuracy: ~1e-12 relative typically, <= 1e-10 over sigma ratios up to 1e4, HBR from 1e-3 to 1e3
    sigma, any miss; Pc below ~1e-300 loses relative accuracy (subnormal numbers) and underflows
    to 0 below ~5e-324.
    """
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_xy, hbr)
    return _foster_flat(s1, s2, mx, my, r, code).reshape(shape)


def chan(miss_xy, cov_xy, hbr):
    """Chan's analytic Pc (Chan eqs. 1-3): Pc = exp(-v/2) (1 - exp(-u/2)), u = R^2/(s1 s2),
    v = x'^2/s1^2 + z'^2/s2^2 (eq. 3 reduces sigma*^2 to this Mahalanobis form).

    Frame/units/assumptions as `foster` (B-plane, metres). It replaces the ellipse by an
    equal-area circle and evaluates the miss term at the disk centre, so it is a fast
    cross-check, not the exact integral. Bias against `foster` (measured over sigma ratios 1 to
    1e4, all miss directions; see bench/pc2d.py and tests/test_against_montecarlo.py):
        |chan/foster - 1| <= 0.15 (R/s_minor)^2 (1 + l^2)   for R/s_minor <= 0.3, l = Mahalanobis,
    i.e. ~3 digits for R/s_minor <= 0.03 at l <= 3 (1.2e-5 at R/s_minor = 0.01, l = 0; 1e-2 at
    0.1, l = 3). It degrades fast beyond: at R = s_minor, -60 %..+12 % for l <= 3 and -87 % at
    l = 5; at R = 3 s_minor, a factor 2 high on thin ellipses and near -100 % for far misses.
    Chan overestimates for near-centre misses on elongated ellipses and underestimates far misses.
    """
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_xy, hbr)
    pc = np.full(r.shape, np.nan)
    ok = code == 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        prod = s1 * s2
        l2 = np.where(prod > 0, (mx / s1) ** 2 + (my / s2) ** 2, np.inf)
        u = np.where(prod > 0, r * r / prod, np.inf)  # Chan eq. 2 (u); v = l2 (eqs. 2-3)
        val = np.exp(-0.5 * l2 + np.log(-np.expm1(-0.5 * u)))  # Chan eq. 1
    val = np.where(r == 0, 0.0, val)
    pc[ok] = np.clip(val[ok], 0.0, 1.0)
    return pc.reshape(shape)
