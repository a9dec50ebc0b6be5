"""Maximum Pc (covariance scaling, missing covariance), covariance repair, small-HBR forms.

Frame:  the encounter plane (B-plane) at TCA, any orthonormal 2-D basis; miss, covariance and
        HBR in that same basis. Units: m, m^2; Pc dimensionless; scale factors dimensionless.
Model:  the short-term-encounter 2-D Pc of `rmm.risk.pc2d.foster` (Aida eq. 1). The maximum Pc
        answers "how large could Pc be if the covariance were wrong": over a scaling C -> k^2 C
        (Aida eqs. 2-3, Alfano), or, when one object has no covariance at all, over the
        worst-case rank-one covariance s^2 m m^T along the miss direction (Frisbee).

Inputs broadcast over leading batch axes exactly as in `foster`; invalid cases give NaN (a
single invalid case raises `GeometryError`/`CovarianceError`).

Maximisations are vectorised (Python loops run over iterations, never over cases).
`alfano_max` climbs log Pc over x = log k from an analytic seed: Chan's Pc (Chan eqs. 1-3)
maximised over k in closed form, which is Aida eq. 3 (k^2 = l^2/2) in the small-HBR limit. Three
points around the seed, a walk uphill with growing steps until the maximum is bracketed (Pc(k)
is unimodal in k: checked on 7000 random encounters, sigma ratio 1-1e4, HBR 1e-3..1e3 sigma_minor,
Mahalanobis 0-10, with a 600-point grid, and in bench/maxpc.py; only misses within ~1e-5 sigma
of the disk edge show extra local maxima, foster's own quadrature noise there), then safeguarded
model steps (`_climb`): fits of log Pc = log t + (quadratic in t), t = 1/k^2, exact for small HBR
(Aida eq. 4 scaled: log t - l^2 t/2 + const), or parabolas in x, with golden-section steps when
a model step leaves the bracket or does not shrink (Brent's rule). A case is done when three
points u - d, u, u + d, with log Pc ~4e-9 lower at u -+ d than at u, bracket the maximum: the
maximum of the parabola through them is then exact to ~1e-14 (relative Pc). In rmm batch chunks
a call of foster costs about the same for 128 or 1000 points, so each iteration evaluates a
stencil of 8 points per case in one call: 2 to 3 calls for most cases, ~13 Pc evaluations per
case on the batch mix (bench/maxpc.py: ~4x less CPU than the former grid search, Pc within
1e-13 of it there, 3e-11 on random encounters). Cases that do not converge that way within
_N_ITER iterations (~0.05 % of random encounters, HBR >> sigma_minor; none on the batch mix) fall
back to that grid search: a fixed 20-point grid over every plausible optimum and 9 zoom rounds
of 10 points inside the bracket around the best point (~110 evaluations, bracket ~2e-7 of the
grid bracket). Pc at a scaled covariance k^2 C comes from the principal axes of C with both
sigmas multiplied by k (exact scaling, no rounding of the scaled matrix entries: on sigma ratios
> ~3e3 the former foster(miss, k^2 C) moved by up to ~2e-9 with that rounding; `_scaled_pc`).
`frisbee_max` climbs the same way over log s (`_frisbee_work`), from the analogous small-HBR
seed and with the analogous model (`_t_vertex`), with cov + s^2 u u^T formed and diagonalised
in extended precision (`_frisbee_stack`): the former search rounded those thin sums to doubles,
which moved foster by ~1e-8 from one s to the next and its maximum by up to ~5e-6 relative on
random cases (measured against the extended-precision reference of
tests/test_maxpc_against_quadrature.py; the new result agrees with it to ~1e-10).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rmm.errors import CovarianceError
from rmm.risk.hbr_shapes import check_shape, pc_foster, square_half_side, square_stack
from rmm.risk.pc2d import (
    _as_inputs,
    _classify,
    _foster_stack,
    _prepare,
    _principal,
    negative_variance,
)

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
_STEP0 = 0.3          # half-spacing of the three starting points around the seed (in log k)
_N_ITER = 16          # iterations (uphill walk steps and model steps) of _climb
_N_T_MODEL = 2        # at most this many t = 1/k^2 model steps, then a parabola in log k
_CERT_DROP = 4e-9     # certificate spacing d = sqrt(2 drop / |f''|) (log Pc drop at u -+ d)
_CERT_MAX = 1e-3      # largest d (flat maxima), keeping the parabola exact on u -+ d
_STENCIL = (0.1, 0.5)  # stencil u -+ these times the model step (`_model_step`)
_GOLD = 0.5 * (1.0 + math.sqrt(5.0))


class MaxPc(NamedTuple):
    """Result of `alfano_max` (arrays of the batch shape).

    pc:            exact maximum of foster(miss, k^2 cov, hbr) over k > 0 (1 when the miss is
                   inside the disk: the supremum for k -> 0); within ~1e-13 relative of an
                   independent maximisation (tests/test_maxpc_against_quadrature.py).
    k2:            the maximising k^2 (0 when the miss is inside the disk); Pc is flat there,
                   so k2 is known less well (~1e-7 relative).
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


