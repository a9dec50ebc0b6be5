"""The report step of `rmm assess FILE... --out DIR [--report] [--send]`.

Collects the assessments as `rmm assess` produces them, then for each event (CDMs of the same
conjunction given together are one event: same CONJUNCTION_ID, else the same object pair and TCAs
within batch.event_tca_tolerance_s) writes one report for the newest CDM (by CREATION_DATE) when
that CDM is at or above risk.alert_pc or `--report` was given; with two or more CDMs of the event,
history.png. `rmm batch` calls `report` directly for the CDM it has just processed, with the
event as its state store groups it.
The maneuver figures and the options table come from the rmm.maneuver sweep with the config
defaults. Sending: with `--send`, or automatically when `[smtp] auto_send = true` and a host is set.
"""

from __future__ import annotations

import hashlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rmm.assess import Assessment
from rmm.assess.products import report_products
from rmm.cdm import parse_cdm, read_cdm
from rmm.errors import ConfigError, DeliveryError, RmmError
from rmm.pipeline.events import EventBook, pair_of
from rmm.report.adapt import message_key
from rmm.report.write import build_report_dir, publish_report_dir, report_input

EXIT_DELIVERY = 3


def _say(msg: str) -> None:
    print(f"rmm: {msg}", file=sys.stderr)


class ReportRun:
    def __init__(self, out_dir: Path, settings: Any, *, force: bool = False, send: bool = False,
                 lenient: bool = False, parallel: bool = False):
        self.out_dir = Path(out_dir)
        self.settings = settings
        self.force = force
        self.send = send or (settings.smtp.auto_send and bool(settings.smtp.host))
        self.lenient = lenient
        self.parallel = parallel  # fork figure workers: only from the single-threaded CLI
        self.assessments: list[Any] = []
        self.written: list[Path] = []
        if send and not settings.smtp.host:
            raise ConfigError("--send: no SMTP server configured (set [smtp] host in --config)")

    def add(self, a: Any) -> None:
        self.assessments.append(a)

    def events(self) -> list[list[Any]]:
        """The assessed CDMs grouped by event, by rmm.pipeline.events' rule (the one `rmm batch`
        uses), in the order they were added."""
        tol = getattr(getattr(self.settings, "batch", None), "event_tca_tolerance_s", 300.0)
        book = EventBook(tol)
        for a in self.assessments:
            if a.assessed and a.encounter is not None:
                pair = pair_of([{"designator": o.designator, "name": o.name} for o in a.objects])
                book.add(a, a.conjunction_id, pair, a.tca)
        return book.groups()

    def finish(self, code: int) -> int:
        """Write (and send) the reports; returns the exit code (3 when a delivery failed)."""
        failed = False
        for group in self.events():
            latest = max(group, key=lambda a: a.creation_date or "")
            if self.force or latest.alert:
                failed |= not self.report(latest, group)
        if not self.written and self.assessments:
            _say(f"no event at or above the alert threshold Pc {self.settings.risk.alert_pc:g}: "
                 "no report written (use --report to write one anyway)")
        if failed and code in (0, 1):
            return EXIT_DELIVERY
        return code

    def report(self, a: Any, group: list[Any]) -> bool:
        """Write (and, when sending, send) the report of CDM `a` with its event's CDMs `group`
        (`a` among them) as the history; False when the delivery failed."""
        path = self._write(a, group)
        self.written.append(path)
        _say(f"report written to {path}")
        return self._send(path) if self.send else True

    def _write(self, a: Any, group: list[Any]) -> Path:
        built = build_report(a, group, self.out_dir, self.settings, lenient=self.lenient,
                             parallel=self.parallel)
        return publish(built)

    def _send(self, path: Path) -> bool:
        from rmm.report.smtp import send_eml

        try:
            to = send_eml(path / "summary.eml", self.settings.smtp)
        except DeliveryError as exc:
            _say(exc.one_line())
            return False
        _say(f"sent {path / 'summary.eml'} to {', '.join(to)}")
        return True


# --------------------------------------------------------------------------- one report, built

@dataclass
class BuiltReport:
    """A report folder built but not yet in place (`publish` puts it there)."""

    tmp: Path
    target: Path
    file: str  # the CDM reported
    message_id: str | None
    pid: int  # the process that rendered it


def build_report(a: Any, group: list[Any], out_dir: Path, settings: Any, *, lenient: bool = False,
                 data: bytes | None = None, parallel: bool = False) -> BuiltReport:
    """The report of CDM `a`, built in a hidden folder beside OUT_DIR/<id>/: the CDM read again
    (or parsed from `data`, its bytes) once, its maneuver products computed
    (rmm.assess.products.report_products), then handed to the report, which draws and writes
    them. `group`: the event's assessments (`a` among them) for history.png. Runs in any
    process (the batch's workers included)."""
    res = _read_cdm(a, settings, lenient, data)
    man, along = report_products(a, res, settings) if res is not None else (None, None)
    inp = report_input(a, man, group if len(group) > 1 else None, along_track=along)
    try:
        tmp, target = build_report_dir(inp, out_dir, settings, parallel=parallel)
    except OSError as exc:
        raise RmmError(f"cannot write the report under {out_dir}: {exc}") from None
    return BuiltReport(tmp, target, str(a.file), a.message_id, os.getpid())


