"""`rmm maneuver FILE`: the avoidance-maneuver sweep, sizing and recommendations for one CDM."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from rmm import fmt
from rmm.assess import assess_file
from rmm.cli.app import LENIENT_ALIAS_HELP, STRICT_HELP, app, check_hbr, fail, lenient_reading
from rmm.config import load_config
from rmm.errors import ConfigError, RmmError
from rmm.fsutil import usable_dir

_UNITS = {"": 1.0, "s": 1.0, "min": 60.0, "h": 3600.0}
# where an option's Pc comes from (rmm.maneuver.recheck), as the report's table says it
PC_FROM = {"foster": "2-D", "nc3d": "3-D Nc", "montecarlo": "Monte Carlo"}
MAX_POINTS = 5_000_000


def _number(text: str, what: str, time: bool) -> float:
    t = text.strip()
    scale = 1.0
    if time:
        m = re.fullmatch(r"([-+0-9.eE]+)\s*(s|min|h)?", t)
        if m is None:
            raise ConfigError(f"{what}: {text!r} is not a time (a number with s, min or h)")
        t, scale = m.group(1), _UNITS[m.group(2) or ""]
    try:
        v = float(t) * scale
    except ValueError:
        raise ConfigError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ConfigError(f"{what}: {text!r} is not finite")
    return v


def parse_range(text: str, what: str = "--dv", *, time: bool = False) -> np.ndarray:
    """'MIN:MAX:STEP', both ends inclusive; times accept the suffixes s, min, h ('0:6h:1min').

    MAX − MIN must be a whole number of steps (to 1e-6 of a step); errors are ConfigError."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ConfigError(f"{what}: expected MIN:MAX:STEP, got {text!r}")
    lo, hi, step = (_number(p, what, time) for p in parts)
    return make_range(lo, hi, step, what, time=time)


def make_range(lo: float, hi: float, step: float, what: str, *, time: bool = False) -> np.ndarray:
    if step <= 0:
        raise ConfigError(f"{what}: STEP must be > 0, got {step:g}")
    if hi < lo:
        raise ConfigError(f"{what}: MAX {hi:g} is below MIN {lo:g}")
    if time and lo < 0:
        raise ConfigError(f"{what}: epochs are seconds before TCA and must be >= 0, got {lo:g}")
    k = (hi - lo) / step
    n = round(k)
    if abs(k - n) > 1e-6:
        raise ConfigError(f"{what}: MAX - MIN ({hi - lo:g}) is not a whole number of steps of {step:g}")
    if n + 1 > MAX_POINTS:
        raise ConfigError(f"{what}: {n + 1} points is too many (at most {MAX_POINTS})")
    return np.round(lo + step * np.arange(n + 1), 12)  # 0.01, not 0.009999999999999998


