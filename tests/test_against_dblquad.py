"""foster vs an independent nested adaptive quadrature of the plain 2-D Gaussian density over the
disk (tests/pc2d_reference.py): scipy.integrate.quad inside quad, in principal axes obtained in
60-digit Decimal arithmetic, with break points, evaluated in BOTH integration orders; the two orders
must agree before the reference is trusted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmm.risk.pc2d import foster
from support.pc2d_reference import reference_pc

TOL = 1e-8  # required worst relative error
REF_AGREE = 1e-9  # the two integration orders must agree this well


def _rot(s1, s2, ang):
    c, s = math.cos(ang), math.sin(ang)
    u = np.array([[c, -s], [s, c]])
    cov = u @ np.diag([s1 * s1, s2 * s2]) @ u.T
    # exactly symmetric float matrix: for thin ellipses the small eigenvalue is so ill-conditioned
    # that the rounding of (c12 + c21)/2 alone would change Pc by ~1e-8
    return 0.5 * (cov + cov.T), u


def _check(cases, label):
    miss = np.array([c[0] for c in cases])
    cov = np.array([c[1] for c in cases])
    hbr = np.array([c[2] for c in cases])
    pc = foster(miss, cov, hbr)  # one vectorised call for the whole set
    worst, where = 0.0, None
    for i, (m, cv, r, name) in enumerate(cases):
        a, b = reference_pc(m, cv, r)
        assert a > 0 and b > 0, name
        assert abs(a - b) <= REF_AGREE * max(a, b), f"reference orders disagree: {name} {a} {b}"
        ref = 0.5 * (a + b)
        err = abs(pc[i] - ref) / ref
        if err > worst:
            worst, where = err, name
    print(f"\n{label}: {len(cases)} cases, worst relative error {worst:.3e} ({where})")
    assert worst <= TOL, (worst, where)
    return worst


def _random_cases(n, seed):
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(n):
        s1 = 10 ** rng.uniform(0, 4)
        s2 = s1 / 10 ** rng.uniform(0, 4)
        r = s2 * 10 ** rng.uniform(-3, 3)
        lm = rng.uniform(0, 10)
        ph = rng.uniform(0, 2 * math.pi)
        cov, u = _rot(s1, s2, rng.uniform(0, math.pi))
        m = u @ np.array([lm * s1 * math.cos(ph), lm * s2 * math.sin(ph)])
        cases.append((m, cov, r, f"random#{i} s1={s1:.3g} s2={s2:.3g} R={r:.3g} l={lm:.2f}"))
    return cases


def _tiny_miss(u, s1, s2, r, direction, target=1e-200):
    """A miss along `direction` (principal frame) whose Pc is about `target` (bisection; any value
    near the target will do, the reference then checks it)."""
    cov = u @ np.diag([s1 * s1, s2 * s2]) @ u.T
    d = np.asarray(direction, float)
    v = u @ (d / np.linalg.norm(d))
    lo, hi = 0.0, r + s1
    while foster(hi * v, cov, r) > target:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if foster(mid * v, cov, r) > target else (lo, mid)
    return lo * v


def _adversarial_cases(angles=(0.0, 0.3), r_over_minor=(1e-3, 1.0, 1e3)):
    cases = []
    for ang in angles:
        for ratio in (1.0, 1e2, 1e4):
            s1 = 100.0
            s2 = s1 / ratio
            rads = {f"{k:g}*s_minor": k * s2 for k in r_over_minor}
            if ratio > 1:
                rads["1e-3*s_major"] = 1e-3 * s1
            for rname, r in rads.items():
                cov, u = _rot(s1, s2, ang)
                misses = {
                    "zero": np.zeros(2),
                    "inside": u @ np.array([0.3 * r, 0.2 * r]),
                    "edge": u @ np.array([0.6 * r, 0.8 * r]),
                    "tiny-major": _tiny_miss(u, s1, s2, r, (1, 0)),
                    "tiny-minor": _tiny_miss(u, s1, s2, r, (0, 1)),
                    "tiny-diag": _tiny_miss(u, s1, s2, r, (1, 1)),
                }
                for mname, m in misses.items():
                    cases.append((m, cov, r, f"ang={ang} ratio={ratio:g} R={rname} miss={mname}"))
    return cases


def test_random_subset():
    _check(_random_cases(60, seed=11), "random (quick)")


def test_adversarial():
    cases = _adversarial_cases()
    assert len(cases) >= 50
    _check(cases, "adversarial")


@pytest.mark.slow
def test_random_sweep():
    _check(_random_cases(500, seed=2024), "random sweep")


@pytest.mark.slow
def test_beyond_domain_huge_disk():
    """HBR = 1e3 sigma_major on a 1e4 thin ellipse (HBR = 1e7 sigma_minor): beyond the stated
    domain; rounding of the miss components (|m| ~ 1e7 sigma_minor) limits any double-precision
    method here, so only the test tolerance is asserted."""
    cases = []
    for ang in (0.0, 0.3):
        cov, u = _rot(100.0, 0.01, ang)
        r = 1e5
        for d in ((1, 0), (0, 1), (1, 1)):
            cases.append((_tiny_miss(u, 100.0, 0.01, r, d), cov, r, f"ang={ang} dir={d}"))
        cases.append((u @ np.array([0.6 * r, 0.8 * r]), cov, r, f"ang={ang} edge"))
    _check(cases, "beyond domain")


def test_series_and_quadrature_agree():
    """The two internal algorithms (positive series with its a-priori order, windowed
    Gauss-Legendre) are independent of each other; where both apply they must agree. Checked on
    many more cases than the nested-quad reference can afford."""
    from rmm.risk.pc2d import _quad, _series

    rng = np.random.default_rng(4)
    n = 20000
    s1 = 10 ** rng.uniform(0, 4, n)
    s2 = s1 / 10 ** rng.uniform(0, 4, n)
    r = s2 * 10 ** rng.uniform(-3, 0.1, n)
    lm = rng.uniform(0, 8, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    mx, my = np.abs(lm * s1 * np.cos(ph)), np.abs(lm * s2 * np.sin(ph))
    # keep cases the largest series order covers (w = u + rho well inside its bound)
    u = 0.5 * r**2 * (1 / s2**2 - 1 / s1**2)
    rho = r * np.hypot(mx / s1**2, my / s2**2)
    keep = u + rho < 4.0
    a = _series(50, s1[keep], s2[keep], mx[keep], my[keep], r[keep])
    b = np.exp(_quad(s1[keep], s2[keep], mx[keep], my[keep], r[keep]))
    rel = np.abs(a / b - 1)
    print(f"\nseries vs quadrature: {keep.sum()} cases, worst relative difference {rel.max():.2e}")
    assert rel.max() < 1e-11