def publish(built: BuiltReport) -> Path:
    """Put a built report in place of the event's folder, as a whole (one writer at a time)."""
    try:
        return publish_report_dir(built.tmp, built.target)
    except OSError as exc:
        raise RmmError(f"cannot write the report {built.target}: {exc}") from None


def _read_cdm(a: Any, settings: Any, lenient: bool, data: bytes | None):
    try:
        if data is not None:
            return parse_cdm(data, name=str(a.file), lenient=lenient)
        return read_cdm(a.file, lenient=lenient, max_bytes=settings.cdm.max_file_bytes)
    except (RmmError, OSError) as exc:
        a.warnings.append(f"report: CDM not re-read, no maneuver sweep: {exc}")
        return None


# --------------------------------------------------------------------------- rmm batch's reports

@dataclass
class ReportJob:
    """What a batch worker needs to render one report (picklable)."""

    result: dict  # the CDM's assessment JSON, with `file` and `sha256`
    history: list[dict]  # the event's results, oldest first, this CDM last
    out_dir: str
    settings: Any
    lenient: bool


def render_job(job: ReportJob) -> BuiltReport:
    """A batch worker's side: build the report of one alerting CDM (not yet in place). The CDM is
    read again; when its bytes no longer have the SHA-256 that was assessed, the report is built
    from the assessment alone (no maneuver sweep) and says why."""
    group = [Assessment.from_json(h) for h in job.history]
    a = group[-1]
    data = None
    try:
        with open(a.file, "rb") as fh:
            data = fh.read(job.settings.cdm.max_file_bytes + 1)
    except OSError as exc:
        a.warnings.append(f"report: CDM not re-read, no maneuver sweep: {exc}")
    digest = job.result.get("sha256")
    if data is not None and len(data) > job.settings.cdm.max_file_bytes:
        a.warnings.append("report: the CDM file grew past cdm.max_file_bytes after it was "
                          "assessed: no maneuver sweep")
        data = None
    elif data is not None and digest and hashlib.sha256(data).hexdigest() != digest:
        a.warnings.append("report: the CDM file changed after it was assessed: no maneuver sweep")
        data = None
    if data is None:
        return _build_without_cdm(a, group, job)
    return build_report(a, group, Path(job.out_dir), job.settings, lenient=job.lenient,
                        data=data)


def _build_without_cdm(a: Any, group: list[Any], job: ReportJob) -> BuiltReport:
    inp = report_input(a, None, group if len(group) > 1 else None)
    try:
        tmp, target = build_report_dir(inp, Path(job.out_dir), job.settings)
    except OSError as exc:
        raise RmmError(f"cannot write the report under {job.out_dir}: {exc}") from None
    return BuiltReport(tmp, target, str(a.file), a.message_id, os.getpid())


class BatchReports:
    """`rmm batch`'s report stage (rmm.pipeline.batch.run_batch `reports=`): the parent decides which
    CDMs get a report (`job`), a worker renders it (`render`), the parent puts it in place in
    input order and mails it (`publish`).

    A report is rendered once per new alerting message of an event: a CDM whose message
    (rmm.report.adapt.message_key: MESSAGE_ID, ORIGINATOR, CREATION_DATE) is already in the
    event's history, e.g. the XML copy of a KVN message, is recorded but not reported again
    (its report, or a newer one, is there)."""

    render = staticmethod(render_job)

    def __init__(self, out_dir: Path, settings: Any, *, lenient: bool = False):
        self.out_dir = Path(out_dir)
        self.settings = settings
        self.lenient = lenient
        self.runner = ReportRun(self.out_dir, settings, lenient=lenient)
        self.delivery_failures: list[str] = []
        self.published: list[BuiltReport] = []
        self.copies = 0  # alerting CDMs not reported: a copy of a message already in the event

    def job(self, result: dict, history) -> ReportJob | None:
        """The job for `result` (an alert, not a copy), else None. `history()`: the event's
        results as the state store has them, this CDM last."""
        if not result.get("alert") or result.get("error"):
            return None
        past = history()
        key = _key(result)
        if key[0] != "file" and any(_key(h) == key for h in past[:-1]):
            self.copies += 1
            return None
        return ReportJob(result, past, str(self.out_dir), self.settings, self.lenient)

    def publish(self, built: BuiltReport) -> None:
        path = publish(built)
        self.published.append(built)
        self.runner.written.append(path)
        _say(f"report written to {path}")
        if self.runner.send and not self.runner._send(path):
            self.delivery_failures.append(built.file)


def _key(result: dict) -> tuple:
    return message_key(result.get("message_id"), result.get("originator"),
                       result.get("creation_date"), result.get("file"))