def _circle_pc(st):
    """foster of principal-axes cases st (n, 5: s1, s2, |mx|, |my|, R), all valid."""
    code = np.zeros(len(st), dtype=np.int8)
    return _foster_stack(st, code, _classify(st[:, 0], st[:, 1], st[:, 2], st[:, 3], st[:, 4],
                                             code))


class _Shape(NamedTuple):
    """How a hard-body shape enters the maximisations: pc(stack) of principal-axes cases whose
    column 4 is `size` (the HBR of a circle, the half side of a square); `outer` the size factor
    to the farthest point (√2 for a square's corner), `area` the one to the radius of the disk of
    equal area (2/√π for a square), used by the seeds and model thresholds only."""

    pc: object
    outer: float
    area: float


_CIRCLE = _Shape(_circle_pc, 1.0, 1.0)


def _shape(shape: str) -> tuple[_Shape, float]:
    """(_Shape, factor from HBR to its size column) of an HBR shape name."""
    if check_shape(shape) == "circle":
        return _CIRCLE, 1.0
    return _Shape(square_stack, math.sqrt(2.0), 2.0 / math.sqrt(math.pi)), float(
        square_half_side(1.0, shape))


def _scaled_pc(stack, rows, x, shape=_CIRCLE):
    """foster(miss, k^2 cov, hbr), k = exp(x), of the cases `rows` of `stack` (flat arrays).

    stack (n, 5): principal-axes columns s1, s2, |mx|, |my|, R (rmm.risk.pc2d._prepare_stack).
    Scaling the covariance by k^2 scales both sigmas by k and keeps the axes, so this is foster
    with exactly k s1, k s2 (k = 1: foster of the given covariance, bit for bit). A square keeps
    its orientation along the miss, which the scaling does not turn."""
    st = stack[rows]
    k = np.exp(x)
    st[:, 0] *= k
    st[:, 1] *= k
    return shape.pc(st)


def _vertex(a, b, c, fa, fb, fc):
    """Vertex and second derivative of the parabola through (a, fa), (b, fb), (c, fc)."""
    with np.errstate(all="ignore"):
        p = (b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)
        q = (b - a) * (fb - fc) - (b - c) * (fb - fa)
        f2 = 2.0 * ((fc - fb) / (c - b) - (fb - fa) / (b - a)) / (c - a)
        return b - 0.5 * p / q, f2


class _TModel(NamedTuple):
    """The model log Pc = power log t + G(t), G smooth and nearly linear in t, of `_t_vertex`.

    to_t(x, rows), to_x(t, rows): t from x and back for the cases `rows`; the model is used only
    above x_t (n,) (where it is accurate)."""

    to_t: object
    to_x: object
    power: float
    x_t: np.ndarray


def _t_vertex(xs, fs, tm, rows):
    """Maximiser in x of the model f = p log t + G(t) (`_TModel`), G the quadratic in t through
    G = f - p log t at the three points xs (3, n) (values fs, log Pc).

    alfano_max: t = 1/k^2 = exp(-2x), p = 1. At covariance k^2 C, Pc = t/(2 pi s1 s2)
    int_disk exp(-t q/2) (q the Mahalanobis form of C), so f = log t + G(t) exactly, G convex; G
    is linear in t when the density is constant over the disk (Aida eq. 4: G = -l^2 t/2 + const,
    maximum at t = 2/l^2, Aida eq. 3), and close to linear whenever HBR << k sigma_minor.
    frisbee_max: t = 1/(1 + a s^2), a = u^T C^-1 u, p = 1/2: det(C + s^2 u u^T) = det C / t and,
    by Sherman-Morrison, the quadratic form of (C + s^2 u u^T)^-1 is linear in t, so again
    f = log t / 2 + G(t) with G convex, linear for a small disk."""
    p = tm.power
    with np.errstate(all="ignore"):
        t3 = tm.to_t(xs, rows)
        g = fs - p * np.log(t3)
        s_ab = (g[1] - g[0]) / (t3[1] - t3[0])
        g2 = ((g[2] - g[1]) / (t3[2] - t3[1]) - s_ab) / (t3[2] - t3[0])  # G = g1 + s_ab (t-t1)
        s = s_ab - g2 * (t3[0] + t3[1])  # + g2 (t-t0)(t-t1); p/t + G'(t) = 0 <=> 2 g2 t^2 + s t + p = 0
        t = 2.0 * p / (np.sqrt(s * s - 8.0 * g2 * p) - s)  # the root that tends to -p/s as g2 -> 0
        return np.where(t > 0, tm.to_x(t, rows), np.nan)


