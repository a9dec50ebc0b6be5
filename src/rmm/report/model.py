"""Plain inputs of the report: one dataclass per figure, one for the summary.

The report never computes Pc from a CDM itself; `rmm.report.adapt` fills these from an assessment and
a maneuver sweep, and tests fill them from arrays they construct. All values SI (m, m/s, s, m^2),
times timezone-aware UTC.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np

from rmm import fmt


@dataclass(frozen=True)
class EventLabel:
    """What a figure title names: the two objects and the TCA."""

    object1: str
    object2: str
    tca: datetime

    def title(self, what: str) -> str:
        return f"{what}\n{self.object1} vs {self.object2} — TCA {fmt.utc(self.tca)}"


@dataclass(frozen=True)
class BplaneInput:
    """bplane.png: the encounter plane centred on the primary (x ~ primary radial, Aida §2.4)."""

    label: EventLabel
    miss_xy: np.ndarray  # (2,) secondary relative to primary in the encounter plane [m]
    cov_xy: np.ndarray  # (2,2) combined position covariance in the plane [m^2]
    hbr: float  # hard-body radius [m]
    # Along-track uncertainty paths (Aida §2.4): projections on the plane of each object's
    # along-track unit vector, and that object's 1-sigma along-track position uncertainty [m].
    along_track_xy1: np.ndarray | None = None
    sigma_t1: float | None = None
    along_track_xy2: np.ndarray | None = None
    sigma_t2: float | None = None
    pc: float | None = None  # the headline Pc, shown in the legend


@dataclass(frozen=True)
class ManeuverInput:
    """maneuver_bplane.png and maneuver_epoch.png: the Δv × epoch sweep (Aida §3.3-3.4, Figs. 3-5)."""

    label: EventLabel
    dv_mps: np.ndarray  # (n,) the Δv options [m/s], signed (+ along velocity)
    epoch_offsets_s: np.ndarray  # (m,) seconds before TCA, >= 0
    pc: np.ndarray  # (m, n)
    xy: np.ndarray  # (m, n, 2) post-maneuver relative position in the ORIGINAL encounter plane [m]
    sep_rtn: np.ndarray  # (m, n, 3) post-maneuver R/T/N separations [m]
    bplane_error: np.ndarray  # (m, n) bool: differs from the original plane by more than the tolerance
    miss_xy: np.ndarray  # (2,) no-burn position [m]
    cov_xy: np.ndarray  # (2,2) [m^2]
    hbr: float
    target_pc: float | None = 1e-6  # None when the sizing aims at a miss distance instead
    bplane_tolerance_m: float = 1.0
    direction: str = "intrack"
    # the options table (rmm.maneuver.plan.recommendations): per Δv option (column), the burn
    # epoch the table lists [s before TCA] and whether it meets the target; `recommended`: the
    # column of the recommended option (rmm.report.adapt.recommended_option), None for none
    table_epoch_s: np.ndarray | None = None  # (n,)
    table_meets_target: np.ndarray | None = None  # (n,) bool
    recommended: int | None = None


@dataclass(frozen=True)
class TradeSpaceInput:
    """tradespace.png: McKinley Fig. 2, miss distance over Δv × phasing time."""

    label: EventLabel
    dv_mps: np.ndarray  # (n,)
    phasing_s: np.ndarray  # (m,) phasing time before TCA [s]
    miss_distance_m: np.ndarray  # (m, n)
    no_burn_miss_m: float
    pc: np.ndarray | None = None  # (m, n), optional
    ground_track_error_m: np.ndarray | None = None  # (n,) McKinley eqs. 13-14, when configured
    source: str = "two-body sweep"  # what computed the grid (shown in the title)
    pc_levels: tuple[float, ...] = (1e-4, 1e-5, 1e-6, 1e-7)  # Pc contour lines drawn


@dataclass(frozen=True)
class HistoryInput:
    """history.png: several CDMs of one event against CDM creation time."""

    label: EventLabel
    creation: list[datetime]
    pc: np.ndarray  # (k,)
    miss_distance_m: np.ndarray  # (k,)
    sigma_m: np.ndarray  # (k,) covariance size: sqrt(sigma_major * sigma_minor) in the plane [m]
    alert_pc: float = 1e-5


@dataclass
class ReportInput:
    """Everything `write_report` needs, already computed."""

    summary: dict[str, Any]  # see rmm.report.summary.SUMMARY_KEYS
    bplane: BplaneInput | None = None
    maneuver: ManeuverInput | None = None
    tradespace: TradeSpaceInput | None = None
    history: HistoryInput | None = None
    extra_json: dict[str, Any] = field(default_factory=dict)
