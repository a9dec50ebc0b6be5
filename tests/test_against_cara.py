"""rmm.risk.nc3d (curvilinear 3-D Nc) against NASA CARA's Pc3D_Hall: CARA's own expected values
(CARA note /work/shared/research/curvilinear-nc.md §7; the inputs are in tests/data/cara, see its
README: NASA Open Source Agreement 1.3).

Inputs are built as CARA's tests build them: EME2000 states of the CDM as inertial, the RTN
covariance rotated to inertial by diag(R, R), R = [r̂, î, ĉ] of the CDM's own state
(rmm.geometry.frames.cov_rtn_to_inertial); CDMs read leniently (CARA labels velocities [m]).
Expected values and tolerances are CARA's (unit tests and A09TestCases_01_12_Distributed.csv)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rmm.cdm import read_cdm
from rmm.geometry.frames import cov_rtn_to_inertial, pair_in_inertial
from rmm.risk.nc3d import nc3d
from support.cdm_paths import SAMPLES

ALFANO = json.loads((SAMPLES / "cara-alfano2009.json").read_text())["cases"]

# §7.1: CARA's Pc3D_Hall for the Alfano 2009 cases (forced windows: Neph = 1000,
# Tmin_initial = Tmin_limit = -T_L, Tmax_initial = Tmax_limit = +T_L), tolerance 1e-3 relative
PC3D_ALFANO = {
    1: 2.1680836276e-01, 2: 1.5567748968e-02, 3: 1.0033642320e-01, 4: 7.3640419383e-02,
    5: 4.4489813350e-02, 6: 4.3331309702e-03, 7: 1.6184123020e-04, 8: 3.5250174961e-02,
    9: 2.7983426149e-01, 10: 3.6406379645e-01, 11: 2.4407488450e-03, 12: 2.4415473580e-03,
}
REL_ALFANO = 1e-3
# §7.1: the AlfanoTestCase CDMs round the states: the same values at 1e-2
REL_ALFANO_CDM = 1e-2
# §7.2: OmitronTestCase_Test08_3DNc, HBR 20 m, default parameters: 1.9271201e-05, rel 1e-3
PC3D_TEST08, REL_TEST08 = 1.9271201e-05, 1e-3
# §7.2: OmitronTestCase_Test07_NonPDCovariance, HBR 20 m: Pc 0 and Nc 0, abs 1e-10
ABS_TEST07 = 1e-10
# §7.1 testOutputStruct: AlfanoTestCase07.cdm, HBR 10, default parameters: Nc = Pc = 1.61462e-4
# (Alfano's Monte Carlo), rel 5e-3
NC_ALFANO07_DEFAULT, REL_ALFANO07_DEFAULT = 1.61462e-4, 5e-3


def cdm_states(name):
    """(r1, v1, C1, r2, v2, C2) inertial [m, m/s, m², ...] from a CARA sample CDM."""
    cdm = read_cdm(SAMPLES / name, lenient=True).cdm
    o1, o2 = cdm.object1, cdm.object2
    r1, v1, r2, v2 = pair_in_inertial(o1.data.state, o1.metadata.ref_frame, o2.data.state,
                                      o2.metadata.ref_frame)
    c1 = cov_rtn_to_inertial(o1.data.covariance_rtn, r1, v1)
    c2 = cov_rtn_to_inertial(o2.data.covariance_rtn, r2, v2)
    return r1, v1, c1, r2, v2, c2


def forced(t_l):
    return dict(window=(-t_l, t_l), limits=(-t_l, t_l), n_eph=1000)


def test_expected_values_match_the_json():
    """The table above is the one the JSON carries (CARA's csv), to 10 digits."""
    for c in ALFANO:
        assert PC3D_ALFANO[c["case"]] == pytest.approx(c["expected"]["pc3d_hall"], rel=1e-10)


@pytest.mark.parametrize("case", ALFANO, ids=lambda c: f"case{c['case']:02d}")
def test_alfano2009_forced_window(case):
    res = nc3d(case["r1_m"], case["v1_mps"], case["C1_eci_m2"], case["r2_m"], case["v2_mps"],
               case["C2_eci_m2"], case["hbr_m"], **forced(case["window_limit_s"]))
    assert res.converged, res.reason
    assert res.pc == pytest.approx(PC3D_ALFANO[case["case"]], rel=REL_ALFANO)
    assert res.t_a == -case["window_limit_s"] and res.t_b == case["window_limit_s"]


@pytest.mark.parametrize("k", range(1, 12), ids=lambda k: f"AlfanoTestCase{k:02d}")
def test_alfano_cdm_forced_window(k):
    case = ALFANO[k - 1]
    res = nc3d(*cdm_states(f"AlfanoTestCase{k:02d}.cdm"), case["hbr_m"],
               **forced(case["window_limit_s"]))
    assert res.converged, res.reason
    assert res.pc == pytest.approx(PC3D_ALFANO[k], rel=REL_ALFANO_CDM)


def test_omitron_test08_default():
    """The case where the 3-D Nc is 1e15 times the 2-D Pc (66.8 m/s, σ_T 4.1 km)."""
    res = nc3d(*cdm_states("OmitronTestCase_Test08_3DNc.cdm"), 20.0)
    assert res.converged, res.reason
    assert res.pc == pytest.approx(PC3D_TEST08, rel=REL_TEST08)
    assert res.nc == res.pc
    # what an analyst checks: the peak lies in the conjunction interval, inside the segment
    assert res.t_a < res.t_a_conj <= res.t_peak <= res.t_b_conj < res.t_b
    assert res.pop_failures == 0 and res.pop_iter_max <= 10
    assert res.avg_leb_numb > 58.1          # CARA's 3D-Nc 'inaccurate' indicator does not fire


def test_omitron_test07_non_pd_covariance():
    res = nc3d(*cdm_states("OmitronTestCase_Test07_NonPDCovariance.cdm"), 20.0)
    assert res.converged, res.reason
    assert res.pc == pytest.approx(0.0, abs=ABS_TEST07)
    assert res.nc == pytest.approx(0.0, abs=ABS_TEST07)


def test_alfano_cdm07_default():
    res = nc3d(*cdm_states("AlfanoTestCase07.cdm"), 10.0)
    assert res.converged, res.reason
    assert res.nc == pytest.approx(NC_ALFANO07_DEFAULT, rel=REL_ALFANO07_DEFAULT)
    assert res.pc == res.nc
    assert res.tau0 < res.t_peak < res.tau1
    assert np.isfinite(res.nc_small_hbr)
