"""rmm.risk.nc3d's parts against independent references: the Lebedev rate against scipy's
adaptive dblquad of the same flux integrand written out here; the peak-overlap position against a
numerical maximisation of the product of the two position Gaussians and against rmm.geometry.kepler's
universal-variable propagation of the expansion centres; Nc against the 2-D Foster Pc on a fast
LEO encounter (Hall 2021: Nc = Pc for a short encounter); invariance under inertial rotations,
including the retrograde re-orientation path; the segment search against dense sampling; the
public API's edges (undefined elements, infinite HBR, a batch with a bad event)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, special
from scipy.spatial.transform import Rotation

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry import equinoctial as eq
from rmm.geometry.encounter import encounter_geometry
from rmm.geometry.frames import cov_rtn_to_inertial
from rmm.geometry.kepler import propagate
from rmm.risk.nc3d import (
    collision_rate,
    nc3d,
    nc3d_many,
    pair_pdf,
    peak_overlap,
    relative_gaussian,
    window,
)
from rmm.risk.pc2d import foster
from test_against_cara import ALFANO, cdm_states

TEST08 = cdm_states("OmitronTestCase_Test08_3DNc.cdm")


def alfano(k):
    c = ALFANO[k - 1]
    return (c["r1_m"], c["v1_mps"], c["C1_eci_m2"], c["r2_m"], c["v2_mps"], c["C2_eci_m2"]), c


def flux_integrand(rel, j, h):
    """Hall's rate integrand per unit solid angle at time index j, written from the equations
    (CARA note §3.1) with plain linear solves and erfc (no clipped inverse, no erfcx)."""
    a, b, c = rel.a_s[j], rel.b_s[j], rel.c_s[j]
    r_u, v_u = rel.r_u[j], rel.v_u[j]
    gain = np.linalg.solve(a, b.T).T                       # B A⁻¹
    c_cond = c - gain @ b.T
    n0 = (2 * math.pi) ** -1.5 / math.sqrt(np.linalg.det(a))

    def f(u, phi):
        s_ = math.sqrt(max(0.0, 1 - u * u))
        rh = np.array([s_ * math.cos(phi), s_ * math.sin(phi), u])
        d = h * rh - r_u
        m2 = d @ np.linalg.solve(a, d)
        mean = rh @ (v_u + gain @ d)
        sd = math.sqrt(rh @ c_cond @ rh)
        z = mean / (math.sqrt(2) * sd)
        nu = sd / math.sqrt(2 * math.pi) * (math.exp(-z * z) - math.sqrt(math.pi) * z * special.erfc(z))
        return h * h * nu * n0 * math.exp(-0.5 * m2)

    return f


@pytest.mark.parametrize("which, times", [
    ("test08", (-28.47, -27.5, -29.5)),      # 66.8 m/s, in-track σ 4 km: a wide, smooth integrand
    ("alfano07", (-36.9,)),                  # LEO, σ_min ≪ HBR: a concentrated one
])
def test_rate_against_dblquad(which, times):
    states, h = (TEST08, 20.0) if which == "test08" else (alfano(7)[0], 10.0)
    pdf = pair_pdf(*states)
    rel = relative_gaussian(pdf, times, h)
    rate = collision_rate(rel, h)
    for j in range(len(times)):
        ref, _ = integrate.dblquad(flux_integrand(rel, j, h), 0, 2 * np.pi, -1, 1, epsabs=0,
                                   epsrel=1e-10)
        # measured: 2e-9 (test08), 1.3e-6 (alfano07, the 5810-point rule on a peaked integrand)
        assert rate.ncdot[j] == pytest.approx(ref, rel=1e-5)
    assert np.all(rate.ncdot_small_hbr > 0)


@pytest.mark.parametrize("which, times", [("test08", (-28.47, -20.0, -35.0)),
                                          ("alfano07", (-36.9, -300.0, 100.0))])
def test_pop_is_the_mode_of_the_product(which, times):
    """The POP is the maximiser of N(p; r_u1, A1)·N(p; r_u2, A2): here the least-squares solution
    of the two whitened systems W_i p = W_i r_u,i (W_i = A_i^(-1/2), numpy's lstsq), to within
    CARA's loosest POP tolerance (Mahalanobis² 1e-6 in Σp + H²I; measured ≤ 1.2e-8). Each
    object's expansion centre, propagated from TCA with rmm.geometry.kepler's universal variables, sits
    there at time t (the fixed point of CARA note §2.3)."""
    states, h = (TEST08, 20.0) if which == "test08" else (alfano(7)[0], 10.0)
    pdf = pair_pdf(*states)
    pop = peak_overlap(pdf, times, h)
    assert pop.converged.all() and pop.iterations.max() < 100
    for j, t in enumerate(times):
        r_u = pop.xu[:, j, :3]
        a = pop.ps[:, j, :3, :3]
        rows, rhs = [], []
        for i in range(2):
            w, u = np.linalg.eigh(a[i])
            whiten = (u / np.sqrt(w)).T
            rows.append(whiten)
            rhs.append(whiten @ r_u[i])
        mode = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
        sigma_p = np.linalg.inv(np.linalg.inv(a[0]) + np.linalg.inv(a[1]))
        d = pop.mu_p[j] - mode
        assert d @ np.linalg.solve(sigma_p + h * h * np.eye(3), d) < 1e-6
        for i in range(2):
            r0, v0 = eq.to_cartesian(pop.es[i, j])
            r_t, _ = propagate(r0, v0, t)
            assert np.linalg.norm(r_t - pop.mu_p[j]) < 1e-6 * np.linalg.norm(r_t) + 1e-3


def fast_leo_event():
    """A 90-degree LEO crossing at 10.6 km/s, position σ 20-150 m, velocity σ ≤ 5 cm/s."""
    a = 7.0e6
    speed = math.sqrt(MU_EARTH / a)
    r1 = np.array([a, 0.0, 0.0])
    v1 = speed * np.array([0.0, math.cos(0.9), math.sin(0.9)])
    v2 = speed * np.array([0.0, math.cos(0.9 + math.pi / 2), math.sin(0.9 + math.pi / 2)])
    r2 = r1 + np.array([40.0, 0.0, 0.0]) + 25.0 * np.cross(v1, v2) / np.linalg.norm(np.cross(v1, v2))
    rtn1 = np.diag([30.0, 150.0, 20.0, 0.05, 0.02, 0.01]) ** 2
    rtn2 = np.diag([40.0, 120.0, 25.0, 0.04, 0.03, 0.01]) ** 2
    return r1, v1, cov_rtn_to_inertial(rtn1, r1, v1), r2, v2, cov_rtn_to_inertial(rtn2, r2, v2)


def test_fast_leo_nc_equals_foster():
    """Hall 2021: for a short, isolated encounter Nc equals the probability; the straight-line
    2-D Pc (Foster) is that probability when the relative motion is linear over the encounter."""
    ev = fast_leo_event()
    res = nc3d(*ev, 10.0)
    enc = encounter_geometry(ev[0], ev[1], ev[2][:3, :3], ev[3], ev[4], ev[5][:3, :3])
    pc2 = float(foster(enc.miss_xy, enc.cov_xy, 10.0))
    assert res.converged and 1e-4 < pc2 < 1e-1
    assert res.pc == pytest.approx(pc2, rel=1e-3)
    assert res.t_b_conj - res.t_a_conj < 1.0                    # a sub-second encounter
    assert res.nc_small_hbr == pytest.approx(res.nc, rel=0.05)


def rotate(states, rot):
    r1, v1, c1, r2, v2, c2 = (np.asarray(x, float) for x in states)
    m6 = np.zeros((6, 6))
    m6[:3, :3] = m6[3:, 3:] = rot
    return rot @ r1, rot @ v1, m6 @ c1 @ m6.T, rot @ r2, rot @ v2, m6 @ c2 @ m6.T


def test_invariant_under_inertial_rotation():
    """Nc is a physical quantity, but the equinoctial Gaussian is defined through a first-order
    map at the mean, and elements in a rotated frame are a non-linear function of the original
    ones: the method is frame-independent only to second order (as CARA's). Measured on Test08:
    8e-6 (two random rotations), 1.0e-5 (the retrograde turn below)."""
    base = nc3d(*TEST08, 20.0)
    for seed in (1, 2):
        rot = Rotation.random(random_state=seed).as_matrix()
        res = nc3d(*rotate(TEST08, rot), 20.0)
        assert not res.reoriented
        assert res.nc == pytest.approx(base.nc, rel=1e-4)
        assert res.t_peak == pytest.approx(base.t_peak, abs=1e-6)


def test_retrograde_reorientation():
    """Test08 turned so that object 1's orbit is exactly retrograde equatorial (f_r = +1 elements
    singular there): both objects are re-expressed in the rotated frame of CARA note §1.2 and Nc
    is that of the unturned event."""
    base = nc3d(*TEST08, 20.0)
    h = np.cross(TEST08[0], TEST08[1])
    rot, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [h / np.linalg.norm(h)])
    turned = rotate(TEST08, rot.as_matrix())
    assert eq.near_retrograde(turned[0], turned[1])
    assert not np.all(np.isfinite(eq.from_cartesian(turned[0], turned[1])))
    res = nc3d(*turned, 20.0)
    assert res.reoriented and res.converged
    assert res.nc == pytest.approx(base.nc, rel=1e-4)


def test_undefined_elements_give_no_number():
    r1, v1, c1, r2, v2, c2 = TEST08
    fast = v2 / np.linalg.norm(v2) * 12e3                       # hyperbolic at LEO altitude
    res = nc3d(r1, v1, c1, r2, fast, c2, 20.0)
    assert res.pc is None and res.nc is None and not res.converged
    assert "object 2" in res.reason and "not elliptic" in res.reason


def test_infinite_hbr_and_bad_hbr():
    assert nc3d(*TEST08, math.inf).pc == 1.0
    with pytest.raises(GeometryError, match="HBR must be positive"):
        nc3d(*TEST08, 0.0)


def test_many_isolates_a_bad_event():
    ev = fast_leo_event()
    keys = ("r1", "v1", "cov1", "r2", "v2", "cov2")
    out = nc3d_many([(*ev, 10.0), (*ev, -1.0), dict(zip(keys, TEST08, strict=True), hbr=20.0)])
    assert isinstance(out[1], GeometryError)
    assert out[0].nc == nc3d(*ev, 10.0).nc
    assert out[2].nc == nc3d(*TEST08, 20.0).nc


def test_relative_gaussian_for_usage_violation():
    """What UsageViolationPc2D's curvilinear part needs: Q_CL(t) = MD²_POP + ln det A_s."""
    pdf = pair_pdf(*TEST08)
    rel = relative_gaussian(pdf, [-30.0, -28.47, -27.0], 20.0)
    assert rel.r_u.shape == rel.v_u.shape == (3, 3) and rel.a_s.shape == (3, 3, 3)
    for j in range(3):
        md2 = rel.r_u[j] @ np.linalg.solve(rel.a_s[j], rel.r_u[j])
        assert rel.md2[j] == pytest.approx(md2, rel=1e-9)
        assert rel.logdet_a[j] == pytest.approx(np.linalg.slogdet(rel.a_s[j])[1], rel=1e-12)
    q = rel.md2 + rel.logdet_a
    assert np.all(np.isfinite(q)) and q[1] < max(q[0], q[2])       # a minimum near the peak


def test_segment_limits_are_separation_maxima():
    """T_A, T_B against |r2 − r1| of the mean orbits propagated with rmm.geometry.kepler (a different
    propagator) on a dense grid: each is within CARA's tolerance P0/100 of a local maximum, and
    there is no other maximum between them."""
    res = nc3d(*TEST08, 20.0)
    r1, v1, _, r2, v2, _ = TEST08
    p0 = min(res.period1, res.period2)
    t = np.linspace(res.t_a - p0 / 10, res.t_b + p0 / 10, 20001)
    d = np.linalg.norm(propagate(r2, v2, t)[0] - propagate(r1, v1, t)[0], axis=-1)
    peaks = t[1:-1][(d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:])]
    for limit in (res.t_a, res.t_b):
        assert np.min(np.abs(peaks - limit)) < p0 / 100
    assert np.count_nonzero((peaks > res.t_a + p0 / 100) & (peaks < res.t_b - p0 / 100)) == 0
    assert res.segment_found and res.t_a < res.tau0 < res.tau1 < res.t_b


