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
(a scalar hbr broadcasts). Invalid cases give NaN in the result and `invalid_reason` says why:
non-finite values, negative HBR, a covariance that is not positive semi-definite (eigenvalue below
-1e-14 of the largest, or a negative variance) or not symmetric (|c12 - c21| > 1e-9 (|c11| + |c22|);
smaller asymmetry is averaged away). When the inputs describe a single case (0-d result) an
invalid case raises instead (`GeometryError` for miss/HBR, `CovarianceError` for the covariance),
so scalar misuse cannot pass silently. Wrong trailing shapes always raise. A singular (rank-one or
zero) covariance is valid: the Gaussian then lives on a line (or a point).

Numerics of `foster` (target 1e-10 relative or better, Pc down to ~1e-300 included):
  * principal axes of the 2x2 covariance in closed form, the determinant with an error-free
    product, so thin ellipses (sigma ratio 1e4) keep their small eigenvalue to full precision;
  * common case (HBR not large against sigma_minor): an exact series of positive terms,
        Pc = exp(-l^2/2) R^2/(2 s1 s2) * sum_n D_n K_n(z)
    (factoring exp(-r^2/(2 s2^2)) out of the integrand, in the spirit of Serra et al. 2016 /
    Garcia-Pelayo & Hernando-Ayuso 2016), with a three-term recurrence for the D_n and a stable
    downward one for K_n; the number of terms per case comes from an a-priori saddle-point bound on
    the (positive) tail, tolerance 1e-13 relative (details above `_series`);
  * all other cases (HBR >~ sigma_minor with a far miss, or z = R^2/(2 s2^2) > 12): the 1-D
    integral along the minor axis of Gaussian x [Phi(upper chord) - Phi(lower chord)] (exact inner
    integral, cancellation-free for narrow chords and deep tails), restricted to where the
    integrand has mass (two zoom passes relying on the log-concavity of that marginal, Prekopa),
    y = R sin(theta) removing the square-root end-point singularity, 64-point Gauss-Legendre in
    theta, summed in log space so tiny Pc keep their relative accuracy.
  Cases are grouped by method/order with boolean masks and evaluated in cache-sized chunks; no
  Python loop over cases.
Measured (tests/test_against_dblquad.py, nested adaptive quadrature in two orders): worst relative
error 1.1e-11 over 500 random cases (sigma ratio 1-1e4, HBR 1e-3..1e3 sigma_minor, Mahalanobis
0-10) and 6.4e-12 over 132 adversarial ones (thin ellipses, HBR 1e-3 / 1e3 sigma, miss at the
centre, inside, on the edge, Pc = 1e-200). The given float matrix is treated as exact. Note the
conditioning of the problem itself, which no double-precision method avoids: (i) in a rotated
basis the entries of a thin covariance fix its small eigenvalue only to ~eps lam1, so one ulp in an
entry moves Pc by ~eps (s1/s2)^2 (1 + l^2) (~1e-8 for a 1e4 ellipse); (ii) one ulp of the miss
moves Pc by ~eps l |m| / s2, which is also the cost of rotating it into the principal axes (this
limits the measured error to ~1e-9 for HBR ~ 1e7 sigma_minor on rotated 1e4 ellipses at 1e-200).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from rmm.errors import CovarianceError, GeometryError
from rmm.risk import _ndtr as special

__all__ = ["foster", "chan", "invalid_reason", "negative_variance"]

_CHUNK = 8192


def _run(tasks):
    """Run zero-argument callables, each writing its own disjoint slice of the outputs.

    (A thread pool here gave no speed-up on the 2-core machine, measured with the machine idle:
    the chunks are too short for numpy's GIL release to pay off; so this stays sequential.)"""
    for t in tasks:
        t()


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


