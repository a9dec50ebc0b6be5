"""Adapters: from an `rmm.assess.Assessment` and its maneuver products (rmm.assess.products,
computed before the report) to the report's plain inputs. Nothing here computes a Pc, a sweep or
a state: it rearranges what it is given.

This is the only module of the report that knows the shapes of other layers' results; the figures and
summaries only see `rmm.report.model` dataclasses and the summary dict.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from rmm.fmt import parse_iso
from rmm.report.model import (
    BplaneInput,
    EventLabel,
    HistoryInput,
    ManeuverInput,
    TradeSpaceInput,
)

if TYPE_CHECKING:  # the products' shape only; they are computed by rmm.assess.products
    from rmm.assess.products import ManeuverProducts


def _obj(a: Any, i: int) -> dict[str, Any]:
    if len(a.objects) <= i:
        return {"designator": None, "name": None}
    o = a.objects[i]
    return {"designator": o.designator, "name": o.name, "object_type": o.object_type,
            "international_designator": o.international_designator,
            "has_covariance": o.has_covariance, "maneuverable": o.maneuverable}


def object_label(o: dict[str, Any]) -> str:
    name, des = o.get("name"), o.get("designator")
    if name and des and str(des) not in str(name):
        return f"{name} ({des})"
    return str(name or des or "unknown")


def event_label(a: Any) -> EventLabel:
    return EventLabel(object_label(_obj(a, 0)), object_label(_obj(a, 1)),
                      parse_iso(a.tca_refined or a.tca) or datetime.now(UTC))


def summary_from(a: Any, maneuver: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary dict (see rmm.report.summary) from an Assessment."""
    p = a.pc
    flags = []
    if a.short_term_valid is False:
        flags.append("2-D Pc assumptions violated (CARA's usage-violation indicators): "
                     + (", ".join(a.violations) or "the indicators did not converge"))
    flags += [f"covariance: {n}" for n in a.covariance_notes]
    flags += list(a.warnings)
    if p.unavailable_reason:
        flags.append(f"no 2-D Pc: {p.unavailable_reason}")
    pcs = {"foster": p.foster, "chan": p.chan, "max": p.max}
    for extra in ("nc3d", "montecarlo"):
        if getattr(p, extra, None) is not None:
            pcs[extra] = getattr(p, extra)
    return {
        "risk": a.risk or "UNKNOWN",
        "alert": a.alert,
        "alert_pc": a.alert_pc,
        "file": a.file,
        "message_id": a.message_id,
        "conjunction_id": a.conjunction_id,
        "creation_date": a.creation_date,
        "originator": a.originator,
        "object1": _obj(a, 0),
        "object2": _obj(a, 1),
        "tca": a.tca_refined or a.tca,
        "tca_cdm": a.tca,
        "tca_shift_s": a.tca_shift_s,
        "miss_distance_m": a.miss_distance_m,
        "miss_distance_reported_m": a.miss_distance_reported_m,
        "miss_rtn_m": a.miss_rtn_m,
        "relative_speed_mps": a.relative_speed_mps,
        "hbr_m": a.hbr_m,
        "hbr_source": a.hbr_source,
        "pc": pcs,
        "pc_max_method": p.max_method,
        "pc_headline": p.recommended,
        "pc_headline_method": p.recommended_method,
        "pc_headline_reason": p.recommended_reason,
        "pc_reported": a.pc_reported,
        "pc_reported_method": a.pc_reported_method,
        "pc_relative_difference": a.pc_relative_difference,
        "covariance_repaired": a.covariance_repaired,
        "short_term_valid": a.short_term_valid,
        "flags": flags,
        "encounter": None if a.encounter is None else {
            "sigma_major_m": a.encounter.sigma_major_m,
            "sigma_minor_m": a.encounter.sigma_minor_m,
            "angle_deg": a.encounter.angle_deg,
            "mahalanobis": a.encounter.mahalanobis},
        "maneuver": maneuver,
    }


def bplane_from(a: Any, along_track: dict[str, Any] | None = None) -> BplaneInput | None:
    """bplane.png input; `along_track`: rmm.assess.products.along_track_geometry's output, for
    the along-track paths (None: no paths)."""
    if a.encounter is None or a.hbr_m is None:
        return None
    extra = along_track
    return BplaneInput(event_label(a), np.asarray(a.encounter.miss_xy_m, dtype=float),
                       np.asarray(a.encounter.cov_xy_m2, dtype=float), float(a.hbr_m),
                       pc=a.pc.recommended, **(extra or {}))


def message_key(message_id: str | None, originator: str | None, creation_date: str | None,
                file: str | None = None) -> tuple:
    """What makes two CDMs the same message: the same MESSAGE_ID from the same ORIGINATOR with the
    same CREATION_DATE (a KVN and an XML copy of one message, or the same file twice). Without a
    MESSAGE_ID every file is its own message."""
    if not message_id:
        return ("file", file)
    return (message_id, originator, creation_date)