def _write_atomic(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_grid(out_dir: Path, s, extra) -> list[Path]:
    """The grid as CSV (one row per point) and NPZ (arrays), each written atomically."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ee, dd = np.meshgrid(s.epoch_offsets_s, s.dv_mps, indexing="ij")
    cols = {
        "epoch_offset_s": ee, "dv_mps": dd, "pc": s.pc, "miss_distance_m": s.miss_distance_m,
        "miss_r_m": s.miss_rtn_m[..., 0], "miss_t_m": s.miss_rtn_m[..., 1],
        "miss_n_m": s.miss_rtn_m[..., 2], "tca_shift_s": s.tca_shift_s,
        "delta_sma_m": s.delta_sma_m, "bplane_error_m": s.bplane_error_m,
        "bplane_flag": s.bplane_flag.astype(int),
        "analytic_miss_distance_m": extra["analytic_miss_distance_m"],
    }
    csv = out_dir / "maneuver_grid.csv"
    table = np.column_stack([np.asarray(v, float).ravel() for v in cols.values()])

    def w_csv(tmp):
        np.savetxt(tmp, table, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")

    def w_npz(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh, dv_mps=s.dv_mps, epoch_offsets_s=s.epoch_offsets_s, pc=s.pc,
                miss_distance_m=s.miss_distance_m, miss_rtn_m=s.miss_rtn_m,
                tca_shift_s=s.tca_shift_s, delta_sma_m=s.delta_sma_m,
                bplane_error_m=s.bplane_error_m, bplane_flag=s.bplane_flag, **extra)

    npz = out_dir / "maneuver_grid.npz"
    _write_atomic(csv, w_csv)
    _write_atomic(npz, w_npz)
    return [csv, npz]


def check_partner(cc, pcc, tolerance_s: float, source: str) -> None:
    """A formation partner's CDM (Aida §4.2) is a conjunction of the partner with the same
    secondary at nearly the same time: the partner meets the secondary about (along-track
    separation) / (orbital speed) after the planned object, seconds for a formation. A CDM of
    another secondary, or of another pass (half an orbit or more away), is refused: an RmmError
    naming the partner file."""
    mine, theirs = cc.designators[1], pcc.designators[1]
    if not mine or not theirs or mine != theirs:
        raise RmmError(f"{pcc.file}: {source}: its secondary {theirs or '(no designator)'} is not "
                       f"the secondary {mine or '(no designator)'} of {cc.file}; a formation "
                       f"partner's CDM must be with the same object")
    if cc.tca is None or pcc.tca is None:
        raise RmmError(f"{pcc.file}: {source}: no TCA to compare with {cc.file}'s")
    gap = abs((_utc(pcc.tca) - _utc(cc.tca)).total_seconds())
    if gap > tolerance_s:
        raise RmmError(f"{pcc.file}: {source}: its TCA {pcc.tca} is {_span(gap)} from {cc.file}'s "
                       f"TCA {cc.tca}, more than formation.tca_tolerance_s = {tolerance_s:g} s: "
                       f"not the same encounter")


def _utc(text: str):
    from datetime import datetime

    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def _span(seconds: float) -> str:
    """A time span readably: 12.5 s, 35.0 min, 6.0 h, 70.0 days."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.1f} {unit}"
    return f"{seconds:.1f} s"


def _pc(x) -> str:
    return fmt.pc(x, missing="-")


def _n(x, sign: bool = False) -> str:
    return "-" if x is None else fmt.number(x, sign=sign)


def format_text(r: dict, file: str, tca: str | None) -> str:
    target = (f"Pc <= {fmt.pc(r['target_pc'])}" if r["target_pc"] is not None
              else f"miss >= {fmt.length(r['target_miss_m'])}")
    lines = [f"{file}   TCA {fmt.utc(tca)}   direction {r['direction']}   HBR {r['hbr_m']:g} m",
             f"  no maneuver: Pc {_pc(r['pc_no_maneuver'])}, miss "
             f"{fmt.length(r['miss_distance_no_maneuver_m'])}; target {target}", ""]
    if not r.get("maneuver_needed", True):
        lines.append(f"  No maneuver needed: without one the event already meets the target "
                     f"({target}).")
    else:
        lines.append("  Recommended options (latest epoch meeting the target, else the best "
                     "epoch):")
        gt = any("ground_track_error_m" in x for x in r["recommendations"])
        head = (f"    {'epoch':>16} {'dv m/s':>8} {'Pc':>10} {'Pc from':>11} {'miss m':>10} "
                f"{'dSMA m':>9} {'R-miss m':>9}")
        lines.append(head + ("  ground-track m" if gt else "") + "  target")
        for x in r["recommendations"]:
            method = x.get("pc_method", "foster")
            row = (f"    {fmt.epoch(x['epoch_offset_s']):>16} {_n(x['dv_mps'], True):>8} "
                   f"{_pc(x['pc']):>10} {PC_FROM.get(method, method):>11} "
                   f"{_n(x['miss_distance_m']):>10} "
                   f"{_n(x['delta_sma_m'], True):>9} {_n(x['radial_separation_m'], True):>9}")
            if gt:
                row += f"  {_n(x['ground_track_error_m']):>14}"
            lines.append(row + ("  met" if x["meets_target"] else "  NOT met"))
    md = r["min_dv_for_target"]
    offs = np.asarray(r["epoch_offsets_s"])
    lines += ["", "  Smallest in-track |dv| reaching the target (and Chan eqs. 4-5, general direction):"]
    lines.append(f"    {'epoch':>16} {'dv m/s':>9} {'Pc':>10} {'Chan m/s':>10} {'general m/s':>11}")
    picks = sorted(set(np.linspace(0, offs.size - 1, min(offs.size, 7)).round().astype(int)))
    gen = r["general_direction"]["dv_norm_mps"]
    for k in picks:
        e = md[k]
        dv = "none" if e is None else _n(e["dv_mps"], True)
        pc = "-" if e is None else _pc(e["pc"])
        lines.append(f"    {fmt.epoch(offs[k]):>16} {dv:>9} {pc:>10} "
                     f"{_n(r['chan_intrack_dv_mps'][k], True):>10} {_n(gen[k]):>11}")
    ro = r["radial_option"]
    if ro["half_orbits"]:
        lines += ["", f"  Radial separation from {fmt.speed(ro['dv_mps'], sign=True)} in-track at "
                  f"odd half orbits (Aida eq. 9: {fmt.length(ro['predicted_radial_m'])}): "
                  + ", ".join(f"{h}x: {fmt.length(p)}" for h, p in
                              zip(ro["half_orbits"], ro["propagated_radial_m"], strict=True))]
    if "formation" in r:
        f = r["formation"]
        lines += ["", f"  Formation partner {f['partner'] or ''}: Pc without maneuver "
                  f"{_pc(f['pc_no_maneuver'])}; replicating the options:"]
        for x in f["options"]:
            lines.append(f"    {fmt.epoch(x['epoch_offset_s']):>16} {_n(x['dv_mps'], True):>8}"
                         f"  Pc {_pc(x['pc'])}  miss {fmt.length(x['miss_distance_m'])}")
    if r["flags"]:
        lines += [""] + [f"  FLAG: {f}" for f in r["flags"]]
    if r.get("outputs"):
        lines += [""] + [f"  wrote {p}" for p in r["outputs"]]
    return "\n".join(lines) + "\n"


def _recheck(result: dict, cc, file: Path, settings, hbr, lenient: bool, direction: str) -> None:
    """Issue 13 item 6: the options' Pc with the method `rmm assess` recommends for this event
    when its 2-D assumptions fail (the 3-D Nc or the Monte Carlo; rmm.maneuver.recheck); the
    sweep, the sizing and the other products stay 2-D."""
    from rmm.maneuver.recheck import recheck_method, recheck_options

    a = assess_file(file, settings, hbr_override=hbr, lenient=lenient)
    method = recheck_method(a) if a.error is None else None
    result["assessment"] = {"short_term_valid": a.short_term_valid,
                            "recommended": a.pc.recommended,
                            "recommended_method": a.pc.recommended_method,
                            "recommended_reason": a.pc.recommended_reason}
    result["pc_method"] = method or "foster"
    if method is not None:
        result["flags"] += recheck_options(cc.conjunction, cc.cov6, result["recommendations"],
                                           direction, method, settings,
                                           target_pc=result["target_pc"])


@app.command()
def maneuver(
    file: Annotated[Path, typer.Argument(help="CDM file (KVN or XML).")],
    dv: Annotated[str | None, typer.Option(
        "--dv", help="Δv axis MIN:MAX:STEP in m/s, inclusive (e.g. -0.02:0.02:0.001).")] = None,
    epochs: Annotated[str | None, typer.Option(
        "--epochs", help="Maneuver epochs before TCA MIN:MAX:STEP, suffixes s/min/h "
                         "(e.g. 0:6h:1min).")] = None,
    direction: Annotated[str | None, typer.Option(
        "--direction", help="intrack (along the velocity), radial or crosstrack.")] = None,
    target_pc: Annotated[float | None, typer.Option(
        "--target-pc", help="Pc the sizing aims at (default maneuver.target_pc).")] = None,
    hbr: Annotated[float | None, typer.Option(
        "--hbr", help="Hard-body radius of the pair (m); overrides the CDM and config.")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Directory for the grid as CSV and NPZ.")] = None,
    config: Annotated[Path | None, typer.Option(
        "--config", help="TOML file overlaid on the built-in defaults.")] = None,
    partner: Annotated[Path | None, typer.Option(
        "--partner", help="Formation partner's CDM with the same secondary (Aida §4.2).")] = None,
    strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
    lenient: Annotated[bool, typer.Option("--lenient", help=LENIENT_ALIAS_HELP, hidden=True)
                       ] = False,
) -> None:
    """Plan an avoidance maneuver: Δv × epoch sweep (Aida §3), sizing (Chan), recommendations."""
    from rmm.assess.conjunction import conjunction_from_cdm
    from rmm.maneuver.plan import plan

    lenient = lenient_reading(strict, lenient)
    check_hbr(hbr, zero_ok=False)
    planning = False
    try:
        settings = load_config(config)
        m = settings.maneuver
        dv_grid = parse_range(dv, "--dv") if dv else make_range(
            m.dv_min_mps, m.dv_max_mps, m.dv_step_mps, "maneuver.dv_*")
        ep_grid = parse_range(epochs, "--epochs", time=True) if epochs else make_range(
            m.epoch_min_s, m.epoch_max_s, m.epoch_step_s, "maneuver.epoch_*", time=True)
        if ep_grid.size * dv_grid.size > MAX_POINTS:
            raise ConfigError(f"grid of {ep_grid.size} x {dv_grid.size} points is too large "
                              f"(at most {MAX_POINTS})")
        d = direction or m.direction
        if d not in ("intrack", "radial", "crosstrack"):
            raise ConfigError(f"--direction: must be intrack, radial or crosstrack, got {d!r}")
        tp = m.target_pc if target_pc is None else target_pc
        if not (0.0 < tp < 1.0):
            raise ConfigError(f"--target-pc: must be in (0, 1), got {tp:g}")
        if out is not None:
            usable_dir(out)  # before the sweep, not after it
        cc = conjunction_from_cdm(file, settings, hbr, lenient)
        pc_path = partner or (Path(settings.formation.partner_cdm)
                              if settings.formation.partner_cdm else None)
        pc = None
        if pc_path is not None:
            pcc = conjunction_from_cdm(pc_path, settings, hbr, lenient)
            check_partner(cc, pcc, settings.formation.tca_tolerance_s,
                          "--partner" if partner else "formation.partner_cdm")
            pc = pcc.conjunction
        planning = True
        result, s, extra = plan(cc.conjunction, settings, dv_grid, ep_grid, d, tp, partner=pc,
                                partner_name=settings.formation.partner or (
                                    pcc.objects[0] if pc is not None else None))
        _recheck(result, cc, file, settings, hbr, lenient, d)
        planning = False
        result["flags"] += cc.warnings
        result["warnings"] = list(cc.warnings)
        result["file"], result["tca"] = cc.file, cc.tca
        result["objects"], result["hbr_source"] = cc.objects, cc.hbr_source
        if out is not None:
            result["outputs"] = [str(p) for p in write_grid(out, s, extra)]
    except RmmError as exc:
        line = exc.one_line()
        if planning:  # e.g. a propagation error deep in the sizing: say which CDM
            line = f"{file}: maneuver planning: {line}"
        fail(line)
    except OSError as exc:  # the folder was checked: a write failing now (disk full, removed)
        fail(f"{exc.filename or out}: cannot write the grid: {exc.strerror or exc}")
    if json_out:
        typer.echo(json.dumps(result, separators=(",", ":"), allow_nan=False))
    else:
        typer.echo(format_text(result, cc.file, cc.tca), nl=False)