def _eig2(c11, c22, c12):
    """Eigen-decomposition of symmetric 2x2 matrices given by their entries (arrays):
    (lam1 >= lam2, ux, uy) with (ux, uy) the unit eigenvector of lam1 (the major axis).
    lam2 = det/lam1 with an error-free determinant, so it keeps full relative accuracy for thin
    ellipses (the input matrix is taken as exact); the eigenvector uses the cancellation-free
    form (lam1 - c22, c12) or (c12, lam1 - c11), whichever is larger."""
    # exact power-of-two scaling to O(1): no overflow/underflow in the products for any entries
    with np.errstate(divide="ignore", invalid="ignore"):
        ex = np.frexp(np.maximum(np.maximum(np.abs(c11), np.abs(c22)), np.abs(c12)))[1]
        sc = np.ldexp(1.0, -ex)
    c11, c22, c12 = c11 * sc, c22 * sc, c12 * sc
    p1, e1 = _two_prod(c11, c22)
    p2, e2 = _two_prod(c12, c12)
    det = (p1 - p2) + (e1 - e2)
    hd = 0.5 * (c11 - c22)
    rad = np.sqrt(hd * hd + c12 * c12)
    lam1 = 0.5 * (c11 + c22) + rad
    with np.errstate(divide="ignore", invalid="ignore"):
        # lam1 = 0 only for the zero matrix (then det = 0); lam1 < 0 is flagged by the caller
        lam2 = det / np.maximum(lam1, 1e-300)
        t = rad + np.abs(hd)
        t = np.maximum(t, 1e-150)  # isotropic (t = 0, c12 = 0): the axis (1, 0)
        inv = 1.0 / np.sqrt(t * t + c12 * c12)
        p = (hd >= 0).astype(float)  # eigenvector (t, c12) if hd >= 0 else (c12, t)
        q = 1.0 - p
        ux = (p * t + q * c12) * inv
        uy = (p * c12 + q * t) * inv
    return np.ldexp(lam1, ex), np.ldexp(lam2, ex), ux, uy


def _principal(cov):
    """_eig2 of (n, 2, 2) arrays (the off-diagonal averaged)."""
    return _eig2(cov[:, 0, 0], cov[:, 1, 1], 0.5 * (cov[:, 0, 1] + cov[:, 1, 0]))


def negative_variance(cov_xy):
    """True where a (..., 2, 2) covariance has a negative variance on its diagonal (the caller
    should refuse such a covariance rather than repair it)."""
    cov = np.asarray(cov_xy, dtype=float)
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise CovarianceError(f"cov_xy must have shape (..., 2, 2), got {cov.shape}")
    return (cov[..., 0, 0] < 0) | (cov[..., 1, 1] < 0)


_REASON_TEXT = {
    1: "non-finite miss, covariance or HBR",
    2: "negative hard-body radius",
    3: "covariance is not symmetric positive semi-definite",
}


def _prepare_chunk(miss, cov, r):
    """Principal-frame quantities and validity code of one chunk (flat arrays).

    code: 0 valid, 1 non-finite, 2 negative HBR, 3 covariance not symmetric PSD."""
    m0, m1 = miss[:, 0], miss[:, 1]
    c11, c22, c01, c10 = cov[:, 0, 0], cov[:, 1, 1], cov[:, 0, 1], cov[:, 1, 0]
    lam1, lam2, ux, uy = _eig2(c11, c22, 0.5 * (c01 + c10))
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(m0 + m1 + c11 + c22 + c01 + c10) & ~np.isnan(r)
        badcov = ((np.abs(c01 - c10) > 1e-9 * (np.abs(c11) + np.abs(c22)))
                  | ~(lam2 >= -1e-14 * lam1) | (c11 < 0) | (c22 < 0))
    code = np.where(finite, np.where(r < 0, 2, np.where(badcov, 3, 0)), 1).astype(np.int8)
    s1 = np.sqrt(np.maximum(lam1, 0.0))
    s2 = np.sqrt(np.maximum(lam2, 0.0))
    # miss in principal axes; signs do not matter (the disk is symmetric)
    mx = np.abs(ux * m0 + uy * m1)
    my = np.abs(ux * m1 - uy * m0)
    return s1, s2, mx, my, code


