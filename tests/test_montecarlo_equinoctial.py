"""The equinoctial Monte Carlo (rmm.risk.montecarlo, rmm.risk.mc) against independent references:
the analytic Jacobian of rmm.geometry.equinoctial (for the finite-difference one), rmm.geometry.kepler's
universal-variable propagation (for the mean-longitude motion), sample moments, brute-force
distance scans, a deterministic quadrature over the element-space Gaussian of a debris-like
encounter (tests/mc_reference.py), and closed forms for the windows and the sample count."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import ndtri

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry import equinoctial as eq
from rmm.geometry.kepler import orbit_period, propagate
from rmm.risk.mc.orbits import Orbits
from rmm.risk.mc.sampling import EquinoctialSampler, element_jacobian_fd, retrograde_factor
from rmm.risk.mc.window import encounter_segment
from rmm.risk.montecarlo import (
    clopper_pearson,
    coppola_bounds,
    default_window,
    montecarlo_pc,
    required_samples,
    sdmc_window,
)
from support.mc_cases import leo_crossing as _leo
from support.mc_reference import debris_case, debris_pc_quadrature
from test_equinoctial import random_states

MU = MU_EARTH


# ------------------------------------------------------------------------------------------------
# sampling


@pytest.mark.parametrize("fr, retro", [(1.0, False), (-1.0, True)])
def test_fd_jacobian_is_the_inverse_of_the_analytic_one(fr, retro):
    """The only place the Monte Carlo's K = ∂E/∂X (central differences of from_cartesian) meets
    the lead's analytic ∂X/∂E: K = J⁻¹ to 1e-7 of each row's largest entry (measured 1e-9), and
    K J = I with n in units of the orbit's own n (measured 3e-8)."""
    r, v = random_states(40, seed=4, retrograde=retro)
    for k in range(40):
        el = eq.from_cartesian(r[k], v[k], fr=fr)
        jac = eq.jacobian(el, fr=fr)
        kfd = element_jacobian_fd(r[k], v[k], fr=fr)
        kan = np.linalg.inv(jac)
        rel = np.abs(kfd - kan) / np.abs(kan).max(axis=1, keepdims=True)
        assert rel.max() < 1e-7, (k, rel.max())
        scale = np.diag([el[0], 1, 1, 1, 1, 1])
        ident = np.linalg.inv(scale) @ kfd @ jac @ scale
        assert np.max(np.abs(ident - np.eye(6))) < 1e-6, (k, ident)


def test_orbits_move_like_kepler_propagate():
    """Mean-longitude motion with series sin/cos steps against universal variables, LEO to HEO
    (e up to 0.9), small and large steps, back and forth."""
    r, v = random_states(3000, seed=5)
    el = eq.from_cartesian(r, v)
    f0 = eq.solve_kepler(el[:, 5], el[:, 1], el[:, 2])
    o = Orbits.from_elements(el.T.copy(), 1.0)
    period = orbit_period(r, v)
    scale = np.linalg.norm(r, axis=-1)
    for frac in (1e-4, 0.003, -0.02, 0.3, -1.7, 5.25):
        dt = frac * period
        o.advance(dt)
        st = o.state()
        rk, vk = propagate(r, v, dt)
        err_r = np.linalg.norm(np.stack(st[:3], -1) - rk, axis=-1) / scale
        err_v = np.linalg.norm(np.stack(st[3:6], -1) - vk, axis=-1) / np.linalg.norm(vk, axis=-1)
        assert err_r.max() < 1e-12 and err_v.max() < 1e-11, (frac, err_r.max(), err_v.max())
        acc = -MU * rk / np.linalg.norm(rk, axis=-1, keepdims=True) ** 3
        err_a = np.linalg.norm(np.stack(st[6:], -1) - acc, axis=-1) / np.linalg.norm(acc, axis=-1)
        assert err_a.max() < 1e-11
    assert np.allclose(np.sin(o.f), o.s, atol=1e-14) and np.allclose(np.cos(o.f), o.c, atol=1e-14)
    # the start from the mean's F (Newton with series steps) equals a fresh bracketed solve
    base = el[7]
    sig = np.array([1e-7 * base[0], 1e-4, 1e-4, 1e-4, 1e-4, 0.2])
    els = base[:, None] + sig[:, None] * np.random.default_rng(1).standard_normal((6, 4000))
    fb = float(eq.solve_kepler(base[5], base[1], base[2]))
    warm = Orbits.from_elements(els, 1.0, f_ref=(fb, math.sin(fb), math.cos(fb)))
    cold = Orbits.from_elements(els, 1.0)
    assert np.max(np.abs(warm.f - cold.f)) < 1e-13 and f0.shape == (3000,)


