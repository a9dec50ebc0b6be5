"""nc3d_many (all events at once) against nc3d called one event at a time, and against the
per-event loop implementation (_nc3d_one: its own window scan, exact Kepler moments at every
point, its own pulse and adaptive integrators), on the inputs rmm.assess builds for the fixture
scenarios and for perturbed copies of them (tests/nc3d_events.py), with bad events mixed in."""

from __future__ import annotations

import numpy as np
import pytest

from rmm.errors import CovarianceError, GeometryError
from rmm.risk import nc3d_cartesian as mod
from rmm.risk.nc3d_cartesian import nc3d, nc3d_many
from support.nc3d_events import KEYS, event_mix, fixture_events


@pytest.fixture(scope="module")
def fixtures():
    return fixture_events()


@pytest.fixture(scope="module")
def mix():
    return event_mix(3 * 14, seed=2026)


# The slow GEO pair (3.5 cm/s, windows of hours) is where nc3d_many's interpolated moments are
# least accurate: on the realistic perturbed copies (object 2 moved across the relative velocity,
# the written TCA the closest approach; issue 14) measured 5.1e-7 for the 32-point fits on
# +-1.25 smooth_span, 7.1e-8 for the window scan's final fit, and 8.6e-7 in Nc against the loop
# implementation (every other scenario: <= 3e-11 and within 2e-8). The former perturbation (TCA
# up to 2.4 h off, states then moved linearly by rmm.assess) happened to stay within 2e-8.
SLOW_TOL = {"geo_slow": 100.0}


def _slack(name: str) -> float:
    return SLOW_TOL.get(name, 1.0)


def _args(ev, i):
    return tuple(ev[k][i] for k in KEYS)


def _same(a, b, rel=1e-9, peak=None):
    """a, b agree as the nc3d_many contract says: nc, pc relative; window and peak time relative
    to the window length (`peak`: another tolerance for the peak time)."""
    assert a.nc == pytest.approx(b.nc, rel=rel, abs=1e-300)
    assert a.pc == pytest.approx(b.pc, rel=rel, abs=1e-300)
    span = b.window[1] - b.window[0]
    assert np.allclose(a.window, b.window, rtol=0, atol=rel * span)
    assert abs(a.rate_peak_time - b.rate_peak_time) <= (peak or rel) * span
    assert a.cov_repaired == b.cov_repaired


def test_fixture_events_match_one_by_one(fixtures):
    names, ev = fixtures
    many = nc3d_many(*(ev[k] for k in KEYS))
    assert len(many) == len(names)
    for i, name in enumerate(names):
        one = nc3d(*_args(ev, i))
        assert not isinstance(many[i], Exception), (name, many[i])
        _same(many[i], one)
        assert many[i].n_rate_evals == one.n_rate_evals, name


def test_perturbed_mix_matches_one_by_one_and_the_loop_implementation(mix):
    names, ev = mix
    many = nc3d_many(*(ev[k] for k in KEYS))
    paths = set()
    for i in range(len(names)):
        _same(many[i], nc3d(*_args(ev, i)))
        a = _args(ev, i)
        loop = mod._nc3d_one(*a[:6], float(a[6]), None, 5.0, 1e-5, 1e-15, 4000, mod.MU_EARTH)
        # different arithmetic (interpolated vs exact moments, other summation orders): the
        # round-off of |r| ~ 7000 km in ρ = r₂ − r₁ alone moves Nc by ~1e-10; the loop has no
        # Gaussian-pulse rule, and the rate-peak estimate depends on the nodes (a log-parabola
        # vertex for the pulse rules, the top node for the adaptive panels: up to ~1e-3 of a
        # long window; test_nc3d_against_montecarlo checks the peak against a dense scan)
        _same(many[i], loop, rel=2e-8 * _slack(names[i]), peak=1e-2)
        paths.add({20: "gauss", 50: "legendre"}.get(many[i].n_rate_evals, "adaptive"))
    assert paths == {"gauss", "legendre", "adaptive"}        # every integrator was exercised


def _bad_events(ev):
    """(index, inputs, expected exception type, message) of events nc3d refuses."""
    good = _args(ev, 0)
    nan_state = (good[0] * np.nan,) + good[1:]
    escape = (good[0], good[1] * 2.0) + good[2:]                  # > escape speed
    neg = good[2].copy()
    neg[1, 1] = -1.0
    inf_cov = good[5].copy()
    inf_cov[0, 0] = np.inf
    return [
        (nan_state, GeometryError, "states must be finite"),
        (escape, GeometryError, "not elliptic"),
        (good[:2] + (neg,) + good[3:], CovarianceError, "primary covariance has a negative"),
        (good[:5] + (inf_cov,) + good[6:], CovarianceError, "secondary covariance must be"),
        (good[:6] + (np.array(-1.0),), GeometryError, "hard-body radius"),
    ]


