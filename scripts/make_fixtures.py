"""Generate the fixture CDMs in fixtures/cdm/ (KVN and XML) from physical scenarios.

    python scripts/make_fixtures.py [OUTDIR]        (default: fixtures/cdm next to this script)

Each scenario is two real two-body orbits that cross at the time of closest approach (TCA):
1. object 1 from Keplerian elements (µ = MU_EARTH) at the true TCA;
2. object 2's velocity from a second orbit through the same point: object 1's local horizontal
   direction turned about the radial by the crossing angle, tilted by a flight-path angle, with
   the speed of the chosen semi-major axis (vis-viva) — a different plane and eccentricity;
3. object 2 placed at r1 + miss vector, the miss vector in the encounter plane (⟂ v2 − v1), so the
   closest approach is exactly at the true TCA. The miss is given, or solved (brentq) so that the
   sender's Pc hits a target;
4. both states moved (two-body Taylor, second order) from the true TCA to the TCA written, which is
   rounded to the millisecond: the true TCA is a few tenths of a ms away, as in real CDMs;
5. states written in km, km/s with 6 and 9 decimals (mm, µm/s); every relative quantity
   written (RELATIVE_POSITION/VELOCITY in object 1's non-rotating RTN frame, RELATIVE_SPEED,
   MISS_DISTANCE = |r2 − r1| at the written TCA) is computed from the states AS WRITTEN, so a reader
   reproduces them to the printed precision; ITRF states are converted with rmm.geometry.frames first;
6. RTN covariances built from sigmas and a correlation matrix (along-track largest, the strong
   T/Ṙ and R/Ṫ anti-correlations of an orbit determination), written with 7 significant digits;
7. the sender's COLLISION_PROBABILITY: the 2-D Gaussian integrated over the hard-body disk in
   the encounter plane with scipy dblquad, from the written data (TCA refined first). The HBR used
   is stated in a COMMENT ("hard-body radius … m").

Deterministic: no clocks, no random numbers; solved quantities are rounded before use. The KVN is
written by the small formatter at the end of this file, laid out as a sender would (fixed decimals,
aligned units); the XML twin is rmm.cdm's `to_xml` of the parsed KVN, so both encodings carry the
same model.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rmm.constants import MU_EARTH, R_EARTH  # noqa: E402
from rmm.geometry.encounter import encounter_basis, encounter_geometry, refine_tca  # noqa: E402
from rmm.geometry.frames import cov_rtn_to_inertial, inertial_to_itrf, state_in_inertial  # noqa: E402

KM = 1e3
DEG = np.pi / 180.0

# --------------------------------------------------------------------------------------------
# orbits


def kepler_to_rv(a, e, inc, raan, argp, nu, mu=MU_EARTH):
    """Inertial r [m], v [m/s] from elements (a [m], angles [deg], true anomaly nu)."""
    inc, raan, argp, nu = (x * DEG for x in (inc, raan, argp, nu))
    p = a * (1 - e * e)
    rr = p / (1 + e * np.cos(nu))
    r_pf = rr * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    rot = _rot3(-raan) @ _rot1(-inc) @ _rot3(-argp)
    return rot @ r_pf, rot @ v_pf


def _rot1(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def _rot3(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def shift_true_anomaly(a, e, nu_deg, dt, mu=MU_EARTH):
    """True anomaly [deg] after dt seconds of two-body motion (Kepler's equation, Newton)."""
    nu = nu_deg * DEG
    ea = 2 * np.arctan2(np.sqrt(1 - e) * np.sin(nu / 2), np.sqrt(1 + e) * np.cos(nu / 2))
    m = ea - e * np.sin(ea) + np.sqrt(mu / a**3) * dt
    ea = m
    for _ in range(30):
        ea -= (ea - e * np.sin(ea) - m) / (1 - e * np.cos(ea))
    nu = 2 * np.arctan2(np.sqrt(1 + e) * np.sin(ea / 2), np.sqrt(1 - e) * np.cos(ea / 2))
    return nu / DEG


def elements_summary(r, v, mu=MU_EARTH):
    """(apoapsis altitude km, periapsis altitude km, inclination deg) of a state."""
    h = np.cross(r, v)
    energy = v @ v / 2 - mu / np.linalg.norm(r)
    a = -mu / (2 * energy)
    e_vec = np.cross(v, h) / mu - r / np.linalg.norm(r)
    e = np.linalg.norm(e_vec)
    inc = np.degrees(np.arccos(h[2] / np.linalg.norm(h)))
    return (a * (1 + e) - R_EARTH) / KM, (a * (1 - e) - R_EARTH) / KM, inc


def second_orbit_velocity(r1, v1, crossing_deg, a2, dfpa_deg, mu=MU_EARTH):
    """Velocity of a second orbit through r1: horizontal direction turned by the crossing angle.

    The flight-path angle is object 1's plus dfpa_deg; the speed is vis-viva's for a2.
    """
    r_hat = r1 / np.linalg.norm(r1)
    n_hat = np.cross(r1, v1)
    n_hat /= np.linalg.norm(n_hat)
    t_hat = np.cross(n_hat, r_hat)
    fpa1 = np.arctan2(v1 @ r_hat, v1 @ t_hat)
    th, g = crossing_deg * DEG, fpa1 + dfpa_deg * DEG
    horiz = np.cos(th) * t_hat + np.sin(th) * n_hat
    speed = np.sqrt(mu * (2 / np.linalg.norm(r1) - 1 / a2))
    return speed * (np.cos(g) * horiz + np.sin(g) * r_hat)


def inclined_orbit_velocity(r1, v1, inc2_deg, northbound, a2, dfpa_deg, mu=MU_EARTH):
    """Velocity at r1 of an orbit of inclination inc2 (heading north or south there).

    The heading azimuth A (from north towards east) of an orbit of inclination i at latitude φ
    obeys sin A = cos i / cos φ; flight-path angle object 1's plus dfpa_deg; speed from a2.
    """
    x, y, _ = r1
    rho = np.hypot(x, y)
    cos_lat = rho / np.linalg.norm(r1)
    sin_a = np.cos(inc2_deg * DEG) / cos_lat
    if abs(sin_a) > 1:
        raise ValueError("an orbit of that inclination does not reach this latitude")
    az = np.arcsin(sin_a) if northbound else np.pi - np.arcsin(sin_a)
    east = np.array([-y / rho, x / rho, 0.0])
    r_hat = r1 / np.linalg.norm(r1)
    north = np.cross(r_hat, east)
    horiz = np.cos(az) * north + np.sin(az) * east
    t_hat = np.cross(np.cross(r1, v1), r_hat)
    t_hat /= np.linalg.norm(t_hat)
    g = np.arctan2(v1 @ r_hat, v1 @ t_hat) + dfpa_deg * DEG
    speed = np.sqrt(mu * (2 / np.linalg.norm(r1) - 1 / a2))
    return speed * (np.cos(g) * horiz + np.sin(g) * r_hat)


def nu_at_latitude(inc, argp, lat, northbound):
    """True anomaly [deg] where an orbit (inc, argp) passes latitude lat going north or south."""
    u = np.degrees(np.arcsin(np.sin(lat * DEG) / np.sin(inc * DEG)))
    if not northbound:
        u = 180.0 - u
    return round(float((u - argp) % 360.0), 4)


def taylor_shift(r, v, dt, mu=MU_EARTH):
    """Two-body state after a short dt (second order; dt of a few ms)."""
    acc = -mu * r / np.linalg.norm(r) ** 3
    return r + v * dt + 0.5 * acc * dt * dt, v + acc * dt


# --------------------------------------------------------------------------------------------
# covariances

# correlation template (R, T, N, Rdot, Tdot, Ndot) of a LEO orbit determination at TCA
CORR_LEO = np.array([
    [1.00, -0.25, 0.05, 0.15, -0.90, 0.02],
    [-0.25, 1.00, 0.10, -0.92, 0.20, -0.05],
    [0.05, 0.10, 1.00, -0.05, 0.02, 0.30],
    [0.15, -0.92, -0.05, 1.00, -0.15, 0.04],
    [-0.90, 0.20, 0.02, -0.15, 1.00, -0.03],
    [0.02, -0.05, 0.30, 0.04, -0.03, 1.00],
])


def cov_rtn(sig_pos, n_rate, mix=1.0, vel_factor=(1.0, 1.0, 1.0)):
    """6×6 RTN covariance [m², m²/s, m²/s²] from position sigmas [m].

    Velocity sigmas follow the orbit: σṘ ≈ n σT, σṪ ≈ n σR, σṄ ≈ n σN (n the mean motion),
    scaled by vel_factor; correlations are CORR_LEO blended with the identity by `mix` (variety
    between objects). Rounded to 7 significant digits and checked positive definite.
    """
    sr, st, sn = sig_pos
    sig = np.array([sr, st, sn, n_rate * st * vel_factor[0], n_rate * sr * vel_factor[1],
                    n_rate * sn * vel_factor[2]])
    corr = mix * CORR_LEO + (1 - mix) * np.eye(6)
    cov = corr * np.outer(sig, sig)
    cov = np.array([[float(f"{x:.6e}") for x in row] for row in cov])
    cov = np.tril(cov) + np.tril(cov, -1).T
    assert np.linalg.eigvalsh(cov / np.outer(sig, sig))[0] > 1e-3, "covariance not PD"
    return cov


def cov_rtn_equinoctial(r, v, sigma, rho_n_lambda=-0.9, digits=10, mu=MU_EARTH):
    """6×6 RTN covariance [m², m²/s, m²/s²] of a Gaussian in equinoctial elements at (r, v).

    The Gaussian is built in E = (n, a_f, a_g, χ, ψ, λ) (rmm.geometry.equinoctial) from the
    sigmas wanted at TCA (σT, σR, σN) [m]: σλ = σT/a (in-track along the orbit), σn from half
    the radial sigma through a = (μ/n²)^(1/3) (δr = (2/3)(a/n)δn), σ(a_f) = σ(a_g) = 0.8 σR/a,
    σχ = σψ = σN/(2a); n and λ correlated by `rho_n_lambda` (a drag error grown over the
    prediction), the rest uncorrelated. Q is mapped to inertial Cartesian with the analytic
    Jacobian, P = J Q Jᵀ, and rotated to the RTN frame of (r, v), diag(R, R) (as CARA and
    rmm.geometry.frames do). Written with `digits` + 1 significant digits: the curvature of a long
    in-track uncertainty makes T and Ṙ nearly ±1 correlated, and 7 digits would make P NPD."""
    from rmm.geometry import equinoctial as eq
    from rmm.geometry.frames import rtn_basis

    el = eq.from_cartesian(r, v, mu)
    n = el[0]
    a = (mu / n**2) ** (1.0 / 3.0)
    s_t, s_r, s_n = sigma
    sd = np.array([0.75 * s_r * n / a, 0.8 * s_r / a, 0.8 * s_r / a, s_n / (2 * a),
                   s_n / (2 * a), s_t / a])
    corr = np.eye(6)
    corr[0, 5] = corr[5, 0] = rho_n_lambda
    q = corr * np.outer(sd, sd)
    jac = eq.jacobian(el, mu)
    p = jac @ q @ jac.T
    rot = np.zeros((6, 6))
    rot[:3, :3] = rot[3:, 3:] = rtn_basis(r, v)
    cov = rot @ p @ rot.T
    cov = np.array([[float(f"{x:.{digits}e}") for x in row] for row in cov])
    cov = np.tril(cov) + np.tril(cov, -1).T
    sig = np.sqrt(np.diag(cov))
    assert np.linalg.eigvalsh(cov / np.outer(sig, sig))[0] > 0, "covariance not PD"
    return cov


# --------------------------------------------------------------------------------------------
# sender's Pc (independent 2-D integration)


def pc_dblquad(miss_xy, cov_xy, hbr):
    """∫∫ over the disk |p| ≤ hbr of N(p; miss, C) — the sender's FOSTER-1992 Pc (Aida eq. 1)."""
    from scipy.integrate import dblquad

    inv = np.linalg.inv(cov_xy)
    norm = 1.0 / (2 * np.pi * np.sqrt(np.linalg.det(cov_xy)))
    mx, my = miss_xy

    def density(y, x):
        dx, dy = x - mx, y - my
        return norm * np.exp(-0.5 * (inv[0, 0] * dx * dx + 2 * inv[0, 1] * dx * dy
                                     + inv[1, 1] * dy * dy))

    val, _ = dblquad(density, -hbr, hbr, lambda x: -np.sqrt(max(hbr * hbr - x * x, 0.0)),
                     lambda x: np.sqrt(max(hbr * hbr - x * x, 0.0)), epsabs=1e-16, epsrel=1e-9)
    return max(val, 0.0)


def pc_polar(miss_xy, cov_xy, hbr, n=48):
    """Fast Gauss-Legendre polar quadrature of the same integral (for tuning the miss only)."""
    xr, wr = np.polynomial.legendre.leggauss(n)
    rho = 0.5 * hbr * (xr + 1)
    wrho = 0.5 * hbr * wr
    th = np.linspace(0, 2 * np.pi, 4 * n, endpoint=False)
    x = rho[:, None] * np.cos(th)[None, :] - miss_xy[0]
    y = rho[:, None] * np.sin(th)[None, :] - miss_xy[1]
    inv = np.linalg.inv(cov_xy)
    q = inv[0, 0] * x * x + 2 * inv[0, 1] * x * y + inv[1, 1] * y * y
    f = np.exp(-0.5 * q) / (2 * np.pi * np.sqrt(np.linalg.det(cov_xy)))
    return float(np.sum(wrho[:, None] * rho[:, None] * f) * (2 * np.pi / th.size))


# --------------------------------------------------------------------------------------------
# scenarios


@dataclass
class Obj:
    designator: str
    name: str
    intl: str
    otype: str
    maneuverable: str
    sig_pos: tuple  # (σR, σT, σN) m
    mix: float = 1.0
    vel_factor: tuple = (1.0, 1.0, 1.0)
    no_cov: bool = False
    operator: str | None = None
    hbr: float | None = None  # CDM 2.0 HBR field
    mass: float | None = None
    area: float = 1.0
    ephemeris: str = "NONE"
    # a Gaussian in equinoctial elements (σ in-track, σ radial, σ cross-track [m]) instead of
    # the RTN sigmas; its covariance is written with more digits (correlations near ±1)
    eq_sigma: tuple | None = None
    cov_digits: int = 6


@dataclass
class Scenario:
    name: str
    summary: str
    tca: str  # written TCA (ms)
    tca_offset_s: float  # true TCA − written TCA
    created_days_before: float
    originator: str
    message_id: str
    elements1: tuple  # a [km], e, i, raan, argp, nu [deg]
    orbit2: tuple  # ("cross", angle deg) or ("inc", inclination deg, northbound)
    a2_km: float
    fpa2_deg: float
    obj1: Obj
    obj2: Obj
    miss_angle_deg: float  # direction of the miss in the encounter plane, from x̂ towards ŷ
    miss_m: float | None = None  # the miss distance, or
    target_pc: float | None = None  # a Pc to hit (miss solved)
    frame: str = "GCRF"
    version: str = "1.0"
    hbr: float = 10.0  # pair HBR the sender used
    hbr_comment: bool = False  # write "COMMENT HBR = … [m]" in the relative section
    conjunction_id: str | None = None
    previous_message_id: str | None = None
    max_pc: bool = False
    message_for: str | None = None
    tca_shift_s: float = 0.0  # move object 1 along its orbit (event updates)
    extra_comments: list = field(default_factory=list)


def _primary(**kw):
    base = dict(designator="58213", name="RMM-EO-1", intl="2023-185A", otype="PAYLOAD",
                maneuverable="YES", sig_pos=(8.0, 60.0, 5.0), operator="RMM SPACE OPERATIONS",
                mass=850.0, area=6.5, ephemeris="RMM-EO-1_OPS_EPHEM")
    base.update(kw)
    return Obj(**base)


DEBRIS_2251 = dict(designator="34427", name="COSMOS 2251 DEB", intl="1993-036PX", otype="DEBRIS",
                   maneuverable="NO", sig_pos=(60.0, 900.0, 30.0), mix=0.8)
SL8_RB = dict(designator="11820", name="SL-8 R/B", intl="1980-043B", otype="ROCKET BODY",
              maneuverable="NO", sig_pos=(25.0, 250.0, 15.0), mix=0.9, area=4.0)
FY1C_DEB = dict(designator="30245", name="FENGYUN 1C DEB", intl="1999-025AZE", otype="DEBRIS",
                maneuverable="NO", sig_pos=(45.0, 500.0, 20.0), mix=0.7)
NOAA16_DEB = dict(designator="41003", name="NOAA 16 DEB", intl="2000-055K", otype="DEBRIS",
                  maneuverable="NO", sig_pos=(40.0, 400.0, 25.0), mix=0.75)
H2A_DEB = dict(designator="43915", name="H-2A DEB", intl="2006-002F", otype="DEBRIS",
               maneuverable="NO", sig_pos=(35.0, 450.0, 20.0), mix=0.85)


def sso(raan: float, lat: float, north: bool) -> tuple:
    """Elements of the 700 km sun-synchronous primary RMM-EO-1 where it passes latitude lat."""
    return (7078.137, 0.0012, 98.19, raan, 88.0, nu_at_latitude(98.19, 88.0, lat, north))


def scenarios() -> list[Scenario]:
    s = []
    s.append(Scenario(
        "leo_head_on", "LEO head-on crossing at about 14 km/s (SSO payload vs Cosmos 2251 debris)",
        "2027-01-12T03:41:27.418", 0.31e-3, 2.6, "CSPOC", "RMM-EO-1_conj_34427_20270112_034127",
        sso(123.4, 72.0, True), ("inc", 74.04, False), 7061.0, 0.08,
        _primary(), Obj(**DEBRIS_2251), 30.0, target_pc=4e-4, frame="GCRF",
        message_for="RMM-EO-1"))
    s.append(Scenario(
        "leo_shallow_angle", "shallow crossing near the pole (two near-polar orbits, ~9°, ~1 km/s): "
        "along-track sigma lies in the encounter plane",
        "2027-01-14T11:08:52.906", -0.22e-3, 3.1, "CSPOC", "RMM-EO-1_conj_41003_20270114_110852",
        sso(123.6, 80.0, True), ("inc", 98.98, True), 7165.0, 0.3,
        _primary(sig_pos=(10.0, 80.0, 6.0)), Obj(**NOAA16_DEB), 60.0, target_pc=3e-4,
        frame="EME2000"))
    s.append(Scenario(
        "geo_slow", "GEO neighbours drifting past each other at a few cm/s (2-D Pc not valid)",
        "2027-02-03T22:15:04.377", 0.4e-3, 5.0, "EU SST", "EUSST_GEO_20270203_221504_40874",
        (42164.170, 0.0002, 0.04, 80.0, 200.0, 100.0), ("cross", 1.0e-5 / DEG), 42164.220, 3.0e-4,
        _primary(designator="45765", name="RMM-GEO-2", intl="2020-034A", sig_pos=(15.0, 60.0, 10.0),
                 mass=3200.0, area=30.0, ephemeris="RMM-GEO-2_OPS_EPHEM"),
        Obj("40874", "INTELSAT-DEB-2015", "2015-039C", "DEBRIS", "NO", (30.0, 150.0, 20.0),
            mix=0.6, vel_factor=(0.8, 1.2, 1.0)),
        40.0, target_pc=5e-4, frame="GCRF"))
    s.append(Scenario(
        "formation_pair", "two formation-flying LEO satellites ~300 m apart, 1 m/s (2-D Pc not valid)",
        "2027-02-10T16:52:11.045", 0.12e-3, 1.5, "RMM-FDS", "RMM-FDS_TWIN_20270210_165211",
        (6892.137, 0.0011, 97.44, 301.0, 92.0, 65.0), ("cross", 1.0 / 7612.0 / DEG), 6892.140, 0.0,
        _primary(designator="61001", name="RMM-TWIN-A", intl="2025-077A",
                 sig_pos=(120.0, 400.0, 60.0), mass=1300.0, area=9.0,
                 ephemeris="RMM-TWIN-A_OPS_EPHEM"),
        Obj("61002", "RMM-TWIN-B", "2025-077B", "PAYLOAD", "YES", (110.0, 450.0, 70.0), mix=0.85,
            operator="RMM SPACE OPERATIONS", mass=1300.0, area=9.0,
            ephemeris="RMM-TWIN-B_OPS_EPHEM"),
        75.0, miss_m=300.0, frame="EME2000"))
    s.append(Scenario(
        "leo_high_pc", "high-risk LEO encounter (README demo), HBR 20 m in a CARA-style comment",
        "2027-01-21T07:30:45.561", -0.35e-3, 2.1, "CSPOC", "RMM-EO-3_conj_11820_20270121_073045",
        (6928.137, 0.0009, 53.0, 211.0, 75.0, nu_at_latitude(53.0, 75.0, 40.0, True)),
        ("inc", 82.93, False), 7153.0, 0.8,
        _primary(designator="58215", name="RMM-EO-3", intl="2023-185C", sig_pos=(6.0, 40.0, 4.0),
                 ephemeris="RMM-EO-3_OPS_EPHEM"),
        Obj(**SL8_RB), -25.0, target_pc=3e-3, frame="GCRF", hbr=20.0, hbr_comment=True,
        message_for="RMM-EO-3"))
    s.append(Scenario(
        "leo_zero_pc", "30 km miss: Pc is zero for every practical purpose",
        "2027-01-25T19:02:17.120", 0.05e-3, 4.0, "CSPOC", "RMM-EO-1_conj_30245_20270125_190217",
        sso(125.0, 30.0, True), ("inc", 98.61, False), 7090.0, 0.0,
        _primary(), Obj(**FY1C_DEB), 10.0, miss_m=30000.0, frame="EME2000"))
    s.append(Scenario(
        "leo_itrf", "LEO encounter (70° crossing) with both states in ITRF (rotating frame): "
        "v_inertial = v + ω×r", "2027-03-02T05:47:39.802", 0.27e-3, 3.0, "CSPOC",
        "RMM-EO-1_conj_43915_20270302_054739",
        sso(150.0, 10.0, True), ("inc", 30.0, True), 7120.0, -0.4,
        _primary(), Obj(**H2A_DEB), 110.0, target_pc=5e-5, frame="ITRF"))
    s.append(Scenario(
        "leo_eme2000", "nearly head-on LEO encounter in EME2000, moderate Pc",
        "2027-03-09T13:20:58.233", -0.41e-3, 2.8, "CSPOC", "RMM-EO-1_conj_34427_20270309_132058",
        sso(157.0, 50.0, True), ("inc", 74.04, False), 7066.0, 0.02,
        _primary(), Obj(**DEBRIS_2251), -70.0, target_pc=1e-5, frame="EME2000"))
    s.append(Scenario(
        "leo_no_secondary_cov", "secondary without covariance (all zeros): maximum-Pc territory",
        "2027-03-15T08:09:10.654", 0.18e-3, 2.2, "CSPOC", "RMM-EO-1_conj_52011_20270315_080910",
        sso(163.0, -45.0, True), ("inc", 86.4, False), 7050.0, 0.1,
        _primary(sig_pos=(15.0, 120.0, 9.0)),
        Obj("52011", "OBJECT 2022-151AB", "2022-151AB", "UNKNOWN", "NO", (0.0, 0.0, 0.0),
            no_cov=True),
        15.0, target_pc=2e-4, frame="GCRF",
        extra_comments=["sender Pc uses object 1's covariance only"]))
    s.append(Scenario(
        "cdm2_hbr", "CDM 2.0: HBR per object (4.0 m + 2.5 m), CONJUNCTION_ID, max Pc; ~100° "
        "crossing at high latitude", "2027-04-01T00:12:48.997", -0.09e-3, 1.9, "CSPOC",
        "RMM-EO-1_conj_11820_20270401_001248",
        sso(180.0, 80.0, True), ("inc", 82.93, True), 7153.0, -0.5,
        _primary(hbr=4.0), Obj(**{**SL8_RB, "hbr": 2.5}), 135.0, target_pc=1e-4, frame="GCRF",
        version="2.0", hbr=6.5, conjunction_id="CONJ-58213-11820-20270401", max_pc=True,
        message_for="RMM-EO-1"))
    s.append(Scenario(
        "leo_long_along_track", "fast head-on pass, secondary along-track sigma 30 km: the "
        "short-encounter (2-D) assumptions fail", "2027-04-07T21:33:06.489", 0.23e-3, 6.5,
        "CSPOC", "RMM-EO-1_conj_30245_20270407_213306",
        sso(186.0, 5.0, True), ("inc", 98.61, False), 7081.0, 0.03,
        _primary(sig_pos=(12.0, 2000.0, 8.0)),
        Obj(**{**FY1C_DEB, "sig_pos": (300.0, 30000.0, 150.0)}), 80.0, miss_m=400.0,
        frame="EME2000"))
    event = dict(
        tca="2027-05-18T09:26:41.730", created_days_before=0.0, originator="CSPOC",
        elements1=(6878.137, 0.0015, 97.40, 30.0, 95.0, nu_at_latitude(97.40, 95.0, 55.0, True)),
        orbit2=("inc", 74.04, False), a2_km=6871.0, fpa2_deg=0.06, frame="GCRF", version="2.0",
        conjunction_id="CONJ-58214-34427-20270518")
    history = [  # (TCA shift s, TCA offset s, days before, σ scale, miss (x, y) m)
        (0.0, 0.21e-3, 3.0, 1.00, (120.0, -260.0)),
        (-0.183, -0.37e-3, 2.0, 0.72, (80.0, -190.0)),
        (-0.241, 0.08e-3, 1.1, 0.50, (45.0, -120.0)),
    ]
    prev = None
    for k, (shift, off, days, scale, (mx, my)) in enumerate(history, start=1):
        mid = f"RMM-EO-2_conj_34427_20270518_092641_{k:02d}"
        tca = fmt_time(parse_time(event["tca"]) + timedelta(seconds=shift))
        s.append(Scenario(
            f"leo_event_{k}", f"event history {k}/3: same objects and TCA, shrinking covariance",
            tca_offset_s=off, message_id=mid, tca_shift_s=shift,
            obj1=_primary(designator="58214", name="RMM-EO-2", intl="2023-185B",
                          ephemeris="RMM-EO-2_OPS_EPHEM",
                          sig_pos=tuple(scale * x for x in (9.0, 70.0, 6.0))),
            obj2=Obj(**{**DEBRIS_2251,
                        "sig_pos": tuple(scale * x for x in (50.0, 700.0, 25.0))}),
            miss_angle_deg=float(np.degrees(np.arctan2(my, mx))), miss_m=float(np.hypot(mx, my)),
            previous_message_id=prev, **{**event, "created_days_before": days, "tca": tca}))
        prev = mid
    s += debris_scenarios()
    return s


def _debris(designator, name, intl, eq_sigma):
    return Obj(designator, name, intl, "DEBRIS", "NO", (0.0, 0.0, 0.0), eq_sigma=eq_sigma,
               cov_digits=10)


def debris_scenarios() -> list[Scenario]:
    """Catalog debris with a long in-track uncertainty, ~14.7 km/s, crossing at ~158°: the
    secondary's covariance is a Gaussian in equinoctial elements (cov_rtn_equinoctial), so its
    in-track uncertainty lies along the curved orbit. The in-track sigma projects onto the
    encounter plane across the track (sin 11° ≈ 0.19), hence misses of kilometres, mostly
    cross-track (1.5 radial sigmas off that axis), with a Pc that matters; the hits come from
    samples tens to hundreds of km along the orbit, where it has curved away from its tangent by
    s²/2r (0.7 km at 100 km)."""
    common = dict(originator="CSPOC", orbit2=("inc", 60.0, False), a2_km=7080.0, fpa2_deg=0.05,
                  frame="EME2000", version="2.0")
    rows = [  # stem, (σT, σR, σN) m, HBR m, miss m, TCA, offset s, days, latitude
        ("leo_debris_10km", (10e3, 1000.0, 300.0), 20.0, 1500.0, "2027-06-02T04:17:33.214",
         0.19e-3, 2.4, 10.0),
        ("leo_debris_100km", (100e3, 300.0, 150.0), 20.0, 6000.0, "2027-06-05T17:52:08.650",
         -0.27e-3, 3.2, 12.0),
        ("leo_debris_400km", (400e3, 50.0, 50.0), 20.0, 30000.0, "2027-06-09T09:03:41.077",
         0.33e-3, 4.1, 8.0),
        ("leo_debris_100km_low", (100e3, 1000.0, 200.0), 10.0, 20000.0,
         "2027-06-12T22:40:19.902", -0.12e-3, 2.9, 14.0),
    ]
    out = []
    for k, (stem, sig, hbr, miss, tca, off, days, lat) in enumerate(rows):
        des = str(48901 + k)
        # along the projected in-track axis (ŷ), 1.5 radial sigmas off it
        angle = round(90.0 - float(np.degrees(np.arcsin(1.5 * sig[1] / miss))), 3)
        out.append(Scenario(
            stem, f"debris, Gaussian in equinoctial elements: in-track σ {sig[0] / KM:g} km, "
                  f"radial σ {sig[1]:g} m; HBR {hbr:g} m",
            tca, off, days, message_id=f"RMM-EO-1_conj_{des}_{tca[:10].replace('-', '')}",
            elements1=sso(140.0, lat, True), obj1=_primary(),
            obj2=_debris(des, f"DEB {des}", f"1999-025{'ABCD'[k]}Q", sig),
            miss_angle_deg=angle, miss_m=miss, hbr=hbr, hbr_comment=True,
            conjunction_id=f"CONJ-58213-{des}", **common))
    return out


# --------------------------------------------------------------------------------------------
# building one message


def parse_time(text: str) -> datetime:
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%S.%f").replace(tzinfo=UTC)


def fmt_time(t: datetime) -> str:
    return t.strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}"