def _prepare_stack(miss_xy, cov_xy, hbr, classify=False):
    """Validated principal-frame quantities for all cases, computed in chunks: an (n, 5) array with
    columns s1 >= s2, |mx|, |my|, R (one gather per batch later), the validity codes, the shape
    (and the method class per case when `classify`)."""
    miss, cov, r, shape = _as_inputs(miss_xy, cov_xy, hbr)
    n = r.size
    stack = np.empty((n, 5))  # row-major: one contiguous row per case to gather
    stack[:, 4] = r
    code = np.empty(n, dtype=np.int8)
    cls = np.empty(n, dtype=np.int8) if classify else None

    def task(a, b):
        with np.errstate(all="ignore"):
            out = _prepare_chunk(miss[a:b], cov[a:b], r[a:b])
            for k in range(4):
                stack[a:b, k] = out[k]
            code[a:b] = out[4]
            if classify:
                cls[a:b] = _classify(*out[:4], r[a:b], code[a:b])

    _run([lambda a=a: task(a, min(n, a + _CHUNK)) for a in range(0, n, _CHUNK)])
    if shape == () and code[0] != 0:
        _raise_scalar(code)
    if classify:
        return stack, code, shape, cls
    return stack, code, shape


def _prepare(miss_xy, cov_xy, hbr):
    """(s1, s2, mx, my, r, code, shape) as flat arrays (see _prepare_stack)."""
    stack, code, shape = _prepare_stack(miss_xy, cov_xy, hbr)
    s = np.ascontiguousarray(stack.T)
    return s[0], s[1], s[2], s[3], s[4], code, shape


def invalid_reason(miss_xy, cov_xy, hbr):
    """Array of str ('' when valid) saying why a case gives NaN in `foster`/`chan`."""
    miss, cov, r, shape = _as_inputs(miss_xy, cov_xy, hbr)
    code = _prepare_chunk(miss, cov, r)[4]
    out = np.array([_REASON_TEXT.get(int(k), "") for k in code], dtype=object)
    return out.reshape(shape)


def _raise_scalar(code):
    k = int(code[0])
    if k == 3:
        raise CovarianceError(_REASON_TEXT[3])
    raise GeometryError(_REASON_TEXT[k])


# ---------------------------------------------------------------------------------------------
# series (small HBR / sigma_minor)
#
# Principal axes (s1 >= s2), miss (mx, my), R. Factoring exp(-r^2/(2 s2^2)) out of the integrand
# of Aida eq. 1 leaves exp(u x^2 + a x + b y) (scaled by R: u = z - R^2/(2 s1^2) >= 0,
# a = R mx/s1^2, b = R my/s2^2, z = R^2/(2 s2^2)), whose circle averages D_n (coefficients of
# s^(2n), s = r/R) are all >= 0. Then
#     Pc = exp(-l^2/2) R^2/(2 s1 s2) sum_n D_n K_n(z),   K_n(z) = int_0^1 t^n e^(-z t) dt.
# Their generating function sum_n n! D_n t^n = (1-ut)^(-1/2) exp(a^2 t/(4(1-ut)) + b^2 t/4)
# satisfies a first-order ODE, whence the recurrence for E_n = D_n (n!)^2
#     E_{n+1} = (c0 + 2un) E_n + n (c1 - u^2 (n-1)) E_{n-1} + n (n-1) c2 E_{n-2},
#     c0 = u/2 + (a^2 + b^2)/4, c1 = -u^2/2 - u b^2/2, c2 = u^2 b^2/4.
# A-priori truncation bound (relative; all terms positive, K_n <= K_0, Hoelder on the circle
# averages): sum_{n>N} D_n K_n / K_0 <= <cos^(2N+2)> sum_{p>=2N+2} [s^p] exp(u s^2 + rho s),
# rho = sqrt(a^2 + b^2), and by Cauchy's estimate for positive coefficients, for any q > 1,
#     sum_{p>=M} [s^p] f <= f(q) q^-M / (1 - 1/q),   M = 2N + 2,
# evaluated at the saddle point 2 u q^2 + rho q = M. The order N per case comes from a table over
# cells of (log u, log rho) evaluated at each cell's upper corner (the bound grows with both).

_SERIES_TOL = 1e-13
_SERIES_ORDERS = (2, 3, 4, 5, 6, 8, 10, 12, 15, 18, 22, 27, 33, 40, 50)
_Z_MAX = 12.0
_N_SERIES = len(_SERIES_ORDERS)
# special classes after the series orders
_C_QUAD, _C_ZERO, _C_INF, _C_DEGEN, _C_BAD = range(_N_SERIES, _N_SERIES + 5)
_TAB_LO = -9.0  # log10 of the smallest cell corner
_TAB_STEP = 0.05
_TAB_HI_U = math.log10(_Z_MAX)
_TAB_HI_R = 2.0


