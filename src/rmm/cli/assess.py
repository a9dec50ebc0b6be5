"""`rmm assess FILE...`: assess each CDM, print a table (or JSON Lines), set the exit code.

Exit code: 2 when at least one file could not be assessed (or no Pc could be computed for it),
else 1 when at least one event is at or above risk.alert_pc, else 0.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from rmm import fmt
from rmm.assess import Assessment, assess_file
from rmm.cli.app import LENIENT_ALIAS_HELP, STRICT_HELP, app, check_hbr, fail, lenient_reading
from rmm.config import Settings, load_config
from rmm.errors import ConfigError, RmmError
from rmm.fsutil import usable_dir

EXIT_OK, EXIT_ALERT, EXIT_UNASSESSED = 0, 1, 2


def exit_code(results: list[Assessment]) -> int:
    if any(not a.assessed for a in results):
        return EXIT_UNASSESSED
    if any(a.alert for a in results):
        return EXIT_ALERT
    return EXIT_OK


def run_assess(files: list[Path], settings: Settings, *, hbr: float | None, lenient: bool,
               emit: Callable[[Assessment], None],
               after: list[Callable[[Assessment], None]] | None = None) -> int:
    """Assess each file in turn, hand each result to `emit` then to each `after` hook (e.g. a
    report writer), and return the exit code. A bad file never stops the others."""
    results = []
    for path in files:
        a = assess_file(path, settings, hbr_override=hbr, lenient=lenient)
        emit(a)
        for hook in after or ():
            hook(a)
        results.append(a)
    return exit_code(results)


@app.command()
def assess(
    files: Annotated[list[Path], typer.Argument(
        help="CDM files (KVN or XML, CDM 1.0 or 2.0).")],
    hbr: Annotated[float | None, typer.Option(
        "--hbr", help="Hard-body radius of the pair [m], >= 0; overrides the CDM and config.")
    ] = None,
    hbr_shape: Annotated[str | None, typer.Option(
        "--hbr-shape", help="Hard body of the 2-D Pc: circle (radius HBR), square (side 2 HBR) "
        "or square-equal-area (side sqrt(pi) HBR); squares are aligned with the miss vector. "
        "Overrides risk.hbr_shape.")] = None,
    json_out: Annotated[bool, typer.Option(
        "--json", help="One JSON object per file (JSON Lines) instead of the table.")] = False,
    config: Annotated[Path | None, typer.Option(
        "--config", help="TOML file overlaid on the built-in defaults.")] = None,
    strict: Annotated[bool, typer.Option("--strict", help=STRICT_HELP)] = False,
    lenient: Annotated[bool, typer.Option("--lenient", help=LENIENT_ALIAS_HELP, hidden=True)
                       ] = False,
    mc: Annotated[bool, typer.Option(
        "--mc", help="Run the two-body Monte Carlo for every event (it runs by itself where the "
        "2-D and 3-D values disagree; seed and sizing from [montecarlo]).")] = False,
    mc_samples: Annotated[int | None, typer.Option(
        "--mc-samples", min=1, help="Monte Carlo sample pairs (default: sized for ~400 hits up "
        "to montecarlo.max_samples).")] = None,
    mc_sampling: Annotated[str | None, typer.Option(
        "--mc-sampling", help="equinoctial (default: CARA's, along the curved orbit) or "
        "cartesian (the Cartesian Gaussian, for comparison: wrong on long in-track "
        "uncertainties).")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Write a report folder under DIR for each event at or above the alert "
        "threshold (see --report).")] = None,
    report: Annotated[bool, typer.Option(
        "--report", help="With --out: write the report even below the alert threshold.")] = False,
    send: Annotated[bool, typer.Option(
        "--send", help="With --out: e-mail each written summary.eml via [smtp].")] = False,
) -> None:
    """Assess the collision risk of each CDM: geometry, the 2-D Pc (Foster, Chan, max), CARA's
    usage-violation indicators, the curvilinear 3-D Nc where they fire, the Monte Carlo where
    2-D and 3-D disagree, the recommended Pc with its reason, and the risk level."""
    lenient = lenient_reading(strict, lenient)
    check_hbr(hbr, zero_ok=True)
    try:
        settings = load_config(config)
    except ConfigError as exc:
        fail(exc.one_line())
    if mc_sampling not in (None, "equinoctial", "cartesian"):
        fail(f"--mc-sampling: must be equinoctial or cartesian, got {mc_sampling!r}")
    settings = with_montecarlo(settings, mc, mc_samples, mc_sampling)
    if hbr_shape is not None:
        from rmm.risk.hbr_shapes import SHAPES

        if hbr_shape not in SHAPES:
            fail(f"--hbr-shape: must be one of {', '.join(SHAPES)}, got {hbr_shape!r}")
        settings = settings.model_copy(update={"risk": settings.risk.model_copy(
            update={"hbr_shape": hbr_shape})})
    emit = emit_json if json_out else emit_text
    reporter = _reporter(out, settings, report=report, send=send, lenient=lenient)
    code = run_assess(files, settings, hbr=hbr, lenient=lenient, emit=emit,
                      after=[reporter.add] if reporter else None)
    raise typer.Exit(reporter.finish(code) if reporter else code)


def _reporter(out: Path | None, settings: Settings, *, report: bool, send: bool, lenient: bool):
    """The report writer for --out (rmm.pipeline.reports; matplotlib is imported only when it writes)."""
    if out is None:
        if report or send:
            fail("--report and --send need --out DIR")
        return None
    from rmm.pipeline.reports import ReportRun

    try:
        usable_dir(out, "report folder")  # before the first assessment, not after it
        run = ReportRun(out, settings, force=report, send=send, lenient=lenient, parallel=True)
        if run.send:  # a wrong mail setup is said before the first file, not after its report
            from rmm.report.smtp import check_delivery

            check_delivery(settings.smtp)
    except RmmError as exc:
        fail(exc.one_line())
    return run


def with_montecarlo(settings: Settings, run: bool, samples: int | None,
                    sampling: str | None = None) -> Settings:
    """`--mc` forces the Monte Carlo for every event; `--mc-samples` sets its sample count,
    `--mc-sampling` its sampling."""
    upd: dict = {}
    if run:
        upd.update(auto=True, auto_min_pc=0.0)
    if samples is not None:
        upd["samples"] = samples
    if sampling is not None:
        upd["sampling"] = sampling
    if not upd:
        return settings
    return settings.model_copy(update={"montecarlo": settings.montecarlo.model_copy(update=upd)})


def emit_json(a: Assessment) -> None:
    typer.echo(json.dumps(a.to_json(), separators=(",", ":")))


def emit_text(a: Assessment) -> None:
    if a.error is not None:
        where = "" if a.error.startswith(str(a.file)) else f"{a.file}: "
        typer.echo(f"rmm: {where}{a.error}", err=True)
        return
    typer.echo(format_text(a))


# ----------------------------------------------------------------------------- plain text table


def _pc(x: float | None) -> str:
    return fmt.pc(x, missing="-")


def _indicators(values: dict, cutoffs: dict, fired: list[str]) -> str:
    """name value/cutoff, '!' on those that fired; NPD flags as yes/no."""
    parts = []
    for name, val in values.items():
        mark = "!" if name in fired else ""
        if isinstance(val, bool):
            parts.append(f"{mark}{name} {'yes' if val else 'no'}")
            continue
        cut = cutoffs.get(name)
        v = "-" if val is None else f"{val:.3g}"
        c = "" if cut is None else f"/{cut:g}"
        parts.append(f"{mark}{name} {v}{c}")
    return ", ".join(parts)


def _span(xs: list | None) -> str:
    if not xs or any(x is None for x in xs):
        return "-"
    return f"{xs[0]:+.4g} .. {xs[1]:+.4g} s"


def _nc3d_line(a: Assessment) -> str:
    n = a.nc3d
    if not n.converged:
        nc = "-" if n.nc is None else f"{n.nc:.3e}"
        return f"-   (curvilinear 3-D, NOT converged: {n.reason}; Nc {nc})"
    peak = "-" if n.peak_s is None else f"{n.peak_s:+.4g} s"
    return (f"{_pc(n.pc)}   (curvilinear 3-D, {n.window} window; peak rate {peak}, conjunction "
            f"{_span(n.conjunction_s)}, segment {_span(n.segment_s)}, POP <= "
            f"{n.pop_iterations_max} iterations)")


def _mc_line(a: Assessment) -> str:
    m = a.montecarlo
    ci = m.ci95 or [None, None]
    cap = ", capped" if m.capped else ""
    widened = ", widened" if m.window_widened else ""
    return (f"{_pc(m.estimate)}   ({m.sampling}, 95% {_pc(ci[0])} .. {_pc(ci[1])}, "
            f"{m.hits}/{m.trials} hits{cap}, window {_span(m.window_s)}{widened}; {m.why})")


def format_text(a: Assessment) -> str:
    """A plain, aligned table for one assessment (readable in a terminal and in a mail)."""
    rows: list[tuple[str, str]] = []
    for o in a.objects:
        ident = " ".join(x for x in (o.designator, o.name) if x)
        if o.international_designator:
            ident += f" ({o.international_designator})"
        extra = ", ".join(x for x in (
            o.object_type, o.ref_frame,
            f"covariance {o.covariance_method}" if o.covariance_method else None,
            "no covariance" if o.has_covariance is False else None,
            f"maneuverable {o.maneuverable}" if o.maneuverable else None) if x)
        rows.append((f"Object {o.label[-1]}", f"{ident}  [{extra}]"))
    shift = "" if a.tca_shift_s is None else \
        f"   (closest approach {fmt.seconds(a.tca_shift_s, sign=True)})"
    rows.append(("TCA", f"{a.tca}{shift}"))
    miss = fmt.length(a.miss_distance_m, missing="-")
    if a.miss_rtn_m is not None:
        r, t, n = (fmt.number(x) for x in a.miss_rtn_m)
        miss += f"   R {r}  T {t}  N {n} m"
    if a.miss_distance_reported_m is not None:
        miss += f"   (CDM {fmt.length(a.miss_distance_reported_m)})"
    rows.append(("Miss distance", miss))
    rows.append(("Relative speed", fmt.speed(a.relative_speed_mps, missing="-")))
    hbr = f"{'-' if a.hbr_m is None else f'{a.hbr_m:g} m'}   (from {a.hbr_source})"
    if a.hbr_shape not in (None, "circle") and a.hbr_m is not None:
        side = 2.0 if a.hbr_shape == "square" else math.sqrt(math.pi)
        hbr += f", {a.hbr_shape} of side {fmt.length(side * a.hbr_m)} along the miss vector"
    rows.append(("HBR", hbr))
    if a.encounter is not None:
        e = a.encounter
        rows.append(("Encounter plane", f"sigma major {fmt.length(e.sigma_major_m)}, minor "
                     f"{fmt.length(e.sigma_minor_m)}, angle {e.angle_deg:.1f} deg, "
                     f"Mahalanobis {e.mahalanobis:.3f}"))
    p = a.pc
    rec = f"   <- recommended ({p.recommended_method})" if p.recommended_method else ""
    rows.append(("Pc foster", _pc(p.foster) + (rec if p.recommended_method == "foster" else "")))
    rows.append(("Pc chan", _pc(p.chan) + ("" if a.hbr_shape in (None, "circle") else
                                           "   (for the disk of the same area)")))
    if p.max_method == "alfano":
        side = "dilution side" if p.dilution_side else "not on the dilution side"
        k2 = "-" if p.alfano_k2 is None else f"{p.alfano_k2:.3g}"
        rows.append(("Pc max", f"{_pc(p.max)}   (Alfano, k^2 = {k2}, {side})"))
    elif p.max_method == "frisbee":
        rows.append(("Pc max", f"{_pc(p.max)}   (Frisbee, one object without covariance)"
                     + (rec if p.recommended_method == "frisbee_max" else "")))
    if a.nc3d is not None:
        rows.append(("Pc nc3d", _nc3d_line(a) + (rec if p.recommended_method == "nc3d" else "")))
    if p.nc3d_cartesian is not None:
        rows.append(("Pc nc3d_cartesian", f"{_pc(p.nc3d_cartesian)}   (rmm 0.1's Cartesian 3-D, "
                     f"for comparison only)"))
    if a.montecarlo is not None:
        rows.append(("Pc montecarlo", _mc_line(a)
                     + (rec if p.recommended_method == "montecarlo" else "")))
    if p.recommended_method == "foster_unvalidated":
        rows.append(("Pc recommended", f"{_pc(p.recommended)}   (2-D value, NOT validated)"))
    if p.recommended_reason:
        rows.append(("Why", f"{p.recommended_method}: {p.recommended_reason}"))
    if p.unavailable_reason:
        rows.append(("Pc", f"not computed: {p.unavailable_reason}"))
    if a.pc_reported is not None:
        rep = _pc(a.pc_reported)
        if a.pc_reported_method:
            rep += f" ({a.pc_reported_method})"
        if a.pc_relative_difference is not None:
            rep += f"   ours differs by {fmt.percent(a.pc_relative_difference)}"
        rows.append(("Pc reported", rep))
    if a.short_term_valid is None:
        if a.pc.foster is not None:
            rows.append(("2-D valid", "not checked"))
    else:
        rows.append(("2-D valid", "yes" if a.short_term_valid else
                     "NO: " + (", ".join(a.violations) or "indicators did not converge")))
        if a.indicators:
            rows.append(("Indicators", "CARA usage violations, value/cutoff, ! = fired: "
                         + _indicators(a.indicators, a.indicator_cutoffs, a.violations)))
    if a.nc3d is not None and a.nc3d.indicators:
        rows.append(("3-D indicators", _indicators(a.nc3d.indicators, a.nc3d.indicator_cutoffs,
                                                   a.nc3d.violations)))
    rows.append(("Covariance", "repaired" if a.covariance_repaired else "ok"))
    rows += [("", note) for note in a.covariance_notes]
    rows += [("Warning", w) for w in a.warnings]
    if a.risk is None:
        risk = "UNKNOWN (no Pc)"
    else:
        risk = a.risk + (f"   ALERT: Pc >= {a.alert_pc:g}" if a.alert else "")
    rows.append(("Risk", risk))
    title = f"{a.file}   MESSAGE_ID {a.message_id}"
    width = max(len(k) for k, _ in rows)
    body = "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)
    return f"{title}\n{body}\n"