@pytest.mark.parametrize("ecc, with_mean", [(0.01, True), (0.7, True), (0.01, False)])
def test_states_at_many_times_like_kepler_propagate(ecc, with_mean):
    """Orbits.states_at (every sample at many times at once; Kepler started from the mean
    orbit's F at each time, or per sample without a mean) against universal variables, LEO and
    HEO (e = 0.7), 5 % of the samples a radian of λ away from the mean (they start afresh),
    times common to all samples and per sample, up to two orbits away; and a sample's states do
    not depend on the other samples of the call (bit for bit)."""
    n0 = math.sqrt(MU / (8000e3 if ecc < 0.5 else 26000e3) ** 3)
    base = np.array([n0, 0.6 * ecc, 0.8 * ecc, 0.2, -0.1, 2.0])
    rng = np.random.default_rng(7)
    sig = np.array([1e-6 * n0, 1e-4, 1e-4, 1e-4, 1e-4, 1e-3])
    els = base[:, None] + sig[:, None] * rng.standard_normal((6, 3000))
    els[5, ::20] += 1.0
    o = Orbits.from_elements(els, 1.0, mean=base if with_mean else None)
    r0, v0 = eq.to_cartesian(els.T)
    period = 2.0 * math.pi / n0
    scale = np.linalg.norm(r0, axis=-1)
    common = np.linspace(-1.3, 2.1, 9) * period
    own = common[:, None] + 0.05 * period * rng.standard_normal((9, 3000))
    for times in (common, own):
        st = o.states_at(times)
        rk, vk = propagate(r0, v0, times if times.ndim == 2 else times[:, None])
        err_r = np.linalg.norm(np.stack(st[:3], -1) - rk, axis=-1) / scale
        err_v = np.linalg.norm(np.stack(st[3:], -1) - vk, axis=-1) / np.linalg.norm(vk, axis=-1)
        assert err_r.max() < 1e-12 and err_v.max() < 1e-11, (err_r.max(), err_v.max())
        idx = np.arange(5, 3000, 7)
        sub = o.take(idx).states_at(times if times.ndim == 1 else times[:, idx])
        assert all(np.array_equal(a[:, idx], b) for a, b in zip(st, sub, strict=True))
    assert o.t.max() == 0.0                            # the orbits were not moved


def test_samples_have_the_element_gaussian_and_clip_negative_eigenvalues():
    r1, v1, c1, _, _, _ = _leo(sig=(80.0, 3000.0, 60.0), sig_v=0.05)
    s = EquinoctialSampler(r1, v1, c1, "object 1")
    assert not s.repaired
    el = s.elements(np.random.default_rng(3), 400_000)
    sd = np.sqrt(np.diag(s.q))
    mean_err = (el.mean(axis=1) - s.mean) / sd
    assert np.max(np.abs(mean_err)) < 5 / math.sqrt(400_000)
    corr = np.cov(el) / np.outer(sd, sd)
    assert np.max(np.abs(corr - s.q / np.outer(sd, sd))) < 0.01
    # a Cartesian covariance that is not positive semi-definite: Q's negative eigenvalues -> 0
    bad = c1.copy()
    bad[0, 1] = bad[1, 0] = 1.5 * math.sqrt(bad[0, 0] * bad[1, 1])
    sb = EquinoctialSampler(r1, v1, bad, "object 1")
    w, vec = np.linalg.eigh(sb.q)
    assert sb.repaired and w[0] < 0 and sb.min_eig < 0
    clipped = (vec * np.clip(w, 0, None)) @ vec.T
    assert np.allclose(sb.factor @ sb.factor.T, clipped, rtol=0, atol=1e-12 * w[-1])


