"""Adapters: from an `rmm.assess.Assessment` (and a maneuver sweep) to the report's plain inputs.

This is the only module of the report that knows the shapes of other layers' results; the figures and
summaries only see `rmm.report.model` dataclasses and the summary dict.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Any

import numpy as np

from rmm.report.model import BplaneInput, EventLabel, HistoryInput


def _dt(iso: str | None) -> datetime | None:
    if not iso:
        return None
    t = datetime.fromisoformat(iso.replace("Z", "+00:00"))
    return t if t.tzinfo else t.replace(tzinfo=UTC)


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
                      _dt(a.tca_refined or a.tca) or datetime.now(UTC))


def summary_from(a: Any, maneuver: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary dict (see rmm.report.summary) from an Assessment."""
    p = a.pc
    flags = []
    if a.short_term_valid is False:
        flags.append("2-D Pc assumptions violated: " + ", ".join(a.violations))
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


def along_track_geometry(cdm: Any) -> dict[str, Any] | None:
    """Each object's along-track unit vector projected on the encounter plane and its σT [m].

    Recomputed from the CDM the same way as the assessment (inertial states, TCA refinement,
    encounter basis of rmm.encounter); None when the CDM does not allow it.
    """
    try:
        from rmm.encounter import encounter_basis, refine_tca
        from rmm.frames import itrf_to_inertial, rtn_basis

        states = []
        for obj in (cdm.object1, cdm.object2):
            x = np.asarray(obj.data.state, dtype=float)
            r, v = x[:3], x[3:]
            frame = str(getattr(obj.metadata.ref_frame, "value", obj.metadata.ref_frame))
            if frame.upper().startswith("ITRF"):
                r, v = (np.asarray(u, dtype=float) for u in itrf_to_inertial(r, v))
            states += [r, v]
        r1, v1, r2, v2 = states
        _, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
        plane = np.asarray(encounter_basis(r1, v1, r2, v2), dtype=float)[:2]
        out = {}
        for k, (obj, r, v) in enumerate(((cdm.object1, r1, v1), (cdm.object2, r2, v2)), 1):
            t_hat = np.asarray(rtn_basis(r, v), dtype=float)[1]
            cov = obj.data.covariance_rtn
            sig = math.sqrt(max(float(cov[1, 1]), 0.0)) if cov is not None else None
            out[f"along_track_xy{k}"] = plane @ t_hat
            out[f"sigma_t{k}"] = sig
        return out
    except Exception:  # the path is an extra; never fail a report for it
        return None


def bplane_from(a: Any, cdm: Any | None = None) -> BplaneInput | None:
    if a.encounter is None or a.hbr_m is None:
        return None
    extra = along_track_geometry(cdm) if cdm is not None else None
    return BplaneInput(event_label(a), np.asarray(a.encounter.miss_xy_m, dtype=float),
                       np.asarray(a.encounter.cov_xy_m2, dtype=float), float(a.hbr_m),
                       pc=a.pc.recommended, **(extra or {}))


def history_from(assessments: list[Any]) -> HistoryInput | None:
    """history.png input from several assessments of one event (None for fewer than two)."""
    pts = [a for a in assessments if a.creation_date and a.encounter is not None]
    if len(pts) < 2:
        return None
    latest = max(pts, key=lambda a: _dt(a.creation_date))
    return HistoryInput(
        event_label(latest),
        [_dt(a.creation_date) for a in pts],
        np.array([np.nan if a.pc.recommended is None else a.pc.recommended for a in pts]),
        np.array([a.miss_distance_m for a in pts], dtype=float),
        np.array([math.sqrt(a.encounter.sigma_major_m * a.encounter.sigma_minor_m)
                  for a in pts]),
        alert_pc=latest.alert_pc if latest.alert_pc is not None else 1e-5)


def event_key(a: Any) -> tuple:
    """Which CDMs describe the same event: the conjunction id, else the pair and the TCA (to 10 min)."""
    if a.conjunction_id:
        return ("id", a.conjunction_id)
    tca = _dt(a.tca)
    bucket = None if tca is None else round(tca.timestamp() / 600.0)
    ids = tuple(o.designator for o in a.objects)
    return ("pair", ids, bucket)
