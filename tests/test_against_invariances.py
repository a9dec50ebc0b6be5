"""foster against exact mathematical invariances of the 2-D Pc integral (no reference numbers):
rotation of the B-plane basis, reflection, common scaling of lengths, monotonicity in HBR and under
shrinking the disk's Gaussian ... each checked on random cases with hypothesis."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rmm.risk import foster

# log10 ranges: sigma_major 1e-1..1e4 m, ratio 1..1e4, HBR 1e-3..1e3 sigma_minor, Mahalanobis 0..9
case = st.tuples(
    st.floats(-1, 4), st.floats(0, 4), st.floats(-3, 3), st.floats(0, 9),
    st.floats(0, 2 * math.pi), st.floats(0, math.pi),
)


def _build(c):
    ls1, lratio, lr, lm, ph, ang = c
    s1 = 10.0**ls1
    s2 = s1 / 10.0**lratio
    r = s2 * 10.0**lr
    ca, sa = math.cos(ang), math.sin(ang)
    u = np.array([[ca, -sa], [sa, ca]])
    cov = u @ np.diag([s1 * s1, s2 * s2]) @ u.T
    cov = 0.5 * (cov + cov.T)
    miss = u @ np.array([lm * s1 * math.cos(ph), lm * s2 * math.sin(ph)])
    return miss, cov, r


def _close(a, b, rel):
    return abs(a - b) <= rel * max(abs(a), abs(b)) or (a == 0 and b == 0)


@settings(max_examples=300, deadline=None)
@given(case, st.floats(0, 2 * math.pi))
def test_rotation_of_the_basis(c, beta):
    miss, cov, r = _build(c)
    p = float(foster(miss, cov, r))
    if p < 1e-280:
        return
    cb, sb = math.cos(beta), math.sin(beta)
    q = np.array([[cb, -sb], [sb, cb]])
    cov2 = q @ cov @ q.T
    cov2 = 0.5 * (cov2 + cov2.T)
    p2 = float(foster(q @ miss, cov2, r))
    # conditioning of the rotated inputs themselves (not of the method): rounding the rotated
    # covariance moves its small eigenvalue by ~eps lam1, i.e. Pc by ~eps (s1/s2)^2 (1 + l^2);
    # rounding the rotated miss moves Pc by ~eps l |m| / s2
    s2 = 10.0 ** (c[0] - c[1])
    cond = 4e-16 * ((10.0 ** c[1]) ** 2 * (1 + c[3] ** 2) + (1 + c[3]) * np.linalg.norm(miss) / s2)
    assert _close(p, p2, max(1e-10, cond)), (p, p2)


@settings(max_examples=200, deadline=None)
@given(case)
def test_reflection(c):
    miss, cov, r = _build(c)
    p = float(foster(miss, cov, r))
    flip = np.array([[1.0, 0.0], [0.0, -1.0]])
    assert _close(p, float(foster(flip @ miss, flip @ cov @ flip, r)), 1e-12)
    assert _close(p, float(foster(-miss, cov, r)), 1e-15)


@settings(max_examples=200, deadline=None)
@given(case, st.integers(-140, 140))
def test_common_scaling_of_lengths(c, ek):
    """Pc(k m, k^2 C, k R) = Pc(m, C, R), also for extreme magnitudes (k = 2^-140 .. 2^140)."""
    miss, cov, r = _build(c)
    k = 2.0**ek  # a power of two: the scaled inputs are exact
    assert _close(float(foster(miss, cov, r)), float(foster(k * miss, k * k * cov, k * r)), 1e-13)


@settings(max_examples=200, deadline=None)
@given(case, st.floats(1e-6, 0.5))
def test_monotone_in_hbr(c, dr):
    miss, cov, r = _build(c)
    p = foster(miss, cov, np.array([r, r * (1 + dr)]))
    assert p[1] >= p[0] * (1 - 1e-12)


def test_axis_aligned_circular_closed_form():
    """Centred circular Gaussian: Pc = 1 - exp(-R^2 / (2 s^2)) exactly (Rayleigh)."""
    s = 3.0
    r = np.logspace(-4, 1.3, 200) * s
    p = foster(np.zeros((200, 2)), np.eye(2) * s * s, r)
    exact = -np.expm1(-0.5 * (r / s) ** 2)
    assert np.max(np.abs(p / exact - 1)) < 1e-12