def _log_tail_bound(n, u, rho):
    """log of the truncation bound after the n-th term (arrays u, rho >= 0)."""
    m = 2 * n + 2
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(rho * rho + 8.0 * u * m)
        q = 2.0 * m / np.maximum(disc + rho, 1e-300)  # positive root, cancellation-free
        q = np.maximum(q, 1.0 + 1e-9)
        lcos = math.lgamma(2 * m / 2 + 1) - 2 * math.lgamma(m / 2 + 1) - m / 2 * math.log(4.0)
        return lcos + u * q * q + rho * q - m * np.log(q) - np.log1p(-1.0 / q)


def _order_table():
    """int8 table [iu, ir] -> series class, with a last row/column meaning 'quadrature'.

    Each cell gets the lowest order whose tail bound meets _SERIES_TOL: the orders are tried from
    the lowest up, each on the cells still undecided (built at every import: most cells settle
    at low orders, so this costs a third of trying every order on every cell)."""
    gu = 10.0 ** np.arange(_TAB_LO, _TAB_HI_U + _TAB_STEP, _TAB_STEP)
    gr = 10.0 ** np.arange(_TAB_LO, _TAB_HI_R + _TAB_STEP, _TAB_STEP)
    uu, rr = np.meshgrid(gu, gr, indexing="ij")
    u, r = uu.ravel(), rr.ravel()
    cls = np.full(u.size, _C_QUAD, dtype=np.int8)
    todo = np.arange(u.size)
    for i, n in enumerate(_SERIES_ORDERS):
        ok = _log_tail_bound(n, u[todo], r[todo]) <= math.log(_SERIES_TOL)
        cls[todo[ok]] = i
        todo = todo[~ok]
    tab = np.full((gu.size + 1, gr.size + 1), _C_QUAD, dtype=np.int8)
    tab[:-1, :-1] = cls.reshape(uu.shape)
    return tab


_ORDER_TABLE = _order_table()


def _kn_series(n, z):
    """K_n(z) = e^-z sum_k z^k n! / (n+k+1)!, for 0 <= z < n + 1 (all terms positive)."""
    zmax = float(z.max())
    terms = 1
    if zmax > 0:  # smallest M with zmax^M (n+1)! / (n+M+1)! < 1e-17
        lz = math.log(zmax)
        while terms < 120 and (terms * lz + math.lgamma(n + 2) - math.lgamma(n + terms + 2)
                               > -39.2):
            terms += 1
    term = np.full_like(z, 1.0 / (n + 1))
    acc = term.copy()
    for k in range(1, terms + 1):
        term *= z * (1.0 / (n + 1 + k))
        acc += term
    return np.exp(-z) * acc


def _kn_top(n, z):
    """K_n(z) = int_0^1 t^n exp(-z t) dt, z >= 0 (the top of the downward recurrence).

    Series for z < n (split at z = 1 so that the many tiny-z cases need few terms); for z >= n
    the upward recurrence K_k = (k K_{k-1} - e^-z) / z from K_0 = (1 - e^-z) / z, stable there
    (errors multiply by k/z <= 1)."""
    out = np.empty_like(z)
    low = z <= min(1.0, n)
    mid = ~low & (z < n)
    up = ~low & ~mid
    if low.any():
        out[low] = _kn_series(n, z[low])
    if mid.any():
        out[mid] = _kn_series(n, z[mid])
    if up.any():
        zu = z[up]
        ez = np.exp(-zu)
        k_val = -np.expm1(-zu) / zu
        for k in range(1, n + 1):
            k_val = (k * k_val - ez) / zu
        out[up] = k_val
    return out


@cache
def _fact_consts(n):
    """1/(k!)^2 and 1/(k! (k-1)!) for k = 0..n."""
    inv_sq = [1.0 / math.factorial(k) ** 2 for k in range(n + 1)]
    inv_mix = [0.0] + [1.0 / (math.factorial(k) * math.factorial(k - 1)) for k in range(1, n + 1)]
    return inv_sq, inv_mix


