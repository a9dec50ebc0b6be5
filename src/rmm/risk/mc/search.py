"""Closest approach and first contact of many sample pairs under two-body motion.

For a pair, dr(t) = r2 − r1, d(t) = |dr|, g(t) = dr·dv = (d²)'/2, g' = |dv|² + dr·da.

* Convexity certificate (from the TCA states). Let rho = 0.95 x the lower perigee radius of the two
  mean orbits (pairs whose perigee is lower take the grid path) and R an upper bound of |dr| over
  the window. The gravity-gradient norm bound 2 mu / r^3 gives |da| <= L |dr| with
  L = 2 mu / (rho sqrt(3)/2)^3 (valid while R <= rho). Comparing with u'' = L (|dr0| + |dv0| |t| + u)
  bounds the departure from straight-line motion, u(t) = |dr0| (cosh kt - 1) + |dv0|/k (sinh kt - kt),
  k = sqrt(L); so R = |dr0| + |dv0| tau + u(tau) and |dv| >= V = |dv0| - L R tau over |t| <= tau.
  If V^2 > L R^2 then g' > 0 on the whole window: d^2 is strictly convex there and has exactly one
  minimum (possibly at an edge). Fast encounters (LEO at km/s, windows up to a few minutes) pass.
* Certified pairs (`newton_min`): safeguarded Newton on g(t) = 0 inside the window, each step a
  two-body move of both samples (rmm.risk.mc.orbits), with a bracket kept from the signs of g
  (bisection when Newton leaves it; a window edge is evaluated when the root lies beyond it, which
  gives the edge minimum). A pair stops when the 2nd-order Taylor step from its propagated states
  is exact to < 1e-6 HBR, or — "far" pairs — when the same error bounds prove its minimum is
  above the HBR (then its distance is only approximate; it cannot be a hit). Most pairs stop after
  one propagation.
* Other pairs (`grid_min`; slow encounters: GEO at cm/s, formations, long windows): a time grid
  over the window with step <= T/64 of the shorter orbit and at least 8 steps (two-body relative
  motion has a few stationary points of d^2 per orbit, so a step of 1/64 orbit separates them);
  every grid point is a candidate (edges included), and each grid interval where g changes sign
  from - to + (a local minimum) is refined by the same safeguarded Newton. Then a Lipschitz
  check makes sure no encounter is missed between grid points: on an interval of length h,
  |dv| <= V (the relative speed at an end plus the acceleration bound L|dr|), so
  d(t) >= (d_a + d_b - V h) / 2; intervals whose bound is below the HBR (for pairs not already
  hits) are bisected with two-body moves until cleared or a point closer than the HBR is found.
  Hit/miss is thereby decided rigorously (up to 40 halvings for exactly grazing pairs).
* Pruning before the grid (Monte Carlo runs only): most slow pairs never come near the HBR.
  First, without moving the orbits, `separation_bound` (rmm.risk.mc.separation) bounds each
  pair's distance from below at all times from the radial/cross-track separation of the two
  orbits; a pair whose bound exceeds 1.001 HBR cannot be a hit at any time (nor have its own
  closest approach within the HBR) and skips the grid (its distance is then that lower bound,
  its time NaN: not located). Then (`far_pairs`) each remaining pair is sampled on every 4th
  grid point, and `interval_bound` gives a certified lower bound of d between neighbouring
  points: the Lipschitz bound above with the two ends' estimates averaged (|dv| <= (v̄ + L H d̄/2)
  / (1 − L H²/4)), or, where larger, a second-order bound on d² from g at both ends and
  f'' >= 2 (w² − L D²). A pair whose bound exceeds 1.001 HBR on every interval cannot be a hit
  and skips the fine grid (its distance is then the smallest sampled one: an upper bound of its
  minimum, above the HBR); the others are tried again on every 2nd point, and what remains
  takes the fine grid unchanged. Pairs whose smallest sample lies at a window edge always take
  the fine grid (their own closest approach beyond the edge is looked for by the caller). So
  the hits, their times and every diagnostic of a hit are those of the fine grid; only far
  pairs' distances and times are coarser (or, for the first pruning, a lower bound and NaN).
* First contact (`first_contact`, hits only, for the diagnostics): certified pairs by bracketed
  Newton on d² − HBR²; others on a grid of the same step, then an 8-ary search.
"""

from __future__ import annotations

import math

import numpy as np