def _best_triple(x, f):
    """Per column of the candidate points x (m, n) with values f: the best point and its two
    neighbours in x order ((3, n), (3, n)), and whether it has a neighbour on each side."""
    o = np.argsort(x, axis=0, kind="stable")
    x = np.take_along_axis(x, o, 0)
    f = np.take_along_axis(f, o, 0)
    j = np.argmax(np.where(np.isnan(f), -np.inf, f), axis=0)
    inner = (j > 0) & (j < len(x) - 1)
    j = np.clip(j, 1, len(x) - 2)
    pick = np.stack([j - 1, j, j + 1])
    return np.take_along_axis(x, pick, 0), np.take_along_axis(f, pick, 0), inner


def _climb(logf, x0, lo, hi, x_also, tm):
    """Vectorised maximisation of logf over x in [lo, hi] (n,) from the seeds x0 (n,).

    logf(x, rows) gives the log of the objective for the cases `rows` at the points x (flat);
    logf(x, rows, raw=True) the objective itself. Returns (x_best, f_best, done, f_also): done is
    False where no certificate was reached (the caller falls back to the grid search there;
    x_best, f_best are NaN there); f_also = the objective (not its log) at x_also (n,),
    evaluated with the first points (one call less). tm: the `_TModel` of the first steps.

    Each case holds a triple of points xs (3, n) (values fs). While its middle point is not the
    highest, it walks uphill, steps growing by the golden ratio; a case still rising at lo or hi
    has its maximum there (Pc(k) is unimodal); a case whose two outer points are both higher
    than the middle one is given up (the fallback takes it). Once bracketed it takes model steps
    (`_model_step`) until certified (`_model_update`). All cases evaluate their new points in one
    call per iteration: in rmm batch chunks the cost of a call depends little on its number of
    points, so the number of iterations is what counts."""
    n = x0.size
    best = np.full((2, n), np.nan)
    alive = np.ones(n, dtype=bool)
    x0 = np.clip(x0, lo + _STEP0, hi - _STEP0)
    xs = np.stack([x0 - _STEP0, x0, x0 + _STEP0, x_also])  # x_also: any point (n,)
    fs = logf(xs.ravel(), np.tile(np.arange(n), 4), raw=True).reshape(4, n)
    f_also = fs[3]
    xs = xs[:3]
    with np.errstate(divide="ignore"):
        fs = np.log(fs[:3])
    steps = np.full((2, n), np.inf)  # last and one-before-last step inside the bracket
    n_model = np.zeros(n, dtype=int)
    act = np.arange(n)
    for _ in range(_N_ITER):
        right = fs[2, act] > fs[1, act]
        left = fs[0, act] > fs[1, act]
        alive[act[(right & left) | ~np.isfinite(fs[1, act])]] = False
        walk = (right ^ left) & alive[act]
        w, m = act[walk], act[~walk & alive[act]]
        if not act.size or not (w.size or m.size):
            break
        a, b, c = xs[:, w]
        end = np.where(right[walk], hi[w], lo[w])
        uw = np.where(right[walk], np.minimum(c + _GOLD * (c - b), end),
                      np.maximum(a - _GOLD * (b - a), end))
        pts, d, cert = _model_step(xs[:, m], fs[:, m], lo[m], hi[m], steps[:, m], tm, m,
                                   (n_model[m] < _N_T_MODEL) & (xs[1, m] > tm.x_t[m]))
        n_model[m] += 1
        fx = logf(np.concatenate([uw, pts.ravel()]), np.concatenate([w, np.tile(m, len(pts))]))
        _walk_update(xs, fs, w, right[walk], uw, fx[:w.size], end, best, alive)
        _model_update(xs, fs, m, pts, fx[w.size:].reshape(pts.shape), d, cert, best, alive)
        act = act[alive[act]]
    done = ~np.isnan(best[1])
    return best[0], best[1], done, f_also


