"""Synthetic report inputs built from plain arrays (no CDM, no risk engine).

The maneuver sweep uses the linearised in-track response (Aida eq. 7 secular term plus the
once-per-orbit radial/along-track oscillation of a tangential burn), which is enough to exercise
the figures; the numbers are not a reference for anything.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta

import numpy as np

from rmm.report.model import (
    BplaneInput,
    EventLabel,
    HistoryInput,
    ManeuverInput,
    ReportInput,
    TradeSpaceInput,
)

TCA = datetime(2026, 12, 16, 3, 14, 15, 926000, tzinfo=UTC)
LABEL = EventLabel("SAT-A (12345)", "FENGYUN 1C DEB (31415)", TCA)
MISS_XY = np.array([-120.0, 260.0])
COV_XY = np.array([[180.0**2, 0.6 * 180 * 900], [0.6 * 180 * 900, 900.0**2]])
HBR = 12.0
N_MOTION = 2 * math.pi / 5640.0  # rad/s, ~94 min orbit


def _pc(xy: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(COV_XY)
    l2 = np.einsum("...i,ij,...j->...", xy, inv, xy)
    return HBR**2 / (2 * math.sqrt(np.linalg.det(COV_XY))) * np.exp(-0.5 * l2)


def bplane() -> BplaneInput:
    return BplaneInput(LABEL, MISS_XY, COV_XY, HBR,
                       along_track_xy1=np.array([0.15, 0.99]), sigma_t1=60.0,
                       along_track_xy2=np.array([-0.2, 0.7]), sigma_t2=250.0,
                       pc=float(_pc(MISS_XY)))


def maneuver(dv=(-0.02, -0.01, 0.01, 0.02), hours: float = 6.0, step_s: float = 60.0):
    t = np.arange(0.0, hours * 3600 + 1, step_s)
    dv = np.asarray(dv)
    nt = N_MOTION * t[:, None]
    d_r = 2 * dv / N_MOTION * (1 - np.cos(nt))  # radial
    d_t = 3 * dv * t[:, None] - 4 * dv / N_MOTION * np.sin(nt)  # along-track (Aida eq. 7 term)
    sep = np.stack([d_r, -d_t, np.zeros_like(d_r)], axis=-1)
    # plane axes: x ~ radial, y ~ mostly along-track in this synthetic geometry
    xy = MISS_XY + np.stack([d_r, -0.9 * d_t], axis=-1)
    sep = sep + np.array([MISS_XY[0], MISS_XY[1], 30.0])
    err = np.abs(d_t) * np.abs(dv) > 200 * 0.02  # some points flagged
    return ManeuverInput(LABEL, dv, t, _pc(xy), xy, sep, err, MISS_XY, COV_XY, HBR)


def tradespace(with_ground_track: bool = True) -> TradeSpaceInput:
    dv = np.linspace(-0.02, 0.02, 81)
    ph = np.linspace(0, 24 * 3600, 97)
    shift = 3 * dv[None, :] * ph[:, None]  # Aida eq. 7 / McKinley in-track shift
    xy = MISS_XY + np.stack([np.zeros_like(shift), -shift], axis=-1)
    miss = np.hypot(xy[..., 0], xy[..., 1])
    ge = -4.5e5 * dv * np.abs(dv) * 1e2 if with_ground_track else None
    return TradeSpaceInput(LABEL, dv, ph, miss, float(np.hypot(*MISS_XY)), pc=_pc(xy),
                           ground_track_error_m=ge)


def history(k: int = 6) -> HistoryInput:
    created = [TCA - timedelta(days=5) + timedelta(hours=16 * i) for i in range(k)]
    pc = np.array([2e-6, 8e-6, 3e-5, 1.2e-4, 9e-5, 2.1e-4])[:k]
    miss = np.array([900.0, 620, 410, 300, 320, 286])[:k]
    sig = np.array([1500.0, 1100, 800, 520, 450, 402])[:k]
    return HistoryInput(LABEL, created, pc, miss, sig)


def summary() -> dict:
    return {
        "file": "fixtures/cdm/leo_high_pc.kvn",
        "message_id": "SYNTH/2026-350/0001",
        "conjunction_id": "EVT 2026/0042",
        "creation_date": (TCA - timedelta(days=1)).isoformat(),
        "originator": "TEST",
        "object1": {"designator": "12345", "name": "SAT-A"},
        "object2": {"designator": "31415", "name": "FENGYUN 1C DEB"},
        "tca": TCA.isoformat(),
        "tca_shift_s": 0.0004,
        "miss_distance_m": float(np.hypot(*MISS_XY)),
        "miss_rtn_m": [-120.0, 250.0, 70.0],
        "relative_speed_mps": 14200.0,
        "hbr_m": HBR,
        "hbr_source": "cdm-comment",
        "pc": {"foster": float(_pc(MISS_XY)), "chan": float(_pc(MISS_XY)) * 1.01, "max": 4e-3},
        "pc_reported": 1.4e-4,
        "covariance_repaired": False,
        "risk": "RED",
        "flags": [],
    }


def report_input(history_too: bool = True) -> ReportInput:
    m = maneuver()
    return ReportInput(summary=summary(), bplane=bplane(), maneuver=m, tradespace=tradespace(),
                       history=history() if history_too else None,
                       extra_json={"maneuver": {"recommendations": [
                           {"epoch_offset_s": 2820.0, "dv_mps": -0.01, "pc": 3e-7,
                            "miss_distance_m": 1250.0, "delta_sma_m": -17.8},
                           {"epoch_offset_s": 8460.0, "dv_mps": 0.01, "pc": 2e-8,
                            "miss_distance_m": 1900.0, "delta_sma_m": 17.8}]}})


def synthetic_assessment(miss_rtn=(30.0, 150.0, 0.0), sigma_rtn=(40.0, 300.0, 30.0), hbr=10.0,
                         message_id="SYNTH-LEO-0001", conjunction_id=None,
                         created=None):
    """An Assessment of support.synthetic.leo_crossing built with the public geometry and Pc
    functions (no CDM reader needed), and the states the maneuver sweep needs."""
    from rmm.assess import Assessment, ObjectSummary
    from rmm.assess.steps2d import encounter2d
    from rmm.geometry.encounter import encounter_geometry
    from rmm.geometry.frames import rtn_basis
    from rmm.risk.pc2d import foster
    from support.synthetic import leo_crossing

    r1, v1, r2, v2, cov, hbr = leo_crossing(miss_rtn=miss_rtn, sigma_rtn=sigma_rtn, hbr=hbr)
    enc = encounter_geometry(r1, v1, cov, r2, v2, np.zeros((3, 3)))
    miss_xy, cov_xy = np.asarray(enc.miss_xy), np.asarray(enc.cov_xy)
    pc = float(np.asarray(foster(miss_xy, cov_xy, np.asarray(hbr))))
    a = Assessment(file="synthetic", message_id=message_id, conjunction_id=conjunction_id,
                   originator="TEST", creation_date=(created or TCA - timedelta(days=1)).isoformat(),
                   tca=TCA.isoformat(), tca_refined=TCA.isoformat(), tca_shift_s=0.0,
                   miss_distance_m=float(np.linalg.norm(r2 - r1)),
                   miss_rtn_m=(np.asarray(rtn_basis(r1, v1)) @ (r2 - r1)).tolist(),
                   relative_speed_mps=float(np.linalg.norm(v2 - v1)),
                   encounter=encounter2d(miss_xy, cov_xy), hbr_m=hbr, hbr_source="config",
                   pc_reported=pc * 1.2, risk="RED" if pc >= 1e-4 else "YELLOW",
                   alert=pc >= 1e-5, alert_pc=1e-5)
    a.objects = [ObjectSummary("OBJECT1", "12345", "SAT-A", has_covariance=True),
                 ObjectSummary("OBJECT2", "31415", "FENGYUN 1C DEB", has_covariance=True)]
    a.pc.foster = a.pc.chan = a.pc.recommended = pc
    a.pc.recommended_method = "foster"
    a.pc.max = min(1.0, hbr**2 / (math.e * math.sqrt(np.linalg.det(cov_xy))
                                  * float(miss_xy @ np.linalg.solve(cov_xy, miss_xy))))
    a.pc.max_method = "alfano"
    a.pc_relative_difference = (pc - a.pc_reported) / a.pc_reported
    return a, (r1, v1, r2, v2, cov, hbr)