def test_retrograde_factor_and_near_equatorial_retrograde_orbit():
    r = np.array([7000e3, 0.0, 0.0])
    speed = math.sqrt(MU / 7000e3)
    for inc, fr in ((98.0, 1.0), (170.0, 1.0), (172.0, -1.0), (179.99, -1.0)):
        i = math.radians(inc)
        assert retrograde_factor(r, speed * np.array([0.0, math.cos(i), math.sin(i)])) == fr
    # i = 179.99 deg: singular for f_r = +1; the sampler uses f_r = -1 and the MC runs
    i = math.radians(179.99)
    v1 = speed * np.array([0.0, math.cos(i), math.sin(i)])
    v2 = speed * np.array([0.0, 0.0, 1.0])
    c = np.diag([50.0, 200.0, 40.0, 0.01, 0.01, 0.01]) ** 2
    res = montecarlo_pc(r, v1, c, r + np.array([5.0, 0.0, 0.0]), v2, c, hbr=10.0,
                        window=(-1.0, 1.0), n_samples=20_000, seed=2)
    assert res.invalid_samples == 0 and res.hits > 40 and math.isfinite(res.estimate)


# ------------------------------------------------------------------------------------------------
# counting


def test_reproducible_for_a_seed_whatever_the_worker_count():
    case = _leo(miss=(5.0, 5.0))
    runs = [montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=100_000, seed=9,
                          workers=w, batch=b, parallel="threads")
            for w, b in ((1, 1 << 15), (2, 1 << 15), (2, 5000))]
    a = runs[0]
    assert a.hits > 150 and a.workers == 1 and runs[1].workers == 2
    for b in runs[1:]:
        assert (b.hits, b.contact_at_start, b.min_distance_min, b.tca_spread, b.window) == (
            a.hits, a.contact_at_start, a.min_distance_min, a.tca_spread, a.window)
    c = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=100_000, seed=10)
    assert c.hits != a.hits or c.min_distance_min != a.min_distance_min
    p = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=100_000, seed=9,
                      workers=2, parallel="processes")
    assert (p.hits, p.contact_at_start, p.min_distance_min, p.tca_spread) == (
        a.hits, a.contact_at_start, a.min_distance_min, a.tca_spread)


def _auto_in_a_pool_worker(case):
    res = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=40_000, seed=9, workers=2)
    return res.workers, res.hits


def test_auto_parallel_runs_serially_inside_a_pool_worker_or_beside_threads():
    """parallel="auto" forks its pool only from the main process of a single-threaded program:
    a pool worker (an `rmm batch --workers N` worker) and a process with other threads run it
    serially, with the same hits (a pool this process already keeps is reused: no fork)."""
    import multiprocessing as mp
    import threading
    from concurrent.futures import ProcessPoolExecutor

    case = _leo(miss=(5.0, 5.0))
    serial = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=40_000, seed=9,
                           workers=1)
    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as pool:
        assert pool.submit(_auto_in_a_pool_worker, case).result() == (1, serial.hits)
    from rmm.risk import montecarlo

    montecarlo._KeptPool.close()          # a kept pool is reused without a fork: none here
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert _auto_in_a_pool_worker(case) == (1, serial.hits)
    finally:
        stop.set()
        other.join()


def test_first_contacts_split_by_window_and_contact_at_start():
    """Fast encounter, one contact interval per pair: the first contacts in (-2, 0) and (0, 2) add
    up to those in (-2, 2) on the same samples; pairs in contact at t = 0 are the (0, 2) run's
    contact_at_start, not its hits, and are a subset of the (-2, 0) hits."""
    case = _leo(miss=(3.0, 2.0), sig=(10.0, 80.0, 10.0))
    kw = dict(hbr=10.0, n_samples=200_000, seed=4, cover_closest_approaches=False)
    full = montecarlo_pc(*case, window=(-2.0, 2.0), **kw)
    early = montecarlo_pc(*case, window=(-2.0, 0.0), **kw)
    late = montecarlo_pc(*case, window=(0.0, 2.0), **kw)
    assert full.contact_at_start == early.contact_at_start == 0
    assert early.hits + late.hits == full.hits
    assert 0 < late.contact_at_start < early.hits
    assert not late.window_covers and full.window_covers
    assert late.estimate_with_start == pytest.approx((late.hits + late.contact_at_start) / 2e5)
    # brute force on the pairs of one block is not needed here: the split is exact bookkeeping;
    # the distances themselves are checked in tests/test_montecarlo.py (dense grids)