def _series_arguments(s1, s2, mx, my, r):
    """The series' arguments from the principal-axes case: R², z = R²/2σ2², u, x_m/σ1², y_m/σ2²."""
    inv1 = 1.0 / (s1 * s1)
    inv2 = 1.0 / (s2 * s2)
    r2 = r * r
    z = 0.5 * r2 * inv2
    u = np.maximum(z - 0.5 * r2 * inv1, 0.0)
    return r2, z, u, mx * inv1, my * inv2


def _series(n, s1, s2, mx, my, r):
    """Pc by the positive series with n+1 terms (see above)."""
    r2, z, u, ax, by = _series_arguments(s1, s2, mx, my, r)
    a2 = r2 * ax * ax
    beta = 0.25 * r2 * by * by
    c0 = 0.5 * u + 0.25 * a2 + beta
    uu = u * u
    c1 = -0.5 * uu - 2.0 * u * beta
    c2 = beta * uu
    u2 = 2.0 * u
    inv_sq, inv_mix = _fact_consts(n)
    # Kt_k = K_k / (k!)^2, downward: Kt_{k-1} = k z Kt_k + e^-z / (k! (k-1)!)
    kt = [None] * (n + 1)
    kt[n] = _kn_top(n, z) * inv_sq[n]
    ez = np.exp(-z)
    for k in range(n, 0, -1):
        t = kt[k] * z
        t *= k
        t += ez * inv_mix[k]
        kt[k - 1] = t
    # E_k = D_k (k!)^2 upward: E_{k+1} = A_k E_k + B_k E_{k-1} + k (k-1) c2 E_{k-2} with
    # A_k = c0 + 2uk and B_k = k (c1 - u^2 (k-1)) updated incrementally
    e_prev2 = None
    e_prev = None
    e = np.ones_like(z)
    total = kt[0].copy()
    a_k = c0.copy()
    b_k = c1.copy()  # B_1
    d_k = c1 - 2.0 * uu  # B_{k+1} - B_k at k = 1
    uu2 = 2.0 * uu
    for k in range(n):
        nxt = a_k * e
        if k >= 1:
            t = b_k * e_prev
            nxt += t
            b_k += d_k
            d_k -= uu2
        if k >= 2:
            t = c2 * e_prev2
            t *= k * (k - 1)
            nxt += t
        a_k += u2
        e_prev2, e_prev, e = e_prev, e, nxt
        total += nxt * kt[k + 1]
    l2 = mx * ax + my * by
    pc = np.exp(-0.5 * l2) * (0.5 * r2 / (s1 * s2)) * total
    low = ~(pc > 1e-280)
    if low.any():  # log space against underflow of exp(-l^2/2) alone
        pc[low] = np.exp(-0.5 * l2[low] + np.log(0.5 * r2[low] / (s1[low] * s2[low]))
                         + np.log(total[low]))
    return pc


