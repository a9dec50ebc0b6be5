"""rmm.risk.usage (CARA's UsageViolationPc2D, CARA note §5.1) against independent computations
and CARA's sample CDMs.

Independent checks: the rectilinear vertex and time-sigma against a direct scipy minimisation
of (r + vt)ᵀA⁻¹(r + vt) and a root-find / finite differences of it; the small-HBR Nc against
rmm.risk.pc2d.foster (Hall: the small-HBR 2-D Nc is the Pc for a short encounter) and the
Lo/Hi limits around it; the refinement loop on analytic Q functions; L against a time quadrature
of the small-HBR curvilinear rate (same POP, no parabola); the limits against CARA's Pc3D.

CARA samples (tests/data/cara) are built as CARA's tests build them: EME2000 states at the CDM's
TCA, RTN covariances rotated with the CDM's own states (rmm.geometry.frames.cov_rtn_to_inertial), read
leniently; HBR from the CDM's "COMMENT HBR", else 20 m (CARA's Omitron tests). CARA's Pc3D
values (CARA note §7.1, §7.2) are the expected values of tests/test_against_cara.py.

Measured on these samples (this file; bench/usage.py prints the whole table):
- OmitronTestCase_Test08_3DNc: L = 36.5, Inaccurate = 1 fires (CARA: 2-D Pc 2.3e-20, 3-D 1.9e-5);
  Nc2DSmallHBR 1.61e-5, [Lo, Hi] = [1.0e-6, 6.9e-5] around CARA's Pc3D 1.93e-5.
- Alfano 01, 02 fire Extended and Offset (Inaccurate 0.014); 04, 09, 10 fire all three.
- Alfano 07 and 03 do not fire Inaccurate (0.0157, 1.7e-5). Alfano 05 and 06 DO fire it (0.041,
  0.027 > 0.02) although CARA's 2-D and 3-D Pc agree to 5e-4 there: the indicator compares
  small-HBR Pcs, and a time quadrature of the curvilinear small-HBR rate gives the same ratio
  (ln 0.0419, −0.0276); at their HBR of 10 m (28 and 0.5 radial sigmas) the finite-HBR Pcs do not
  see the 4 mm curvature shift (05) or the time-varying covariance (06) that the small-HBR ones do.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar
from scipy.spatial.transform import Rotation
from scipy.special import erfcinv

from rmm.cdm import read_cdm
from rmm.errors import CovarianceError, GeometryError
from rmm.geometry.encounter import encounter_geometry, refine_tca
from rmm.geometry.frames import cov_rtn_to_inertial, pair_in_inertial
from rmm.risk.nc3d.pdf import pair_pdf, stack_pairs
from rmm.risk.nc3d.pop import relative_gaussian
from rmm.risk.pc2d import foster
from rmm.risk.usage import (
    INDICATORS,
    UsageCutoffs,
    UsageParams,
    fit_q_function,
    usage_violations,
    usage_violations_many,
)
from support.cdm_paths import ROOT, SAMPLES

MU = 3.986004418e14
LN_KM6 = 6.0 * math.log(1e3)
ALFANO = {c["case"]: c for c in json.loads((SAMPLES / "cara-alfano2009.json").read_text())["cases"]}
# CARA note §7.1/§7.2: CARA's Pc3D_Hall for the sample CDMs (as tests/test_against_cara.py)
PC3D = {f"AlfanoTestCase{k:02d}": ALFANO[k]["expected"]["pc3d_hall"] for k in range(1, 12)}
PC3D["OmitronTestCase_Test08_3DNc"] = 1.9271201e-05
ALL_SAMPLES = sorted(p.stem for p in SAMPLES.glob("*.cdm"))


def cdm_event(path, lenient=True, default_hbr=20.0):
    """(r1, v1, C1, r2, v2, C2, hbr) of a CDM as CARA builds its inputs."""
    cdm = read_cdm(path, lenient=lenient).cdm
    o1, o2 = cdm.object1, cdm.object2
    r1, v1, r2, v2 = pair_in_inertial(o1.data.state, o1.metadata.ref_frame, o2.data.state,
                                      o2.metadata.ref_frame)
    c1 = cov_rtn_to_inertial(o1.data.covariance_rtn, r1, v1)
    c2 = cov_rtn_to_inertial(o2.data.covariance_rtn, r2, v2)
    hbr = cdm.comment_hbr if cdm.comment_hbr is not None else default_hbr
    return r1, v1, c1, r2, v2, c2, float(hbr)


def sample(name):
    return cdm_event(SAMPLES / f"{name}.cdm")


_CACHE: dict = {}


def sample_result(name):
    if name not in _CACHE:
        _CACHE[name] = usage_violations(*sample(name))
    return _CACHE[name]


def leo_event(angle_deg=90.0, miss=(30.0, 60.0), dt_off=0.05, sig1=(20.0, 150.0, 30.0),
              sig2=(30.0, 300.0, 40.0), vel=1e-4, alt=7.0e6):
    """Two circular LEO orbits crossing at `angle_deg`, given `dt_off` s before their closest
    approach with a miss of `miss` (radial, across) m; RTN sigmas [m], velocity variance [m²/s²]."""
    speed = math.sqrt(MU / alt)
    a = math.radians(angle_deg)
    r1, v1 = np.array([alt, 0.0, 0.0]), np.array([0.0, speed, 0.0])
    v2 = speed * np.array([0.0, math.cos(a), math.sin(a)])
    dv = v2 - v1
    across = np.cross(dv, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    r2 = r1 + miss[0] * np.array([1.0, 0.0, 0.0]) + miss[1] * across - dv * dt_off

    def cov(s, r, v):
        return cov_rtn_to_inertial(np.diag([s[0]**2, s[1]**2, s[2]**2, vel, vel, vel]), r, v)

    return r1, v1, cov(sig1, r1, v1), r2, v2, cov(sig2, r2, v2)


def foster_pc(ev, hbr):
    """The exact 2-D Pc at the linearly refined TCA (rmm's own Foster)."""
    r1, v1, c1, r2, v2, c2 = ev
    _, a1, b1, a2, b2 = refine_tca(r1, v1, r2, v2)
    enc = encounter_geometry(a1, b1, c1[:3, :3], a2, b2, c2[:3, :3])
    return float(foster(enc.miss_xy, enc.cov_xy, hbr))


# ---------------------------------------------------------------------------------------------
# the rectilinear curve against a direct minimisation

RECTILINEAR_CASES = ["synthetic", "AlfanoTestCase01", "AlfanoTestCase08",
                     "OmitronTestCase_Test08_3DNc", "OmitronTestCase_Test06_MinRelVel"]


@pytest.mark.parametrize("name", RECTILINEAR_CASES)
def test_rectilinear_vertex_against_direct_minimisation(name):
    ev = (*leo_event(), 10.0) if name == "synthetic" else sample(name)
    r1, v1, c1, r2, v2, c2, hbr = ev
    u = usage_violations(*ev)
    r, v, a = r2 - r1, v2 - v1, (c1 + c2)[:3, :3]

    def md2(t):
        x = r + v * t
        return float(x @ np.linalg.solve(a, x))

    # bounded Brent on a bracket found by doubling (MD² is convex: above MD²(0) on both sides
    # means the minimum is inside): no use of the closed form
    span = 1.0
    while md2(span) <= md2(0.0) or md2(-span) <= md2(0.0):
        span *= 2.0
    t_star = minimize_scalar(md2, bounds=(-span, span), method="bounded",
                             options={"xatol": 1e-10 * span}).x
    # the time-sigma: MD² rises by exactly 1 at T ± σ, and f'' = 2/σ² (central differences)
    def rise(x):
        return md2(t_star + x) - md2(t_star) - 1.0

    top = span
    while rise(top) < 0.0:
        top *= 2.0
    d = brentq(rise, 1e-12 * top, top, xtol=1e-14 * top)
    fdd = (md2(t_star + d) - 2 * md2(t_star) + md2(t_star - d)) / d**2
    assert u.t_rl == pytest.approx(t_star, abs=1e-5 * u.sigma_rl)
    assert u.sigma_rl == pytest.approx(d, rel=1e-6)
    assert u.sigma_rl == pytest.approx(math.sqrt(2.0 / fdd), rel=1e-5)
    # Q_RL(T_RL) = MD²_min + ln det A [km⁶]
    assert u.q_rl == pytest.approx(md2(t_star) + math.log(np.linalg.det(a)) - LN_KM6, abs=1e-6)
    assert u.v_rl == pytest.approx(np.linalg.norm(v))


# ---------------------------------------------------------------------------------------------
# a fast LEO encounter: curvilinear = rectilinear, and the small-HBR Nc = Foster's Pc

def test_fast_leo_curvilinear_agrees_with_rectilinear():
    ev = leo_event()
    u = usage_violations(*ev, 0.1)
    assert u.converged and u.reason is None and not u.preliminary
    assert u.fired == []
    assert u.refinements == 0 and u.pop_evaluations == 4        # 3 points + the final one
    assert u.inaccurate < 1e-4
    assert u.t_cl == pytest.approx(u.t_rl, abs=1e-3 * u.sigma_rl)
    assert u.sigma_cl == pytest.approx(u.sigma_rl, rel=1e-3)
    assert u.v_cl == pytest.approx(u.v_rl, rel=1e-6)
    # Extended = 2·8.3048 σ/P, Offset = (|T| + 8.3048 σ)/P with P the circular period
    period = 2 * math.pi * math.sqrt(7.0e6**3 / MU)
    k = math.sqrt(2.0) * float(erfcinv(1e-16))     # CARA's ConjDurationGamma 1e-16
    assert k == pytest.approx(8.3048, abs=1e-4)
    assert u.period_min_s == pytest.approx(period, rel=1e-12)
    assert u.extended == pytest.approx(2 * k * u.sigma_cl / period, rel=1e-6)
    assert u.offset == pytest.approx((abs(u.t_cl) + k * u.sigma_cl) / period, rel=1e-6)
    # measured: 2.4e-5 (HBR 0.1 m, sigmas 20-300 m)
    assert u.nc2d_small_hbr == pytest.approx(foster_pc(ev, 0.1), rel=2e-4)
    assert u.nc2d_lo <= foster_pc(ev, 0.1) <= u.nc2d_hi


def _random_leo(rng):
    return leo_event(rng.uniform(20, 170), rng.uniform(-200, 200, 2), rng.uniform(-0.5, 0.5),
                     rng.uniform([5, 50, 5], [50, 2000, 100]), rng.uniform([5, 50, 5], [50, 2000, 100]))


@pytest.mark.parametrize("hbr", [0.5, 5.0, 20.0])
def test_nc2d_limits_bracket_foster(hbr):
    """Nc2DLoLimit <= Pc (Foster, exact) <= Nc2DHiLimit, and Lo <= SmallHBR, over random fast LEO
    encounters (measured: 36/36 for 12 events x these HBRs); SmallHBR -> Foster as HBR -> 0."""
    rng = np.random.default_rng(1)
    for _ in range(8):
        ev = _random_leo(rng)
        u = usage_violations(*ev, hbr)
        pc = foster_pc(ev, hbr)
        assert u.converged, u.reason
        assert u.nc2d_lo <= pc <= u.nc2d_hi
        assert u.nc2d_lo <= u.nc2d_small_hbr <= 1.0
        assert u.inaccurate < 5e-3 and u.fired == []
        if hbr == 0.5 and pc > 1e-20:
            assert u.nc2d_small_hbr == pytest.approx(pc, rel=5e-3)


FAST_FIXTURES = ["cdm2_hbr", "leo_eme2000", "leo_event_1", "leo_event_2", "leo_event_3",
                 "leo_head_on", "leo_high_pc", "leo_itrf", "leo_long_along_track",
                 "leo_shallow_angle"]


@pytest.mark.parametrize("name", FAST_FIXTURES)
def test_fast_fixture_events_do_not_fire(name):
    u = usage_violations(*cdm_event(ROOT / "fixtures" / "cdm" / f"{name}.kvn", lenient=False,
                                    default_hbr=10.0))
    assert u.converged, u.reason
    assert u.fired == []
    assert u.inaccurate < 5e-3         # measured: at most 2.1e-3 (leo_eme2000)
    assert u.extended < 1e-3 and u.offset < 1e-3


def test_slow_fixture_events_fire_extended_and_offset():
    for name in ("geo_slow", "formation_pair"):
        u = usage_violations(*cdm_event(ROOT / "fixtures" / "cdm" / f"{name}.kvn", lenient=False,
                                        default_hbr=10.0))
        assert u.converged, u.reason
        assert {"extended", "offset"} <= set(u.fired), (name, u.fired)


# ---------------------------------------------------------------------------------------------
# the parabola fit and its refinement loop on analytic Q functions

class _Recorder:
    def __init__(self, fn):
        self.fn, self.calls = fn, []

    def __call__(self, times):
        t = np.asarray(times, float)
        self.calls.append(t.copy())
        return np.array([self.fn(x) for x in t]), None


def test_fit_finds_an_offset_parabola_in_one_refinement():
    t0, s, q0 = 15.0, 2.0, -3.0        # inside the clamp [−1 − 10·2, 1 + 10·2]
    ev = _Recorder(lambda t: ((t - t0) / s) ** 2 + q0)
    out = fit_q_function(ev, 0.0, 1.0, 5.0)
    assert out.reason is None
    # three points give the exact vertex; it is 15 σ_RL from T_RL, so one refinement there
    assert out.refinements == 1
    assert out.fit.t == pytest.approx(t0, abs=1e-9) and out.fit.sigma == pytest.approx(s, rel=1e-9)
    assert out.q_star == pytest.approx(q0, abs=1e-12)
    assert [c.size for c in ev.calls] == [3, 1, 1]


def test_fit_walks_a_clamped_vertex_out():
    """A vertex beyond t3 + 10(t3 − t1) is clamped, which forces refinement (CARA note §5.1)."""
    t0 = 500.0
    ev = _Recorder(lambda t: ((t - t0) / 30.0) ** 2)
    out = fit_q_function(ev, 0.0, 1.0, 0.0)
    assert out.reason is None
    assert abs(ev.calls[1][0] - 21.0) < 1e-9          # the first clamp: 1 + 10·2
    assert out.fit.t == pytest.approx(t0, abs=1e-6)
    assert 1 < out.refinements <= 20
    capped = fit_q_function(ev, 0.0, 1.0, 0.0, UsageParams(max_refinements=1))
    assert capped.reason == "curvilinear fit did not settle in 1 refinements"


def test_fit_bisects_toward_the_best_point_when_the_pop_fails():
    t0 = 15.0
    state = {"n": 0}

    def q(t):
        return ((t - t0) / 5.0) ** 2

    def ev(times):
        state["n"] += 1
        t = np.asarray(times, float)
        vals = np.array([q(x) for x in t])
        if state["n"] == 2:                              # the first vertex: "POP failed"
            vals[:] = np.nan
        ev.calls.append(t.copy())
        return vals, None

    ev.calls = []
    out = fit_q_function(ev, 0.0, 1.0, 0.0)
    assert out.reason is None
    # the failed vertex t = 15 is bisected toward the best point t = 1: 8
    assert ev.calls[1][0] == pytest.approx(15.0)
    assert ev.calls[2][0] == pytest.approx(8.0)
    assert out.fit.t == pytest.approx(t0, abs=1e-6)


def test_fit_accepts_only_improvements():
    """A vertex whose Q is not below the 3rd-smallest is not taken: bisected toward the best."""
    # Q rises steeply beyond t = 8 (not what the parabola through −1, 0, 1 predicts)
    def q(t):
        return 0.02 * (t - 10.0) ** 2 + (1e3 * (t - 8.0) ** 2 if t > 8.0 else 0.0)

    ev = _Recorder(q)
    out = fit_q_function(ev, 0.0, 1.0, q(0.0))
    assert out.reason is None
    first = ev.calls[1][0]
    assert q(first) >= np.sort([q(-1.0), q(0.0), q(1.0)])[2]
    assert ev.calls[2][0] == pytest.approx(0.5 * (first + 1.0))
    assert out.t[3] == pytest.approx(5.5) and out.refinements == 2
    # the refit through 0, 1, 5.5 is the exact parabola again: its vertex passes the tests
    # (|Q* − Q_best| < 1), and Q_CL* is then recomputed there exactly, as CARA does
    assert out.fit.t == pytest.approx(10.0) and out.q_star == pytest.approx(q(10.0))


def test_fit_not_convex_is_not_converged():
    out = fit_q_function(_Recorder(lambda t: -t * t), 0.0, 1.0, 0.0)
    assert out.reason is not None and "not convex" in out.reason
    out = fit_q_function(_Recorder(lambda t: math.nan), 0.0, 1.0, 0.0)
    assert out.reason == "POP did not converge at T_RL ∓ σ_RL, T_RL"


# ---------------------------------------------------------------------------------------------
# CARA's samples

def test_omitron_test08_fires_inaccurate():
    """CARA runs the 3-D Nc here: 2-D Pc 2.2660816e-20, Pc3D 1.9271201e-05 (CARA note §7.2)."""
    u = sample_result("OmitronTestCase_Test08_3DNc")
    assert u.converged, u.reason
    assert "inaccurate" in u.fired and u.inaccurate > 0.99
    assert u.log_pc_correction > 30            # measured 36.5; ln(Pc3D/Pc2D) = 34.4
    pc3d = PC3D["OmitronTestCase_Test08_3DNc"]
    assert u.nc2d_lo <= pc3d <= u.nc2d_hi
    assert u.nc2d_small_hbr == pytest.approx(pc3d, rel=0.3)      # measured 1.61e-5


@pytest.mark.parametrize("name", ["AlfanoTestCase01", "AlfanoTestCase02", "AlfanoTestCase04",
                                  "AlfanoTestCase09", "AlfanoTestCase10"])
def test_nonlinear_alfano_cases_fire(name):
    """A09's 'nonlinear' cases (2-D and 3-D Pc differ, CARA note §7.1)."""
    u = sample_result(name)
    assert u.converged, u.reason
    assert {"extended", "offset"} <= set(u.fired)
    assert u.nc2d_lo <= PC3D[name] <= u.nc2d_hi


def test_alfano04_09_10_fire_inaccurate_too():
    for name in ("AlfanoTestCase04", "AlfanoTestCase09", "AlfanoTestCase10"):
        assert "inaccurate" in sample_result(name).fired


@pytest.mark.parametrize("name", ["AlfanoTestCase03", "AlfanoTestCase07"])
def test_linear_alfano_cases_do_not_fire_inaccurate(name):
    u = sample_result(name)
    assert u.converged, u.reason
    assert "inaccurate" not in u.fired
    assert u.nc2d_lo <= PC3D[name] <= u.nc2d_hi


def test_alfano03_fires_nothing():
    assert sample_result("AlfanoTestCase03").fired == []


@pytest.mark.parametrize("name", ["AlfanoTestCase05", "AlfanoTestCase06", "AlfanoTestCase01",
                                  "AlfanoTestCase03", "OmitronTestCase_Test08_3DNc"])
def test_log_correction_is_the_small_hbr_ratio(name):
    """L = ln(curvilinear / rectilinear small-HBR Pc): against a trapezoid quadrature over
    T_CL ± 8σ_CL of the small-HBR rate π H² N0 e^(−MD²/2)|v_u| about the POP (no parabola), over
    the 2-D small-HBR Pc π H² N(miss; 0, C_xy) at the refined TCA (rmm.geometry.encounter).
    Alfano 05 and 06 fire Inaccurate at 0.041 and 0.027 by this very ratio (module doc)."""
    r1, v1, c1, r2, v2, c2, hbr = ev = sample(name)
    u = sample_result(name)
    ts = u.t_cl + u.sigma_cl * np.linspace(-8.0, 8.0, 1601)
    rel = relative_gaussian(pair_pdf(r1, v1, c1, r2, v2, c2), ts, hbr)
    rate = (math.pi * hbr**2 * (2 * math.pi) ** -1.5 * np.exp(-0.5 * (rel.md2 + rel.logdet_a))
            * np.linalg.norm(rel.v_u, axis=1))
    nc = np.trapezoid(rate, ts)
    _, a1, b1, a2, b2 = refine_tca(*ev[:2], *ev[3:5])
    enc = encounter_geometry(a1, b1, c1[:3, :3], a2, b2, c2[:3, :3])
    m, c = enc.miss_xy, enc.cov_xy
    pc = math.pi * hbr**2 * math.exp(-0.5 * m @ np.linalg.solve(c, m)) / (2 * math.pi
                                                                          * math.sqrt(np.linalg.det(c)))
    assert u.log_pc_correction == pytest.approx(math.log(nc / pc), abs=3e-3)   # measured <= 2.5e-3
    assert u.nc2d_small_hbr == pytest.approx(nc, rel=3e-3)


def test_alfano05_06_fire_inaccurate():
    assert sample_result("AlfanoTestCase05").fired == ["inaccurate"]
    assert "inaccurate" in sample_result("AlfanoTestCase06").fired


def test_alfano11_q_function_not_convex():
    """Relative speed 8 cm/s against ~0.9 m/s velocity sigmas: the position covariance grows
    faster than the pair separates, Q_CL falls through the three points; the preliminary
    (rectilinear) Extended and Offset fire, Inaccurate is NaN."""
    u = sample_result("AlfanoTestCase11")
    assert not u.converged and u.preliminary
    assert "not convex" in u.reason
    assert math.isnan(u.inaccurate) and {"extended", "offset"} <= set(u.fired)


def test_omitron_test07_npd():
    u = sample_result("OmitronTestCase_Test07_NonPDCovariance")
    assert not u.npd_primary and u.npd_secondary and u.npd_combined
    assert u.fired[:2] == ["npd_secondary", "npd_combined"]


ZERO_VELOCITY_COV = (["FrisbeeMaxPcTestCase_Test01"]
                     + [f"OmitronTestCase_Test0{k}_{s}" for k, s in
                        ((1, "HighPc"), (2, "MaxRadialSigma"), (3, "MaxIntrackSigma"),
                         (4, "MaxCrossTrackSigma"))]
                     + [n for n in ALL_SAMPLES if n.startswith("SingleCov")])


@pytest.mark.parametrize("name", ALL_SAMPLES)
def test_every_sample_answers(name):
    """No exception, bounded work, values in [0, 1] or NaN, the velocity-covariance flag where
    CARA's PcMultiStep would not call UsageViolationPc2D."""
    u = sample_result(name)
    assert 0 <= u.refinements <= 20 and u.pop_evaluations <= 3 + 20 + 1
    for k in ("extended", "offset", "inaccurate"):
        x = getattr(u, k)
        assert math.isnan(x) or 0.0 <= x <= 1.0
    assert u.converged == all(math.isfinite(getattr(u, k)) for k in ("extended", "offset",
                                                                         "inaccurate"))
    assert (u.reason is None) == u.converged
    assert set(u.fired) <= set(INDICATORS)
    assert u.zero_velocity_covariance == (name in ZERO_VELOCITY_COV)


# ---------------------------------------------------------------------------------------------
# edge cases and the batch entry point

def test_zero_relative_velocity():
    r1, v1, c1, r2, _, c2 = leo_event()
    u = usage_violations(r1, v1, c1, r2, v1.copy(), c2, 10.0)
    assert not u.converged and u.preliminary
    assert u.extended == 1.0 and u.offset == 1.0 and math.isnan(u.inaccurate)
    assert math.isinf(u.sigma_rl) and u.t_rl == 0.0
    assert "relative motion" in u.reason
    assert u.fired == ["extended", "offset"]


def test_hyperbolic_object():
    r1, v1, c1, r2, v2, c2 = leo_event()
    u = usage_violations(r1, v1, c1, r2, v2 * 1.5, c2, 10.0)
    assert not u.converged and math.isnan(u.inaccurate)
    assert "not elliptic" in u.reason


def test_npd_flags_from_raw_eigenvalues():
    r1, v1, c1, r2, v2, c2 = leo_event()
    bad = c2.copy()
    bad[:3, :3] -= 1.01 * np.linalg.eigvalsh(c2[:3, :3])[0] * np.eye(3)   # one eigenvalue < 0
    u = usage_violations(r1, v1, c1, r2, v2, bad, 10.0)
    assert (u.npd_primary, u.npd_secondary) == (False, True)
    zero = usage_violations(r1, v1, c1, r2, v2, np.zeros((6, 6)), 10.0)
    assert zero.npd_secondary and not zero.npd_combined and zero.zero_velocity_covariance
    assert "npd_secondary" in zero.fired


def test_cutoffs_decide_what_fires():
    u = usage_violations(*leo_event(), 10.0, cutoffs=UsageCutoffs(0.0, 0.0, 0.0))
    assert u.fired == ["extended", "offset", "inaccurate"]
    assert u.cutoffs == UsageCutoffs(0.0, 0.0, 0.0)


def test_frame_invariance():
    """Rotating every input by one rotation changes nothing (here it also crosses into CARA's
    retrograde re-orientation for none of them)."""
    ev = sample("AlfanoTestCase08")
    rot = Rotation.from_euler("zyx", [40.0, -25.0, 70.0], degrees=True).as_matrix()
    big = np.zeros((6, 6))
    big[:3, :3] = big[3:, 3:] = rot
    turned = [rot @ ev[0], rot @ ev[1], big @ ev[2] @ big.T, rot @ ev[3], rot @ ev[4],
              big @ ev[5] @ big.T, ev[6]]
    a, b = usage_violations(*ev), usage_violations(*turned)
    for k in ("t_rl", "sigma_rl", "t_cl", "sigma_cl", "log_pc_correction", "extended", "offset",
              "inaccurate", "nc2d_small_hbr", "nc2d_lo", "nc2d_hi"):
        assert getattr(b, k) == pytest.approx(getattr(a, k), rel=1e-6, abs=1e-9), k


def test_many_matches_single_and_isolates_a_bad_event():
    evs = [sample("AlfanoTestCase03"), sample("OmitronTestCase_Test08_3DNc"), (*leo_event(), 5.0)]
    bad = list(evs[2])
    bad[0] = np.full(3, np.nan)
    rows = evs[:2] + [tuple(bad)] + evs[2:]
    cols = [np.array([row[k] for row in rows]) for k in range(7)]
    out = usage_violations_many(*cols)
    assert isinstance(out[2], GeometryError)
    for got, ev in zip([out[0], out[1], out[3]], evs, strict=True):
        one = usage_violations(*ev)
        assert got.fired == one.fired
        for k in ("extended", "offset", "inaccurate", "t_cl", "nc2d_hi"):
            assert getattr(got, k) == pytest.approx(getattr(one, k), rel=1e-12)
    with pytest.raises(GeometryError):
        usage_violations_many(cols[0], cols[1][:2], *cols[2:])


def test_a_stack_of_pairs_is_each_pair_on_its_own():
    """relative_gaussian over several events' points at once (what usage_violations_many does)
    equals each event's own call."""
    evs = [sample("AlfanoTestCase08"), sample("OmitronTestCase_Test08_3DNc"), (*leo_event(), 5.0)]
    pdfs = [pair_pdf(*ev[:6]) for ev in evs]
    times = [np.array([-900.0, 0.0, 1500.0]), np.array([-26.4]), np.array([0.01, 0.05])]
    index = np.repeat(np.arange(3), [t.size for t in times])
    hbrs = np.array([evs[j][6] for j in index])
    both = relative_gaussian(stack_pairs(pdfs, index), np.concatenate(times), hbrs)
    at = 0
    for pdf, ev, t in zip(pdfs, evs, times, strict=True):
        one = relative_gaussian(pdf, t, ev[6])
        sl = slice(at, at + t.size)
        at += t.size
        for k in ("md2", "logdet_a", "r_u", "v_u", "a_s"):
            np.testing.assert_allclose(getattr(both, k)[sl], getattr(one, k), rtol=1e-12,
                                       atol=1e-9)
        assert np.array_equal(both.iterations[sl], one.iterations)


def test_bad_input_is_one_error():
    r1, v1, c1, r2, v2, c2 = leo_event()
    with pytest.raises(GeometryError):
        usage_violations(r1, v1, c1, r2, v2, c2, 0.0)
    with pytest.raises(GeometryError):
        usage_violations(r1, v1, c1, r2, v2, c2, math.inf)
    with pytest.raises(CovarianceError):
        usage_violations(r1, v1, c1[:3, :3], r2, v2, c2, 10.0)
    with pytest.raises(GeometryError):
        usage_violations(r1[:2], v1, c1, r2, v2, c2, 10.0)
