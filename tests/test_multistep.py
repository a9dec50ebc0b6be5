"""rmm.risk.multistep, the decision of `rmm assess` (CARA's PcMultiStep and the brief's rule), on
numbers: every branch of the gates, the 3-D window and indicators, the Monte Carlo question,
`confirms`, `recommend` and the raise rule; and the invariant that no recommendation goes below
an alert that the 2-D Pc and the Monte Carlo both raise."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rmm.config import Settings
from rmm.risk.multistep import (
    MAX_POSITION_VARIANCE,
    Cutoffs,
    Evidence,
    McEvidence,
    Scale,
    confirms,
    differ,
    huge_position_variance,
    montecarlo_question,
    nc3d_indicators,
    nc3d_window,
    recommend,
    zero_velocity_covariance,
)

SCALE = Scale.from_risk(Settings().risk)      # RED >= 1e-4, YELLOW >= 1e-5, GREEN; alert 1e-5
CUT = Cutoffs()


def mc(estimate, lo, hi, hits=400, trials=None, covers=True, capped=False):
    trials = trials or (int(hits / estimate) if estimate > 0 else 10_000_000)
    return McEvidence(estimate, lo, hi, hits, trials, covers=covers, capped=capped)


# ----------------------------------------------------------------------------- scale and cut-offs


def test_scale_ranks_levels_and_alert():
    assert [SCALE.name(x) for x in (0.0, 9.99e-6, 1e-5, 5e-5, 1e-4, 1.0)] == [
        "GREEN", "GREEN", "YELLOW", "YELLOW", "RED", "RED"]
    assert SCALE.rank(0.0) == 0 and SCALE.rank(1e-5) == 1 and SCALE.rank(1e-4) == 2
    assert SCALE.alert(1e-5) and not SCALE.alert(9.9e-6)


def test_cutoffs_are_pcmultistep_defaults_and_config_carries_them():
    assert (CUT.usage_extended, CUT.usage_offset, CUT.usage_inaccurate) == (0.02, 0.01, 0.02)
    assert (CUT.nc3d_extended, CUT.nc3d_offset, CUT.nc3d_inaccurate) == (0.5, 0.75, 0.01)
    assert CUT.nc3d_inaccurate_min_nc == 1e-15
    assert Cutoffs.from_settings(Settings().validity) == CUT


# ----------------------------------------------------------------------------- step 1


def test_huge_position_variance_gate():
    c = np.diag([1.0, MAX_POSITION_VARIANCE * 0.999, 1.0, 1, 1, 1])
    assert not huge_position_variance(c)
    c[1, 1] = MAX_POSITION_VARIANCE
    assert huge_position_variance(c)
    assert MAX_POSITION_VARIANCE == pytest.approx((0.99 * 10 * 6378135.0) ** 2)


def test_zero_velocity_covariance_gate():
    c = np.diag([100.0, 1e4, 25.0, 1e-2, 1e-4, 1e-4])
    assert "position-velocity" in zero_velocity_covariance(c)   # diagonal: no coupling at all
    c[3, 1] = c[1, 3] = -0.5                              # a correlated one passes
    assert zero_velocity_covariance(c) is None
    d = c.copy()
    d[3:, 3:] = 0.0
    assert "velocity variances" in zero_velocity_covariance(d)
    f = np.diag([100.0, 1e4, 25.0, 0.0, 0.0, 0.0])
    assert "velocity variances" in zero_velocity_covariance(f)


def test_zero_position_velocity_block():
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([100.0, 1e4, 25.0])
    c[3:, 3:] = np.diag([1e-2, 1e-4, 1e-4])
    c[3, 4] = c[4, 3] = 1e-5                              # velocity block only, no pos-vel terms
    assert "position-velocity" in zero_velocity_covariance(c)


# ----------------------------------------------------------------------------- step 4


@pytest.mark.parametrize("fired, converged, expected", [
    ((), True, None), (("inaccurate",), True, None), (("npd_combined",), True, None),
    (("extended",), True, "segment"), (("offset", "inaccurate"), True, "segment"),
    ((), False, "segment")])
def test_nc3d_window(fired, converged, expected):
    assert nc3d_window(fired, converged) == expected


def test_nc3d_indicators_values_and_cutoffs():
    v, fired = nc3d_indicators(-10.0, 10.0, -1000.0, 1000.0, 2900.0, 1e-4)
    assert v == {"extended": pytest.approx(0.01), "offset": pytest.approx(0.01),
                 "inaccurate": 0.0} and fired == []
    v, fired = nc3d_indicators(-600.0, 500.0, -1000.0, 1000.0, 2900.0, 1e-4)
    assert v["extended"] == pytest.approx(0.55) and fired == ["extended"]
    v, fired = nc3d_indicators(-100.0, 800.0, -1000.0, 1000.0, 2900.0, 1e-4)
    assert v["offset"] == pytest.approx(0.8) and fired == ["offset"]
    v, fired = nc3d_indicators(-1.0, 1.0, -1000.0, 1000.0, 57.0, 1e-4)
    assert v["inaccurate"] == pytest.approx((58.1 - 57.0) / 58.1) and fired == ["inaccurate"]
    # waived for a negligible Nc
    assert nc3d_indicators(-1.0, 1.0, -1000.0, 1000.0, 10.0, 1e-16)[1] == []
    # Nc = 0: no conjunction interval, nothing to measure, nothing fires
    v, fired = nc3d_indicators(math.nan, math.nan, -1000.0, 1000.0, math.nan, 0.0)
    assert v == {"extended": None, "offset": None, "inaccurate": None} and fired == []


# ----------------------------------------------------------------------------- step 5


def test_differ():
    assert differ(1e-5, 1.01e-3) and not differ(1e-5, 0.99e-3)
    assert differ(0.0, 1e-6)                              # zero against a value above the floor
    assert not differ(1e-30, 1e-12)                       # both negligible


def test_confirms():
    m = mc(5e-5, 4.5e-5, 5.5e-5)
    assert confirms(m, 5e-5, SCALE) and confirms(m, 4.6e-5, SCALE)
    assert not confirms(m, 4e-5, SCALE) and not confirms(m, None, SCALE)
    assert not confirms(None, 5e-5, SCALE)
    assert not confirms(mc(5e-5, 4.5e-5, 5.5e-5, covers=False), 5e-5, SCALE)
    # in the interval, but across a level boundary from the estimate: the level is not confirmed
    m = mc(1.05e-5, 0.95e-5, 1.15e-5)
    assert confirms(m, 1.1e-5, SCALE) and not confirms(m, 0.97e-5, SCALE)
    # no trials: nothing is confirmed
    assert not confirms(McEvidence(0.0, 0.0, 1.0, 0, 0), 0.5, SCALE)


def test_gate_keeps_the_2d_pc():
    r = recommend(Evidence(3e-4, None, gate="OBJECT2 velocity variances all zero"), SCALE)
    assert (r.value, r.method) == (3e-4, "foster") and "velocity variances" in r.reason
    assert montecarlo_question(Evidence(3e-4, None, gate="x"), SCALE) is None


def test_switched_off_keeps_the_2d_pc():
    r = recommend(Evidence(3e-4, None), SCALE)
    assert (r.value, r.method) == (3e-4, "foster") and "switched off" in r.reason
    assert montecarlo_question(Evidence(3e-4, None), SCALE) is None


def test_short_term_valid_keeps_the_2d_pc():
    e = Evidence(2e-6, True, pc3d=5e-4)                   # a 3-D value is ignored when valid
    assert montecarlo_question(e, SCALE) is None
    r = recommend(e, SCALE)
    assert (r.value, r.method) == (2e-6, "foster") and r.warnings == []


def test_no_converged_3d_keeps_the_2d_pc_unvalidated_and_asks_the_monte_carlo():
    e = Evidence(2e-6, False)
    assert montecarlo_question(e, SCALE) == "no converged 3-D Nc"
    r = recommend(e, SCALE)
    assert (r.value, r.method) == (2e-6, "foster_unvalidated") and r.warnings
    # a Monte Carlo consistent with it (or lower) changes nothing: one method cannot lower it
    r = recommend(Evidence(2e-6, False, mc=mc(1e-7, 1e-8, 5e-6, hits=3)), SCALE)
    assert (r.value, r.method) == (2e-6, "foster_unvalidated")
    # a Monte Carlo clearly above it, at a higher level, raises it
    r = recommend(Evidence(2e-6, False, mc=mc(3e-5, 2.7e-5, 3.3e-5)), SCALE)
    assert (r.value, r.method) == (3e-5, "montecarlo") and any("raised" in w for w in r.warnings)


def test_3d_at_the_same_or_higher_level_is_recommended():
    for pc2d, pc3d in ((2e-5, 5e-5), (5e-5, 2e-5), (2e-5, 2e-4), (1e-7, 2e-6)):
        e = Evidence(pc2d, False, pc3d=pc3d)
        assert montecarlo_question(e, SCALE) is None, (pc2d, pc3d)
        r = recommend(e, SCALE)
        assert (r.value, r.method) == (pc3d, "nc3d") and r.warnings == []


@pytest.mark.parametrize("pc2d, pc3d, words", [
    (2e-4, 5e-5, "lower the risk level"),                 # RED -> YELLOW
    (2e-5, 5e-6, "clear the alert"),                      # YELLOW (alert) -> GREEN
    (1e-8, 5e-6, "differ by more than 100x"),             # higher, but > 100x apart
    (2e-7, 1e-9, "differ by more than 100x"),             # both GREEN, > 100x apart
    (0.0, 5e-9, "differ by more than 100x")])
def test_montecarlo_question(pc2d, pc3d, words):
    assert words in montecarlo_question(Evidence(pc2d, False, pc3d=pc3d), SCALE)


def test_3d_violations_ask_the_monte_carlo():
    e = Evidence(2e-5, False, pc3d=3e-5, nc3d_fired=("extended",))
    assert "own indicators" in montecarlo_question(e, SCALE)


def test_no_monte_carlo_the_larger_value_and_a_warning():
    r = recommend(Evidence(2e-4, False, pc3d=5e-5), SCALE)
    assert (r.value, r.method) == (2e-4, "foster") and r.warnings
    r = recommend(Evidence(1e-8, False, pc3d=5e-6), SCALE)
    assert (r.value, r.method) == (5e-6, "nc3d") and r.warnings


def test_monte_carlo_confirms_the_3d_and_excludes_the_2d():
    r = recommend(Evidence(2e-4, False, pc3d=5e-5, mc=mc(5.1e-5, 4.6e-5, 5.6e-5)), SCALE)
    assert (r.value, r.method) == (5e-5, "nc3d") and "confirmed" in r.reason
    assert r.warnings == []


def test_monte_carlo_confirms_the_2d_and_excludes_the_3d():
    r = recommend(Evidence(5e-5, False, pc3d=1e-9, mc=mc(5.1e-5, 4.6e-5, 5.6e-5)), SCALE)
    assert (r.value, r.method) == (5e-5, "foster") and "excludes the 3-D" in r.reason


def test_monte_carlo_confirms_both():
    r = recommend(Evidence(5.3e-5, False, pc3d=5e-5, nc3d_fired=("offset",),
                           mc=mc(5.1e-5, 4.6e-5, 5.6e-5)), SCALE)
    assert (r.value, r.method) == (5.3e-5, "foster") and "both confirmed" in r.reason


def test_monte_carlo_with_no_hits_excludes_what_its_interval_excludes():
    # 0 hits in 1e7: 95 % 0 .. 3.7e-7 confirms a GREEN 3-D Nc and excludes a YELLOW 2-D Pc
    m = mc(0.0, 0.0, 3.7e-7, hits=0, trials=10_000_000, capped=True)
    r = recommend(Evidence(2e-5, False, pc3d=1e-8, mc=m), SCALE)
    assert (r.value, r.method) == (1e-8, "nc3d") and r.warnings == []


def test_monte_carlo_too_few_hits_cannot_decide():
    # 0 hits in 1e5 (capped): 95 % 0 .. 3.7e-5 holds both values: it cannot tell them apart
    m = mc(0.0, 0.0, 3.7e-5, hits=0, trials=100_000, capped=True)
    r = recommend(Evidence(2e-5, False, pc3d=1e-8, mc=m), SCALE)
    assert (r.value, r.method) == (2e-5, "foster") and "cannot tell them apart" in r.reason
    assert r.warnings and "capped" in r.warnings[0]
    # both GREEN and both inside: confirmed both, the larger one
    r = recommend(Evidence(2e-7, False, pc3d=1e-10, mc=m), SCALE)
    assert (r.value, r.method) == (2e-7, "foster") and "both confirmed" in r.reason


def test_monte_carlo_confirms_neither_takes_the_largest():
    r = recommend(Evidence(2e-4, False, pc3d=5e-6, mc=mc(3e-3, 2.8e-3, 3.2e-3)), SCALE)
    assert (r.value, r.method) == (3e-3, "montecarlo") and "confirms neither" in r.reason
    r = recommend(Evidence(2e-4, False, pc3d=5e-6, mc=mc(5e-5, 4.5e-5, 5.5e-5)), SCALE)
    assert (r.value, r.method) == (2e-4, "foster")


def test_window_that_missed_encounters_decides_nothing():
    m = mc(5.1e-5, 4.6e-5, 5.6e-5, covers=False)
    r = recommend(Evidence(2e-4, False, pc3d=5e-5, mc=m), SCALE)
    assert (r.value, r.method) == (2e-4, "foster") and "missed" in r.reason


def test_no_2d_pc():
    assert recommend(Evidence(None, False, pc3d=3e-5), SCALE).method == "nc3d"
    assert montecarlo_question(Evidence(None, False, pc3d=3e-5), SCALE) is None
    assert montecarlo_question(Evidence(None, False), SCALE) == "no converged 3-D Nc"
    r = recommend(Evidence(None, False, mc=mc(2e-5, 1.8e-5, 2.2e-5)), SCALE)
    assert (r.value, r.method) == (2e-5, "montecarlo")
    assert recommend(Evidence(None, False), SCALE).value is None


def test_forced_monte_carlo_raises_a_valid_2d_pc_only_above_its_level():
    e = Evidence(2e-6, True, mc=mc(2.5e-6, 2.0e-6, 3.0e-6))
    assert recommend(e, SCALE).method == "foster"         # lo above it, but the same level
    e = Evidence(2e-6, True, mc=mc(2e-5, 1.8e-5, 2.2e-5))
    assert recommend(e, SCALE).method == "montecarlo"


# ----------------------------------------------------------------------------- the invariant


GRID = [0.0, 1e-12, 1e-9, 3e-7, 5e-6, 9.5e-6, 1e-5, 1.2e-5, 5e-5, 9.9e-5, 1.1e-4, 3e-3, 1.0]


def _mcs():
    for est in GRID:
        for rel in (0.02, 0.15, 0.6):
            lo, hi = max(0.0, est * (1 - rel)), min(1.0, est * (1 + rel) + 3.7e-7)
            for covers in (True, False):
                yield mc(est, lo, hi, hits=400, trials=10_000_000, covers=covers)
    yield None


def test_an_alert_the_2d_pc_and_the_monte_carlo_both_raise_is_never_cleared():
    """Over a grid of 2-D, 3-D, Monte Carlo values and flags: whenever the 2-D Pc and the Monte
    Carlo estimate are both at or above the alert threshold, the recommendation alerts; and the
    recommended value is never below the 2-D Pc's level unless a Monte Carlo supports it."""
    n = 0
    for pc2d, pc3d, m, fired, valid in itertools.product(
            GRID, GRID + [None], list(_mcs()), ((), ("offset",)), (False, True)):
        e = Evidence(pc2d, valid, pc3d=pc3d, nc3d_fired=fired, mc=m)
        r = recommend(e, SCALE)
        n += 1
        assert r.value is not None
        if m is not None and SCALE.alert(pc2d) and SCALE.alert(m.estimate):
            assert SCALE.alert(r.value), (e, r)
        if SCALE.rank(r.value) < SCALE.rank(pc2d):        # lowered: a Monte Carlo supports it
            assert m is not None and confirms(m, r.value, SCALE), (e, r)
    assert n > 10_000