def _entry_bruteforce(r1, v1, r2, v2, t_lo, t_hi, hbr, n_grid=4001):
    """First time in [t_lo, t_hi] with |dr| <= hbr by a dense grid of rmm.geometry.kepler propagations and
    bisection (per pair, plain loops)."""
    out = []
    for j in range(r1.shape[0]):
        def d(t, j=j):
            return np.linalg.norm(propagate(r2[j], v2[j], t)[0] - propagate(r1[j], v1[j], t)[0])
        tg = np.linspace(t_lo, t_hi[j], n_grid)
        dg = np.linalg.norm(propagate(r2[j], v2[j], tg[:, None])[0]
                            - propagate(r1[j], v1[j], tg[:, None])[0], axis=-1)
        k = int(np.argmax(dg <= hbr))
        lo, hi = tg[max(k - 1, 0)], tg[k]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if d(mid) <= hbr else (mid, hi)
        out.append(hi)
    return np.array(out)


@pytest.mark.parametrize("kind", ["fast", "geo_slow"])
def test_first_contact_times_against_bruteforce(kind):
    from rmm.risk.mc.search import first_contact, search_setup, window_min

    if kind == "fast":
        r1, v1, c1, r2, v2, c2 = _leo(miss=(3.0, 2.0), sig=(10.0, 80.0, 10.0))
        window, hbr = (-2.0, 2.0), 10.0
    else:
        r = 42164e3
        sp = math.sqrt(MU / r)
        r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, sp, 0.0])
        r2, v2 = r1 + np.array([0.0, 30.0, 20.0]), v1 + np.array([0.01, -0.02, 0.005])
        c1 = np.diag([40.0, 150.0, 40.0, 0.005, 0.003, 0.005]) ** 2
        c2 = c1.copy()
        window, hbr = (-7200.0, 7200.0), 20.0
    rng = np.random.default_rng(8)
    x1 = np.concatenate([r1, v1]) + rng.standard_normal((4000, 6)) @ np.linalg.cholesky(c1).T
    x2 = np.concatenate([r2, v2]) + rng.standard_normal((4000, 6)) @ np.linalg.cholesky(c2).T
    el1, el2 = eq.from_cartesian(x1[:, :3], x1[:, 3:]), eq.from_cartesian(x2[:, :3], x2[:, 3:])
    o1, o2 = Orbits.from_elements(el1.T.copy(), 1.0), Orbits.from_elements(el2.T.copy(), 1.0)
    setup = search_setup(np.stack([r1, r2]), np.stack([v1, v2]), MU, 0.95)
    dist, tmin, slow, _, _ = window_min(o1, o2, window, hbr, setup)
    o1, o2 = Orbits.from_elements(el1.T.copy(), 1.0), Orbits.from_elements(el2.T.copy(), 1.0)
    start = np.linalg.norm(propagate(x2[:, :3], x2[:, 3:], window[0])[0]
                           - propagate(x1[:, :3], x1[:, 3:], window[0])[0], axis=-1)
    hits = np.flatnonzero((dist < hbr) & (start > hbr))[:25]
    assert hits.size >= 10 and (slow[hits].all() if kind == "geo_slow" else not slow.any())
    got = first_contact(o1.take(hits), o2.take(hits), window[0], tmin[hits], hbr, setup[2],
                        ~slow[hits])
    ref = _entry_bruteforce(x1[hits, :3], x1[hits, 3:], x2[hits, :3], x2[hits, 3:], window[0],
                            tmin[hits], hbr)
    tol = 1e-6 if kind == "fast" else 1e-3
    assert np.max(np.abs(got - ref)) < tol, np.max(np.abs(got - ref))


