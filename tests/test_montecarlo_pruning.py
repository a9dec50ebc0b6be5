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


@pytest.mark.parametrize("name", list(CASES))
def test_pruning_keeps_hits_and_prunes_most_pairs(name, monkeypatch):
    make, window, hbr = CASES[name]
    case = make()
    kw = dict(hbr=hbr, window=window, n_samples=20_000, seed=11, workers=1,
              cover_closest_approaches=False)
    cleared = []
    real = search.far_pairs

    def counting(o1, o2, grid, h):
        out = real(o1, o2, grid, h)
        cleared.append((int(out[0].sum()), out[0].size))
        return out

    monkeypatch.setattr(search, "far_pairs", counting)
    fast = montecarlo_pc(*case, **kw)
    def none_far(o1, o2, grid, h):
        n = o1.n.size
        return np.zeros(n, bool), np.full(n, np.inf), np.zeros(n)

    monkeypatch.setattr(search, "far_pairs", none_far)
    full = montecarlo_pc(*case, **kw)
    assert fast.slow_path_pairs == full.slow_path_pairs == 20_000
    assert full.hits > 20
    assert (fast.hits, fast.contact_at_start, fast.hits_near_edges, fast.tca_spread_hits) == (
        full.hits, full.contact_at_start, full.hits_near_edges, full.tca_spread_hits)
    assert fast.min_distance_min == full.min_distance_min      # the smallest is a hit
    n_far, n_all = map(sum, zip(*cleared, strict=True))
    assert n_all == 20_000 and n_far > 0.8 * n_all


def test_min_distance_is_not_pruned():
    # min_distance promises every pair's minimum to 1e-6 hbr, hits or not: no pruning there
    from rmm.risk.montecarlo import min_distance

    case = _geo_slow()
    s = _samples(case, 200, seed=2)
    d = min_distance(*s, (-7200.0, 7200.0), hbr=20.0)
    tg = np.linspace(-7200.0, 7200.0, 2001)
    dense, _, _ = _relative(*s, tg)
    assert np.all(d <= dense.min(axis=0) + 1e-6)
