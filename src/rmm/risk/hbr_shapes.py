"""Hard-body shapes of the 2-D Pc: CARA's circle, square and equal-area square (Pc2D_Foster's
HBRType 'circle', 'square', 'squareEquArea'), and Foster's integral over a square.

Frame:  the encounter plane at TCA, any orthonormal basis; miss, covariance and sizes in it (m, m²).
Shapes: "circle"             the disk of radius HBR (rmm.risk.pc2d.foster);
        "square"             the square of side 2·HBR (half side HBR), which contains the disk;
        "square-equal-area"  the square of side √π·HBR (half side √π/2·HBR), of the disk's area.
Orientation (an assumption: CARA's Pc2D_Foster integrates in a conjunction plane whose x axis is
the relative position at TCA, the miss vector, and the research note does not say more): the
square's sides are parallel and perpendicular to the miss vector, centred on the primary. The Pc
of a square, unlike a disk's, depends on that orientation. With a zero miss vector the sides are
taken along the principal axes of the covariance.
Chan's series (Chan eqs. 1-3) integrates a disk: for a square it is given for the disk of the same
area (radius side/√π; for the equal-area square that is the HBR disk itself), a cross-check only.

`foster_square(miss, cov, half_side)` broadcasts like `foster`; invalid cases give NaN (a single
invalid case raises). Method: in the square's frame (p along the miss, q across it) the density is
integrated exactly across q (normal CDFs of the conditional Gaussian, in log space) and by
Gauss-Legendre along p over the part of [-a, a] where the (log-concave, Prekopa) marginal has mass
(two zoom passes to its e^-36 level set), split at the two places where the q-edges cross the
conditional mean (the steps of a thin oblique covariance, ±8 of their widths), 64 nodes per
piece. The conditional quantities come from the principal axes, so thin covariances keep their
small eigenvalue. Checked against scipy dblquad over the square (tests/test_hbr_shapes.py).
"""

from __future__ import annotations

import math

import numpy as np

from rmm.risk import _ndtr as special
from rmm.risk import pc2d
from rmm.risk.pc2d import _gl, _prepare_stack

SHAPES = ("circle", "square", "square-equal-area")
_HALF_SIDE = {"square": 1.0, "square-equal-area": 0.5 * math.sqrt(math.pi)}
_EQUAL_AREA_RADIUS = {"circle": 1.0, "square": 2.0 / math.sqrt(math.pi), "square-equal-area": 1.0}

_K_WINDOW = 39.0  # sigmas: mass beyond < e^-760
_L_LEVEL = 36.0
_N_ZOOM = 16
_N_GL = 64
_STEP_HALF = 8.0  # half-width of a step piece, in widths of the step
_LOG_2PI = math.log(2.0 * math.pi)


def check_shape(shape: str) -> str:
    if shape not in SHAPES:
        raise ValueError(f"unknown HBR shape {shape!r} (one of {', '.join(SHAPES)})")
    return shape


def square_half_side(hbr, shape: str):
    """Half side of the square of `shape` for a hard-body radius hbr (square: HBR,
    square-equal-area: √π/2·HBR)."""
    return np.asarray(hbr, dtype=float) * _HALF_SIDE[shape]


def pc_foster(miss_xy, cov_xy, hbr, shape: str = "circle"):
    """Foster's 2-D Pc of the hard body of `shape` (module docstring) for radius hbr."""
    if check_shape(shape) == "circle":
        return pc2d.foster(miss_xy, cov_xy, hbr)
    return foster_square(miss_xy, cov_xy, square_half_side(hbr, shape))


def pc_chan(miss_xy, cov_xy, hbr, shape: str = "circle"):
    """Chan's Pc (Chan eqs. 1-3) of the disk with the area of the `shape` hard body."""
    return pc2d.chan(miss_xy, cov_xy, equal_area_radius(hbr, shape))


def equal_area_radius(hbr, shape: str):
    """The radius of the disk with the area of the hard body of `shape`."""
    return np.asarray(hbr, dtype=float) * _EQUAL_AREA_RADIUS[check_shape(shape)]


def foster_square(miss_xy, cov_xy, half_side):
    """Foster's integral (Aida eq. 1) over the square of half side `half_side`, centred on the
    origin with sides parallel and perpendicular to the miss vector (module docstring).
    miss (..., 2) [m], cov (..., 2, 2) [m²] symmetric PSD, half_side (...) [m] >= 0."""
    stack, code, shape = _prepare_stack(miss_xy, cov_xy, half_side)
    pc = np.full(code.size, np.nan)
    ok = np.flatnonzero(code == 0)
    if ok.size:
        pc[ok] = square_stack(stack[ok])
    return pc.reshape(shape)