def _classify(s1, s2, mx, my, r, code):
    """Method class per case: series order index, or one of the special classes."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r2, z, u, ax, by = _series_arguments(s1, s2, mx, my, r)
        rho = r * np.sqrt(ax * ax + by * by)
        nu, nr = _ORDER_TABLE.shape
        # cell index whose upper corner bounds the value; -inf (u = 0) -> 0; NaN only for cases
        # that are overwritten below
        iu = np.fmin(np.fmax(np.ceil((np.log10(u) - _TAB_LO) / _TAB_STEP), 0.0), nu - 1)
        ir = np.fmin(np.fmax(np.ceil((np.log10(rho) - _TAB_LO) / _TAB_STEP), 0.0), nr - 1)
        iu = iu.astype(np.intp)
        ir = ir.astype(np.intp)
        cls = _ORDER_TABLE[iu, ir]
        cls[~(z <= _Z_MAX)] = _C_QUAD
        cls[~(s2 > 0)] = _C_DEGEN
        cls[np.isposinf(r)] = _C_INF
        cls[r == 0] = _C_ZERO
        cls[code != 0] = _C_BAD
    return cls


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


def _log_f_narrow(h, tm):
    """log int_{tm-h}^{tm+h} phi(t) dt for h max(1, |tm|) < 0.05, by the midpoint expansion
    phi(tm + s) / phi(tm) = sum_k He_k(tm) (-s)^k / k!  (no cancellation for narrow chords)."""
    tm = np.asarray(tm, dtype=float)
    he_prev, he = np.ones_like(tm), tm  # He_0, He_1
    g = np.ones_like(tm)
    h2 = h * h
    hp = np.ones_like(h)
    for k in range(1, 12):  # He_{k+1} = x He_k - k He_{k-1}
        he_prev, he = he, tm * he - k * he_prev
        if k % 2 == 1:  # he is now He_{k+1}, even order
            hp = hp * h2
            g += he * hp / math.factorial(k + 2)
    return np.log(2.0 * h) - 0.5 * tm * tm - 0.5 * math.log(2.0 * math.pi) + np.log(g)


def _log_f(c, mx, s1):
    """log[Phi((c-mx)/s1) - Phi((-c-mx)/s1)] for c >= 0, mx >= 0 (inner integral across the chord),
    in a form without cancellation: a midpoint expansion for narrow chords, log-space for tails."""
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
        h = np.broadcast_to(c / s1, out.shape)
        tm = np.broadcast_to(-mx / s1, out.shape)
        narrow = (h * np.maximum(1.0, np.abs(tm)) < 0.05) & (h > 0)
        if narrow.any():
            out[narrow] = _log_f_narrow(h[narrow], tm[narrow])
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


def _foster_stack(stack, code, cls):
    """foster on prepared cases (stack columns s1, s2, mx, my, R; see _prepare_stack)."""
    n = code.size
    order = np.argsort(cls, kind="stable")
    counts = np.bincount(cls, minlength=_C_BAD + 1)
    starts = np.concatenate([[0], np.cumsum(counts)])
    pc = np.empty(n)

    def task(c, j):
        with np.errstate(all="ignore"):
            if c <= _C_DEGEN:
                g = np.take(stack, j, axis=0).T
            if c < _N_SERIES:
                pc[j] = np.minimum(_series(_SERIES_ORDERS[c], *g), 1.0)
            elif c == _C_QUAD:
                pc[j] = np.minimum(np.exp(_quad(*g)), 1.0)
            elif c == _C_DEGEN:
                pc[j] = _degenerate(*g)
            else:
                pc[j] = {_C_ZERO: 0.0, _C_INF: 1.0, _C_BAD: np.nan}[c]

    tasks = []
    for c in range(_C_BAD + 1):
        step = _CHUNK if c != _C_QUAD else 1024  # (chunk, nodes) arrays in the quadrature
        for a in range(starts[c], starts[c + 1], step):
            j = order[a:min(a + step, starts[c + 1])]
            tasks.append(lambda c=c, j=j: task(c, j))
    _run(tasks)
    return pc


def foster(miss_xy, cov_xy, hbr):
    """Exact 2-D Pc (Aida eq. 1): the bivariate Gaussian N(miss_xy, cov_xy) integrated over the
    disk of radius `hbr` centred at the origin of the encounter plane.

    Frame/units/assumptions: see the module docstring (B-plane, metres, m^2; short-term encounter).
    miss (..., 2) [m], cov (..., 2, 2) [m^2] symmetric positive semi-definite (repair it first with
    `rmm.risk.maxpc.repair_cov2` if needed), hbr (...) [m] >= 0. Returns Pc (...), in [0, 1];
    HBR = 0 gives 0, HBR = inf gives 1; NaN for invalid cases (raises for a single invalid case).
    Accuracy: ~1e-14 relative typically, <= ~1e-11 over sigma ratios up to 1e4, HBR from 1e-3 to
    1e3 sigma, any miss (see the module docstring for the measured figures and the conditioning
    limit); Pc near 1 has the same relative accuracy (so 1 - Pc only to ~1e-13 absolute); Pc below
    ~1e-300 loses relative accuracy (subnormal numbers) and underflows to 0 below ~5e-324.
    Throughput: ~4e6 Pc/s for realistic encounters on one core of the 2-core machine when idle
    (bench/pc2d.py; ~2e6 with the machine shared), ~1.6e5 Pc/s for hard (quadrature) cases.
    """
    stack, code, shape, cls = _prepare_stack(miss_xy, cov_xy, hbr, classify=True)
    return _foster_stack(stack, code, cls).reshape(shape)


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
    NaN for a singular covariance (the equal-area circle does not exist).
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
    val = np.where(prod > 0, val, np.nan)  # undefined for a singular covariance
    pc[ok] = np.clip(val[ok], 0.0, 1.0)
    return pc.reshape(shape)
