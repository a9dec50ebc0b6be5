"""Hard-body shapes (issue 14, item 4): rmm.risk.hbr_shapes and `--hbr-shape`, against independent
integrals over the square and against NASA CARA's expected values (research note §7.2-7.3).

References written here, sharing no code with rmm:
- `dblquad_square`: scipy dblquad of the plain 2-D Gaussian density over the square, in the square's
  own frame (p along the miss vector, q across it), for moderate cases;
- `corner_quad_square`: in the covariance's principal axes, scipy quad along the major axis of the
  exact chord probability across the minor axis (scipy.special.ndtr), split at the square's corners
  and at the mean: for the thin, oblique and large-square cases where dblquad gives up.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import dblquad, quad
from scipy.optimize import minimize_scalar
from scipy.special import ndtr

from rmm.assess import assess_cdm
from rmm.cdm import read_cdm
from rmm.config import Settings
from rmm.risk.hbr_shapes import foster_square, pc_chan, pc_foster, square_half_side
from rmm.risk.maxpc import alfano_max, frisbee_max
from rmm.risk.pc2d import chan, foster

SAMPLES = Path(__file__).parent / "data" / "cara"
_S = Settings()


def settings(shape):
    return _S.model_copy(update={"risk": _S.risk.model_copy(update={"hbr_shape": shape}),
                                 "validity": _S.validity.model_copy(update={"nc3d": False})})


def _square_frame(miss, cov):
    m = np.asarray(miss, float)
    n = np.linalg.norm(m)
    u = m / n if n > 0 else np.linalg.eigh(cov)[1][:, 1]
    rot = np.array([u, [-u[1], u[0]]])
    return rot @ m, rot @ np.asarray(cov, float) @ rot.T


def dblquad_square(miss, cov, a):
    mu, c = _square_frame(miss, cov)
    inv, det = np.linalg.inv(c), np.linalg.det(c)

    def f(q, p):
        d = np.array([p - mu[0], q - mu[1]])
        return math.exp(-0.5 * d @ inv @ d) / (2 * math.pi * math.sqrt(det))

    return dblquad(f, -a, a, -a, a, epsabs=0.0, epsrel=1e-11)[0]


def corner_quad_square(s1, s2, mx, my, a):
    """Pc of N((mx, my), diag(s1², s2²)) over the square of half side a centred on the origin,
    aligned with (mx, my)."""
    m = math.hypot(mx, my)
    u = np.array([mx, my]) / m
    w = np.array([-u[1], u[0]])
    xs = sorted(a * (i * u[0] + j * w[0]) for i in (-1, 1) for j in (-1, 1))

    def chord(x):
        lo, hi = -math.inf, math.inf
        for cx, cy in ((u[0], u[1]), (w[0], w[1])):  # |cx x + cy y| <= a
            if abs(cy) < 1e-300:
                if abs(cx * x) > a:
                    return None
                continue
            b1, b2 = (-a - cx * x) / cy, (a - cx * x) / cy
            lo, hi = max(lo, min(b1, b2)), min(hi, max(b1, b2))
        return (lo, hi) if hi > lo else None

    def f(x):
        c = chord(x)
        if c is None:
            return 0.0
        return (math.exp(-0.5 * ((x - mx) / s1) ** 2) / (math.sqrt(2 * math.pi) * s1)
                * (ndtr((c[1] - my) / s2) - ndtr((c[0] - my) / s2)))

    pts = [p for p in xs[1:-1] + [mx] if xs[0] < p < xs[-1]]
    return quad(f, xs[0], xs[-1], points=pts, epsabs=0.0, epsrel=1e-12, limit=5000)[0]


def _rotated(s1, s2, angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c * c * s1**2 + s * s * s2**2, c * s * (s1**2 - s2**2)],
                     [c * s * (s1**2 - s2**2), s * s * s1**2 + c * c * s2**2]]), c, s


def _rel(a, b):
    return abs(a - b) / abs(b)


def test_square_against_dblquad_over_the_square():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(40):
        s1 = 10 ** rng.uniform(0, 3)
        s2 = s1 / 10 ** rng.uniform(0, 2.5)
        cov, c, s = _rotated(s1, s2, rng.uniform(0, math.pi))
        l, ph = rng.uniform(0, 5), rng.uniform(0, 2 * math.pi)
        xp, yp = l * s1 * math.cos(ph), l * s2 * math.sin(ph)
        miss = np.array([c * xp - s * yp, s * xp + c * yp])
        a = s2 * 10 ** rng.uniform(-2, 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = dblquad_square(miss, cov, a)
        worst = max(worst, _rel(float(foster_square(miss, cov, a)), ref))
    assert worst < 1e-9  # measured 2.6e-12


def test_square_against_corner_quadrature_on_hard_cases():
    """Thin (σ ratio to 3e3), oblique covariances, squares from 0.1 σ_minor to 1e3 σ_minor, the
    miss inside, on the edge and far outside."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for k in range(60):
        s1 = 10 ** rng.uniform(0, 3)
        s2 = s1 / 10 ** rng.uniform(0, 3.5)
        angle = rng.uniform(0, math.pi)
        cov, c, s = _rotated(s1, s2, angle)
        a = s2 * 10 ** rng.uniform(-1, 3)
        mag = rng.uniform(0, 3) * a if k % 2 else rng.uniform(0, 8) * s1
        ph = rng.uniform(0, 2 * math.pi)
        miss = mag * np.array([math.cos(ph), math.sin(ph)])
        mp = np.array([[c, s], [-s, c]]) @ miss
        ref = corner_quad_square(s1, s2, mp[0], mp[1], a)
        got = float(foster_square(miss, cov, a))
        worst = max(worst, _rel(got, ref) if ref > 1e-200 else got)
    assert worst < 1e-9  # measured 2.2e-11


