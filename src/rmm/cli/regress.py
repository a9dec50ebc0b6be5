"""`rmm regress`: the regression check over fixture CDMs (CI), against a baseline JSON file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from rmm.cli.app import app, fail
from rmm.config import load_config
from rmm.fsutil import atomic_write_text, usable_dir


def _warn(line: str) -> None:
    """A warning of the run (a skipped fixture entry): stderr."""
    print(f"rmm: warning: {line}", file=sys.stderr, flush=True)


@app.command()
def regress(
    fixtures: Path = typer.Argument(..., help="folder of CDMs to assess"),
    baseline: Path = typer.Option(..., "--baseline", help="baseline JSON file"),
    update: bool = typer.Option(False, "--update", help="rewrite the baseline with current results"),
    rtol: float = typer.Option(1e-6, "--rtol", help="relative tolerance for numbers"),
    config: Path = typer.Option(None, "--config", help="TOML config file"),
) -> None:
    """Assess every CDM under FIXTURES and compare key results with a baseline.

    Exit code 0: no change beyond tolerance; 1: changes (a diff table is printed); 2: a folder,
    baseline or config that cannot be used.
    """
    # what only `rmm regress` needs is imported here (every command module is imported for
    # every command)
    from rmm.pipeline.batch import assess_path
    from rmm.pipeline.inbox import check_inbox
    from rmm.pipeline.regress import baseline_text, collect, compare, load_baseline

    check_inbox(fixtures, "fixtures folder")
    load_config(config)
    if baseline.is_dir():
        fail(f"{baseline}: baseline: is a folder, not a file")
    if update:
        usable_dir(baseline.parent, "baseline folder")  # before the assessments, not after
    else:
        known = load_baseline(baseline)
    current = collect(fixtures, lambda p: assess_path(str(p), str(config) if config else None),
                      warn=_warn)
    if update:
        try:
            atomic_write_text(baseline, baseline_text(current))
        except OSError as exc:
            fail(f"{baseline}: baseline: cannot write it: {exc.strerror or exc}")
        typer.echo(f"baseline {baseline}: {len(current)} CDMs written")
        return
    diffs = compare(known, current, rtol)
    if not diffs:
        typer.echo(f"{len(current)} CDMs: no change beyond rtol={rtol:g}")
        return
    width = max(len(d.file) for d in diffs)
    typer.echo(f"{'file':<{width}}  {'field':<22} {'baseline':>24} {'current':>24}")
    for d in diffs:
        typer.echo(f"{d.file:<{width}}  {d.field:<22} {_fmt(d.baseline):>24} {_fmt(d.current):>24}")
    typer.echo(f"{len(diffs)} difference(s) in {len({d.file for d in diffs})} of {len(current)} CDMs")
    raise typer.Exit(1)


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:.10g}"
    return json.dumps(value) if not isinstance(value, str) else value