def test_narrow_window_is_widened_to_the_own_closest_approaches():
    """Debris-like case: the encounter is ~13-19 s after TCA. A window of (-1, 1) s is widened
    until it holds every within-HBR pair's own closest approach; the hits equal those of a wide
    window on the same samples. Without widening the window misses them and says so."""
    c = debris_case(k_w=2.5, hbr=200.0, sig_r=1000.0, sig_n=1000.0)
    args = [c[k] for k in ("r1", "v1", "c1", "r2", "v2", "c2")]
    kw = dict(hbr=c["hbr"], n_samples=300_000, seed=5)
    wide = montecarlo_pc(*args, window=(-60.0, 60.0), **kw)
    narrow = montecarlo_pc(*args, window=(-1.0, 1.0), **kw)
    assert wide.hits > 10 and wide.window_covers and not wide.window_widened
    assert narrow.window_widened and narrow.window_covers
    assert narrow.window[0] <= narrow.tca_spread_hits[0] and narrow.window[1] >= narrow.tca_spread_hits[1]
    assert narrow.hits == wide.hits
    assert narrow.window_requested == (-1.0, 1.0)
    fixed = montecarlo_pc(*args, window=(-1.0, 1.0), cover_closest_approaches=False, **kw)
    assert fixed.hits == 0 and not fixed.window_covers and fixed.window == (-1.0, 1.0)
    assert fixed.tca_spread_hits[0] > 10.0                  # where the encounters really are


def test_hits_near_window_edges_are_counted():
    case = _leo(miss=(3.0, 2.0), sig=(10.0, 80.0, 10.0))
    res = montecarlo_pc(*case, hbr=10.0, window=(-0.005, 0.2), n_samples=50_000, seed=6,
                        cover_closest_approaches=False)
    inner = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), n_samples=50_000, seed=6)
    assert res.hits_near_edges > 0 and inner.hits_near_edges == 0


def test_invalid_element_samples_are_left_out():
    """A huge radial/velocity uncertainty: some sampled eccentricity vectors leave the unit disk."""
    r1, v1, c1, r2, v2, c2 = _leo()
    c2 = c2.copy()
    c2[:3, :3] = np.diag([800e3, 300e3, 300e3]) ** 2
    c2[3:, 3:] = np.eye(3) * 1500.0**2
    res = montecarlo_pc(r1, v1, c1, r2, v2, c2, hbr=10.0, window=(-2.0, 2.0), n_samples=20_000,
                        seed=1, cover_closest_approaches=False)
    assert res.invalid_samples > 0 and res.trials == res.samples - res.invalid_samples


def test_sample_count_from_the_pc_hint():
    case = _leo()
    res = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), pc_hint=0.02, seed=1)
    assert res.samples == required_samples(0.02)
    capped = montecarlo_pc(*case, hbr=10.0, window=(-2.0, 2.0), pc_hint=1e-9, seed=1,
                           max_samples=30_000)
    assert capped.samples == 30_000


# ------------------------------------------------------------------------------------------------
# the reason for the design: Cartesian sampling on a debris-like encounter


def test_debris_cartesian_sampling_fails_equinoctial_matches_quadrature():
    """In-track σ 100 km, radial and cross-track σ 1 km, 15 km/s, miss along the encounter-plane
    axis of the secondary's cross-track direction (2.5 σ). The hits need in-track offsets of
    ~250 km, where the tangent line of the Cartesian Gaussian is s²/2r ≈ 4.5 km (4.5 radial σ)
    off the orbit. The quadrature over the element-space Gaussian (exact two-body slices,
    tests/mc_reference.py) is the reference."""
    c = debris_case(k_w=2.5, hbr=200.0, sig_r=1000.0, sig_n=1000.0)
    ref = debris_pc_quadrature(c)
    assert ref == pytest.approx(debris_pc_quadrature(c, n_nodes=3201, span=10.0), rel=1e-6)
    assert 5e-5 < ref < 3e-4
    args = [c[k] for k in ("r1", "v1", "c1", "r2", "v2", "c2")]
    eqn = montecarlo_pc(*args, hbr=c["hbr"], n_samples=1_000_000, seed=11)
    car = montecarlo_pc(*args, hbr=c["hbr"], n_samples=1_000_000, seed=11, sampling="cartesian")
    lo, hi = clopper_pearson(eqn.hits, eqn.trials, 0.999)
    assert lo <= ref <= hi, (ref, eqn.estimate, eqn.hits)
    assert eqn.hits >= 50 and eqn.sampling == "equinoctial"
    assert car.sampling == "cartesian" and car.ci95[1] < ref / 10, (ref, car.hits)