def test_coppola_bounds_isotropic():
    """For A = σ²I: b = 0, σ_v2 = √2 σ, q0 = 0, so τ0 = −(H + α√2σ)/|v|, τ1 = α√2σ/|v|."""
    sigma, h, speed = 50.0, 10.0, 7000.0
    c = np.eye(6) * 0.5 * sigma**2
    r1, v1 = np.array([7e6, 0, 0]), np.array([0, 7.5e3, 0])
    r2, v2 = r1 + np.array([30.0, 0, 0]), v1 + np.array([0, 0, speed])
    tau0, tau1 = window.coppola_bounds(r1, v1, c, r2, v2, c, h)
    alpha = special.erfcinv(1e-16)
    assert tau0 == pytest.approx(-(h + alpha * math.sqrt(2) * sigma) / speed, rel=1e-12)
    assert tau1 == pytest.approx(alpha * math.sqrt(2) * sigma / speed, rel=1e-12)


def test_window_modes():
    default = nc3d(*TEST08, 20.0)
    whole = nc3d(*TEST08, 20.0, window="segment")       # CARA method 3.5
    assert whole.converged and whole.t_min_initial == whole.t_a
    assert whole.nc == pytest.approx(default.nc, rel=1e-3)
    forced = nc3d(*TEST08, 20.0, window=(-60.0, 0.0), limits=(-100.0, 100.0), n_eph=51)
    assert forced.limits_given and (forced.t_a, forced.t_b) == (-100.0, 100.0)
    assert forced.nc == pytest.approx(default.nc, rel=1e-3)
    assert default.t_min_initial == pytest.approx(default.tau0)
    with pytest.raises(ValueError):
        nc3d(*TEST08, 20.0, window="everything")
