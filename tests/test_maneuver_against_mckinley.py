"""McKinley's closed-form trade space (eqs. 5–12) against the Kepler sweep, and the ground-track
model (eqs. 13–14) against the paper's Table 2.

Comparison region, from the paper's assumptions: in-track Δv, circular orbit, a crossing encounter
(high relative speed), and phasing times T of many orbits.  The analytic in-track shift is the
secular CW term −3ẏ0·T only (McKinley eq. 7); the periodic term (4ẏ0/ω)·sin ωT it drops is at most
4/(3ωT) of it, and the radial CW term 2ẏ0/ω·(1 − cos ωT) is ≤ 4/(3ωT)·|secular| as well.  So the
relative error of the analytic miss distance should stay below ~4/(3ωT) plus the neglected
curvature; we require ≤ 4/(3ωT) + 0.5 % for T ≥ 12 orbits (≈ 19 h at 500 km, like the paper's 18
and 36 h cases; bound ≈ 2.3 %), and for |Δv| ≥ 5 mm/s so the shift dominates the original miss.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmm.geometry.kepler import orbit_period
from rmm.maneuver import sweep
from rmm.maneuver.analytic import (
    GroundTrackInputs,
    max_ground_track_error,
    post_maneuver_state,
    trade_space,
)
from support.synthetic import leo_crossing


@pytest.mark.parametrize("crossing_deg", [45.0, 90.0, 135.0])
def test_trade_space_against_kepler_sweep(crossing_deg):
    r1, v1, r2, v2, cov, hbr = leo_crossing(crossing_deg=crossing_deg, miss_rtn=(20.0, 60.0, 0.0))
    p = float(orbit_period(r1, v1))
    omega = 2 * np.pi / p
    ph = np.linspace(12 * p, 20 * p, 41)
    dv = np.concatenate([np.linspace(-0.05, -0.005, 10), np.linspace(0.005, 0.05, 10)])
    s = sweep(r1, v1, r2, v2, cov, hbr, dv, ph)
    ts = trade_space(r1, v1, r2, v2, dv, ph)
    rel = np.abs(ts.miss_distance_m - s.miss_distance_m) / s.miss_distance_m
    bound = 4.0 / (3.0 * omega * ph) + 0.005
    assert np.all(rel <= bound[:, None]), rel.max()
    assert rel.max() < 0.03
    # the periodic term is what is missing: at whole orbits it vanishes (measured ~3e-5)
    whole = np.arange(12, 21) * p
    s2 = sweep(r1, v1, r2, v2, cov, hbr, dv, whole)
    t2 = trade_space(r1, v1, r2, v2, dv, whole)
    assert np.max(np.abs(t2.miss_distance_m - s2.miss_distance_m) / s2.miss_distance_m) < 1e-3


def test_post_maneuver_state_eq8_units():
    """Eq. 8's shift is 3·Δv·T metres along the new velocity *direction*."""
    r, v = np.array([7e6, 0.0, 0.0]), np.array([0.0, 7500.0, 0.0])
    rn, vn = post_maneuver_state(r, v, 0.01, 3600.0)
    assert np.allclose(vn, [0.0, 7500.01, 0.0])
    assert np.allclose(rn - r, [0.0, -108.0, 0.0])


def test_zero_dv_is_the_linear_miss():
    r1, v1, r2, v2, cov, hbr = leo_crossing()
    ts = trade_space(r1, v1, r2, v2, [0.0], [3600.0])
    assert ts.miss_distance_m[0, 0] == pytest.approx(np.linalg.norm(r2 - r1), rel=1e-9)


def test_ground_track_table2():
    """McKinley Table 2: initial error −3.2 km, rate −0.02 km/day; β, ρ in SI as read in
    rmm.maneuver.analytic (0.0223 m²/kg, 1.84e-14 kg/m³), V of a 705 km orbit.  The paper's own
    analytic column is −4.1, −8.0, −21.7 km (propagated −3.8, −7.1, −18.9)."""
    g = GroundTrackInputs(-3200.0, -20.0 / 86400.0, 0.0223, 1.84e-14)
    err, tmax = max_ground_track_error(np.array([0.010, 0.025, 0.050]), 7504.0, g)
    paper = np.array([-4.1e3, -8.0e3, -21.7e3])
    assert np.all(tmax > 0)
    assert np.allclose(err, paper, rtol=0.15)
    assert np.all(np.diff(err) < 0)  # bigger posigrade burns, larger (more negative) excursion


def test_ground_track_no_drag_or_negative_tmax():
    g = GroundTrackInputs(-1000.0, 0.0, 0.0, 0.0)
    err, tmax = max_ground_track_error(np.array([0.01]), 7500.0, g)
    assert err[0] == -1000.0 and tmax[0] == 0.0
    g = GroundTrackInputs(-1000.0, -0.01, 0.02, 1e-13)
    err, tmax = max_ground_track_error(np.array([-0.1]), 7500.0, g)  # retrograde: error rate > 0
    assert tmax[0] == 0.0 and err[0] == -1000.0