@pytest.mark.slow
def test_debris_equinoctial_large_sample():
    c = debris_case(k_w=2.0, hbr=100.0, sig_r=1000.0, sig_n=1000.0)
    ref = debris_pc_quadrature(c)
    args = [c[k] for k in ("r1", "v1", "c1", "r2", "v2", "c2")]
    res = montecarlo_pc(*args, hbr=c["hbr"], n_samples=4_000_000, seed=12)
    lo, hi = clopper_pearson(res.hits, res.trials, 0.999)
    assert res.hits > 300 and lo <= ref <= hi, (ref, res.estimate, res.hits)


# ------------------------------------------------------------------------------------------------
# windows and counts


def test_required_samples_is_400_hits():
    z = float(ndtri(0.975))
    assert required_samples(1e-3) == math.ceil((z / 0.1) ** 2 * 0.999 / 1e-3)
    assert 380 < required_samples(1e-4) * 1e-4 < 390
    assert required_samples(0.5) == 10_000                      # floor
    assert required_samples(None) == required_samples(0.0) == 37_000_000
    assert required_samples(1e-9) == 37_000_000
    assert required_samples(1e-9, maximum=1_000_000) == 1_000_000


def test_sdmc_window_rule():
    # 3-D Nc interval (-10, 30): tmid 10, half-width max(3*40, 180)/2 = 90
    assert sdmc_window(-10.0, 30.0, -1000.0, 1000.0) == (-80.0, 100.0)
    assert sdmc_window(-100.0, 20.0, -1000.0, 1000.0) == (-220.0, 140.0)      # 3 x 120 = 360
    assert sdmc_window(-100.0, 20.0, -150.0, 100.0) == (-150.0, 100.0)        # clipped
    assert sdmc_window(-100.0, 20.0, -150.0, 100.0, violations=True) == (-150.0, 100.0)
    assert sdmc_window(-100.0, 20.0, -500.0, 600.0, violations=True) == (-500.0, 600.0)
    assert sdmc_window(-1.0, 1.0) == (-90.0, 90.0)                            # no segment
    with pytest.raises(GeometryError):
        sdmc_window(5.0, 1.0)
    with pytest.raises(GeometryError):
        sdmc_window(-1.0, 1.0, violations=True)


def test_coppola_bounds_closed_form_and_default_window():
    """Uncorrelated isotropic position covariance (σ each, both objects): b = 0, η² = 2σ², so
    σ_v2 = 2σ, q0 = 0, d_min = 0, d_max = H and τ0 = −(H + 2ασ)/|v|, τ1 = 2ασ/|v| with
    α = erfcinv(γ) (Coppola 2012b eqs 4–16 as CARA note §3.2 restates them)."""
    from scipy.special import erfcinv

    sig, hbr = 40.0, 10.0
    r1, v1, c1, r2, v2, c2 = _leo(miss=(20.0, 0.0), sig=(sig, sig, sig))
    speed = np.linalg.norm(v2 - v1)
    spread = 2.0 * float(erfcinv(1e-16)) * sig
    t0, t1 = coppola_bounds(r1, v1, c1, r2, v2, c2, hbr)
    assert t0 == pytest.approx(-(hbr + spread) / speed, rel=1e-12)
    assert t1 == pytest.approx(spread / speed, rel=1e-12)
    assert default_window(r1, v1, c1, r2, v2, c2, hbr) == (t0, t1)
    # no relative velocity: the standalone default is CARA's ±P_min/4
    w = default_window(r1, v1, c1, r1 + 10.0, v1, c2, hbr)
    quarter = 0.25 * float(orbit_period(r1, v1))
    assert w[0] == pytest.approx(-quarter, rel=1e-9) and w[1] == pytest.approx(quarter, rel=1e-9)


def test_encounter_segment_of_crossing_circular_orbits():
    """Equal circular orbits crossing at TCA: d(t) = 2R |sin(θ/2) sin(nt)|, maxima at ±P/4."""
    r1, v1, _, _, v2, _ = _leo(angle_deg=50.0)
    ta, tb = encounter_segment(r1, v1, r1, v2)
    quarter = 0.25 * float(orbit_period(r1, v1))
    assert ta == pytest.approx(-quarter, abs=1e-3 * quarter)
    assert tb == pytest.approx(quarter, abs=1e-3 * quarter)
