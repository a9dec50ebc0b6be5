"""rmm.risk._ndtr (math.erfc for small arrays) against scipy.special.ndtr / log_ndtr."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from rmm.risk import _ndtr

T = np.concatenate([np.linspace(-60.0, 12.0, 20001), -np.logspace(-8, 3, 2000),
                    np.logspace(-8, 1.5, 2000), [0.0, -0.0]])


def _rel(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


def test_ndtr_small_path_matches_scipy():
    a, b = _ndtr.ndtr(T), special.ndtr(T)
    ok = b > 0
    assert np.all(a[~ok] < 1e-300)  # underflow (scipy gives 0, erfc may give a subnormal)
    # the rounding of t/sqrt(2) is amplified by 2x^2 in erfc: ~1e-13 relative at t = -37
    assert np.max(_rel(a[ok], b[ok])) < 1e-12
    mid = ok & (np.abs(T) < 10)
    assert np.max(_rel(a[mid], b[mid])) < 1e-13


def test_log_ndtr_small_path_matches_scipy_including_tails():
    t = np.concatenate([T, -np.logspace(1.5, 8, 500)])
    a, b = _ndtr.log_ndtr(t), special.log_ndtr(t)
    assert np.all(np.isfinite(a))
    assert np.max(_rel(a, b)) < 1e-12


def test_special_values_and_shapes():
    assert _ndtr.ndtr(np.array([-np.inf, np.inf])).tolist() == [0.0, 1.0]
    assert np.isnan(_ndtr.ndtr(np.nan))
    assert _ndtr.log_ndtr(np.array(-np.inf)) == -np.inf
    assert _ndtr.ndtr(0.0) == pytest.approx(0.5, abs=0)
    x = np.linspace(-5, 5, 12).reshape(3, 4)
    assert _ndtr.ndtr(x).shape == (3, 4) and _ndtr.log_ndtr(x).shape == (3, 4)


def test_large_arrays_take_the_scipy_path():
    t = np.linspace(-40, 10, _ndtr.SMALL + 1)
    np.testing.assert_array_equal(_ndtr.ndtr(t), special.ndtr(t))
    np.testing.assert_array_equal(_ndtr.log_ndtr(t), special.log_ndtr(t))


def test_erfcinv_matches_scipy():
    """The scalar erfcinv of the window tolerances (nc3d's γ = 1e-16 and γ_dur = 1e-6) and a
    sweep over (0, 2): within 1e-13 absolute of scipy.special.erfcinv, 1e-14 relative where
    |x| > 0.1."""
    from rmm.risk._ndtr import erfcinv

    ys = np.concatenate([np.logspace(-300, -1, 300), np.linspace(0.01, 1.99, 199),
                         2.0 - np.logspace(-15, -1, 30), [1e-16, 1e-6, 1.0]])
    for y in ys:
        ref = float(special.erfcinv(y))
        got = erfcinv(float(y))
        assert abs(got - ref) <= max(1e-13, 1e-14 * abs(ref)), (y, got, ref)
    assert erfcinv(0.0) == np.inf and erfcinv(2.0) == -np.inf and np.isnan(erfcinv(3.0))