def _walk_update(xs, fs, w, right, new, fn, end, best, alive):
    """Shift the triples of the walking cases w to end at their new point (in place); a case
    still rising at its bound is done there."""
    a, b, c = xs[:, w]
    fa, fb, fc = fs[:, w]
    xs[:, w] = np.where(right, [b, c, new], [new, a, b])
    fs[:, w] = np.where(right, [fb, fc, fn], [fn, fa, fb])
    edge = (new == end) & (fn >= fs[1, w])
    best[:, w[edge]] = new[edge], fn[edge]
    alive[w[edge]] = False


def _model_step(xs, fs, lo, hi, steps, tm, rows, t):
    """Points to evaluate next for bracketed triples xs (3, n): pts (8, n), the certificate
    half-spacing d (n,) and whether pts holds a certificate (cert).

    u is the model maximum (the t-model of `_t_vertex` where t, else the parabola in x), or a
    golden-section point of the larger side when u is outside the bracket or not shorter than
    half the step before last (Brent's rule; steps is updated in place).
    Around it, at the scale of its expected error, the stencil u + (-+0.5, -+0.1) |u - b| and
    the mirror point 2b - u (b the best point so far): the next model step fits a triple that is
    tight on both sides of whichever point is best (points are cheap, calls are not). After a
    model step, u -+ d is the certificate stencil (elsewhere those two slots hold copies of a):
    d = sqrt(2 drop / |f''|) puts log Pc ~4e-9 below u there, far above foster's noise
    (~1e-14), and over so short an interval the parabola through the three points is exact to
    ~0.06 |f'''| d^3 (~1e-14 for small HBR): when they bracket the maximum, the parabola's
    maximum is the answer (`_model_update`)."""
    a, b, c = xs
    u, f2 = _vertex(*xs, *fs)
    if t.any():
        ut = _t_vertex(xs, fs, tm, rows)
        u = np.where(t & (ut > a) & (ut < c), ut, u)
    model = (u > a) & (u < c) & (f2 < 0) & (np.abs(u - b) < 0.5 * steps[1])
    golden = np.where(b - a > c - b, b - (2.0 - _GOLD) * (b - a), b + (2.0 - _GOLD) * (c - b))
    u = np.where(model, u, golden)
    step = np.abs(u - b)
    steps[:] = np.where(model, step, np.maximum(b - a, c - b)), steps[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.minimum(np.sqrt(2.0 * _CERT_DROP / -f2), _CERT_MAX)
    cert = model & (d > 0)
    near, far = _STENCIL
    pts = np.stack([np.where(cert, u - d, a), np.where(cert, u + d, a), u,
                    u - far * step, u - near * step, u + near * step, u + far * step, 2.0 * b - u])
    pts = np.clip(pts, lo, hi)
    return pts, d, cert & (pts[0] == u - d) & (pts[1] == u + d)


def _model_update(xs, fs, m, pts, fp, d, cert, best, alive):
    """Keep, for the cases m, the best of their triple and the new points pts (values fp) with
    its two neighbours (in place). The copies of a in pts[:2] come before a in the candidates,
    so a stays the neighbour of anything to its right. A case is done when its best triple lies
    within its certificate stencil (width <= 2d, the maximum bracketed): its maximum is then that
    of the parabola through the triple (x = the vertex, log Pc = the value there). A case whose
    best point has no neighbour on one side is given up."""
    cx = np.concatenate([pts[:2], xs[:, m], pts[2:]])
    cf = np.concatenate([fp[:2], fs[:, m], fp[2:]])
    nx, nf, inner = _best_triple(cx, cf)
    xs[:, m], fs[:, m] = nx, nf
    v, f2 = _vertex(*nx, *nf)
    with np.errstate(invalid="ignore"):
        gain = 0.5 * np.abs(f2) * (v - nx[1]) ** 2
    ok = cert & inner & (nx[2] - nx[0] <= 2.0001 * d) & (f2 < 0)
    best[:, m[ok]] = v[ok], nf[1, ok] + gain[ok]
    alive[m[ok | ~inner]] = False


def _eq2_eq3(s1, s2, mx, my, r):
    with np.errstate(divide="ignore", invalid="ignore"):
        l2v = (mx / s1) ** 2 + (my / s2) ** 2
        pca = np.minimum(r * r / (math.e * s1 * s2 * l2v), 1.0)  # Aida eq. 2
    pca = np.where(r == 0, 0.0, pca)
    return pca, 0.5 * l2v  # Aida eq. 3


def _alfano_work(stack, shape=_CIRCLE):
    """(pc, k2) of alfano_max for cases with the miss outside a disk of finite radius R > 0
    (or a square of half side R, `shape`).

    stack (n, 5): principal-axes s1, s2, |mx|, |my|, R (`_prepare`)."""
    s1, s2, mx, my, r = stack.T
    dist = np.hypot(mx, my)
    gap = np.maximum(dist - r, 1e-9 * dist)  # miss on the edge: sup -> 1/2
    # the optimum Gaussian size lies between the gap to the disk and the far side of the disk
    lo = np.log(1e-3 * gap / s1)
    hi = np.log(10.0 * (dist + shape.outer * r) / s2)
    r = shape.area * r  # the disk of equal area, for the seed and the model's threshold
    # seed: Chan's Pc at covariance k^2 C, exp(-l^2/(2k^2)) (1 - exp(-a/(2k^2))), a = R^2/(s1 s2)
    # (Chan eqs. 1-3), is largest at 1/k^2 = (2/a) log(1 + a/l^2); k^2 -> l^2/2 as a -> 0 (Aida
    # eq. 3, the maximum of Aida eq. 4)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = r * r / (s1 * s2)
        x0 = 0.5 * np.log(0.5 * a / np.log1p(a / ((mx / s1) ** 2 + (my / s2) ** 2)))
    x0 = np.where(np.isnan(x0), 0.0, x0)

    def logf(x, rows, raw=False):
        p = _scaled_pc(stack, rows, x, shape)
        if raw:
            return p
        with np.errstate(divide="ignore"):
            return np.log(p)

    # the t-model while HBR < k sigma_minor (Aida eq. 4 then nearly holds)
    tm = _TModel(lambda x, rows: np.exp(-2.0 * x), lambda t, rows: -0.5 * np.log(t), 1.0,
                np.log(r / s2))
    x, f, done, p1 = _climb(logf, x0, lo, hi, np.zeros(len(x0)), tm)
    f = np.exp(f)  # p1: foster of the given covariance (k = 1, bit for bit)
    rest = np.flatnonzero(~done)
    if rest.size:
        x[rest], f[rest] = _alfano_grid(stack[rest], lo[rest], hi[rest], shape)
    return np.maximum(f, p1), np.where(f >= p1, np.exp(2.0 * x), 1.0)


def _alfano_grid(stack, lo, hi, shape=_CIRCLE):
    """The fallback: `_maximise` (grid + zoom) of foster at covariance k^2 C over log k."""
    s1, _, mx, my, r = stack.T
    g = np.hypot(mx, my) - r  # the nearest point of the disk (of the square: its side's middle)

    def fun(x, rows=None):
        if rows is None:
            return _scaled_pc(stack, np.repeat(np.arange(len(x)), x.shape[1]),
                              x.ravel(), shape).reshape(x.shape)
        return _scaled_pc(stack, rows, x, shape)

    def log_bound(x):
        # every disk point is at least dist - R from the mean, and for X ~ N(0, k^2 C) in
        # 2-D, P(|X| >= g) <= P(chi2_2 >= g^2 / (k^2 s1^2)) = exp(-g^2 / (2 k^2 s1^2))
        return -0.5 * (g * g)[:, None] / (np.exp(2.0 * x) * (s1 * s1)[:, None])

    return _maximise(fun, lo, hi, log_bound)


def alfano_max(miss_xy, cov_xy, hbr, shape: str = "circle") -> MaxPc:
    """Maximum Pc over covariance scaling C -> k^2 C (Aida eqs. 2-3), exact and eq. 2.

    miss (..., 2) [m], cov (..., 2, 2) [m^2] positive definite, hbr (...) [m], B-plane (module
    docstring). `shape`: the hard body, "circle" (radius hbr), "square" or "square-equal-area"
    (rmm.risk.hbr_shapes: the covariance is scaled and the square integrated; eq. 2/3, the
    small-HBR forms, are given for the disk of the same area). The exact maximum maximises
    `foster` over log k numerically (module docstring: seed from Chan's Pc / Aida eq. 3,
    certified model steps, grid fallback); eq. 2/3 are the
    small-HBR closed forms, off by large factors either way when HBR is not small against the
    scaled sigmas at the optimum (see `MaxPc`). Miss inside the disk: pc = 1 (k -> 0), k2 = 0.
    A singular covariance gives NaN (scaling cannot fix a missing dimension: use `frisbee_max`).
    """
    body, size = _shape(shape)
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_xy, hbr)
    pca, k2a = _eq2_eq3(s1, s2, mx, my, r * (size * body.area))
    r = r * size  # the disk's radius, or the square's half side
    n = r.size
    pc = np.full(n, np.nan)
    k2 = np.full(n, np.nan)
    ok = (code == 0) & (s2 > 0)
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
        stack = np.stack([s1[work], s2[work], mx[work], my[work], r[work]], axis=1)
        pc[work], k2[work] = _alfano_work(stack, body)
    if shape == () and not ok[0]:
        raise CovarianceError("alfano_max needs a positive definite covariance")
    dil = np.where(np.isnan(k2), False, k2 < 1.0)
    return MaxPc(
        pc.reshape(shape), k2.reshape(shape), dil.reshape(shape),
        np.where(ok, pca, np.nan).reshape(shape), np.where(ok, k2a, np.nan).reshape(shape),
    )