def test_square_contains_the_disk_and_the_equal_area_square_tends_to_the_disk():
    rng = np.random.default_rng(5)
    for _ in range(30):
        s1 = 10 ** rng.uniform(1, 3)
        cov, *_ = _rotated(s1, s1 / 10 ** rng.uniform(0, 2), rng.uniform(0, math.pi))
        miss = rng.normal(size=2) * s1
        h = 10 ** rng.uniform(-1, 1.5)
        circle, square = float(foster(miss, cov, h)), float(pc_foster(miss, cov, h, "square"))
        assert square >= circle * (1 - 1e-12)
    # small against the covariance, only the area counts: the shapes differ by their second
    # moments, a relative O((HBR/σ)²) (1.3e-5 at HBR = σ_minor/100 here)
    cov, *_ = _rotated(300.0, 50.0, 0.7)
    miss = np.array([120.0, -40.0])
    for h, tol in ((0.5, 3e-5), (0.05, 3e-7)):
        eq = float(pc_foster(miss, cov, h, "square-equal-area"))
        assert _rel(eq, float(foster(miss, cov, h))) < tol
        assert _rel(float(pc_foster(miss, cov, h, "square")), 4 / math.pi * eq) < tol


def test_square_follows_the_miss_vector():
    """The same encounter in a rotated basis: the square turns with the miss, Pc does not change;
    the same covariance with the miss in another direction (same Mahalanobis distance) does."""
    cov, *_ = _rotated(400.0, 30.0, 0.3)
    miss, a = np.array([60.0, 25.0]), 40.0
    base = float(foster_square(miss, cov, a))
    for t in (0.4, 1.9, -2.5):
        r = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        assert _rel(float(foster_square(r @ miss, r @ cov @ r.T, a)), base) < 1e-12
    assert float(foster_square(np.array([25.0, 60.0]), cov, a)) != pytest.approx(base, rel=1e-3)