from rmm.geometry.kepler import orbit_period
from rmm.risk.mc.separation import separation_bound

_NEWTON_STEPS = 30
_GRID_PER_ORBIT = 64
_GRID_MIN_STEPS = 8
_BISECT_LEVELS = 40            # interval halvings of the slow-path Lipschitz check
_GRID_CELLS = 1 << 18          # (grid points x pairs) per slow-path sub-batch: ~60 MB peak
_FAR_MARGIN = 0.25             # a far pair stops when its error bound is < this x (d - HBR)
_PRUNE_STRIDES = (4, 2)        # coarse grids (in fine steps) on which slow pairs may be cleared
_PRUNE_MARGIN = 1e-3           # cleared only when the bound exceeds (1 + this) x HBR
_ROW_CELLS = 1 << 15           # (times x pairs) per Orbits.states_at call of the grid path
_ENTRY_SPLIT, _ENTRY_LEVELS = 8, 10    # first contact on the grid path: 8^10 = 2^30 refinement


# ------------------------------------------------------------------------------------------------
# certificate and bounds


def perigee(r, v, mu):
    """Perigee radius of Cartesian states (..., 3)."""
    r2 = np.einsum("...i,...i->...", r, r)
    v2 = np.einsum("...i,...i->...", v, v)
    rv = np.einsum("...i,...i->...", r, v)
    p = (r2 * v2 - rv * rv) / mu              # |r x v|^2 / mu (Lagrange identity)
    alpha = 2.0 / np.sqrt(r2) - v2 / mu
    e = np.sqrt(np.clip(1.0 - p * alpha, 0.0, None))
    return p / (1.0 + e)


def lipschitz(rho):
    """L = 2 / (rho sqrt(3)/2)^3 (times mu by the caller): bounds the gravity-gradient norm
    2 mu / r^3 on any chord of length <= rho between points at radius >= rho."""
    return 2.0 / (rho * (0.5 * math.sqrt(3.0))) ** 3


def search_setup(r, v, mu, rho_factor):
    """(rho, L, slow grid step) for a run, from representative Cartesian states (n, 3): rho =
    rho_factor x their lowest perigee, step = 1/64 of their shortest period. One set per run, so
    the results do not depend on the batch. Raises GeometryError for non-elliptic states."""
    rho = rho_factor * float(np.min(perigee(r, v, mu)))
    step = float(np.min(orbit_period(r, v, mu))) / _GRID_PER_ORBIT
    return rho, mu * lipschitz(rho), step


def convex_certified(st1, st2, rp1, rp2, rho, lip, tau):
    """True where d^2 is provably strictly convex over |t| <= tau (module docstring); st1, st2:
    the (x, y, z of r, then of v) arrays of the two samples at TCA, rp1, rp2 their perigee
    radii."""
    dr = [st2[k] - st1[k] for k in range(3)]
    dv = [st2[k + 3] - st1[k + 3] for k in range(3)]
    a = np.sqrt(dr[0] * dr[0] + dr[1] * dr[1] + dr[2] * dr[2])
    b = np.sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2])
    k = math.sqrt(lip)
    kt = k * tau
    r_max = a * math.cosh(kt) + b * (tau + (math.sinh(kt) - kt) / k)   # |dr0| + |dv0| tau + u
    v_min = b - lip * tau * r_max
    return ((r_max <= rho) & (v_min > 0) & (v_min * v_min > lip * r_max * r_max)
            & (rp1 >= rho) & (rp2 >= rho))


# ------------------------------------------------------------------------------------------------
# certified pairs: Newton on the orbits of rmm.risk.mc.orbits


def relative(o1, o2):
    """dr, dv, da (three arrays each) of the pairs at their current times."""
    s1 = o1.state()
    s2 = o2.state()
    return [s2[k] - s1[k] for k in range(9)]


def distance(o1, o2, t) -> np.ndarray:
    """|r2 − r1| of each pair at its time t (moves the orbits to t)."""
    o1.advance(t)
    o2.advance(t)
    s1 = o1.state()
    s2 = o2.state()
    x, y, z = s2[0] - s1[0], s2[1] - s1[1], s2[2] - s1[2]
    return np.sqrt(x * x + y * y + z * z)