def test_bad_events_are_isolated(mix):
    names, ev = mix
    clean = nc3d_many(*(ev[k] for k in KEYS))
    bad = _bad_events(ev)
    rows = [_args(ev, i) for i in range(len(names))]
    at = [5, 6, 20, 21, len(rows) - 1]
    for (b, *_), i in zip(bad, at, strict=True):
        rows.insert(i, b)
    got = nc3d_many(*(np.stack([r[j] for r in rows]) for j in range(7)))
    bad_at = dict(zip(at, bad, strict=True))
    clean_iter = iter(clean)
    for i, res in enumerate(got):
        if i in bad_at:
            b, kind, text = bad_at[i]
            assert isinstance(res, kind) and text in str(res), (i, res)
            with pytest.raises(kind, match=text.split()[0]):   # what nc3d raises for it
                nc3d(*b)
            assert str(res) == str(pytest.raises(kind, nc3d, *b).value)
        else:
            _same(res, next(clean_iter), rel=1e-12)


def test_repaired_covariance_and_zero_radius_in_a_batch(fixtures):
    names, ev = fixtures
    ev = {k: v.copy() for k, v in ev.items()}
    i = names.index("leo_head_on")
    c = ev["c2"][i]
    c[0, 3] = c[3, 0] = 2.0 * np.sqrt(c[0, 0] * c[3, 3])         # correlation 2: not PSD
    j = names.index("leo_high_pc")
    ev["hbr"][j] = 0.0
    many = nc3d_many(*(ev[k] for k in KEYS))
    assert many[i].cov_repaired == (False, True)
    _same(many[i], nc3d(*_args(ev, i)))
    assert many[j].nc == 0.0 and many[j].pc == 0.0
    _same(many[j], nc3d(*_args(ev, j)))


def test_interpolated_moments_match_kepler(mix):
    """Chebyshev-interpolated moments (16, 32 or 64 points) against exact two-body propagation +
    STM at every point: on each event's window, on a 20x longer interval, and on intervals 2.5x
    and 6x the 16-point limit (32 and 64 points; for LEO that is 0.3 and 0.7 of an orbit)."""
    names, ev = mix
    events = mod._Events(*(ev[k] for k in KEYS), mod.MU_EARTH)
    res = nc3d_many(*(ev[k] for k in KEYS))
    lo = np.array([r.window[0] for r in res])
    hi = np.array([r.window[1] for r in res])
    idx = np.arange(len(names))
    lim = events.smooth_span
    for a, b, points in ((lo, hi, 16), (lo - 10 * (hi - lo), hi + 10 * (hi - lo), 16),
                         (-1.25 * lim, 1.25 * lim, 32), (-3.0 * lim, 3.0 * lim, 64)):
        use = (b - a) <= lim * mod._CHEB_MARGIN / mod._CHEB_RULES[points][2]
        assert use.mean() > 0.5
        fit = events.chebyshev_fit(idx[use], a[use], b[use])
        assert np.all(fit[3] <= points) and np.any(fit[3] == points)
        t = np.linspace(a, b, 23, axis=-1)
        exact = events.moments(idx[use], t[use])
        interp = events.moments_on(idx[use], t[use], a[use], b[use])
        slack = np.array([_slack(n) for n in np.asarray(names)[idx[use]]])
        for x, y in zip(exact, interp, strict=True):
            scale = np.max(np.abs(x), axis=1, keepdims=True)
            tol = 1e-8 * slack.reshape((-1,) + (1,) * (x.ndim - 1))
            # the exact values carry the round-off of r₂ − r₁ (|r| ~ 7000 km): ~1e-10 of |ρ|
            assert np.all(np.abs(x - y) <= tol * scale + 1e-300), points