def square_stack(stack: np.ndarray) -> np.ndarray:
    """Pc of principal-axes cases (stack (n, 5): s1 >= s2, |mx|, |my| of the miss in the principal
    axes, a the half side); the square is aligned with (mx, my)."""
    s1, s2, mx, my, a = (np.ascontiguousarray(c) for c in stack.T)
    pc = np.zeros(len(a))
    m = np.hypot(mx, my)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(m > 0, mx / m, 1.0)
        uy = np.where(m > 0, my / m, 0.0)
    lam1, lam2 = s1 * s1, s2 * s2
    vp = lam1 * ux * ux + lam2 * uy * uy  # variance along p = u·x
    cpq = (lam2 - lam1) * ux * uy  # cov(p, q), q = w·x, w = (-uy, ux)
    inf = np.isposinf(a)
    pc[inf] = 1.0
    live = (a > 0) & ~inf
    degen = live & ~(s2 > 0)
    if degen.any():
        pc[degen] = _degenerate(m[degen], vp[degen], cpq[degen], a[degen])
    work = np.flatnonzero(live & (s2 > 0))
    if work.size:
        with np.errstate(all="ignore"):
            sc = np.sqrt(lam1[work] * lam2[work] / vp[work])  # conditional sigma of q given p
            pc[work] = np.minimum(np.exp(_quad(m[work], np.sqrt(vp[work]), cpq[work] / vp[work],
                                               sc, a[work])), 1.0)
    return pc


def _degenerate(mp, vp, slope_num, a):
    """s2 = 0: the Gaussian lives on the line of the major axis through the mean."""
    sdp = np.sqrt(vp)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(vp > 0, slope_num / vp, 0.0)
        reach = np.where(slope != 0, a / np.abs(slope), np.inf)  # |slope (p - mp)| <= a
    lo = np.maximum(-a, mp - reach)
    hi = np.minimum(a, mp + reach)
    with np.errstate(divide="ignore", invalid="ignore"):
        line = special.ndtr((hi - mp) / sdp) - special.ndtr((lo - mp) / sdp)
    point = (mp < a).astype(float)  # no spread at all: inside or not
    return np.where(hi > lo, np.where(sdp > 0, np.maximum(line, 0.0), point), 0.0)


def _log_interval(lo, hi):
    """log P(lo < Z < hi) for Z ~ N(0, 1), lo <= hi, taken on the side without cancellation."""
    flip = lo > 0
    lo, hi = np.where(flip, -hi, lo), np.where(flip, -lo, hi)
    la, lb = special.log_ndtr(lo), special.log_ndtr(hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        return lb + np.log(-np.expm1(la - lb))


def _log_integrand(p, mp, sdp, slope, sc, a):
    """log of the density of p times P(|q| <= a | p) (all broadcast)."""
    mq = slope * (p - mp)
    z = (p - mp) / sdp
    return (-0.5 * z * z - np.log(sdp) - 0.5 * _LOG_2PI
            + _log_interval((-a - mq) / sc, (a - mq) / sc))


def _zoom(lo, hi, args):
    t = np.linspace(0.0, 1.0, _N_ZOOM)
    p = lo[:, None] + (hi - lo)[:, None] * t
    with np.errstate(all="ignore"):
        lg = _log_integrand(p, *(x[:, None] for x in args))
    lg = np.where(np.isnan(lg), -np.inf, lg)
    top = lg.max(axis=1)
    keep = lg >= (top - _L_LEVEL)[:, None]
    ilo = np.maximum(np.argmax(keep, axis=1) - 1, 0)
    ihi = np.minimum(_N_ZOOM - 1 - np.argmax(keep[:, ::-1], axis=1) + 1, _N_ZOOM - 1)
    rows = np.arange(len(lo))
    return p[rows, ilo], p[rows, ihi]


def _quad(mp, sdp, slope, sc, a):
    """log Pc by the windowed, zoomed, split Gauss-Legendre rule of the module docstring."""
    args = (mp, sdp, slope, sc, a)
    lo = np.maximum(-a, mp - _K_WINDOW * sdp)
    hi = np.minimum(a, mp + _K_WINDOW * sdp)
    empty = ~(hi > lo)
    hi = np.where(empty, lo + 1.0, hi)
    lo, hi = _zoom(lo, hi, args)
    lo, hi = _zoom(lo, hi, args)
    # the q-edges +-a cross the conditional mean at p = mp -+ a/slope; steps of width sc/|slope|
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(slope != 0, a / np.abs(slope), np.inf)
        width = np.where(slope != 0, sc / np.abs(slope), np.inf)
    d = _STEP_HALF * width
    cuts = np.stack([mp - reach - d, mp - reach, mp - reach + d,
                     mp + reach - d, mp + reach, mp + reach + d], axis=1)
    cuts = np.clip(np.nan_to_num(cuts, nan=-np.inf), lo[:, None], hi[:, None])
    edges = np.sort(np.concatenate([lo[:, None], cuts, hi[:, None]], axis=1), axis=1)
    x, w = _gl(_N_GL)
    mid = 0.5 * (edges[:, 1:] + edges[:, :-1])  # (n, 7)
    half = 0.5 * (edges[:, 1:] - edges[:, :-1])
    p = mid[..., None] + half[..., None] * x  # (n, 7, 64)
    with np.errstate(all="ignore"):
        lg = _log_integrand(p, *(v[:, None, None] for v in args))
    lg = np.where(np.isnan(lg) | (half[..., None] <= 0), -np.inf, lg)
    top = lg.max(axis=(1, 2))
    top = np.where(np.isfinite(top), top, 0.0)
    acc = (np.exp(lg - top[:, None, None]) * w * half[..., None]).sum(axis=(1, 2))
    with np.errstate(divide="ignore"):
        out = top + np.log(acc)
    return np.where(empty, -np.inf, out)