def newton_min(o1, o2, lo, hi, hbr, lip, far_exit=True, rel0=None, known=False, own=False):
    """Minimum of d(t) over [lo, hi] for pairs whose g has at most one − to + root there (the
    certified ones). o1, o2: Orbits of the pairs at their start times (taken as the first Newton
    iterate; rel0: their relative dr, dv, da there if already known); lo, hi: (n,) or scalars
    (known: both evaluated, g(lo) < 0 <= g(hi)).

    Returns (dist, t_min): dist accurate to 1e-6 hbr, except for pairs proven to stay above hbr
    when far_exit (dist then approximate, > hbr). own=True adds (t_own, d_own): each pair's own
    closest approach, the minimum itself when inside [lo, hi]; for a minimum at an edge the
    Newton estimate past the edge from the edge state, with d_own the model distance there
    minus twice its error bound (a lower bound to refine when it is below hbr; −inf when the
    model does not apply)."""
    n = o1.n.shape[0]
    lo = np.broadcast_to(np.asarray(lo, float), (n,)).copy()
    hi = np.broadcast_to(np.asarray(hi, float), (n,)).copy()
    lo0, hi0 = lo.copy(), hi.copy()
    dist = np.full(n, np.inf)
    tmin = np.empty(n)
    t_own = np.empty(n) if own else None
    d_own = np.empty(n) if own else None
    idx = np.arange(n)
    t = o1.t.copy()
    lo_known = np.full(n, known)
    hi_known = np.full(n, known)
    tol_d = 1e-6 * hbr
    sl = math.sqrt(lip)
    for it in range(_NEWTON_STEPS + 1):
        if it:
            o1.advance(t)
            o2.advance(t)
        if it or rel0 is None:
            rel0 = relative(o1, o2)
        drx, dry, drz, dvx, dvy, dvz, dax, day, daz = rel0
        g = drx * dvx + dry * dvy + drz * dvz
        vv = dvx * dvx + dvy * dvy + dvz * dvz
        gp = vv + (drx * dax + dry * day + drz * daz)
        neg = g < 0
        if it == 0:                    # the start may lie outside [lo, hi]: no bracket from it
            inb = (t >= lo) & (t <= hi)
            pos = ~neg & inb
            neg &= inb
        else:
            pos = ~neg
        lo = np.where(neg, t, lo)
        lo_known |= neg
        hi = np.where(pos, t, hi)
        hi_known |= pos
        with np.errstate(divide="ignore", invalid="ignore"):
            p = t - g / gp
        inside = (gp > 0) & (p >= lo) & (p <= hi)
        tn = np.where((p >= hi) & ~hi_known, hi,
                      np.where((p <= lo) & ~lo_known, lo, 0.5 * (lo + hi)))
        np.copyto(tn, p, where=inside)
        s = tn - t
        # the 2nd-order Taylor step s is exact to |jerk| s^3 / 6 (gravity-gradient bound
        # |jerk| <= L (|dv| + sqrt(L) |dr|)); the Newton root error |g''| s^2 / (2 g'), with
        # |g''| <= 3 |dv| L |dr| + |dr| |jerk|, moves d by at most |dv| times it
        vn = np.sqrt(vv)
        rn = np.sqrt(drx * drx + dry * dry + drz * drz)
        jerk = lip * (vn + sl * rn)
        s2 = s * s
        taylor = jerk * s2 * np.abs(s) / 6.0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            root = (3.0 * lip * vn + jerk) * rn * s2 / (2.0 * gp) * vn
        h = 0.5 * s
        xx = drx + s * (dvx + h * dax)
        xy = dry + s * (dvy + h * day)
        xz = drz + s * (dvz + h * daz)
        dx = np.sqrt(xx * xx + xy * xy + xz * xz)
        done = ((taylor <= tol_d) & (gp > 0) & (root <= tol_d)) | ((hi - lo) * vn <= tol_d)
        if far_exit:
            err = taylor + root
            done |= inside & (err <= _FAR_MARGIN * (dx - hbr))
        if it == _NEWTON_STEPS:                 # not converged after many safeguarded steps
            done[:] = True                      # (never seen in tests): take where we are
        if done.all():
            dist[idx] = dx
            tmin[idx] = tn
            if own:
                _own_estimate(t_own, d_own, idx, slice(None), tn, dx, p, t, rel0, vn, rn, jerk,
                              gp, lip, lo0, hi0)
                return dist, tmin, t_own, d_own
            return dist, tmin
        if done.any():
            dist[idx[done]] = dx[done]
            tmin[idx[done]] = tn[done]
            if own:
                _own_estimate(t_own, d_own, idx[done], done, tn, dx, p, t, rel0, vn, rn, jerk,
                              gp, lip, lo0, hi0)
            keep = np.flatnonzero(~done)
            idx = idx[keep]
            o1, o2 = o1.take(keep), o2.take(keep)
            t, lo, hi = tn[keep], lo[keep], hi[keep]
            lo_known, hi_known = lo_known[keep], hi_known[keep]
        else:
            t = tn
    raise AssertionError("unreachable")