def test_half_sides_and_chan_of_the_equal_area_disk():
    assert float(square_half_side(10.0, "square")) == 10.0
    assert float(square_half_side(10.0, "square-equal-area")) == pytest.approx(
        5.0 * math.sqrt(math.pi), rel=1e-15)
    cov, *_ = _rotated(300.0, 50.0, 0.7)
    miss = np.array([120.0, -40.0])
    assert float(pc_chan(miss, cov, 10.0, "square-equal-area")) == float(chan(miss, cov, 10.0))
    assert float(pc_chan(miss, cov, 10.0, "square")) == float(chan(miss, cov,
                                                                   20.0 / math.sqrt(math.pi)))


def _brent_max(fun, lo, hi):
    return -minimize_scalar(lambda x: -fun(x), bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10}).fun


def _reference_pc(cov, miss, a):
    """corner_quad_square of a general covariance (principal axes by numpy.linalg.eigh)."""
    lam, vec = np.linalg.eigh(cov)
    q = vec.T @ miss  # components along the minor, then the major axis
    return corner_quad_square(math.sqrt(lam[1]), math.sqrt(lam[0]), q[1], q[0], a)


@pytest.mark.parametrize("shape", ["square", "square-equal-area"])
@pytest.mark.parametrize("s1, s2, angle, miss", [
    (400.0, 40.0, 0.4, (150.0, 90.0)), (90.0, 60.0, 2.0, (-30.0, 200.0)),
    (2000.0, 15.0, 1.2, (500.0, -80.0))])
def test_maximum_pc_of_a_square_against_an_independent_maximisation(shape, s1, s2, angle, miss):
    """Alfano: the covariance scaled and the square integrated; Frisbee: the worst rank-one
    covariance along the miss added; both maximised here by scipy's bounded Brent search over
    the corner-quadrature reference."""
    a = float(square_half_side(12.0, shape))
    cov, *_ = _rotated(s1, s2, angle)
    miss = np.array(miss)
    u = miss / np.linalg.norm(miss)
    best = _brent_max(lambda x: _reference_pc(math.exp(2 * x) * cov, miss, a), -8, 6)
    assert _rel(float(alfano_max(miss, cov, 12.0, shape).pc), best) < 1e-7
    best = _brent_max(lambda x: _reference_pc(cov + math.exp(2 * x) * np.outer(u, u), miss, a),
                      -3, 10)
    assert _rel(float(frisbee_max(miss, cov, 12.0, shape)), best) < 1e-7


# ----------------------------------------------------------------------------- CARA's values


def _assess_one_covariance(name, zeroed, hbr, shape):
    """rmm assess of a CARA sample with the covariance of object `zeroed` set to zero: the other
    object's covariance alone, Frisbee's maximum Pc (CARA's FrisbeeMaxPc with C1 or C2 := 0)."""
    cdm = read_cdm(SAMPLES / name, lenient=True).cdm
    (cdm.object1 if zeroed == 1 else cdm.object2).data.covariance_rtn = np.zeros((6, 6))
    a = assess_cdm(cdm, settings=settings(shape), hbr_override=hbr)
    assert a.error is None and a.pc.max_method == "frisbee", a.error
    return a


@pytest.mark.parametrize("hbr, expected", [(5.0, 4.3e-5), (10.0, 1.71e-4)])
def test_cara_frisbee_test01(hbr, expected):
    """FrisbeeMaxPcTestCase_Test01 with C2 := 0 (the primary's covariance alone): 4.3e-5 at HBR 5
    and 1.71e-4 at HBR 10 (abs 5e-7), each equal to Pc2D_Foster with both covariances (rel 1e-4)
    (research note §7.3)."""
    a = _assess_one_covariance("FrisbeeMaxPcTestCase_Test01.cdm", 2, hbr, "circle")
    assert abs(a.pc.frisbee_max - expected) < 5e-7
    both = assess_cdm(read_cdm(SAMPLES / "FrisbeeMaxPcTestCase_Test01.cdm", lenient=True).cdm,
                      settings=settings("circle"), hbr_override=hbr)
    assert _rel(a.pc.frisbee_max, both.pc.foster) < 1e-4
    assert abs(both.pc.foster - expected) < 5e-7


