"""Write a report folder: figures, summaries, result.json — all or nothing.

Layout: OUT_DIR/<conjunction id, else message id, sanitised>/ with bplane.png, maneuver_bplane.png,
maneuver_epoch.png, tradespace.png, history.png (when several CDMs of the event are given),
summary.txt, summary.html, summary.eml, result.json.

How a report is replaced: the new folder is built as a hidden temp sibling `.NAME.tmp-*` (every file
in it written atomically, temp file + os.replace), then swapped in place of `NAME` with
`rmm.fsutil.replace_dir` (one atomic renameat2 exchange on Linux; two renames elsewhere). A reader
sees the complete old report or the complete new one; the replaced folder is kept hidden as
`.NAME.old-*` for `OLD_GRACE_S` (so a reader in the middle of listing it does not see it emptied)
and deleted by a later write. If the process dies while building, the old report is untouched and
the hidden temp folder is left behind; the next write for the same name removes temp folders older
than `STALE_TMP_S` (and restores the `.old-*` folder if a crash hit the fallback's two-rename
window, when `NAME` itself is briefly absent).
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

from rmm.config import Settings
from rmm.fsutil import atomic_write_bytes, atomic_write_text, recover_dir, replace_dir, temp_sibling_dir
from rmm.procs import fork_is_safe
from rmm.report.model import ReportInput

STALE_TMP_S = 600.0  # hidden temp build folders older than this are from a crashed run
OLD_GRACE_S = 60.0  # a replaced report stays (hidden) this long for readers still listing it

FIGURE_FILES = ("bplane.png", "maneuver_bplane.png", "maneuver_epoch.png", "tradespace.png",
                "history.png")
SUMMARY_FILES = ("summary.txt", "summary.html", "summary.eml", "result.json")


def report_name(summary: dict) -> str:
    """Folder name: the conjunction id, else the message id, reduced to [A-Za-z0-9._-]."""
    raw = str(summary.get("conjunction_id") or summary.get("message_id") or "report")
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", raw).strip("._-")
    return name[:120] or "report"


def _jobs(inp: ReportInput):
    from rmm.report import figures as f

    jobs = []
    if inp.bplane is not None:
        jobs.append(("bplane.png", f.plot_bplane, inp.bplane))
    if inp.maneuver is not None:
        jobs.append(("maneuver_bplane.png", f.plot_maneuver_bplane, inp.maneuver))
        jobs.append(("maneuver_epoch.png", f.plot_maneuver_epoch, inp.maneuver))
    if inp.tradespace is not None:
        jobs.append(("tradespace.png", f.plot_tradespace, inp.tradespace))
    if inp.history is not None:
        jobs.append(("history.png", f.plot_history, inp.history))
    return jobs


def _render(job_dpi):
    """(name, PNG bytes or None, error or None): a figure that fails (a bug) must not cost the
    rest of the report of a dangerous event; the failure is listed in the report's flags."""
    (name, fn, data), dpi = job_dpi
    try:
        return name, fn(data, dpi=dpi), None
    except Exception as exc:  # noqa: BLE001
        return name, None, f"{type(exc).__name__}: {exc}"


def render_figures(inp: ReportInput, dpi: int = 100, workers: int = 1,
                   errors: dict[str, str] | None = None) -> dict[str, bytes]:
    """PNG bytes per file name. With workers > 1 (and fork available) figures render in parallel.
    Figures that failed are left out and their error put in `errors`."""
    import matplotlib.backends.backend_agg  # noqa: F401  imported once, before any fork
    import matplotlib.figure  # noqa: F401

    jobs = [(j, dpi) for j in _jobs(inp)]
    workers = min(workers, len(jobs), os.cpu_count() or 1)
    if workers > 1 and fork_is_safe():          # else serially (rmm.procs: when a fork is safe)
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
            results = list(pool.map(_render, jobs))
        return _collect(results, errors)
    return _collect([_render(j) for j in jobs], errors)


def _collect(results, errors: dict[str, str] | None) -> dict[str, bytes]:
    out = {}
    for name, png, err in results:
        if png is not None:
            out[name] = png
        elif errors is not None:
            errors[name] = err
    return out


def _clean_stale(target: Path) -> None:
    recover_dir(target)  # a crash between the fallback's two renames
    now = time.time()
    for tmp in target.parent.glob(f".{target.name}.tmp-*"):
        try:
            if now - tmp.stat().st_mtime > STALE_TMP_S:
                shutil.rmtree(tmp, ignore_errors=True)
        except FileNotFoundError:
            pass