def frisbee_max(miss_xy, cov_known_xy, hbr, shape: str = "circle"):
    """Maximum Pc when one object has no covariance (Frisbee's method).

    The missing covariance is replaced by the worst-case rank-one covariance s^2 m m^T along the
    unit miss direction m, with s >= 0 chosen to maximise foster(miss, cov_known + s^2 m m^T, hbr).
    miss (..., 2) [m], cov_known (..., 2, 2) [m^2] (the covariance of the object that has one;
    may be singular, even zero), hbr (...) [m]; B-plane. Returns the maximum Pc (...).
    Zero miss: no direction to spread along, and adding covariance to a centred Gaussian only
    lowers the Pc of the centred disk (Anderson's inequality), so the result is foster(cov_known).
    `shape`: the hard body, as in `alfano_max` (a square stays aligned with the miss vector,
    along which the worst-case covariance lies).
    """
    body, size = _shape(shape)
    name = shape
    s1, s2, mx, my, r, code, shape = _prepare(miss_xy, cov_known_xy, hbr)
    miss, cov, rr, _ = _as_inputs(miss_xy, cov_known_xy, hbr)
    n = r.size
    pc = np.full(n, np.nan)
    ok = code == 0
    dist = np.hypot(miss[:, 0], miss[:, 1])
    simple = np.flatnonzero(ok & ((dist == 0) | (r == 0) | np.isposinf(r)))
    if simple.size:
        pc[simple] = pc_foster(miss[simple], cov[simple], r[simple], name)
    work = np.flatnonzero(ok & (dist > 0) & (r > 0) & np.isfinite(r))
    if work.size:
        m = miss[work]
        cv = cov[work]
        rw = r[work] * size  # the disk's radius, or the square's half side
        dw = dist[work]
        gap = np.maximum(np.abs(dw - rw), 1e-6 * rw)
        lo = np.log(1e-3 * gap)
        hi = np.log(10.0 * (dw + body.outer * rw) + 10.0 * s1[work])
        stack0 = np.stack([s1[work], s2[work], mx[work], my[work], rw], axis=1)
        pc[work] = _frisbee_work(m, cv, rw, lo, hi, stack0, body)
    return pc.reshape(shape)


