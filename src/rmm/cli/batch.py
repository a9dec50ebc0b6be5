"""`rmm batch`: every new CDM of an inbox (run by hand or from cron)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from rmm import fmt
from rmm.cli.app import LENIENT_ALIAS_HELP, STRICT_HELP, app, lenient_reading
from rmm.config import load_config


class _ProgressBar:
    """A rich progress bar on a terminal; errors and alerts still get their own lines above it."""

    def __init__(self, console=None) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        # a TextColumn, not a plain format string: a plain string is rendered with the markup
        # setting of the last console.print, so after an alert line (markup=False, file names
        # may hold brackets) the bar read "[progress.description]assessing"
        self.progress = Progress(TextColumn("{task.description}", style="progress.description"),
                                 BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                                 transient=True, console=console)
        self.task = None

    def start(self, total: int) -> None:
        self.progress.start()
        self.task = self.progress.add_task("assessing", total=total)

    def result(self, result: dict) -> None:
        if result.get("error"):
            self.progress.console.print(f"error  {result['error']}", style="red", markup=False,
                                        highlight=False, soft_wrap=True)
        elif result.get("alert"):
            pc_text = fmt.pc((result.get("pc") or {}).get("recommended"))
            self.progress.console.print(f"ALERT  {result['file']}  {result.get('message_id')}  "
                                        f"Pc={pc_text}", markup=False, highlight=False,
                                        soft_wrap=True)
        for w in result.get("warnings") or ():
            self.progress.console.print(f"warning  {w}", style="yellow", markup=False,
                                        highlight=False, soft_wrap=True)
        self.progress.advance(self.task)

    def warning(self, line: str) -> None:
        self.progress.console.print(f"rmm: warning: {line}", style="yellow", markup=False,
                                    highlight=False, soft_wrap=True)

    def stop(self) -> None:
        self.progress.stop()


def _warn(line: str) -> None:
    """A warning of the run (a skipped inbox entry, a leftover it could not remove): stderr."""
    print(f"rmm: warning: {line}", file=sys.stderr, flush=True)


def _json_line(text: str) -> None:
    """`--json`: the result as one line, the text of its results file (run_batch's `on_json`;
    the same as json.dumps(result, sort_keys=True), not encoded a second time)."""
    print(text, flush=True)


def _log_printer():
    """A per-result callback: a plain log line per file (not a terminal, not --json)."""

    def log(result: dict) -> None:
        if result.get("error"):
            err = str(result["error"])  # usually "FILE:LINE: KEY: reason" already
            text = err if err.startswith(str(result["file"])) else f"{result['file']}: {err}"
            print(f"error  {text}", file=sys.stderr, flush=True)
        else:
            pc_text = fmt.pc((result.get("pc") or {}).get("recommended"))
            tag = "ALERT" if result.get("alert") else "ok   "
            print(f"{tag}  {result['file']}  {result.get('message_id')}  Pc={pc_text}", flush=True)
        for w in result.get("warnings") or ():  # read deviations and assessment warnings
            print(f"warning  {w}", file=sys.stderr, flush=True)

    return log


@app.command()
def batch(
    inbox: Path = typer.Argument(..., help="folder of incoming CDMs (searched recursively)"),
    out: Path = typer.Option(..., "--out", help="output folder (results, reports, state)"),
    state: Path = typer.Option(None, "--state", help="SQLite state file [default: OUT/rmm-state.sqlite]"),
    workers: int = typer.Option(1, "--workers", min=1, help="worker processes"),
    config: Path = typer.Option(None, "--config", help="TOML config file"),
    wait: bool = typer.Option(False, "--wait", help="wait for another run's lock instead of exiting"),
    as_json: bool = typer.Option(False, "--json", help="one JSON line per processed file"),
    no_reports: bool = typer.Option(
        False, "--no-reports", help="assess only: no report folders (or mails) for alerts"),
    strict: bool = typer.Option(False, "--strict", help=STRICT_HELP + " Also batch.strict."),
    lenient: bool = typer.Option(False, "--lenient", help=LENIENT_ALIAS_HELP, hidden=True),
) -> None:
    """Assess every CDM in INBOX not processed before; write reports for alerts.

    Exit code 0: all good; 1: at least one alert; 2: at least one file could not be assessed,
    or a path, the state file or the config cannot be used (one line saying which and why);
    3: a summary could not be delivered; 4: another run holds the lock. The output and state
    folders are never scanned, even inside INBOX; only regular files are read.
    """
    from rmm.pipeline.batch import run_batch

    settings = load_config(config)  # fail early, with one line, on a bad config
    if not no_reports and settings.smtp.auto_send and settings.smtp.host:
        from rmm.report.smtp import check_delivery

        check_delivery(settings.smtp)  # before the first report, not after it
    # a flag wins over the config; --lenient is the default spelled out
    lenient = lenient_reading(strict, lenient) and (lenient or not settings.batch.strict_reading)
    reports = None
    if not no_reports:
        from rmm.pipeline.reports import BatchReports

        # rendered by the worker pool, once per new alerting message of an event; built from
        # the worker's result and the event's earlier results in the state store (history.png)
        reports = BatchReports(Path(out) / "reports", settings, lenient=lenient)
    bar = _ProgressBar() if sys.stdout.isatty() and not as_json else None
    try:
        summary = run_batch(inbox, out, state_path=state, config_path=config, workers=workers,
                            wait=wait,
                            on_result=bar.result if bar else (
                                None if as_json else _log_printer()),
                            on_json=_json_line if as_json else None,
                            on_start=bar.start if bar else None, reports=reports,
                            event_tolerance_s=settings.batch.event_tca_tolerance_s,
                            lenient=lenient, chunk_size=settings.batch.chunk_size,
                            on_warning=bar.warning if bar else _warn,
                            max_file_bytes=settings.cdm.max_file_bytes)
    finally:
        if bar:
            bar.stop()
    if not as_json:
        typer.echo(
            f"found {summary.found}  processed {summary.processed}  alerts {summary.alerts}  "
            f"errors {summary.errors}  skipped {summary.skipped}"
        )
    if summary.errors:
        raise typer.Exit(2)
    if reports is not None and reports.delivery_failures:
        raise typer.Exit(3)
    if summary.alerts:
        raise typer.Exit(1)