# SingleCovTestCase1-k, FrisbeeMaxPc 'squareEquArea': (C1 := 0 i.e. secondary covariance only,
# C2 := 0 i.e. primary only) at HBR 70, then at HBR 20 (research note §7.3, rel 1e-2)
SINGLECOV = {
    "1-1": (3.1394e-6, 3.1860e-4, 2.5628e-7, 2.6520e-5),
    "1-3": (7.1823e-4, 1.5071e-3, 6.2288e-5, 4.2044e-4),
    "1-4": (3.3299e-4, 4.2791e-4, 2.7330e-5, 3.5247e-5),
    "1-5": (9.8187e-7, 3.3912e-4, 8.0154e-8, 2.8746e-5),
    "1-6": (9.7227e-5, 5.8415e-4, 7.9600e-6, 5.4289e-5),
    "1-7": (1.4561e-4, 7.0648e-4, 1.1887e-5, 5.7679e-5),
    "1-8": (1.4553e-4, 8.0636e-4, 1.1880e-5, 6.5836e-5),
    "1-9": (1.3853e-4, 6.7446e-4, 1.1309e-5, 5.5064e-5),
    "1-10": (5.1819e-6, 3.9759e-4, 4.2302e-7, 3.5481e-5),
    "1-11": (1.7958e-5, 1.7066e-4, 1.4659e-6, 1.3941e-5),
    "1-12": (2.6764e-1, 2.6808e-1, 5.4455e-2, 7.6646e-2),
    "1-13": (8.4809e-4, 4.5470e-3, 6.9822e-5, 1.0159e-3),
    "1-14": (3.3442e-4, 7.8710e-4, 2.7323e-5, 6.4567e-5),
    "1-15": (1.1225e-3, 1.1361e-3, 1.6925e-4, 2.0861e-4),
}


@pytest.mark.parametrize("case", sorted(SINGLECOV))
def test_cara_singlecov_frisbee_equal_area_square(case):
    sec70, pri70, sec20, pri20 = SINGLECOV[case]
    name = f"SingleCovTestCase{case}.cdm"
    for hbr, sec, pri in ((70.0, sec70, pri70), (20.0, sec20, pri20)):
        secondary_only = _assess_one_covariance(name, 1, hbr, "square-equal-area")
        primary_only = _assess_one_covariance(name, 2, hbr, "square-equal-area")
        assert secondary_only.hbr_shape == "square-equal-area"
        assert _rel(secondary_only.pc.frisbee_max, sec) < 1e-2, (hbr, "C1 := 0")
        assert _rel(primary_only.pc.frisbee_max, pri) < 1e-2, (hbr, "C2 := 0")


def test_cli_hbr_shape_option_and_json():
    f = Path(__file__).parents[1] / "fixtures" / "cdm" / "leo_head_on.kvn"
    out = {}
    for shape in ("circle", "square", "square-equal-area"):
        p = subprocess.run([sys.executable, "-m", "rmm", "assess", "--json", "--hbr-shape", shape,
                            str(f)], capture_output=True, text=True, timeout=60)
        assert p.returncode == 1, p.stderr  # Pc 4e-4: an alert
        out[shape] = json.loads(p.stdout)
        assert out[shape]["hbr_shape"] == shape
    assert out["square"]["pc"]["foster"] > out["circle"]["pc"]["foster"]
    assert _rel(out["square-equal-area"]["pc"]["foster"], out["circle"]["pc"]["foster"]) < 1e-2
    p = subprocess.run([sys.executable, "-m", "rmm", "assess", "--hbr-shape", "oval", str(f)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.strip().splitlines() == [
        "rmm: --hbr-shape: must be one of circle, square, square-equal-area, got 'oval'"]