def _frisbee_stack(m, cv, r, s2):
    """Principal-axes stack (n, 5: s1, s2, |mx|, |my|, R) of the miss m (n, 2) and covariance
    cv + s2 m m^T / |m|^2 (cv (n, 2, 2), s2 (n,)), computed in extended precision from the given
    floats (`_eig2`'s formulas): rounding cv + s2 u u^T to doubles first would move the small
    eigenvalue of the thin sums by ~eps s2, foster by up to ~1e-8, differently at each s."""
    ld = np.longdouble
    m0, m1 = m[:, 0].astype(ld), m[:, 1].astype(ld)
    w = s2.astype(ld) / (m0 * m0 + m1 * m1)
    c11 = cv[:, 0, 0].astype(ld) + w * m0 * m0
    c22 = cv[:, 1, 1].astype(ld) + w * m1 * m1
    c12 = 0.5 * (cv[:, 0, 1].astype(ld) + cv[:, 1, 0].astype(ld)) + w * m0 * m1
    hd = 0.5 * (c11 - c22)
    rad = np.sqrt(hd * hd + c12 * c12)
    lam1 = 0.5 * (c11 + c22) + rad
    with np.errstate(divide="ignore", invalid="ignore"):
        lam2 = (c11 * c22 - c12 * c12) / lam1
        t = np.maximum(rad + np.abs(hd), ld(1e-300))
        inv = 1.0 / np.sqrt(t * t + c12 * c12)
    ux = np.where(hd >= 0, t, c12) * inv  # unit eigenvector of lam1 (the major axis)
    uy = np.where(hd >= 0, c12, t) * inv
    st = np.empty((len(r), 5))
    st[:, 0] = np.sqrt(lam1)
    st[:, 1] = np.sqrt(np.maximum(lam2, 0.0))
    st[:, 2] = np.abs(ux * m0 + uy * m1)
    st[:, 3] = np.abs(ux * m1 - uy * m0)
    st[:, 4] = r
    return st