def test_window_scan_fits_cover_the_final_window(mix):
    """The fits the window scan made (first round, widenings) and the final fit assembled from them
    (_FitBook.final_fit) reproduce exact two-body moments + STM on each event's window with TCA."""
    names, ev = mix
    events = mod._Events(*(ev[k] for k in KEYS), mod.MU_EARTH)
    m = len(names)
    half = 0.5 * np.minimum(mod._periods(events.r1, events.v1, mod.MU_EARTH),
                            mod._periods(events.r2, events.v2, mod.MU_EARTH))
    lo, hi, _, _, book = mod._choose_windows(events, 5.0, -half, half)
    a, b = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    fit = book.final_fit(events, a, b)
    t = np.linspace(a, b, 17, axis=-1)
    exact = events.moments(np.arange(m), t)
    for positions in (False, True):
        got = events.interpolate(fit, np.arange(m), t, positions=positions)
        for x, y in zip(exact, got, strict=True):
            if y is None:
                continue
            x = x[..., :3, :3] if (positions and x.ndim == 4) else x
            scale = np.max(np.abs(x), axis=1, keepdims=True)
            tol = 1e-8 * np.array([_slack(n) for n in names]).reshape((-1,) + (1,) * (x.ndim - 1))
            assert np.all(np.abs(x - y) <= tol * scale + 1e-300)


def test_vectorised_overlap_intervals_match_the_scalar_walk():
    rng = np.random.default_rng(3)
    t = np.linspace(-1.0, 1.3, 161)
    rows = []
    for _ in range(400):
        a, b, c = rng.normal(size=3)
        m2 = 30 * (t - a) ** 2 + 3 * np.sin(8 * b * t) + c * 20 * t
        if rng.random() < 0.2:
            m2 = np.round(m2)                                    # plateaus: ties
        rows.append(m2)
    m2 = np.array(rows)
    tt = np.broadcast_to(t, m2.shape)
    lo, hi, imin = mod._overlap_intervals(tt, m2, 5.0)
    for r in range(m2.shape[0]):
        assert (lo[r], hi[r], imin[r]) == mod._overlap_interval(t, m2[r], 5.0)


def test_batch_nc3d_uses_the_same_results(mix):
    names, ev = mix
    res = nc3d(*(ev[k][:6] for k in KEYS))
    many = nc3d_many(*(ev[k][:6] for k in KEYS))
    assert np.array_equal(res.nc, [m.nc for m in many])


def test_vectorised_panel_bisection_matches_the_scalar_rule():
    """_panels_to_split (all events at once) against the bisection rule of _integrate written out
    for one event: the panels with the largest errors until the rest carry less than
    err − target/2, at least one, at most the cap."""
    rng = np.random.default_rng(8)
    sizes = rng.integers(1, 40, size=60)
    owner = np.repeat(np.arange(sizes.size), sizes)
    rng.shuffle(owner)
    err = rng.lognormal(sigma=3.0, size=owner.size)
    total = np.bincount(owner, err)
    target = total * rng.choice([1e-3, 0.3, 0.9, 1.5], size=sizes.size)
    cap = rng.integers(1, 50, size=sizes.size)
    active = rng.random(sizes.size) < 0.8
    got = mod._panels_to_split(owner, err, active, total - 0.5 * target, cap)
    for e in range(sizes.size):
        mine = np.flatnonzero(owner == e)
        if not active[e]:
            assert not got[mine].any()
            continue
        order = np.argsort(err[mine])[::-1]
        cum = np.cumsum(err[mine][order])
        n_split = int(np.searchsorted(cum, total[e] - 0.5 * target[e]) + 1)
        n_split = max(min(n_split, cap[e], mine.size), 1)
        assert set(mine[order[:n_split]]) == set(mine[got[mine]]), e


def test_time_rules_stay_within_rtol_of_a_tight_integration():
    """The time integration (fixed rules accepted at 0.1·rtol, adaptive panels of 2τ at rtol) is
    within 0.2·rtol of the same rate integrated to rtol = 1e-10, on the scenarios that exercise
    every integrator (slow GEO and the LEO sequence go adaptive, formation_pair the 50-point rule).
    Measured 4.7e-7 (the former 0.01·rtol and 1τ panels: 5.6e-7); looser rules (panels of 3–8τ,
    fixed rules accepted at 0.3–30·rtol) give 2.8e-6 to 6.5e-6 and fail."""
    names, ev = event_mix(14 * 6, seed=7)
    keep = np.flatnonzero(np.isin(names, ["geo_slow", "leo_event_2", "leo_event_3",
                                          "formation_pair", "leo_high_pc"]))
    args = [ev[k][keep] for k in KEYS]
    rtol = 1e-5
    got = nc3d_many(*args, rtol=rtol)
    tight = nc3d_many(*args, rtol=1e-10)
    evals = set()
    for g, t in zip(got, tight, strict=True):
        evals.add({20: "gauss", 50: "legendre"}.get(g.n_rate_evals, "adaptive"))
        if t.nc >= 1e-12:
            assert abs(g.nc - t.nc) <= 0.2 * rtol * t.nc, (g.nc, t.nc, g.n_rate_evals)
    assert {"legendre", "adaptive"} <= evals