def _own_estimate(t_own, d_own, j, sel, tn, dx, p, t, rel, vn, rn, jerk, gp, lip, lo0, hi0):
    """newton_min's own-closest-approach output for the pairs j (positions sel of the current
    arrays) that are done."""
    tn, dx, p, t, vn, rn, jerk, gp = (x[sel] for x in (tn, dx, p, t, vn, rn, jerk, gp))
    t_own[j] = tn
    d_own[j] = dx
    edge = (tn <= lo0[j]) | (tn >= hi0[j])
    if not edge.any():
        return
    e = np.flatnonzero(edge)
    sp = p[e] - t[e]
    drx, dry, drz, dvx, dvy, dvz, dax, day, daz = (x[sel][e] for x in rel)
    h = 0.5 * sp
    xx = drx + sp * (dvx + h * dax)
    xy = dry + sp * (dvy + h * day)
    xz = drz + sp * (dvz + h * daz)
    s2 = sp * sp
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        err = (jerk[e] * s2 * np.abs(sp) / 6.0
               + (3.0 * lip * vn[e] + jerk[e]) * rn[e] * s2 / (2.0 * gp[e]) * vn[e])
        lower = np.sqrt(xx * xx + xy * xy + xz * xz) - 2.0 * err
    lower = np.where((gp[e] > 0) & np.isfinite(lower), lower, -np.inf)
    t_own[j[e]] = np.where(np.isfinite(p[e]), p[e], tn[e])
    d_own[j[e]] = lower


# ------------------------------------------------------------------------------------------------
# grid path


def _speed_distance(o1, o2, t):
    """|dr| and |dv| of each pair at its time t (moves the orbits)."""
    o1.advance(t)
    o2.advance(t)
    drx, dry, drz, dvx, dvy, dvz = relative(o1, o2)[:6]
    return (np.sqrt(drx * drx + dry * dry + drz * drz),
            np.sqrt(dvx * dvx + dvy * dvy + dvz * dvz))


def grid_min(o1, o2, window, hbr, lip_run, step, prune=True):
    """Minimum distance over the window by a time grid, refinement of every local minimum and a
    Lipschitz check between grid points (module docstring). Orbits of the pairs at any time.
    prune: pairs that `separation_bound` proves stay above the HBR (with _PRUNE_MARGIN) at all
    times skip the grid: their distance is that lower bound (> HBR) and their time NaN (not
    located); then pairs that `far_pairs` proves stay above the HBR on coarser grids skip the
    fine grid: their distance is only an upper bound of their minimum (> HBR).
    Returns (dist, t_min)."""
    t0, t1 = window
    k = max(_GRID_MIN_STEPS, math.ceil((t1 - t0) / step))
    grid = np.linspace(t0, t1, k + 1)
    m = o1.n.shape[0]
    out_d = np.empty(m)
    out_t = np.empty(m)
    todo = np.arange(m)
    if prune:
        low = separation_bound(o1, o2)
        clear = low >= (1.0 + _PRUNE_MARGIN) * hbr
        out_d[clear], out_t[clear] = low[clear], np.nan
        todo = np.flatnonzero(~clear)
        # coarse grids next, on larger sub-batches (fewer rows each)
        far = np.zeros(todo.size, bool)
        per = max(1, _GRID_CELLS // _grid_rows(k, _PRUNE_STRIDES[0]).size)
        for s in range(0, todo.size, per):
            sel = todo[s:s + per]
            f, fd, ft = far_pairs(o1.take(sel), o2.take(sel), grid, hbr)
            far[s:s + per] = f
            out_d[sel[f]], out_t[sel[f]] = fd[f], ft[f]
        todo = todo[~far]
    per = max(1, _GRID_CELLS // (k + 1))
    for s in range(0, todo.size, per):
        sel = todo[s:s + per]
        a, b = o1.take(sel), o2.take(sel)
        mb = sel.size
        dg, vg, g = _sample_grid(a, b, grid)
        jmin = dg.argmin(axis=0)
        cols = np.arange(mb)
        dmin = dg[jmin, cols]                                 # every grid point is a candidate
        tmn = grid[jmin]
        kk, jj = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))     # local-minimum brackets
        if kk.size:
            ga, gb = g[kk, jj], g[kk + 1, jj]
            lo, hi = grid[kk], grid[kk + 1]
            ra, rb = a.take(jj), b.take(jj)
            tg = lo - ga * (hi - lo) / (gb - ga)
            ra.advance(tg)
            rb.advance(tg)
            d, td = newton_min(ra, rb, lo, hi, hbr, lip_run, far_exit=False, known=True)
            _update_min(dmin, tmn, jj, d, td)
        # per-pair bound: these pairs may have a perigee below the run's rho
        rho = np.maximum(np.minimum(a.rp, b.rp), 1.0)
        _lipschitz_check(a, b, grid, dg, vg, dmin, tmn, a.mu * lipschitz(rho), hbr)
        out_d[sel] = dmin
        out_t[sel] = tmn
    return out_d, out_t


