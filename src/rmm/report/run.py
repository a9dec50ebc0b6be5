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

import sys
from pathlib import Path
from typing import Any

from rmm.errors import ConfigError, DeliveryError, RmmError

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
        """The assessed CDMs grouped by event: the same CONJUNCTION_ID; without one, the same
        object pair with TCAs within batch.event_tca_tolerance_s of each other (chained)."""
        from rmm.report.adapt import _dt

        tol = getattr(getattr(self.settings, "batch", None), "event_tca_tolerance_s", 300.0)
        by_id: dict[str, list[Any]] = {}
        by_pair: dict[tuple, list[Any]] = {}
        for a in self.assessments:
            if not (a.assessed and a.encounter is not None):
                continue
            if a.conjunction_id:
                by_id.setdefault(a.conjunction_id, []).append(a)
            else:
                by_pair.setdefault(tuple(o.designator for o in a.objects), []).append(a)
        groups = list(by_id.values())
        for items in by_pair.values():
            items.sort(key=lambda a: _dt(a.tca).timestamp() if a.tca else 0.0)
            current = [items[0]]
            for prev, a in zip(items, items[1:], strict=False):
                if prev.tca and a.tca and (_dt(a.tca) - _dt(prev.tca)).total_seconds() <= tol:
                    current.append(a)
                else:
                    groups.append(current)
                    current = [a]
            groups.append(current)
        return groups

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
        from rmm.report.write import write_report

        cdm = self._cdm(a)
        man = self._maneuvers(a)
        try:
            return write_report(a, man, self.out_dir, self.settings,
                                history=group if len(group) > 1 else None, cdm=cdm,
                                parallel=self.parallel)
        except OSError as exc:
            raise RmmError(f"cannot write the report under {self.out_dir}: {exc}") from None

    def _cdm(self, a: Any) -> Any | None:
        try:
            from rmm.cdm import read_cdm

            return read_cdm(a.file, lenient=self.lenient,
                            max_bytes=self.settings.cdm.max_file_bytes).cdm
        except (ImportError, RmmError, OSError) as exc:
            a.warnings.append(f"report: CDM not re-read, no maneuver sweep: {exc}")
            return None

    def _maneuvers(self, a: Any) -> Any | None:
        """The maneuver products, or None (with the reason in the report's flags)."""
        from rmm.report.adapt import plan_maneuvers

        try:
            from rmm.maneuver.from_cdm import conjunction_from_cdm

            c = conjunction_from_cdm(a.file, self.settings, hbr_override=a.hbr_m,
                                     lenient=self.lenient).conjunction
            return plan_maneuvers(c, self.settings)
        except (ImportError, RmmError) as exc:
            a.warnings.append(f"report: no maneuver sweep: {exc}")
        except Exception as exc:  # a bug in the sweep must not cost the rest of the report
            a.warnings.append(f"report: no maneuver sweep (internal error, a bug, please report "
                              f"it): {type(exc).__name__}: {exc}")
        return None

    def _send(self, path: Path) -> bool:
        from rmm.report.smtp import send_eml

        try:
            to = send_eml(path / "summary.eml", self.settings.smtp)
        except DeliveryError as exc:
            _say(exc.one_line())
            return False
        _say(f"sent {path / 'summary.eml'} to {', '.join(to)}")
        return True
