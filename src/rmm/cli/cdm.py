"""`rmm validate`, `rmm show`, `rmm convert`: the CDM commands (exit 2 on bad input, one line per
problem: `rmm: FILE:LINE: KEYWORD: reason`, as `rmm assess` prints it)."""

from __future__ import annotations

import json
import sys
from datetime import datetime
from pathlib import Path

import numpy as np
import typer

from rmm import fmt
from rmm.cdm import read_cdm, to_kvn, to_xml
from rmm.cdm.write import layout
from rmm.cli.app import app
from rmm.config import CdmSettings
from rmm.errors import CdmError, RmmError
from rmm.fsutil import atomic_write_text

LENIENT_HELP = "report unknown keywords, bad enumeration values and incompatible units as " \
               "warnings instead of errors"


def _err(line: str) -> None:
    typer.echo(line, err=True)


def _read(path: Path, lenient: bool):
    result = read_cdm(path, lenient=lenient, max_bytes=CdmSettings().max_file_bytes)
    for w in result.warnings:
        _err(f"warning: {w}")
    return result


@app.command()
def validate(
    files: list[Path] = typer.Argument(..., help="CDM files (KVN or XML)"),  # noqa: B008
    lenient: bool = typer.Option(False, "--lenient", help=LENIENT_HELP),
) -> None:
    """Check CDM files against the standard: exit 0 when all are valid, else one line per bad
    file on stderr (saying whether `rmm assess`, which reads leniently, would read it), exit 2."""
    bad = 0
    for path in files:
        try:
            _read(path, lenient)
        except RmmError as exc:
            bad += 1
            # a file that cannot be read at all (missing, empty, binary, ...) needs no note
            note = lenient or getattr(exc, "key", None) == "FILE"
            _err(f"rmm: {exc.one_line()}" + ("" if note else _assess_reads(path)))
            continue
        typer.echo(f"{path}: OK")
    if bad:
        raise typer.Exit(2)


def _assess_reads(path: Path) -> str:
    """Whether the lenient reading of `rmm assess` (and maneuver, batch) takes a file that the
    strict reading refused, as a note for the refusal's line."""
    try:
        res = read_cdm(path, lenient=True, max_bytes=CdmSettings().max_file_bytes)
    except RmmError:
        return " (rmm assess refuses it too)"
    n = len(res.warnings)
    return f" (rmm assess reads this file, with {'a warning' if n == 1 else f'{n} warnings'})"


def _text(v) -> str:
    """A metadata string for the summary: absent, empty or `NaN` reads as 'not stated'."""
    t = "" if v is None else str(v).strip()
    return "not stated" if t == "" or t.lower() == "nan" else t


def summary(cdm, name: str) -> str:
    """A human summary of the message."""
    h, r = cdm.header, cdm.relative
    lines = [f"{name}: CDM {h.version}  id {h.message_id}  from {h.originator}  "
             f"created {h.creation_date.isoformat().replace('+00:00', 'Z')}",
             f"  TCA                {r.tca.isoformat().replace('+00:00', 'Z')}",
             f"  miss distance      {fmt.length(r.miss_distance, missing='-')}",
             f"  relative speed     {fmt.speed(r.relative_speed, missing='-')}"]
    if r.relative_position_rtn is not None:
        p = np.round(r.relative_position_rtn, 3) + 0.0
        lines.append(f"  relative pos RTN   [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m")
    if r.collision_probability is not None:
        method = r.collision_probability_method or "method not stated"
        lines.append(f"  message Pc         {r.collision_probability:.3e} ({method})")
    hbr = cdm.comment_hbr
    if hbr is not None:
        lines.append(f"  HBR (comment)      {hbr:g} m")
    for label, seg in (("OBJECT1", cdm.object1), ("OBJECT2", cdm.object2)):
        m, d = seg.metadata, seg.data
        if d.covariance_rtn is None:
            cov = "none"
        elif not d.covariance_rtn.any():
            cov = "6x6 RTN, all zero"
        else:
            cov = "6x6 RTN"
        if d.covariance_extra_rows:
            cov += " + " + "/".join(d.covariance_extra_rows)
        if d.covariance_xyz is not None:
            cov += f", XYZ in {m.alt_cov_ref_frame or m.ref_frame}"
        kind = _text(m.object_type)
        lines.append(f"  {label}  {m.object_designator} {_text(m.object_name)} "
                     f"({_text(m.international_designator)}, "
                     f"{'type not stated' if kind == 'not stated' else kind})")
        lines.append(f"    frame {m.ref_frame}  covariance {cov} ({m.covariance_method})  "
                     f"maneuverable {m.maneuverable}" + (f"  HBR {d.hbr:g} m" if d.hbr else ""))
        s = d.state / 1e3
        s = np.concatenate([np.round(s[:3], 3), np.round(s[3:], 6)]) + 0.0  # no "-0.000000"
        lines.append(f"    r [{s[0]:.3f}, {s[1]:.3f}, {s[2]:.3f}] km   "
                     f"v [{s[3]:.6f}, {s[4]:.6f}, {s[5]:.6f}] km/s")
    return "\n".join(lines)