def solve_miss(sc, r1, v1, v2, cov1_in, cov2_in, basis):
    """Miss distance [m] along the scenario's direction giving the target Pc (rounded to 0.1 m)."""
    from scipy.optimize import brentq

    u = np.cos(sc.miss_angle_deg * DEG) * basis[0] + np.sin(sc.miss_angle_deg * DEG) * basis[1]
    enc = encounter_geometry(r1, v1, cov1_in, r1, v2, cov2_in)

    def log_pc(d):
        m = (basis[:2] @ (u * d))
        return np.log(max(pc_polar(m, enc.cov_xy, sc.hbr), 1e-300)) - np.log(sc.target_pc)

    hi = 50.0 * float(enc.sigma_major)
    if log_pc(0.0) <= 0:
        raise SystemExit(f"{sc.name}: target Pc {sc.target_pc} unreachable")
    d = brentq(log_pc, 0.0, hi, xtol=1e-6)
    return round(d, 1)


def build(sc: Scenario) -> dict:
    """Sections of the message: {'header': [...], 'relative': [...], 'objects': [meta, data]}."""
    a1, e1, i1, raan1, argp1, nu1 = sc.elements1
    nu1 = shift_true_anomaly(a1 * KM, e1, nu1, sc.tca_shift_s)
    r1, v1 = kepler_to_rv(a1 * KM, e1, i1, raan1, argp1, nu1)
    if sc.orbit2[0] == "cross":
        v2 = second_orbit_velocity(r1, v1, sc.orbit2[1], sc.a2_km * KM, sc.fpa2_deg)
    else:
        v2 = inclined_orbit_velocity(r1, v1, sc.orbit2[1], sc.orbit2[2], sc.a2_km * KM,
                                     sc.fpa2_deg)
    n1 = np.sqrt(MU_EARTH / (a1 * KM) ** 3)
    covs = []
    for obj, v in ((sc.obj1, v1), (sc.obj2, v2)):
        if obj.eq_sigma is not None:           # at the crossing point first, then at r2 below
            covs.append(cov_rtn_equinoctial(r1, v, obj.eq_sigma, digits=obj.cov_digits))
        else:
            covs.append(np.zeros((6, 6)) if obj.no_cov else cov_rtn(obj.sig_pos, n1, obj.mix,
                                                                     obj.vel_factor))
    cov1_in = cov_rtn_to_inertial(covs[0], r1, v1)
    cov2_in = cov_rtn_to_inertial(covs[1], r1, v2) if not sc.obj2.no_cov else np.zeros((6, 6))
    basis = encounter_basis(r1, v1, r1, v2)
    miss = sc.miss_m if sc.miss_m is not None else solve_miss(sc, r1, v1, v2, cov1_in, cov2_in,
                                                              basis)
    u = np.cos(sc.miss_angle_deg * DEG) * basis[0] + np.sin(sc.miss_angle_deg * DEG) * basis[1]
    r2 = r1 + miss * u
    if sc.obj2.eq_sigma is not None:           # the Gaussian of object 2's own mean state
        covs[1] = cov_rtn_equinoctial(r2, v2, sc.obj2.eq_sigma, digits=sc.obj2.cov_digits)
    # from the true TCA to the written one
    w1 = taylor_shift(r1, v1, -sc.tca_offset_s)
    w2 = taylor_shift(r2, v2, -sc.tca_offset_s)
    states, texts = [], []
    for r, v in (w1, w2):
        if sc.frame.startswith("ITRF"):
            r, v = inertial_to_itrf(r, v)
        txt = [f"{x / KM:.6f}" for x in r] + [f"{x / KM:.9f}" for x in v]
        texts.append(txt)
        states.append(np.array([float(t) for t in txt]) * KM)
    # everything relative from the states as written
    (p1, q1), (p2, q2) = (state_in_inertial(st, sc.frame) for st in states)
    cov_in = [cov_rtn_to_inertial(c, p, q) for c, p, q in zip(covs, (p1, p2), (q1, q2),
                                                               strict=True)]
    enc0 = encounter_geometry(p1, q1, cov_in[0], p2, q2, cov_in[1])
    dt, *refined = refine_tca(p1, q1, p2, q2)
    enc = encounter_geometry(refined[0], refined[1], cov_in[0], refined[2], refined[3], cov_in[1])
    pc = pc_dblquad(enc.miss_xy, enc.cov_xy, sc.hbr)
    info = dict(name=sc.name, summary=sc.summary, miss=float(enc0.miss_distance),
                speed=float(enc0.relative_speed), pc=pc, hbr=sc.hbr, frame=sc.frame,
                version=sc.version, dt=float(dt), miss_true=float(enc.miss_distance),
                crossing=float(np.degrees(np.arccos(np.clip(
                    q1 @ q2 / np.linalg.norm(q1) / np.linalg.norm(q2), -1, 1)))))
    if sc.max_pc:
        info["max_pc"] = max_pc(enc, sc.hbr)
    return dict(info=info, sections=sections(sc, texts, covs, enc0, info, (p1, q1), (p2, q2)))


