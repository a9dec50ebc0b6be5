"""The compiled thin-axis sphere sum (rmm.risk._nc3d_fast) against the numpy path, its reference:
same nodes, weights and formula, so the two agree to rounding (≤ 1e-12 relative), on random
geometries (thin, wide, velocity-pole, offset means, deterministic velocity), on the inputs rmm.assess
builds for the fixture and perturbed events (tests/nc3d_events.py), and for nc3d_many as a whole
with the numpy path chosen in-process (numpy_kernel) and by RMM_PURE_PYTHON=1 in a subprocess.
test_kernel_is_built makes a silent fallback to numpy visible."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from nc3d_events import KEYS, event_mix, fixture_events
from rmm.cdm import accel
from rmm.risk import nc3d as mod
from rmm.risk.nc3d import nc3d, nc3d_many, sphere_rate

compiled = pytest.mark.skipif(mod._fast is None, reason="the compiled nc3d kernel is not in use "
                              "(RMM_PURE_PYTHON=1 or not built: see test_kernel_is_built)")


def test_kernel_is_built():
    """The dev install (pip install -e '.[test]') builds the extension; only the switch may turn
    it off."""
    if accel.forced_pure():
        pytest.skip("RMM_PURE_PYTHON=1 forces the numpy nc3d kernel")
    import rmm.risk._nc3d_fast  # noqa: F401  (ImportError here: the build failed silently)
    assert mod.kernel() == "compiled"


def test_switch_selects_numpy():
    with mod.numpy_kernel():
        assert mod.kernel() == "numpy"
    env = dict(os.environ, RMM_PURE_PYTHON="1")
    out = subprocess.run([sys.executable, "-c", "import rmm.risk.nc3d as m; print(m.kernel())"],
                         env=env, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "numpy"


def _random_states(rng, n, kind):
    """n relative states (rho, u, cov 6x6, hbr) of one geometry family."""
    hbr = rng.uniform(2.0, 30.0, n)
    q = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
    if kind == "thin":        # σ_min ≲ 3 R: the thin-axis rule
        sp = np.stack([hbr * rng.uniform(0.05, 3.0, n), hbr * rng.uniform(0.4, 20, n),
                       hbr * rng.uniform(5, 300, n)], axis=1)
    elif kind == "wide":      # σ_min > 3 R: the velocity-pole rule
        sp = hbr[:, None] * rng.uniform(3.2, 200, (n, 3))
    elif kind == "patch":     # two or three σ below R/3
        sp = np.stack([hbr * rng.uniform(0.01, 0.3, n), hbr * rng.uniform(0.01, 0.3, n),
                       hbr * rng.uniform(0.01, 30, n)], axis=1)
    else:                     # mixed scales
        sp = hbr[:, None] * np.exp(rng.uniform(np.log(0.02), np.log(100), (n, 3)))
    sv = np.exp(rng.uniform(np.log(1e-3), np.log(20.0), (n, 3)))
    low = np.zeros((n, 6, 6))
    low[:, :3, :3] = q * sp[:, None, :]
    low[:, 3:, :3] = rng.normal(size=(n, 3, 3)) * sv[:, :, None] * 0.5
    low[:, 3:, 3:] = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0] * sv[:, None, :]
    cov = low @ np.swapaxes(low, 1, 2)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scale = np.sqrt(np.linalg.eigvalsh(cov[:, :3, :3])[:, -1])
    rho = d * scale[:, None] * rng.uniform(0, 4, (n, 1)) + d * hbr[:, None] * rng.uniform(0, 3, (n, 1))
    speed = np.exp(rng.uniform(np.log(0.01), np.log(15000), n))
    u = rng.normal(size=(n, 3))
    u *= (speed / np.linalg.norm(u, axis=1))[:, None]
    return rho, u, cov, hbr


def _both(fn):
    got = fn()
    with mod.numpy_kernel():
        ref = fn()
    return np.asarray(got), np.asarray(ref)


def _close(got, ref, rel=1e-12):
    """got == ref to `rel` relative, for every rate above 1e-30 of the largest. Below, in the far
    tails (rates ~1e-100 of the peak and less), m Φ(m/s) + s φ(m/s) cancels for m/s ≲ −30 and Φ
    turns subnormal near −38, so the reference itself carries relative errors of 1e-11 and more
    there (both paths do; those rows contribute nothing to Nc)."""
    floor = 1e-30 * np.max(np.abs(ref), initial=0.0) + 1e-300
    bad = np.abs(got - ref) > rel * np.abs(ref) + floor
    assert not bad.any(), (got[bad][:5], ref[bad][:5])


def _thin_rows(cov, hbr):
    lam = np.linalg.eigvalsh(cov[:, :3, :3])
    return ~(np.sqrt(lam[:, 0]) > 3 * hbr) & ~(np.sqrt(lam[:, 1]) < hbr / 3)


@compiled
@pytest.mark.parametrize("kind", ["thin", "wide", "patch", "mixed"])
@pytest.mark.parametrize("nq", [(18, 20), (24, 48), (20, 16), (12, 64)])
@pytest.mark.parametrize("fast_ndtr", [False, True])
def test_random_geometries(kind, nq, fast_ndtr):
    rng = np.random.default_rng(zlib.crc32(repr((kind, nq, fast_ndtr)).encode()))
    rho, u, cov, hbr = _random_states(rng, 300, kind)
    got, ref = _both(lambda: sphere_rate(rho, u, cov, hbr, nq, fast_ndtr=fast_ndtr))
    if kind == "thin":
        assert _thin_rows(cov, hbr).mean() > 0.5         # the compiled branch is exercised
    assert np.all(np.isfinite(ref)) and np.any(ref > 0)
    _close(got, ref)


@compiled
def test_deterministic_and_zero_velocity():
    """Σ = 0 (no velocity uncertainty: flux max(m, 0)) and ũ = 0 (no kink roots)."""
    rng = np.random.default_rng(11)
    rho, u, cov, hbr = _random_states(rng, 200, "thin")
    cov[:, 3:, :] = 0.0
    cov[:, :, 3:] = 0.0
    u[::3] = 0.0
    got, ref = _both(lambda: sphere_rate(rho, u, cov, hbr, (18, 24)))
    assert _thin_rows(cov, hbr).mean() > 0.5 and np.any(ref > 0)
    _close(got, ref)


@compiled
@pytest.mark.parametrize("fast_ndtr", [False, True])
def test_flux_sum(fast_ndtr):
    """The compiled node sum against _flux_sum's numpy arithmetic, with spread and deterministic
    (s² <= 0: max(m, 0)) nodes, deep-tail and underflowing weights, strided inputs."""
    from scipy.special import ndtr as scipy_ndtr

    from rmm.risk._ndtr import ndtr as small_ndtr

    rng = np.random.default_rng(21 + fast_ndtr)
    vals = np.empty((40, 3, 300))
    vals[:, 0] = rng.uniform(-800, 5, (40, 300))
    vals[:, 1] = rng.normal(0, 50, (40, 300))
    vals[:, 2] = rng.lognormal(2, 3, (40, 300))
    vals[::4, 2, ::3] = 0.0
    vals[1::4, 2, ::5] = -1e-9
    ref = np.empty(40)
    with mod.numpy_kernel():
        ndtr = scipy_ndtr if fast_ndtr else small_ndtr
        ref[:] = mod._flux_sum(vals[:, 0].copy(), vals[:, 1].copy(), vals[:, 2].copy(), ndtr)
    got = mod._fast.flux_sum(vals[:, 0], vals[:, 1], vals[:, 2])
    _close(got, ref)


@compiled
def test_flux_tails_node_by_node():
    """The compiled term skips the erfc where m/s > 8.5 (flux = m) and the whole term where
    m/s < −38.7 (exactly 0): node by node (one node per row) it equals the numpy formula on both
    sides of both thresholds and far out in both tails. For m/s < −3 the formula itself cancels
    (m Φ(m/s) + s φ(m/s) → 0: both paths carry relative errors ~1e-16 x⁴, 1e-11 at −20, from
    their different Φ), so there the compiled terms are checked against Mills' bound
    0 <= flux <= s φ(x)/x² instead."""
    from scipy.special import ndtr as scipy_ndtr

    rng = np.random.default_rng(8)
    x = np.concatenate([np.linspace(8.3, 8.7, 401), np.linspace(-38.9, -38.5, 401),
                        np.linspace(-40, 12, 521), rng.uniform(-1e4, 1e4, 200),
                        [8.5, -38.7, np.nextafter(8.5, 9), np.nextafter(-38.7, 0)]])
    s = rng.lognormal(0, 4, x.size)
    m = x * s
    log_w = rng.uniform(-30, 30, x.size)
    with mod.numpy_kernel():
        ref = mod._flux_sum(log_w[:, None].copy(), m[:, None].copy(), (s * s)[:, None].copy(),
                            scipy_ndtr)
    got = mod._fast.flux_sum(log_w[:, None], m[:, None], (s * s)[:, None])
    fine = x > -3
    assert np.allclose(got[fine], ref[fine], rtol=1e-14, atol=0)
    xt, st, lt = x[~fine], s[~fine], log_w[~fine]
    mills = np.exp(lt - 0.5 * xt * xt) * st / np.sqrt(2 * np.pi) / (xt * xt) * (1 + 1e-9) + 1e-300
    assert np.all((got[~fine] >= -1e-300) & (got[~fine] <= mills))
    above, below = x > 8.5 + 1e-9, x < -38.7 - 1e-9     # (m/s rounds: not at the thresholds)
    assert np.allclose(got[above], (m * np.exp(log_w))[above], rtol=3e-16, atol=0)   # m exp(f₀)
    assert np.all(got[below] == 0.0)


@compiled
@pytest.mark.parametrize("kind", ["thin", "wide"])
def test_rows_in_the_flux_tails(kind):
    """Fast, nearly deterministic relative velocities (σ_v/|u| ~ 1e-7..3e-3): most nodes of every
    row are in one of the cheap tails (m/s > 8.5 or < −38.7; checked on the numpy nodes), some in
    the bounded-skip one (−38.7 < m/s < −8.5), and the sum still agrees with the numpy path."""
    rng = np.random.default_rng(zlib.crc32(kind.encode()))
    rho, u, cov, hbr = _random_states(rng, 300, kind)
    u *= (rng.uniform(7e3, 15e3, u.shape[0]) / np.linalg.norm(u, axis=1))[:, None]
    xs = []
    real = mod._flux_sum

    def record(log_w, m, s2, ndtr, scratch=False):
        with np.errstate(divide="ignore", invalid="ignore"):
            xs.append((m / np.sqrt(np.maximum(s2, 0.0))).ravel())
        return real(log_w, m, s2, ndtr, scratch)

    got = sphere_rate(rho, u, cov, hbr, (18, 20))
    with mod.numpy_kernel():
        mod._flux_sum = record
        try:
            ref = sphere_rate(rho, u, cov, hbr, (18, 20))
        finally:
            mod._flux_sum = real
    x = np.concatenate(xs)
    assert np.mean(x > 8.5) > 0.25 and np.mean(x < -38.7) > 0.25
    assert np.mean((x > -38.7) & (x < -8.5)) > 0.005       # the bounded-skip tail too
    if kind == "thin":
        assert _thin_rows(cov, hbr).mean() > 0.5
    assert np.any(ref > 0)
    _close(got, ref)


@compiled
def test_negligible_terms_skipped_only_below_their_bound():
    """A row's term is dropped only when its bound is below 2⁻⁶⁰ of the running sum: after a term
    of 10 (m/s = 10), lower-tail (m/s = −9, −20) and middle (m/s = −2, 1) nodes of relative size
    1e-20 are dropped (sum exactly 10, as the numpy sum rounds too), those of 1e-12 and 1e-9 are
    kept (the sum moves by them as in the numpy path); before the large term nothing is dropped."""
    x = np.array([-9.0, -20.0, -2.0, 1.0])
    s = np.ones(4)
    flux1 = np.array([mod._fast.flux_sum(np.zeros((1, 1)), np.array([[v]]), np.ones((1, 1)))[0]
                      for v in x])                  # the flux of each node alone (weight 1)
    for rel, kept in ((1e-20, False), (1e-12, True), (1e-9, True)):
        log_w = np.concatenate([[0.0], np.log(rel * 10 / flux1)])
        m = np.concatenate([[10.0], x * s])[None]
        got = mod._fast.flux_sum(log_w[None], m, np.ones((1, 5)))[0]
        with mod.numpy_kernel():
            ref = mod._flux_sum(log_w[None].copy(), m.copy(), np.ones((1, 5)), _scipy_ndtr())[0]
        if kept:
            assert got - 10.0 == pytest.approx(ref - 10.0, rel=1e-3)
            assert got - 10.0 == pytest.approx(4 * rel * 10, rel=1e-3)
        else:
            assert got == 10.0 and ref == pytest.approx(10.0, rel=1e-18)
        # the same nodes before the large one: the running sum is still 0, nothing is skipped
        first = mod._fast.flux_sum(log_w[None, ::-1].copy(), m[:, ::-1].copy(), np.ones((1, 5)))[0]
        assert first - 10.0 == pytest.approx(ref - 10.0, rel=1e-3, abs=1e-300)


def _scipy_ndtr():
    from scipy.special import ndtr

    return ndtr


@compiled
@pytest.mark.parametrize("n_y", [12, 18, 24])
def test_latitudes_against_numpy(n_y):
    """_thin_axis_latitudes with its panel lines in C (_fast.latitude_panels) against the numpy
    lines: latitudes and log weights, rows with three panels and with one (a tangency near a pole),
    ũ = 0 and ũ along the thin axis."""
    rng = np.random.default_rng(40 + n_y)
    rho, u, cov, hbr = _random_states(rng, 400, "thin")
    u[::7] = 0.0
    u[1::7, 1:] = 0.0
    lam, q = np.linalg.eigh(cov[:, :3, :3])
    lam, mp, u_tilde, gs, sig = mod._eigenframe(q, lam, rho, u, cov, hbr)
    got = mod._thin_axis_latitudes(mp, lam, hbr, u_tilde, n_y)
    with mod.numpy_kernel():
        ref = mod._thin_axis_latitudes(mp, lam, hbr, u_tilde, n_y)
    assert np.allclose(got[0], ref[0], rtol=0, atol=1e-14)
    assert np.allclose(got[1], ref[1], rtol=1e-14, atol=1e-13)
    _, w1 = mod._cos_gauss(3 * (n_y // 3))             # one panel: weights ∝ the 3k-point rule
    single = np.all(np.isclose(ref[1] - ref[1][:, :1], np.log(w1 / w1[0]), atol=1e-12), axis=1)
    assert np.any(single) and not np.all(single)         # both kinds of row occur


@compiled
def test_eigenframe_against_numpy():
    """The per-row eigenframe moments of sphere_rate in C (_fast.eigenframe) against the numpy
    lines (_eigenframe): both signs of the pole, and rank-deficient C_ρρ (the λ floor)."""
    rng = np.random.default_rng(31)
    rho, u, cov, hbr = _random_states(rng, 400, "mixed")
    flat = slice(0, 400, 4)
    cov[flat, :3, :3] = np.einsum("ni,nj->nij", rho[flat], rho[flat])    # rank 1: λ₀, λ₁ floored
    lam, q = np.linalg.eigh(cov[:, :3, :3])
    ref = mod._eigenframe(q, lam.copy(), rho, u, cov, hbr)
    lam_c = lam.copy()
    got = mod._fast.eigenframe(np.ascontiguousarray(q), lam_c, rho, u, cov, hbr)
    assert np.mean(ref[1][:, 0] == np.einsum("nji,nj->ni", q, rho)[:, 0]) < 0.9   # signs flipped
    assert np.all(lam_c[flat, 0] == ref[0][flat, 0]) and np.any(lam[flat, 0] < lam_c[flat, 0])
    assert np.array_equal(lam_c, ref[0])
    # K = C_uρ diag(1/λ) is ill-conditioned where λ was floored (ũ, gs, Σ cancel huge terms in
    # both): those rows are compared on mp only. Elsewhere the two differ by the rounding of
    # qᵀCq amplified by λ_max/λ_min (up to 1e6 here): 1e-11 of the row's largest entry (mp: 1e-14).
    good = np.ones(400, bool)
    good[flat] = False
    for k, (g, r) in enumerate(zip(got, ref[1:], strict=True)):
        rows = slice(None) if k == 0 else good
        g, r = g[rows], r[rows]
        scale = np.max(np.abs(r).reshape(r.shape[0], -1), axis=1).reshape((-1,) + (1,) * (r.ndim - 1))
        assert np.all(np.abs(g - r) <= (1e-14 if k == 0 else 1e-11) * scale)


@compiled
def test_a_wrong_sum_would_be_seen():
    """The comparison above can fail: the numpy sum on half the ϕ weight is far off."""
    rng = np.random.default_rng(5)
    rho, u, cov, hbr = _random_states(rng, 50, "thin")
    got, ref = _both(lambda: sphere_rate(rho, u, cov, hbr, (18, 20)))
    _close(got, ref)
    with pytest.raises(AssertionError):
        _close(got, ref * (1 + 1e-11))


@pytest.fixture(scope="module")
def fixtures():
    return fixture_events()


def _same_results(got, ref):
    assert len(got) == len(ref)
    for a, b in zip(got, ref, strict=True):
        assert type(a) is type(b)
        if isinstance(b, Exception):
            continue
        assert a.nc == pytest.approx(b.nc, rel=1e-12, abs=1e-300)
        assert a.pc == pytest.approx(b.pc, rel=1e-12, abs=1e-300)
        assert a.n_rate_evals == b.n_rate_evals
        assert np.allclose(a.window, b.window, rtol=1e-12, atol=0)
        _close(np.asarray(a.rate), np.asarray(b.rate))


@compiled
def test_fixture_events(fixtures):
    names, ev = fixtures
    got, ref = _both_results(lambda: nc3d_many(*(ev[k] for k in KEYS)))
    _same_results(got, ref)
    one, one_ref = _both_results(lambda: [nc3d(*(ev[k][i] for k in KEYS))
                                          for i in range(len(names))])
    _same_results(one, one_ref)


def _both_results(fn):
    got = fn()
    with mod.numpy_kernel():
        ref = fn()
    return got, ref


@compiled
def test_perturbed_mix():
    names, ev = event_mix(3 * 14, seed=77)
    got, ref = _both_results(lambda: nc3d_many(*(ev[k] for k in KEYS)))
    _same_results(got, ref)


_CHILD = """
import json, sys
import numpy as np
import rmm.risk.nc3d as m
assert m.kernel() == "numpy"
KEYS = ("r1", "v1", "c1", "r2", "v2", "c2", "hbr")
ev = {k: np.array(v) for k, v in json.load(sys.stdin).items()}
res = m.nc3d_many(*(ev[k] for k in KEYS))
print(json.dumps([[r.nc, r.pc, r.n_rate_evals] for r in res]))
"""


@compiled
def test_against_rmm_pure_python(fixtures):
    """nc3d_many in a process where RMM_PURE_PYTHON=1 chose numpy at import."""
    names, ev = fixtures
    env = dict(os.environ, RMM_PURE_PYTHON="1")
    data = json.dumps({k: ev[k].tolist() for k in KEYS})
    out = subprocess.run([sys.executable, "-c", _CHILD], input=data, env=env, text=True,
                         capture_output=True, check=True, cwd=Path(__file__).parent).stdout
    pure = json.loads(out)
    got = nc3d_many(*(ev[k] for k in KEYS))
    assert len(got) == len(pure) == len(names)
    for a, (nc, pc, evals) in zip(got, pure, strict=True):
        assert a.nc == pytest.approx(nc, rel=1e-12, abs=1e-300)
        assert a.pc == pytest.approx(pc, rel=1e-12, abs=1e-300)
        assert a.n_rate_evals == evals