def _frisbee_work(m, cv, r, lo, hi, stack0, shape=_CIRCLE):
    """Maximum over s of foster(m, cv + s^2 u u^T, r), u = m/|m| (flat arrays): over x = log s
    in [lo, hi] by `_climb` from an analytic seed, else the grid search (Pc from
    `_frisbee_stack`), and s = 0 (x = -inf: foster of cv itself, from its principal axes
    stack0 as foster computes them, so bit for bit, in the first call).

    Seed: the small-HBR form (Aida eq. 4), density at the disk centre times its area, with the
    covariance C + s^2 u u^T: det = det C (1 + s^2 a) and m^T (C + s^2 u u^T)^-1 m =
    |m|^2 a / (1 + s^2 a) (Sherman-Morrison), a = u^T C^-1 u, so the density is largest at
    1 + s^2 a = |m|^2 a, s^2 = |m|^2 - 1/a (1/a = det C / u^T adj(C) u; none when |m|^2 a <= 1:
    the maximum is then at s -> 0, the walk finds lo)."""

    def pcs(x, rows):
        st = _frisbee_stack(m[rows], cv[rows], r[rows], np.exp(2.0 * x))
        zero = np.isneginf(x)
        st[zero] = stack0[rows[zero]]
        return shape.pc(st)

    def logf(x, rows, raw=False):
        p = pcs(x, rows)
        if raw:
            return p
        with np.errstate(divide="ignore"):
            return np.log(p)

    d2 = np.einsum("ij,ij->i", m, m)
    det = cv[:, 0, 0] * cv[:, 1, 1] - cv[:, 0, 1] * cv[:, 1, 0]
    adj = (m[:, 0] ** 2 * cv[:, 1, 1] + m[:, 1] ** 2 * cv[:, 0, 0]
           - m[:, 0] * m[:, 1] * (cv[:, 0, 1] + cv[:, 1, 0])) / d2  # u^T adj(C) u
    with np.errstate(divide="ignore", invalid="ignore"):
        s2 = d2 - np.where(adj > 0, np.maximum(det, 0.0) / adj, 0.0)
        x0 = np.where(s2 > 0, 0.5 * np.log(s2), lo)
        a = adj / det  # u^T C^-1 u
    # the t-model where C is regular and HBR < its sigma across the miss direction (u_perp^T C
    # u_perp = u^T adj(C) u: the minor sigma of C + s^2 u u^T for large s)
    use = (det > 0) & (adj > 0) & ((shape.area * r) ** 2 < adj)
    tm = _TModel(lambda x, rows: 1.0 / (1.0 + a[rows] * np.exp(2.0 * x)),
                lambda t, rows: 0.5 * np.log((1.0 / t - 1.0) / a[rows]), 0.5,
                np.where(use, -np.inf, np.inf))
    x, f, done, p0 = _climb(logf, x0, lo, hi, np.full(len(lo), -np.inf), tm)
    f = np.exp(f)
    rest = np.flatnonzero(~done)
    if rest.size:

        def fun(xg):
            rows = np.repeat(rest, xg.shape[1])
            return pcs(xg.ravel(), rows).reshape(xg.shape)

        _, f[rest] = _maximise(fun, lo[rest], hi[rest])
    return np.maximum(f, p0)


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