def _grid_rows(k, stride):
    """Indices 0, stride, 2 stride, ... of a grid of k intervals, k included."""
    return np.unique(np.r_[np.arange(0, k + 1, stride), k])


def _sample_grid(o1, o2, times):
    """|dr|, |dv| and g = dr·dv of each pair at each time (rows), by Orbits.states_at on a few
    rows at a time (~_ROW_CELLS values per array: small pair sets take many rows per call, large
    ones stay in cache). The orbits are not moved."""
    m = o1.n.shape[0]
    d, v, g = (np.empty((times.size, m)) for _ in range(3))
    rows = max(1, _ROW_CELLS // max(m, 1))
    for i in range(0, times.size, rows):
        t = times[i:i + rows]
        s1, s2 = o1.states_at(t), o2.states_at(t)
        drx, dry, drz, dvx, dvy, dvz = (s2[j] - s1[j] for j in range(6))
        d[i:i + rows] = np.sqrt(drx * drx + dry * dry + drz * drz)
        v[i:i + rows] = np.sqrt(dvx * dvx + dvy * dvy + dvz * dvz)
        g[i:i + rows] = drx * dvx + dry * dvy + drz * dvz
    return d, v, g


def interval_bound(d, v, g, t, lip, rho, target=np.inf):
    """Certified lower bound of the distance on each interval [t_i, t_i+1] (rows) of each pair
    (columns) from d = |dr|, v = |dv|, g = dr·dv at the interval ends; lip, rho: (m,) per-pair
    gravity-gradient bound L and the radius it holds to (chords <= rho, module docstring).

    With H the length, v̄, d̄ the end means and |da| <= L |dr|: |dv| <= V = (v̄ + L H d̄ / 2) /
    (1 − L H² / 4) and |dr| <= D = d̄ + V H / 2 on the interval (each is below the mean of its
    bounds from the two ends), so d >= (d_a + d_b − V H) / 2 (Lipschitz). Where that is below
    `target`, the second-order bound (`_parabola_bound`) is taken when larger. −inf where
    L H² / 4 >= 3/4 or D > rho (no bound)."""
    h = np.broadcast_to(np.diff(t)[:, None], (t.size - 1, d.shape[1]))
    da, db, va, vb = d[:-1], d[1:], v[:-1], v[1:]
    lh = lip * h
    den = 1.0 - 0.25 * lh * h
    vbar = 0.5 * (va + vb)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        vmax = np.where(den > 0.25, (vbar + 0.25 * lh * (da + db)) / den, np.inf)
        lin = 0.5 * (da + db - vmax * h)
        dmax = 0.5 * (da + db + vmax * h)
    valid = np.isfinite(vmax) & (dmax <= rho)
    bound = np.where(valid, lin, -np.inf)
    i = np.nonzero(valid & (lin < target))
    if i[0].size:
        sec = _parabola_bound(da[i], db[i], g[:-1][i], g[1:][i], h[i], vbar[i], lh[i], dmax[i])
        bound[i] = np.maximum(lin[i], sec)
    return bound


def _parabola_bound(da, db, ga, gb, h, vbar, lh, dmax):
    """Second-order lower bound of d on intervals (interval_bound's quantities): f = d² has
    f' = 2 g and f'' = 2 |dv|² + 2 dr·da >= 2 K, K = w² − L D², w = max(0, v̄ − L D H / 2) a
    lower bound of |dv| (as V above it); so f >= max(p_a, p_b), the Taylor parabolas from both
    ends, whose minimum over [0, H] lies at an end, at their crossing or at a vertex."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = np.maximum(vbar - 0.5 * lh * dmax, 0.0)
        kk = w * w - (lh / h) * dmax * dmax
        fa, fb = da * da, db * db

        def para(s):                          # max of the two Taylor parabolas at s in [0, h]
            u = h - s
            return np.maximum(fa + 2.0 * ga * s + kk * s * s, fb - 2.0 * gb * u + kk * u * u)

        cross = -(fa - fb + 2.0 * gb * h - kk * h * h) / (2.0 * (ga - gb + kk * h))
        low = np.minimum(fa, fb)
        for s in (cross, -ga / kk, h - gb / kk):              # crossing, vertices
            ok = (s > 0) & (s < h)
            low = np.where(ok, np.minimum(low, para(np.where(ok, s, 0.0))), low)
    return np.sqrt(np.maximum(low, 0.0))


def far_pairs(o1, o2, grid, hbr):
    """Pairs proven to stay above the HBR over the whole grid span without the fine grid (the
    orbits are moved). On every _PRUNE_STRIDES[0]-th grid point, then on the halved stride for
    the pairs not yet cleared, `interval_bound` must exceed (1 + _PRUNE_MARGIN) HBR on every
    interval (the margin covers the fine search's 1e-6 HBR tolerance and rounding). Pairs whose
    smallest sampled distance lies at an end of the span are never cleared: the caller's
    own-closest-approach step treats window-edge minima apart, so they keep the fine grid.
    Returns (far mask, smallest sampled distance, its time); both meaningful where far."""
    k = grid.size - 1
    m = o1.n.shape[0]
    rho = np.maximum(np.minimum(o1.rp, o2.rp), 1.0)
    lip = o1.mu * lipschitz(rho)
    far = np.zeros(m, bool)
    out_d = np.full(m, np.inf)
    out_t = np.zeros(m)
    live = np.arange(m)
    limit = (1.0 + _PRUNE_MARGIN) * hbr
    rows = _grid_rows(k, _PRUNE_STRIDES[0])
    d, v, g = _sample_grid(o1, o2, grid[rows])
    for level, stride in enumerate(_PRUNE_STRIDES):
        if level:
            new = np.setdiff1d(_grid_rows(k, stride), rows)
            dn, vn, gn = _sample_grid(o1, o2, grid[new])
            rows, order = np.unique(np.r_[rows, new], return_index=True)
            d, v, g = (np.concatenate([x, y])[order] for x, y in ((d, dn), (v, vn), (g, gn)))
        bound = interval_bound(d, v, g, grid[rows], lip[live], rho[live], limit)
        j = d.argmin(axis=0)
        ok = (bound.min(axis=0) >= limit) & (j > 0) & (j < rows.size - 1)
        cols = np.flatnonzero(ok)
        far[live[cols]] = True
        out_d[live[cols]] = d[j[cols], cols]
        out_t[live[cols]] = grid[rows[j[cols]]]
        rest = np.flatnonzero(~ok)
        if rest.size == 0 or level == len(_PRUNE_STRIDES) - 1:
            break
        live = live[rest]
        d, v, g = d[:, rest], v[:, rest], g[:, rest]
        o1, o2 = o1.take(rest), o2.take(rest)
    return far, out_d, out_t


def _update_min(dmin, tmin, jj, d, td):
    """dmin[jj] = min(dmin[jj], d) with the time of the minimum (jj may repeat)."""
    order = np.lexsort((d, jj))              # per pair, the smallest d first
    jj, d, td = jj[order], d[order], td[order]
    first = np.ones(jj.size, bool)
    first[1:] = jj[1:] != jj[:-1]
    jj, d, td = jj[first], d[first], td[first]
    better = d < dmin[jj]
    dmin[jj[better]] = d[better]
    tmin[jj[better]] = td[better]


def _vmax(v_a, v_b, d_a, d_b, lip, h):
    """Bound of |dv| on an interval of length h from both ends (inf where L h^2 > 1/2)."""
    lh = lip * h
    den = 1.0 - lh * h
    with np.errstate(divide="ignore"):
        return np.where(den > 0.5, np.minimum(v_a + lh * d_a, v_b + lh * d_b) / den, np.inf)


def _lipschitz_check(o1, o2, grid, dg, vg, dmin, tmin, lip, hbr):
    """Make sure no grid interval hides a distance below hbr (updates dmin, tmin in place).

    On [a, b] (h = b - a), |dv| <= V = (|dv_a| + L h d_a) / (1 - L h^2) (the relative
    acceleration is <= L |dr|), so d(t) >= (d_a + d_b - V h) / 2. Intervals of pairs not yet hits
    whose bound is below hbr are bisected (two-body moves to the midpoint) until every piece is
    cleared or a point closer than hbr is found. lip: (m,) per-pair bound L (valid for chords
    <= rho between points above the lower perigee rho of the pair)."""
    h = grid[1] - grid[0]
    va = _vmax(vg[:-1], vg[1:], dg[:-1], dg[1:], lip[None, :], h)
    sus = (dg[:-1] + dg[1:] - va * h < 2.0 * hbr) & (dmin >= hbr)[None, :]
    ii, jj = np.nonzero(sus)
    lo, hi = grid[ii], grid[ii + 1]
    d_lo, d_hi = dg[ii, jj], dg[ii + 1, jj]
    v_lo, v_hi = vg[ii, jj], vg[ii + 1, jj]
    for _ in range(_BISECT_LEVELS):
        if jj.size == 0:
            return
        mid = 0.5 * (lo + hi)
        d_m, v_m = _speed_distance(o1.take(jj), o2.take(jj), mid)
        _update_min(dmin, tmin, jj, d_m, mid)
        hh = 0.5 * (hi - lo)
        # the two halves [lo, mid] and [mid, hi]
        jj2 = np.concatenate([jj, jj])
        lo2 = np.concatenate([lo, mid])
        hi2 = np.concatenate([mid, hi])
        da2 = np.concatenate([d_lo, d_m])
        db2 = np.concatenate([d_m, d_hi])
        va2 = np.concatenate([v_lo, v_m])
        vb2 = np.concatenate([v_m, v_hi])
        h2 = np.concatenate([hh, hh])
        vmax = _vmax(va2, vb2, da2, db2, lip[jj2], h2)
        keep = (da2 + db2 - vmax * h2 < 2.0 * hbr) & (dmin[jj2] >= hbr)
        jj, lo, hi = jj2[keep], lo2[keep], hi2[keep]
        d_lo, d_hi, v_lo, v_hi = da2[keep], db2[keep], va2[keep], vb2[keep]


# ------------------------------------------------------------------------------------------------
# the two paths together


def window_min(o1, o2, window, hbr, setup, far_exit=True):
    """Minimum distance over the window of each pair (Orbits at TCA). Returns (dist, t_min,
    slow mask, t_own, d_own) with newton_min's own-closest-approach estimates (grid pairs: the
    window minimum, d_own = −inf when it lies at an edge; NaN times for grid pairs that the
    separation bound keeps above the HBR at all times, see grid_min). The orbits are moved."""
    rho, lip, step = setup
    st1, st2 = o1.state(), o2.state()
    tau = max(abs(window[0]), abs(window[1]))
    fast = convex_certified(st1, st2, o1.rp, o2.rp, rho, lip, tau)
    n = fast.shape[0]
    if fast.all():
        rel = [b - a for a, b in zip(st1, st2, strict=True)]
        dist, tmin, t_own, d_own = newton_min(o1, o2, window[0], window[1], hbr, lip, far_exit,
                                              rel, own=True)
        return dist, tmin, ~fast, t_own, d_own
    dist, tmin, t_own, d_own = (np.empty(n) for _ in range(4))
    i = np.flatnonzero(fast)
    if i.size:
        rel = [b[i] - a[i] for a, b in zip(st1, st2, strict=True)]
        dist[i], tmin[i], t_own[i], d_own[i] = newton_min(
            o1.take(i), o2.take(i), window[0], window[1], hbr, lip, far_exit, rel, own=True)
    j = np.flatnonzero(~fast)
    if i.size:
        o1, o2 = o1.take(j), o2.take(j)
    dj, tj = grid_min(o1, o2, window, hbr, lip, step, prune=far_exit)
    dist[j], tmin[j], t_own[j] = dj, tj, tj
    d_own[j] = np.where((tj <= window[0]) | (tj >= window[1]), -np.inf, dj)
    return dist, tmin, ~fast, t_own, d_own


def first_contact(o1, o2, t_lo, t_hi, hbr, step, fast):
    """The first time in [t_lo, t_hi] at which d <= hbr, for pairs with d(t_lo) > hbr and
    d(t_hi) <= hbr (t_hi: per-pair array, the time of the minimum).

    fast pairs (certified convex: d decreases on [t_lo, t_hi]): Newton on d² − hbr² inside the
    bracket, from the straight-line entry time, until the steps are below 1e-9 s (at most 8). Other pairs:
    a grid of the step (<= 64 points) finds the first sub-HBR grid point and an 8-ary search
    (10 levels: the first of 7 interior points within the HBR, so the bracket shrinks as by 30
    halvings) the crossing before it; a dip below the HBR between grid points is found only if
    its width exceeds the grid step. Used for diagnostics; the hits are decided before."""
    n = o1.n.shape[0]
    out = np.empty(n)
    i = np.flatnonzero(fast)
    if i.size:
        out[i] = _entry_newton(o1.take(i), o2.take(i), t_lo, t_hi[i], hbr)
    j = np.flatnonzero(~fast)
    if j.size:
        out[j] = _entry_grid(o1.take(j), o2.take(j), t_lo, t_hi[j], hbr, step)
    return out


def _entry_newton(o1, o2, t_lo, t_hi, hbr):
    lo = np.full(t_hi.shape, float(t_lo))
    hi = t_hi.copy()
    o1.advance(hi)
    o2.advance(hi)
    drx, dry, drz, dvx, dvy, dvz = relative(o1, o2)[:6]
    d2 = drx * drx + dry * dry + drz * drz
    vv = dvx * dvx + dvy * dvy + dvz * dvz
    t = np.clip(hi - np.sqrt(np.clip(hbr * hbr - d2, 0.0, None) / vv), lo, hi)
    for _ in range(8):
        o1.advance(t)
        o2.advance(t)
        drx, dry, drz, dvx, dvy, dvz = relative(o1, o2)[:6]
        h = drx * drx + dry * dry + drz * drz - hbr * hbr
        dh = 2.0 * (drx * dvx + dry * dvy + drz * dvz)
        inside = h <= 0
        hi = np.where(inside, t, hi)
        lo = np.where(inside, lo, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = t - h / dh
        new = np.where((p > lo) & (p < hi), p, 0.5 * (lo + hi))
        if np.all(np.abs(new - t) <= 1e-9 * np.maximum(1.0, np.abs(t))):
            return new
        t = new
    return t


def _entry_grid(o1, o2, t_lo, t_hi, hbr, step):
    n = o1.n.shape[0]
    cols = np.arange(n)
    span = np.maximum(t_hi - t_lo, 0.0)
    k = int(min(64, max(1, math.ceil(float(span.max()) / step))))
    times = t_lo + np.linspace(0.0, 1.0, k + 1)[1:, None] * span         # (k, n)
    inside = _distance_at(o1, o2, times) <= hbr
    first = inside.argmax(axis=0)
    some = inside[first, cols]
    hi = np.where(some, times[first, cols], t_hi)
    lo = np.where(some, np.where(first > 0, times[first - 1, cols], float(t_lo)), hi)
    # 8-ary search (10 levels = 30 halvings): the first of 7 interior points within the HBR
    frac = np.arange(1, _ENTRY_SPLIT)[:, None] / _ENTRY_SPLIT
    for _ in range(_ENTRY_LEVELS):
        pts = lo + frac * (hi - lo)                                       # (7, n)
        inside = _distance_at(o1, o2, pts) <= hbr
        j = np.where(inside.any(axis=0), inside.argmax(axis=0), _ENTRY_SPLIT - 1)
        hi = np.where(j < _ENTRY_SPLIT - 1, pts[np.minimum(j, _ENTRY_SPLIT - 2), cols], hi)
        lo = np.where(j > 0, pts[np.maximum(j - 1, 0), cols], lo)
    return hi


def _distance_at(o1, o2, times):
    """|r2 − r1| of each pair (columns) at times (k, n) (rows); the orbits are not moved."""
    s1, s2 = o1.states_at(times), o2.states_at(times)
    x, y, z = s2[0] - s1[0], s2[1] - s1[1], s2[2] - s1[2]
    return np.sqrt(x * x + y * y + z * z)