def build_report_dir(inp: ReportInput, out_dir: Path | str, settings: Settings | None = None,
                     *, name: str | None = None, parallel: bool = False) -> tuple[Path, Path]:
    """Write the report for `inp` into a new hidden folder beside OUT_DIR/<name>/ and return
    (that folder, OUT_DIR/<name>); `publish_report_dir` then puts it in place. Safe to run in
    several processes at once (each builds its own folder)."""
    from rmm.report import summary as sm

    settings = settings or Settings()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / (name or report_name(inp.summary))
    tmp = temp_sibling_dir(target)
    try:
        failed: dict[str, str] = {}
        workers = settings.report.workers if parallel else 1
        figures = render_figures(inp, settings.report.dpi, workers, failed)
        for fname in FIGURE_FILES:
            if fname in figures:
                atomic_write_bytes(tmp / fname, figures[fname], fsync=False)
        names = [f for f in FIGURE_FILES if f in figures]
        s = dict(inp.summary)
        s.setdefault("alert_pc", settings.risk.alert_pc)
        if failed:
            s["flags"] = [*s.get("flags", []), *(f"figure {n} not drawn (internal error, a bug, "
                                                  f"please report it): {e}"
                                                  for n, e in sorted(failed.items()))]
        s.update(inp.extra_json)
        result = sm.result_json(s, [*names, *SUMMARY_FILES])
        atomic_write_text(tmp / "result.json", result, fsync=False)
        atomic_write_text(tmp / "summary.txt", sm.summary_text(s, names), fsync=False)
        atomic_write_text(tmp / "summary.html", sm.summary_html(s, names), fsync=False)
        smtp = settings.smtp
        eml = sm.summary_eml(s, figures, sender=smtp.sender, recipients=list(smtp.to),
                             result=result)
        atomic_write_bytes(tmp / "summary.eml", eml, fsync=False)
        _fsync_tree(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return tmp, target


def publish_report_dir(tmp: Path | str, target: Path | str) -> Path:
    """Put the folder `build_report_dir` made in place of `target`, as a whole (one writer at a
    time per OUT_DIR: the CLI's process, or the batch's parent). Stale temp folders of crashed
    runs are removed first."""
    tmp, target = Path(tmp), Path(target)
    try:
        _clean_stale(target)
        replace_dir(tmp, target, grace_s=OLD_GRACE_S)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _fsync_tree(folder: Path) -> None:
    """The files of a built report on disk before it can be swapped in (written without an fsync
    each: one pass at the end of the build)."""
    for f in folder.iterdir():
        fd = os.open(f, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_report_input(inp: ReportInput, out_dir: Path | str, settings: Settings | None = None,
                       *, name: str | None = None, parallel: bool = False) -> Path:
    """Write the report for `inp` into OUT_DIR/<name>/, replacing an existing one as a whole."""
    tmp, target = build_report_dir(inp, out_dir, settings, name=name, parallel=parallel)
    return publish_report_dir(tmp, target)


def report_input(assessment, maneuver_result, history: list | None = None, *,
                 along_track: dict | None = None) -> ReportInput:
    """The plain inputs of the report of one assessed CDM (see `write_report`)."""
    from rmm.report import adapt

    a = assessment
    man = maneuver_result
    history = adapt.distinct_messages(history) if history else None
    return ReportInput(
        summary=adapt.summary_from(a, adapt.options_from(man) if man is not None else None),
        bplane=adapt.bplane_from(a, along_track),
        maneuver=adapt.maneuver_input_from(a, man) if man is not None else None,
        tradespace=adapt.tradespace_from(a, man) if man is not None else None,
        history=adapt.history_from(history) if history else None,
        extra_json={"assessment": a.to_json(),
                    "history": [{"message_id": h.message_id, "creation_date": h.creation_date,
                                 "pc": h.pc.recommended, "miss_distance_m": h.miss_distance_m}
                                for h in history or []]},
    )


def write_report(assessment, maneuver_result, out_dir: Path | str, settings: Settings | None = None,
                 history: list | None = None, *, along_track: dict | None = None,
                 parallel: bool = False) -> Path:
    """Write the report of one assessed CDM into OUT_DIR/<conjunction or message id>/.

    `maneuver_result`: `rmm.assess.products.ManeuverProducts` (`report_products`,
    `plan_maneuvers`; or None: no maneuver figures, no options table). `history`: all
    assessments of the same event (the CDMs given together); two or more distinct messages give
    history.png. `along_track`: rmm.assess.products.along_track_geometry of the CDM, for the
    along-track paths. `parallel`: render the figures in `report.workers` forked processes.
    Only for a caller that knows its process runs no other threads (the `rmm assess` CLI): a fork
    beside another thread, native ones included, can deadlock the child (seen under
    pytest-xdist). Default: serial.
    """
    inp = report_input(assessment, maneuver_result, history, along_track=along_track)
    return write_report_input(inp, out_dir, settings, parallel=parallel)
