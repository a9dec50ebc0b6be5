"""The equinoctial Monte Carlo against NASA CARA's own Monte Carlo results (CARA note §7,
/work/shared/research/curvilinear-nc.md; files in tests/data/cara, see its README).

CARA's expectations checked here:

* Pc_MC_Kep2body unit tests (equinoctial two-body MC), tolerance rel 0.1:
  AlfanoTestCase05.cdm, HBR 10 m, window forced to ±1420 s → 0.044498913;
  AlfanoTestCase06.cdm, same → 0.0043005.
* The same MC on the Omitron sample CDMs (window: Coppola bounds, γ = 1e-16, of the TCA relative
  state; CARA caps it at 5 % of the primary's period, which none of these reaches), rel 0.1:
  Test01_HighPc HBR 20 → 0.420; Test02_MaxRadialSigma HBR 100 → 3.0216e-3;
  Test03_MaxIntrackSigma HBR 100 → 2.6516e-3; Test04_MaxCrossTrackSigma HBR 100 → 2.4989e-3;
  Test05_MinMiss HBR 20 → 1.70e-3; Test06_MinRelVel (1.2 cm/s) HBR 20, raw Coppola window →
  0.240983606557377. Test01–04 have no velocity covariance.
* Alfano (2009) cases 1–12 (cara-alfano2009.json, TCA states and covariances of the xls files):
  CARA's 1e8-trial two-body MC over the forced window ±T_L; CARA's value must lie in our 99.9 %
  Clopper–Pearson interval (CARA's own 95 % interval is ~100x narrower than ours).

CARA's unit tests force the window and the encounter segment (Tmin_limit = Tmin_initial), so the
window is passed as both `window` and `limits` (no widening beyond it). CARA's Pc_att leaves the
samples already in contact at the window start out; Alfano's own MC counted them (case 9:
0.2798 vs 0.3651), which `estimate_with_start` reproduces.

CDM states are EME2000; the RTN covariances are rotated to it with each object's own CDM state
(rmm.geometry.frames.cov_rtn_to_inertial), as CARA does. Sample counts give >= ~1000 hits where the
tolerance is rel 0.1 (so 0.1 is >= 3 standard deviations of our estimate)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rmm.geometry.kepler import orbit_period
from rmm.risk.montecarlo import clopper_pearson, coppola_bounds, montecarlo_pc
from support.mc_reference import CARA, cara_case

KEP2BODY = [  # (file, HBR, window, expected, samples)
    ("AlfanoTestCase05.cdm", 10.0, (-1420.0, 1420.0), 0.044498913, 120_000),
    ("AlfanoTestCase06.cdm", 10.0, (-1420.0, 1420.0), 0.0043005, 300_000),
]
OMITRON = [  # (file, HBR, expected, samples, raw Coppola window)
    ("OmitronTestCase_Test01_HighPc.cdm", 20.0, 0.420, 20_000, False),
    ("OmitronTestCase_Test02_MaxRadialSigma.cdm", 100.0, 3.0216e-3, 500_000, False),
    ("OmitronTestCase_Test03_MaxIntrackSigma.cdm", 100.0, 2.6516e-3, 500_000, False),
    ("OmitronTestCase_Test04_MaxCrossTrackSigma.cdm", 100.0, 2.4989e-3, 500_000, False),
    ("OmitronTestCase_Test05_MinMiss.cdm", 20.0, 1.70e-3, 2_000_000, False),
    ("OmitronTestCase_Test06_MinRelVel.cdm", 20.0, 0.240983606557377, 20_000, True),
]
A09_SAMPLES = {1: 50_000, 2: 50_000, 3: 50_000, 4: 50_000, 5: 100_000, 6: 100_000, 7: 300_000,
               8: 100_000, 9: 30_000, 10: 20_000, 11: 100_000, 12: 100_000}


def alfano2009_cases():
    return json.loads((CARA / "cara-alfano2009.json").read_text())["cases"]


@pytest.mark.parametrize("name, hbr, window, expected, n", KEP2BODY, ids=[k[0] for k in KEP2BODY])
def test_pc_mc_kep2body_alfano_cdm(name, hbr, window, expected, n):
    res = montecarlo_pc(*cara_case(name), hbr=hbr, window=window, limits=window, n_samples=n,
                        seed=2018)
    assert res.window == window and res.invalid_samples == 0
    assert res.hits >= 900
    assert res.estimate == pytest.approx(expected, rel=0.1), (res.estimate, res.ci95)


@pytest.mark.parametrize("name, hbr, expected, n, raw", OMITRON, ids=[k[0].split("_")[1] for k in OMITRON])
def test_pc_mc_omitron_cdm(name, hbr, expected, n, raw):
    case = cara_case(name)
    window = coppola_bounds(*case, hbr)
    period = float(orbit_period(case[0], case[1]))
    assert raw or window[1] - window[0] < 0.05 * period      # CARA's 5 % cap not reached
    res = montecarlo_pc(*case, hbr=hbr, window=window, n_samples=n, seed=2023)
    assert res.hits >= 900 and res.invalid_samples == 0
    assert res.estimate == pytest.approx(expected, rel=0.1), (res.estimate, res.ci95)
    if not raw:       # fast encounters: every within-HBR closest approach is inside the window
        assert res.window_covers and res.contact_at_start == 0


@pytest.mark.parametrize("case", range(1, 13))
def test_alfano2009_cara_mc_inside_our_interval(case):
    c = alfano2009_cases()[case - 1]
    assert c["case"] == case
    e = c["expected"]
    args = [np.array(c[k], float) for k in ("r1_m", "v1_mps", "C1_eci_m2", "r2_m", "v2_mps",
                                            "C2_eci_m2")]
    w = (-float(c["window_limit_s"]), float(c["window_limit_s"]))
    res = montecarlo_pc(*args, hbr=c["hbr_m"], window=w, limits=w, n_samples=A09_SAMPLES[case],
                        seed=2009)
    lo, hi = clopper_pearson(res.hits, res.trials, 0.999)
    assert lo <= e["pc_mc"] <= hi, (res.estimate, (lo, hi), e["pc_mc"])
    lo95, hi95 = res.ci95
    assert lo95 < e["pc_mc_ci95"][1] * 1.5 and hi95 > e["pc_mc_ci95"][0] / 1.5
    if case == 9:     # Alfano's own MC counted the pairs in contact at the window start
        assert res.contact_at_start > 0.05 * res.trials
        n = res.trials
        lo_s, hi_s = clopper_pearson(res.hits + res.contact_at_start, n, 0.999)
        assert lo_s <= e["pc_mc_alfano2009_1e8"] <= hi_s
