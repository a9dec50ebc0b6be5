"""The slow-path pruning of rmm.risk.mc.search (coarse grids with certified lower bounds): the
bound against dense Kepler propagation (rmm.geometry.kepler, not the Monte Carlo's orbits), and
the Monte Carlo's hits with the pruning against the same run without it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmm.constants import MU_EARTH
from rmm.geometry.kepler import propagate
from rmm.risk.mc import search
from rmm.risk.mc.separation import separation_bound
from rmm.risk.montecarlo import montecarlo_pc
from support.mc_cases import cartesian_samples as _samples
from support.mc_cases import formation_leo as _formation_leo
from support.mc_cases import geo_slow as _geo_slow

MU = MU_EARTH


CASES = {"geo": (_geo_slow, (-25000.0, 50000.0), 20.0),
         "formation": (_formation_leo, (-1500.0, 4000.0), 25.0)}


def _relative(r1, v1, r2, v2, t):
    """|dr|, |dv|, dr·dv at times t (k,) for each pair (k, n), by rmm.geometry.kepler."""
    ra, va = propagate(r1, v1, t[:, None])
    rb, vb = propagate(r2, v2, t[:, None])
    dr, dv = rb - ra, vb - va
    return (np.linalg.norm(dr, axis=-1), np.linalg.norm(dv, axis=-1),
            np.einsum("...i,...i->...", dr, dv))


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("stride", [2, 4, 6])
def test_interval_bound_is_below_the_dense_minimum(name, stride):
    make, window, _ = CASES[name]
    case = make()
    _, _, step = search.search_setup(np.stack([case[0], case[3]]), np.stack([case[1], case[4]]),
                                     MU, 0.95)
    h = stride * step
    k = math.ceil((window[1] - window[0]) / h)
    ends = window[0] + h * np.arange(k + 1)
    # the 300 pairs of 4000 that come closest at the interval ends: where the bound matters
    pairs = _samples(case, 4000, seed=5)
    d, v, g = _relative(*pairs, ends)
    near = np.argsort(d.min(axis=0))[:300]
    r1, v1, r2, v2 = (x[near] for x in pairs)
    d, v, g = d[:, near], v[:, near], g[:, near]
    rho = np.minimum(search.perigee(r1, v1, MU), search.perigee(r2, v2, MU))
    bound = search.interval_bound(d, v, g, ends, MU * search.lipschitz(rho), rho)
    assert np.isfinite(bound).mean() > 0.9            # the bound exists on these intervals
    dense = np.linspace(0.0, 1.0, 201)
    worst = np.inf
    for i in range(k):
        dd, _, _ = _relative(r1, v1, r2, v2, ends[i] + h * dense)
        gap = dd.min(axis=0) - bound[i]
        worst = min(worst, float(gap.min()))
        # tight enough to be useful on the grids the Monte Carlo uses (strides 2, 4)
        if stride <= 4:
            assert np.mean(bound[i] > 0.5 * dd.min(axis=0)) > 0.5
    assert worst >= -1e-6                             # a lower bound (dense grid ~ exact)


def _none_far(o1, o2, grid, h):
    n = o1.n.size
    return np.zeros(n, bool), np.full(n, np.inf), np.zeros(n)


def _no_bound(o1, o2):
    return np.full(o1.n.size, -np.inf)


@pytest.mark.parametrize("name", list(CASES))
def test_pruning_keeps_hits_and_prunes_most_pairs(name, monkeypatch):
    """The same samples with both prunings (the separation bound, then the coarse grids), with
    the coarse grids only, and with the fine grid alone: the same hits and hit diagnostics."""
    make, window, hbr = CASES[name]
    case = make()
    kw = dict(hbr=hbr, window=window, n_samples=20_000, seed=11, workers=1,
              cover_closest_approaches=False)
    counts = {"bound": [], "grid": []}
    real_far, real_bound = search.far_pairs, search.separation_bound

    def counting_far(o1, o2, grid, h):
        out = real_far(o1, o2, grid, h)
        counts["grid"].append((int(out[0].sum()), out[0].size))
        return out

    def counting_bound(o1, o2):
        out = real_bound(o1, o2)
        counts["bound"].append((int(np.sum(out >= 1.001 * hbr)),         # its margin
                                out.size))
        return out

    monkeypatch.setattr(search, "far_pairs", counting_far)
    monkeypatch.setattr(search, "separation_bound", counting_bound)
    fast = montecarlo_pc(*case, **kw)
    n_bound, n_all = map(sum, zip(*counts["bound"], strict=True))
    n_grid, n_left = map(sum, zip(*counts["grid"], strict=True))
    monkeypatch.setattr(search, "separation_bound", _no_bound)
    coarse = montecarlo_pc(*case, **kw)
    monkeypatch.setattr(search, "far_pairs", _none_far)
    full = montecarlo_pc(*case, **kw)
    assert fast.slow_path_pairs == full.slow_path_pairs == 20_000
    assert full.hits > 20
    for res in (fast, coarse):
        assert (res.hits, res.contact_at_start, res.hits_near_edges, res.tca_spread_hits) == (
            full.hits, full.contact_at_start, full.hits_near_edges, full.tca_spread_hits)
        assert res.min_distance_min == full.min_distance_min      # the smallest is a hit
    assert n_all == 20_000 and n_left == n_all - n_bound
    assert n_bound > 0.3 * n_all and n_bound + n_grid > 0.8 * n_all


def test_min_distance_is_not_pruned():
    # min_distance promises every pair's minimum to 1e-6 hbr, hits or not: no pruning there
    from rmm.risk.montecarlo import min_distance

    case = _geo_slow()
    s = _samples(case, 200, seed=2)
    d = min_distance(*s, (-7200.0, 7200.0), hbr=20.0)
    tg = np.linspace(-7200.0, 7200.0, 2001)
    dense, _, _ = _relative(*s, tg)
    assert np.all(d <= dense.min(axis=0) + 1e-6)


# ------------------------------------------------------------------------------------------------
# the orbit-separation bound (rmm.risk.mc.separation), before any propagation


def _eccentric_pair():
    """Two close orbits at e = 0.15 (a = 9000 km), offsets of ~100 m and cm/s: the bound's
    coupling term a e |δF| is largest here."""
    from rmm.geometry import equinoctial as eq

    el = np.array([math.sqrt(MU / 9000e3**3), 0.12, 0.09, 0.3, -0.2, 1.0])
    r1, v1 = (np.asarray(x, float) for x in eq.to_cartesian(el))
    r2 = r1 + np.array([60.0, -80.0, 40.0])
    v2 = v1 + np.array([0.05, 0.02, -0.04])
    c = np.diag([40.0, 150.0, 40.0, 0.03, 0.03, 0.03]) ** 2
    return r1, v1, c, r2, v2, c.copy()


def _crossing_pair():
    from support.mc_cases import leo_crossing

    return leo_crossing(miss=(300.0, 100.0), sig=(200.0, 2000.0, 200.0), sig_v=0.5)


# (case, span of the propagated check [s], HBR [m], share of pairs cleared, tightness [m])
SEPARATION_CASES = {"geo": (_geo_slow, (-25000.0, 80000.0), 10.0, 0.6, 0.5),
                    "formation": (_formation_leo, (-1500.0, 10000.0), 10.0, 0.8, 1.0),
                    "eccentric": (_eccentric_pair, (-3000.0, 12000.0), 10.0, None, None),
                    "crossing": (_crossing_pair, (-3000.0, 3000.0), 10.0, None, None)}


def _orbits(r, v):
    from rmm.geometry import equinoctial as eq
    from rmm.risk.mc.orbits import Orbits
    from rmm.risk.mc.sampling import retrograde_factor

    fr = retrograde_factor(r[0], v[0])
    return Orbits.from_elements(np.ascontiguousarray(eq.from_cartesian(r, v, MU, fr).T), fr)


def _true_min(r1, v1, r2, v2, span, k=2001):
    """min over span of |r2 − r1| by rmm.geometry.kepler: a dense scan, then Newton on dr·dv
    from every local minimum of the scan (kept in its bracket), so ~exact."""
    t = np.linspace(span[0], span[1], k)
    d, _, _ = _relative(r1, v1, r2, v2, t)
    inner = (d[1:-1] <= d[:-2]) & (d[1:-1] <= d[2:])
    ii, jj = np.nonzero(np.vstack([inner, np.ones((0, d.shape[1]), bool)]))
    ii = ii + 1
    lo, hi, tt = t[ii - 1], t[ii + 1], t[ii]
    a1, b1, a2, b2 = r1[jj], v1[jj], r2[jj], v2[jj]
    for _ in range(12):
        ra, va = propagate(a1, b1, tt)
        rb, vb = propagate(a2, b2, tt)
        dr, dv = rb - ra, vb - va
        acc = (-MU * rb / np.linalg.norm(rb, axis=-1, keepdims=True) ** 3
               + MU * ra / np.linalg.norm(ra, axis=-1, keepdims=True) ** 3)
        g = np.einsum("ij,ij->i", dr, dv)
        gp = np.einsum("ij,ij->i", dv, dv) + np.einsum("ij,ij->i", dr, acc)
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = np.clip(np.where(gp > 0, tt - g / gp, tt), lo, hi)
    ra, _ = propagate(a1, b1, tt)
    rb, _ = propagate(a2, b2, tt)
    out = d.min(axis=0)
    np.minimum.at(out, jj, np.linalg.norm(rb - ra, axis=-1))
    return out


@pytest.mark.parametrize("name", list(SEPARATION_CASES))
def test_separation_bound_is_below_the_propagated_minimum(name):
    """The bound of rmm.risk.mc.separation (for all times) against the minimum distance over
    one to two orbits by rmm.geometry.kepler (universal variables, not the Monte Carlo's
    orbits), on the pairs where it is tightest: of 20000, the 300 whose bound is closest to
    their grid-search minimum (rmm.risk.montecarlo.min_distance, only to choose them), and 100
    at random. On the slow cases it must also clear most pairs (what the Monte Carlo relies on)
    and come close to the true minimum for some."""
    from rmm.risk.montecarlo import min_distance

    make, span, hbr, cleared, tight = SEPARATION_CASES[name]
    r1, v1, r2, v2 = _samples(make(), 20_000, seed=3)
    bound = separation_bound(_orbits(r1, v1), _orbits(r2, v2))
    if cleared is not None:
        assert np.mean(bound >= 1.001 * hbr) > cleared
    near = min_distance(r1, v1, r2, v2, span, hbr=hbr)
    pick = np.r_[np.argsort(near - bound)[:300],
                 np.random.default_rng(0).choice(bound.size, 100, replace=False)]
    true = _true_min(r1[pick], v1[pick], r2[pick], v2[pick], span)
    gap = true - bound[pick]
    assert gap.min() >= -1e-6, (name, gap.min())
    if tight is not None:
        assert gap.min() < tight, gap.min()