def max_pc(enc, hbr):
    """Maximum Pc over a scaling k² of the combined covariance (Alfano-style), by dblquad."""
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda lk: -pc_polar(enc.miss_xy, enc.cov_xy * np.exp(2 * lk), hbr),
                          bounds=(-8.0, 8.0), method="bounded", options={"xatol": 1e-6})
    k = float(f"{np.exp(res.x):.4e}")
    return pc_dblquad(enc.miss_xy, enc.cov_xy * k * k, hbr)


def g(x: float, nd: int) -> str:
    """Fixed-point number with nd decimals, no negative zero."""
    t = f"{x:.{nd}f}"
    return t[1:] if t.startswith("-") and float(t) == 0 else t


def sections(sc, texts, covs, enc, info, s1, s2):
    tca = parse_time(sc.tca)
    created = tca - timedelta(days=sc.created_days_before)
    created = created.replace(microsecond=(created.microsecond // 1000) * 1000)
    header = [("CREATION_DATE", fmt_time(created), None), ("ORIGINATOR", sc.originator, None)]
    if sc.message_for:
        header.append(("MESSAGE_FOR", sc.message_for, None))
    header.append(("MESSAGE_ID", sc.message_id, None))
    header_comments = [f"rmm fixture '{sc.name}': {sc.summary}",
                       "generated by scripts/make_fixtures.py from two crossing two-body orbits"]
    rel_comments = []
    if sc.hbr_comment:
        rel_comments.append(f"HBR = {sc.hbr:.1f} [m]")
    method = "FOSTER-1992"
    rel_comments.append(f"COLLISION_PROBABILITY: {method} by numerical 2-D integration "
                        f"(scipy dblquad) with hard-body radius {sc.hbr:.1f} m")
    rel_comments += sc.extra_comments
    rel = []
    if sc.conjunction_id:
        rel.append(("CONJUNCTION_ID", sc.conjunction_id, None))
    rp, rv = enc.relative_position_rtn, enc.relative_velocity_rtn
    rel += [
        ("TCA", sc.tca, None),
        ("MISS_DISTANCE", g(float(enc.miss_distance), 3), "m"),
        ("RELATIVE_SPEED", g(float(enc.relative_speed), 6), "m/s"),
        ("RELATIVE_POSITION_R", g(rp[0], 3), "m"),
        ("RELATIVE_POSITION_T", g(rp[1], 3), "m"),
        ("RELATIVE_POSITION_N", g(rp[2], 3), "m"),
        ("RELATIVE_VELOCITY_R", g(rv[0], 6), "m/s"),
        ("RELATIVE_VELOCITY_T", g(rv[1], 6), "m/s"),
        ("RELATIVE_VELOCITY_N", g(rv[2], 6), "m/s"),
        ("START_SCREEN_PERIOD", fmt_time(created + timedelta(hours=2)), None),
        ("STOP_SCREEN_PERIOD", fmt_time(created + timedelta(days=7)), None),
        ("SCREEN_VOLUME_FRAME", "RTN", None),
        ("SCREEN_VOLUME_SHAPE", "ELLIPSOID", None),
        ("SCREEN_VOLUME_X", "2000", "m") if info["miss"] < 1e4 else ("SCREEN_VOLUME_X", "40000", "m"),
        ("SCREEN_VOLUME_Y", "25000", "m") if info["miss"] < 1e4 else ("SCREEN_VOLUME_Y", "40000", "m"),
        ("SCREEN_VOLUME_Z", "25000", "m") if info["miss"] < 1e4 else ("SCREEN_VOLUME_Z", "40000", "m"),
        ("COLLISION_PROBABILITY", f"{info['pc']:.4e}", None),
        ("COLLISION_PROBABILITY_METHOD", method, None),
    ]
    if sc.max_pc:
        rel.append(("COLLISION_MAX_PROBABILITY", f"{info['max_pc']:.4e}", None))
        rel.append(("COLLISION_MAX_PC_METHOD", "ALFANO-2005", None))
    if sc.previous_message_id:
        rel.append(("PREVIOUS_MESSAGE_ID", sc.previous_message_id, None))
    objects = []
    for k, (obj, txt, cov, st) in enumerate(zip((sc.obj1, sc.obj2), texts, covs, (s1, s2),
                                                strict=True), start=1):
        objects.append(object_sections(sc, k, obj, txt, cov, st, created))
    return dict(version=sc.version, header_comments=header_comments, header=header,
                rel_comments=rel_comments, relative=rel, objects=objects)


def object_sections(sc, k, obj, txt, cov, state, created):
    meta = [("OBJECT", f"OBJECT{k}", None), ("OBJECT_DESIGNATOR", obj.designator, None),
            ("CATALOG_NAME", "SATCAT", None), ("OBJECT_NAME", obj.name, None),
            ("INTERNATIONAL_DESIGNATOR", obj.intl, None), ("OBJECT_TYPE", obj.otype, None)]
    if obj.operator:
        meta.append(("OPERATOR_ORGANIZATION", obj.operator, None))
    meta += [("EPHEMERIS_NAME", obj.ephemeris, None), ("COVARIANCE_METHOD", "CALCULATED", None),
             ("MANEUVERABLE", obj.maneuverable, None), ("ORBIT_CENTER", "EARTH", None),
             ("REF_FRAME", sc.frame, None), ("GRAVITY_MODEL", "EGM-96: 36D 36O", None),
             ("ATMOSPHERIC_MODEL", "JBH09", None), ("N_BODY_PERTURBATIONS", "MOON,SUN", None),
             ("SOLAR_RAD_PRESSURE", "YES", None), ("EARTH_TIDES", "YES", None),
             ("INTRACK_THRUST", "NO", None)]
    last_ob = created - timedelta(hours=5 + 2 * k)
    od = [("TIME_LASTOB_START", fmt_time(last_ob - timedelta(hours=20)), None),
          ("TIME_LASTOB_END", fmt_time(last_ob), None),
          ("RECOMMENDED_OD_SPAN", "6.12" if k == 2 else "2.50", "d"),
          ("ACTUAL_OD_SPAN", "6.12" if k == 2 else "2.50", "d"),
          ("OBS_AVAILABLE", "412" if k == 2 else "1440", None),
          ("OBS_USED", "398" if k == 2 else "1436", None),
          ("TRACKS_AVAILABLE", "57" if k == 2 else "96", None),
          ("TRACKS_USED", "55" if k == 2 else "96", None),
          ("RESIDUALS_ACCEPTED", "96.6" if k == 2 else "99.7", "%"),
          ("WEIGHTED_RMS", "1.214" if k == 2 else "0.982", None)]
    r_in, v_in = state
    apo, peri, inc = elements_summary(r_in, v_in)
    add_comments = [] if sc.version == "2.0" else [f"Apogee Altitude = {apo:.1f} [km]",
                                                   f"Perigee Altitude = {peri:.1f} [km]",
                                                   f"Inclination = {inc:.3f} [deg]"]
    add = [("AREA_PC", f"{obj.area:.2f}", "m**2")]
    if obj.mass:
        add.append(("MASS", f"{obj.mass:.1f}", "kg"))
    if obj.hbr is not None:
        add.append(("HBR", f"{obj.hbr:.2f}", "m"))
    cd_am = 2.2 * obj.area / (obj.mass or 50.0)
    add += [("CD_AREA_OVER_MASS", f"{cd_am:.6f}", "m**2/kg"),
            ("CR_AREA_OVER_MASS", f"{cd_am * 0.6:.6f}", "m**2/kg"),
            ("THRUST_ACCELERATION", "0.0", "m/s**2"), ("SEDR", "0.0025", "W/kg")]
    if sc.version == "2.0":
        add += [("APOAPSIS_ALTITUDE", f"{apo:.3f}", "km"), ("PERIAPSIS_ALTITUDE", f"{peri:.3f}", "km"),
                ("INCLINATION", f"{inc:.4f}", "deg")]
    sv = [(key, t, unit) for key, t, unit in zip(
        ("X", "Y", "Z", "X_DOT", "Y_DOT", "Z_DOT"), txt, ("km",) * 3 + ("km/s",) * 3, strict=True)]
    cov_items = []
    axes = ("R", "T", "N", "RDOT", "TDOT", "NDOT")
    for i in range(6):
        for j in range(i + 1):
            unit = "m**2" if i < 3 else ("m**2/s" if j < 3 else "m**2/s**2")
            cov_items.append((f"C{axes[i]}_{axes[j]}", f"{cov[i, j]:.{obj.cov_digits}e}", unit))
    cov_comments = ["no covariance available for this object: all terms zero"] if obj.no_cov else []
    return dict(meta=meta, od=od, add_comments=add_comments, add=add, state=sv,
                cov_comments=cov_comments, cov=cov_items)


# --------------------------------------------------------------------------------------------
# writers


def to_kvn(msg: dict) -> str:
    lines = [f"{'CCSDS_CDM_VERS':<28} = {msg['version']}"]

    def put(items, comments=()):
        for c in comments:
            lines.append(f"COMMENT {c}")
        for key, value, unit in items:
            line = f"{key:<28} = {value}"
            if unit:
                line = f"{line:<60} [{unit}]"
            lines.append(line)

    put(msg["header"], msg["header_comments"])
    put(msg["relative"], msg["rel_comments"])
    for obj in msg["objects"]:
        put(obj["meta"])
        put(obj["od"])
        put(obj["add"], obj["add_comments"])
        put(obj["state"])
        put(obj["cov"], obj["cov_comments"])
    return "\n".join(lines) + "\n"


def to_xml(kvn: str, name: str) -> str:
    """The XML twin, written by rmm.cdm from the parsed KVN (so both encodings carry one model)."""
    from rmm.cdm import parse_cdm
    from rmm.cdm import to_xml as cdm_to_xml

    return cdm_to_xml(parse_cdm(kvn.encode("utf-8"), name=name).cdm)


def readme(infos: list[dict]) -> str:
    rows = ["| file stem | CDM | frame | miss distance [m] | relative speed [m/s] | crossing [°] | "
            "true TCA − TCA [ms] | sender Pc (HBR m) | what it exercises |",
            "|---|---|---|---|---|---|---|---|---|"]
    for i in infos:
        pc = f"{i['pc']:.3e} ({i['hbr']:g})"
        if "max_pc" in i:
            pc += f"; max {i['max_pc']:.3e}"
        rows.append(f"| `{i['name']}` | {i['version']} | {i['frame']} | {i['miss']:.3f} | "
                    f"{i['speed']:.6g} | {i['crossing']:.4g} | {i['dt'] * 1e3:+.3f} | {pc} | "
                    f"{i['summary']} |")
    return f"""# Fixture CDMs

Generated by `python scripts/make_fixtures.py` (deterministic; `tests/test_fixtures.py` checks the
committed files equal a fresh generation). Do not edit by hand: change the scenario in the script.
Each stem exists as `.kvn` (laid out as a sender would: fixed decimals, aligned units) and `.xml`
(rmm.cdm's `to_xml` of the parsed KVN: the same model).

How they are made: object 1 from Keplerian elements; object 2 on a second two-body orbit through the
same point (crossing angle, flight-path angle, semi-major axis chosen per scenario), displaced by a
miss vector in the encounter plane so the closest approach is exact; both moved to the TCA written
(rounded to the ms). States are in km/km/s with 6/9 decimals; RELATIVE_POSITION/VELOCITY (object 2
relative to object 1 in object 1's non-rotating RTN frame), RELATIVE_SPEED and MISS_DISTANCE
(= |r2 − r1| at the written TCA, so slightly larger than the true closest distance) are computed from
the written states (ITRF converted to the pseudo-inertial frame at TCA). Covariances: RTN 6×6 with
orbit-determination correlations, 7 significant digits, positive definite.

The sender's COLLISION_PROBABILITY is FOSTER-1992 by `scipy.integrate.dblquad` after refining the TCA,
with the hard-body radius named in a COMMENT. Only `leo_high_pc` (`COMMENT HBR = 20.0 [m]`) and
`cdm2_hbr` (CDM 2.0 `HBR` 4.0 m + 2.5 m) state an HBR a reader should use; the others leave it to the
reader's default (10 m = 5 m + 5 m, which is what the sender used). "true TCA − TCA" is the linear
refinement dt = −Δr·Δv/|Δv|² of the written states (for the slow encounters it is dominated by the
mm rounding of the positions).

{chr(10).join(rows)}

Notes
- `geo_slow` and `formation_pair` have relative speeds of cm/s and ~1 m/s: the short-term
  encounter (2-D Pc) assumption does not hold; their sender Pc is the naive 2-D value.
- `leo_long_along_track`: object 2's along-track sigma is 30 km, so the covariance extends for
  seconds along the relative velocity; the 2-D Pc is a poor model there.
- `leo_no_secondary_cov`: object 2's 21 covariance terms are zero (CDM 1.0, COVARIANCE_METHOD
  CALCULATED); the sender Pc uses object 1's covariance alone.
- `leo_event_1..3`: one event (same objects, CONJUNCTION_ID, TCA within 0.25 s) reported three
  times (CREATION_DATE TCA−3 d, −2 d, −1.1 d) with covariances shrinking (×1, ×0.72, ×0.5 in
  sigma) and the miss moving; 2 and 3 carry PREVIOUS_MESSAGE_ID.
- `leo_debris_*`: catalog-debris secondaries whose covariance is a Gaussian in equinoctial
  elements (in-track sigma 10, 100, 400 km; radial 50 m to 1 km), mapped to Cartesian RTN with the
  analytic Jacobian and written with 11 significant digits (their T/Rdot correlations are near
  ±1); ~14.7 km/s at ~158°, misses of 1.5-30 km across the track. The hits come from samples far
  along the curved orbit: a Monte Carlo that samples the Cartesian Gaussian misses them
  (tests/test_debris_fixtures.py).
"""


def generate(outdir: Path) -> list[dict]:
    outdir.mkdir(parents=True, exist_ok=True)
    infos = []
    for sc in scenarios():
        built = build(sc)
        infos.append(built["info"])
        kvn = to_kvn(built["sections"])
        (outdir / f"{sc.name}.kvn").write_text(kvn, encoding="utf-8")
        (outdir / f"{sc.name}.xml").write_text(to_xml(kvn, f"{sc.name}.kvn"), encoding="utf-8")
    (outdir / "README.md").write_text(readme(infos), encoding="utf-8")
    return infos


def main(argv: list[str]) -> int:
    outdir = Path(argv[1]) if len(argv) > 1 else ROOT / "fixtures" / "cdm"
    for i in generate(outdir):
        print(f"{i['name']:<22} miss {i['miss']:>10.3f} m  speed {i['speed']:>12.6f} m/s  "
              f"Pc {i['pc']:.3e} (HBR {i['hbr']:g} m)  dt {i['dt'] * 1e3:+.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
