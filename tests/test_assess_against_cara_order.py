"""rmm assess's Foster Pc against an independent computation in CARA's order (issue 14, item 1).

CARA rotates each RTN covariance into the inertial frame with the CDM's own state of that object
(the RTN frame of a CDM is the one of its state at its TCA), and only then moves the states
linearly to the refined TCA, covariances unchanged (research note §5.2). The reference
(assess_reference.cara_order_pc) does exactly that from the CDM numbers, in 40-digit decimal
arithmetic, in CARA's conjunction plane (x̂ along the corrected miss vector), with its own
1-D scipy quadrature; it shares no code with rmm.

Measured (this file, every fixture and every CARA sample): worst relative difference 5.8e-11
(SingleCovTestCase1-10, Pc 5.6e-90, σ ratio ~800 at a 33 km miss); the former order (states moved
first, covariances rotated with the moved states) was off by up to 4.9e-3 on the same files.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import assess_cdm
from rmm.cdm import read_cdm
from rmm.config import Settings
from support.assess_reference import (
    cara_order_pc,
    cara_pc_for_cdm,
    cara_principal,
    fake_cdm,
    old_order_pc,
    old_order_pc_for_cdm,
    rtn_cov,
)

ROOT = Path(__file__).parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
SAMPLES = Path(__file__).parent / "data" / "cara"
FILES = (sorted(FIXTURES.glob("*.kvn")) + sorted(FIXTURES.glob("*.xml"))
         + sorted(SAMPLES.glob("*.cdm")))
_S = Settings()
NO_3D = _S.model_copy(update={"validity": _S.validity.model_copy(update={"nc3d": False})})
TOL = 1e-9


def _rel(a, b):
    return abs(a - b) / abs(b)


def _thin_far_event(dt_off=0.002):
    """Two LEO objects crossing at 150°, 30 km apart across the relative velocity, given 2 ms
    before their closest approach; along-track sigmas of 50 and 15 km against radial ones of 2
    and 3 m: a conjunction-plane covariance with σ_major/σ_minor = 830."""
    mu, alt = 3.986004418e14, 7.0e6
    speed = np.sqrt(mu / alt)
    a = np.radians(150.0)
    r1, v1 = np.array([alt, 0.0, 0.0]), np.array([0.0, speed, 0.0])
    v2 = speed * np.array([0.0, np.cos(a), np.sin(a)])
    dv = v2 - v1
    across = np.cross(dv, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    r2 = r1 + 30_000.0 * across + np.array([30.0, 0.0, 0.0]) - dv * dt_off
    cov1 = rtn_cov(2.0, 50_000.0, 10.0, vel=1e-2)
    cov2 = rtn_cov(3.0, 15_000.0, 15.0, vel=1e-2)
    return np.r_[r1, v1], np.r_[r2, v2], cov1, cov2


def test_the_order_matters_on_a_thin_covariance_at_a_far_miss():
    s1, s2, c1, c2 = _thin_far_event()
    hbr = 20.0
    mx, my, lam1, lam2, miss, _ = cara_principal(s1, "EME2000", c1, s2, "EME2000", c2, hbr)
    assert 700 < np.sqrt(lam1 / lam2) < 900 and 29_000 < miss < 31_000
    new = cara_order_pc(s1, "EME2000", c1, s2, "EME2000", c2, hbr)
    old = old_order_pc(s1, "EME2000", c1, s2, "EME2000", c2, hbr)
    assert new > 1e-12
    assert _rel(old, new) > 1e-3  # the former order is wrong here (measured: 2.8e-2)
    a = assess_cdm(fake_cdm(s1, s2, c1, c2, comment_hbr=hbr), settings=NO_3D)
    assert a.error is None, a.error
    assert abs(a.tca_shift_s - 0.002) < 1e-6
    assert _rel(a.pc.foster, new) <= TOL


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_foster_in_cara_order_on_every_fixture_and_sample(path):
    cdm = read_cdm(path, lenient=True).cdm
    a = assess_cdm(cdm, settings=NO_3D, source=str(path))
    assert a.error is None, a.error
    assert a.pc.foster is not None, a.pc.unavailable_reason
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's quad on the integrands that are 0 throughout
        ref = cara_pc_for_cdm(cdm, a.hbr_m)
    if ref == 0.0:  # below the smallest double (30 km misses on 100 m covariances)
        assert a.pc.foster < 1e-300
    else:
        assert _rel(a.pc.foster, ref) <= TOL, (a.pc.foster, ref)


def test_the_samples_include_cases_where_the_order_matters():
    """On the thin SingleCov samples the former order is off by more than 1e-4 (up to 4.9e-3),
    so the test above does tell the two orders apart on real CDMs."""
    worst = 0.0
    for name in ("SingleCovTestCase1-10.cdm", "SingleCovTestCase1-14.cdm"):
        cdm = read_cdm(SAMPLES / name, lenient=True).cdm
        a = assess_cdm(cdm, settings=NO_3D)
        worst = max(worst, _rel(old_order_pc_for_cdm(cdm, a.hbr_m), cara_pc_for_cdm(cdm, a.hbr_m)))
    assert worst > 1e-3


def test_cara_test08_foster_circle():
    """CARA's Pc2D_Foster 'circle' on OmitronTestCase_Test08_3DNc at HBR 20: 2.2660816e-20
    (research note §7.2, rel 1e-3)."""
    cdm = read_cdm(SAMPLES / "OmitronTestCase_Test08_3DNc.cdm", lenient=True).cdm
    a = assess_cdm(cdm, settings=NO_3D, hbr_override=20.0)
    assert _rel(a.pc.foster, 2.2660816e-20) < 1e-3