def _json_value(v):
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, datetime):
        from rmm.cdm.times import format_time

        return format_time(v, z=True)
    return v


def to_json_dict(cdm) -> dict:
    """`rmm show --json`: CDM keywords as in the standard, values in the standard's units."""
    out: dict = {}
    for name, part, comments, entries in layout(cdm):
        section: dict = {}
        if part == "H":
            section["CCSDS_CDM_VERS"] = cdm.header.version
        section["COMMENT"] = list(comments)
        for _g, kw, v, _unit in entries:
            section[kw] = _json_value(v)
        if part in "HR":
            out[name] = section
        else:
            out.setdefault(name, {})["metadata" if part == "M" else "data"] = section
    return out


@app.command()
def show(
    file: Path = typer.Argument(..., help="a CDM file (KVN or XML)"),  # noqa: B008
    as_json: bool = typer.Option(False, "--json", help="print the message as one JSON object"),
    lenient: bool = typer.Option(False, "--lenient", help=LENIENT_HELP),
) -> None:
    """Print a CDM: a readable summary, or --json with the standard's keywords and units."""
    try:
        result = _read(file, lenient)
    except RmmError as exc:
        _err(f"rmm: {exc.one_line()}")
        raise typer.Exit(2) from None
    if as_json:
        typer.echo(json.dumps(to_json_dict(result.cdm), indent=2))
    else:
        typer.echo(summary(result.cdm, str(file)))



@app.command()
def convert(
    file: Path = typer.Argument(..., help="a CDM file (KVN or XML)"),  # noqa: B008
    to: str = typer.Option(..., "--to", help="output encoding: xml or kvn"),
    out: Path | None = typer.Option(None, "-o", "--out", help="output file (default: stdout)"),  # noqa: B008
    lenient: bool = typer.Option(False, "--lenient", help=LENIENT_HELP),
) -> None:
    """Convert a CDM between KVN and XML (lossless: KVN -> XML -> KVN gives the same model)."""
    fmt = to.strip().lower()
    if fmt not in ("xml", "kvn"):
        _err(f"rmm: --to {to!r}: expected xml or kvn")
        raise typer.Exit(2)
    try:
        result = _read(file, lenient)
        text = to_xml(result.cdm) if fmt == "xml" else to_kvn(result.cdm)
        if out is None:
            sys.stdout.write(text)
            return
        if out.exists() and file.exists() and out.resolve() == file.resolve():
            raise CdmError("refusing to overwrite the input file", file=str(out))
        try:
            atomic_write_text(out, text)
        except OSError as exc:
            raise CdmError(f"cannot write: {exc.strerror or exc}", file=str(out)) from None
    except RmmError as exc:
        _err(f"rmm: {exc.one_line()}")
        raise typer.Exit(2) from None
    typer.echo(f"{file} -> {out}", err=True)