def distinct_messages(assessments: list[Any]) -> list[Any]:
    """The assessments with copies of the same message (message_key) dropped, first kept."""
    seen, out = set(), []
    for a in assessments:
        key = message_key(a.message_id, a.originator, a.creation_date, a.file)
        if key not in seen:
            seen.add(key)
            out.append(a)
    return out


def history_from(assessments: list[Any]) -> HistoryInput | None:
    """history.png input from several assessments of one event (None for fewer than two distinct
    messages: KVN and XML copies of one message are one point)."""
    pts = [a for a in distinct_messages(assessments) if a.creation_date and a.encounter is not None]
    if len(pts) < 2:
        return None
    latest = max(pts, key=lambda a: parse_iso(a.creation_date))
    return HistoryInput(
        event_label(latest),
        [parse_iso(a.creation_date) for a in pts],
        np.array([np.nan if a.pc.recommended is None else a.pc.recommended for a in pts]),
        np.array([a.miss_distance_m for a in pts], dtype=float),
        np.array([math.sqrt(a.encounter.sigma_major_m * a.encounter.sigma_minor_m)
                  for a in pts]),
        alert_pc=latest.alert_pc if latest.alert_pc is not None else 1e-5)


# --------------------------------------------------------------------------- maneuver products

def options_from(p: ManeuverProducts) -> dict[str, Any]:
    """The options table and its notes for the summary / result.json."""
    s = p.sweep
    flags = list(p.notes)
    if np.any(s.bplane_flag):
        flags.append(f"{int(np.sum(s.bplane_flag))} of {s.bplane_flag.size} sweep points exceed "
                     f"the B-plane error tolerance {s.bplane_tolerance_m:g} m (Aida §3.4)")
    if p.target_miss_m is not None:
        needed = not s.miss0_m >= p.target_miss_m
    else:
        needed = not (p.target_pc is not None and s.pc0 <= p.target_pc)
    t = np.asarray(s.epoch_offsets_s, dtype=float)
    return {"direction": s.direction, "target_pc": p.target_pc, "target_miss_m": p.target_miss_m,
            "needed": needed,
            "pc_method": p.pc_method,
            "options": p.recommendations,
            "recommended": recommended_option(p.recommendations, needed),
            "rule": "per option: the latest epoch (closest to TCA) meeting the target, else the "
                    "epoch where it does best",
            "epoch_range_s": [float(t.min()), float(t.max())] if t.size else [],
            "pc_no_burn": s.pc0, "miss_no_burn_m": s.miss0_m, "flags": flags}


def recommended_option(options: list[dict[str, Any]], needed: bool = True) -> int | None:
    """The option to recommend among the table's rows: of those meeting the target, the smallest
    |Δv| (the least fuel and the smallest change of orbit), then the latest burn epoch (closest
    to TCA: the most tracking before committing); None when no row meets the target or no
    maneuver is needed."""
    ok = [k for k, o in enumerate(options) if o.get("meets_target")]
    if not needed or not ok:
        return None
    return min(ok, key=lambda k: (abs(options[k]["dv_mps"]), options[k]["epoch_offset_s"]))


def maneuver_input_from(a: Any, p: ManeuverProducts) -> ManeuverInput:
    s = p.sweep
    rows = p.recommendations
    table = options_from(p)
    return ManeuverInput(
        event_label(a), np.asarray(s.dv_mps), np.asarray(s.epoch_offsets_s), np.asarray(s.pc),
        p.xy0, np.asarray(s.miss_rtn_m), np.asarray(s.bplane_flag),
        np.asarray(a.encounter.miss_xy_m, dtype=float),
        np.asarray(a.encounter.cov_xy_m2, dtype=float), float(a.hbr_m),
        target_pc=p.target_pc, bplane_tolerance_m=float(s.bplane_tolerance_m),
        direction=s.direction,
        table_epoch_s=np.array([r["epoch_offset_s"] for r in rows], dtype=float),
        table_meets_target=np.array([bool(r["meets_target"]) for r in rows]),
        recommended=table["recommended"])


def tradespace_from(a: Any, p: ManeuverProducts) -> TradeSpaceInput | None:
    t = p.trade
    if t is None:
        return None
    levels = tuple(sorted({lv for lv in (a.alert_pc, p.target_pc) if lv}, reverse=True))
    return TradeSpaceInput(event_label(a), np.asarray(t.dv_mps), np.asarray(t.epoch_offsets_s),
                           np.asarray(t.miss_distance_m), float(t.miss0_m), pc=np.asarray(t.pc),
                           ground_track_error_m=p.ground_track_error_m,
                           pc_levels=levels or (1e-4, 1e-6))
