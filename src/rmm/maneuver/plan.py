"""Everything `rmm maneuver` reports for one conjunction, as one JSON-ready dict (the CLI prints)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rmm import fmt
from rmm.config import Settings
from rmm.maneuver.analytic import GroundTrackInputs, max_ground_track_error, trade_space
from rmm.maneuver.gsoc import Conjunction, SweepResult, burn_states, direction_vectors, evaluate, sweep
from rmm.maneuver.sizing import (
    chan_intrack,
    evaluate_options,
    general_direction,
    min_dv_for_target,
    radial_option,
)


def _f(x) -> float | None:
    v = float(x)
    return v if math.isfinite(v) else None


def _list(a) -> Any:
    a = np.asarray(a, float)
    out = a.tolist()
    if np.all(np.isfinite(a)):
        return out

    def fix(x):
        if isinstance(x, list):
            return [fix(y) for y in x]
        return x if math.isfinite(x) else None

    return fix(out)


def ground_track_inputs(settings: Settings) -> GroundTrackInputs | None:
    m = settings.maneuver
    if not m.ground_track:
        return None
    return GroundTrackInputs(m.gt_initial_error_m, m.gt_error_rate_mps,
                             m.gt_ballistic_coefficient_m2_per_kg, m.gt_density_kg_m3)


def recommendations(c: Conjunction, epochs, options, direction, target_pc, target_miss):
    """One row per Δv option: the latest grid epoch (closest to TCA) at which the option meets the
    target, else the epoch where it does best (flagged `meets_target = false`)."""
    epochs = np.asarray(epochs, float)
    opts = np.asarray(options, float)
    if opts.size == 0:
        return []
    b = burn_states(c, epochs)
    u = direction_vectors(b, direction)
    out = evaluate(c, b, opts[None, :, None] * u[:, None, :])
    return recommendations_from(epochs, opts, out.pc, out.miss_distance, out.delta_sma,
                                out.miss_rtn[..., 0], out.bplane_error, target_pc, target_miss)


def recommendations_from(epochs, options, pc, miss, delta_sma, radial, bplane_error, target_pc,
                         target_miss):
    """`recommendations` from a sweep already computed over epochs (m,) x options (n,): arrays
    (m, n) of Pc, miss distance, ΔSMA, radial separation and B-plane error."""
    epochs = np.asarray(epochs, float)
    opts = np.asarray(options, float)
    out_pc, out_miss = np.asarray(pc), np.asarray(miss)
    rows = []
    for j, dv in enumerate(opts):
        pc, miss = out_pc[:, j], out_miss[:, j]
        ok = (miss >= target_miss) if target_miss is not None else (pc <= target_pc)
        if np.any(ok):
            i = int(np.flatnonzero(ok)[np.argmin(epochs[ok])])
        else:
            i = int(np.argmax(miss) if target_miss is not None else np.argmin(pc))
        rows.append({
            "epoch_offset_s": float(epochs[i]), "dv_mps": float(dv), "pc": _f(pc[i]),
            "miss_distance_m": _f(miss[i]), "delta_sma_m": _f(delta_sma[i, j]),
            "radial_separation_m": _f(radial[i, j]), "meets_target": bool(ok[i]),
            "bplane_error_m": _f(bplane_error[i, j]),
        })
    return rows


def plan(c: Conjunction, settings: Settings, dv_grid, epochs, direction: str,
         target_pc: float, *, partner: Conjunction | None = None,
         partner_name: str | None = None) -> tuple[dict[str, Any], SweepResult, dict[str, Any]]:
    """(JSON dict, sweep result, extra arrays for --out) for conjunction c."""
    m = settings.maneuver
    target_miss = m.target_miss_m if m.target_miss_m > 0 else None
    tgt_pc = None if target_miss is not None else target_pc
    s = sweep(c.r1, c.v1, c.r2, c.v2, c.cov_pos, c.hbr, dv_grid, epochs, direction,
              bplane_tol=m.bplane_tolerance_m, pc_floor=m.pc_floor, mu=c.mu)
    flags: list[str] = []
    if direction == "intrack":
        pc_it, miss_it = s.pc, s.miss_distance_m
    else:
        it = sweep(c.r1, c.v1, c.r2, c.v2, c.cov_pos, c.hbr, dv_grid, epochs, "intrack",
                   bplane_tol=m.bplane_tolerance_m, pc_floor=m.pc_floor, mu=c.mu)
        pc_it, miss_it = it.pc, it.miss_distance_m
        flags.append(f"sweep direction {direction}; the min-Δv sizing is in-track")
    md = min_dv_for_target(c, s.epoch_offsets_s, s.dv_mps, pc_it, miss_it, target_pc=tgt_pc,
                           target_miss_m=target_miss)
    recs = recommendations(c, s.epoch_offsets_s, m.options_mps, direction, tgt_pc, target_miss)
    gt = ground_track_inputs(settings)
    speed = float(np.linalg.norm(c.v1))
    if gt is not None:
        err, tmax = max_ground_track_error(np.array([r["dv_mps"] for r in recs]), speed, gt)
        for r, e, t in zip(recs, err, tmax, strict=True):
            r["ground_track_error_m"], r["ground_track_t_max_s"] = _f(e), _f(t)
    chan = chan_intrack(c, s.epoch_offsets_s, target_pc)
    gen = general_direction(c, s.epoch_offsets_s, target_pc)
    opt_abs = [abs(x) for x in m.options_mps if x != 0] or [0.01]
    rad = radial_option(c, min(opt_abs), float(np.max(s.epoch_offsets_s)))
    ts = trade_space(c.r1, c.v1, c.r2, c.v2, s.dv_mps, s.epoch_offsets_s)

    needed = bool(s.miss0_m < target_miss) if target_miss is not None else bool(s.pc0 > target_pc)
    if not needed and target_miss is None:
        flags.append(f"Pc without maneuver {fmt.pc(s.pc0)} is already at or below the target "
                     f"{fmt.pc(target_pc)}: no maneuver needed")
    if s.pc0 >= settings.risk.alert_pc:
        flags.append(f"Pc {fmt.pc(s.pc0)} >= risk.alert_pc {settings.risk.alert_pc:g}: maneuver "
                     f"products warranted (Aida §4.1)")
    nflag = int(np.count_nonzero(s.bplane_flag))
    if nflag:
        i, j = np.unravel_index(np.argmax(s.bplane_error_m), s.bplane_error_m.shape)
        flags.append(f"B-plane error above {m.bplane_tolerance_m:g} m at {nflag} of {s.pc.size} grid "
                     f"points (largest {fmt.length(s.bplane_error_m[i, j])} at Δv "
                     f"{fmt.speed(s.dv_mps[j], sign=True)}, "
                     f"{fmt.epoch(s.epoch_offsets_s[i])}; Aida §3.4)")
    nfloor = int(np.count_nonzero(s.pc_below_floor))
    if nfloor:
        flags.append(f"{nfloor} of {s.pc.size} grid points have Pc < {m.pc_floor:g} (certified by an "
                     f"upper bound, not integrated): reported as 0")
    none = int(np.count_nonzero(~np.isfinite(md.best_mps)))
    if none:
        flags.append(f"no in-track Δv within the grid reaches the target at {none} of "
                     f"{md.best_mps.size} epochs")

    min_dv = []
    for k in range(md.best_mps.size):
        b = md.best_mps[k]
        if not math.isfinite(b):
            min_dv.append(None)
            continue
        min_dv.append({"epoch_offset_s": float(md.epoch_offsets_s[k]), "dv_abs_mps": abs(float(b)),
                       "sign": 1 if b >= 0 else -1, "dv_mps": float(b),
                       "pc": _f(md.pc_at_best[k]), "miss_distance_m": _f(md.miss_at_best_m[k]),
                       "dv_plus_mps": _f(md.dv_plus_mps[k]), "dv_minus_mps": _f(md.dv_minus_mps[k])})
    out: dict[str, Any] = {
        "direction": direction,
        "hbr_m": c.hbr,
        "target_pc": tgt_pc,
        "target_miss_m": target_miss,
        "maneuver_needed": needed,
        "pc_no_maneuver": _f(s.pc0),
        "miss_distance_no_maneuver_m": _f(s.miss0_m),
        "dv_mps": _list(s.dv_mps),
        "epoch_offsets_s": _list(s.epoch_offsets_s),
        "pc": _list(s.pc),
        "miss_distance_m": _list(s.miss_distance_m),
        "recommendations": recs,
        "min_dv_for_target": min_dv,
        "chan_intrack_dv_mps": _list(chan.best_mps),
        "general_direction": {
            "dv_norm_mps": _list(gen.dv_norm_mps),
            "dv_rtn_mps": _list(gen.dv_rtn_mps),
            "dv_norm_eq26_mps": _list(gen.dv_norm_eq26_mps),
            "pc": _list(gen.pc),
        },
        "radial_option": {
            "dv_mps": min(opt_abs), "half_orbits": rad.half_orbits.tolist(),
            "epoch_offsets_s": _list(rad.epoch_offsets_s),
            "predicted_radial_m": rad.predicted_radial_m,
            "propagated_radial_m": _list(rad.propagated_radial_m), "pc": _list(rad.pc),
        },
        "pc_floor": m.pc_floor,
        "bplane_tolerance_m": m.bplane_tolerance_m,
        "bplane_flagged_points": nflag,
        "flags": flags,
    }
    if partner is not None:
        po = evaluate_options(partner, [r["epoch_offset_s"] for r in recs],
                              [r["dv_mps"] for r in recs], direction)
        p0 = evaluate_options(partner, [0.0], [0.0], direction)
        out["formation"] = {
            "partner": partner_name,
            "pc_no_maneuver": _f(p0.pc[0, 0]),
            "miss_distance_no_maneuver_m": _f(p0.miss_distance[0, 0]),
            "options": [{"epoch_offset_s": r["epoch_offset_s"], "dv_mps": r["dv_mps"],
                         "pc": _f(po.pc[k, 0]), "miss_distance_m": _f(po.miss_distance[k, 0])}
                        for k, r in enumerate(recs)],
        }
    extra = {"analytic_miss_distance_m": ts.miss_distance_m,
             "chan_dv_mps": chan.best_mps, "min_dv_mps": md.best_mps,
             "general_dv_norm_mps": gen.dv_norm_mps}
    return out, s, extra
