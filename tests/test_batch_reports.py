"""`rmm batch`'s report stage: reports are rendered by the worker pool, once per new alerting
message of an event (a KVN and an XML copy of one message, or a copy arriving in a later run, is
not rendered again), put in place in input order, and a run killed between two reports repeats
none of them. Counts of renders and the rendering process ids, not timings."""

from __future__ import annotations

import json
import os
import sqlite3
from pathlib import Path

import pytest

from rmm.config import Settings
from rmm.pipeline.batch import run_batch
from rmm.pipeline.reports import BatchReports

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "fixtures" / "cdm"
EVENT = "CONJ-58214-34427-20270518"
# leo_event_1 is below the alert threshold; 2 and 3 alert; leo_high_pc alerts (no CONJUNCTION_ID)
NAMES = [f"leo_event_{k}.{ext}" for k in (1, 2, 3) for ext in ("kvn", "xml")] + [
    "leo_high_pc.kvn", "leo_high_pc.xml"]


def _inbox(folder: Path, names=NAMES) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_bytes((FIX / name).read_bytes())
    return folder


class Counting(BatchReports):
    """BatchReports that keeps what it published, in order; `stop_after` raises (as a kill would)
    when the parent is about to publish that many + 1."""

    def __init__(self, *a, stop_after: int | None = None, **k):
        super().__init__(*a, **k)
        self.stop_after = stop_after

    def publish(self, built) -> None:
        if self.stop_after is not None and len(self.published) == self.stop_after:
            raise KeyboardInterrupt
        super().publish(built)


def _stage(out: Path, **kw) -> Counting:
    return Counting(out / "reports", Settings(), **kw)


@pytest.mark.parametrize("workers", [2, 1])
def test_one_render_per_new_alerting_message(tmp_path: Path, workers: int):
    inbox = _inbox(tmp_path / "inbox")
    out = tmp_path / "out"
    stage = _stage(out)
    summary = run_batch(inbox, out, workers=workers, reports=stage, chunk_size=4)
    assert summary.processed == 8 and summary.alerts == 6
    rendered = [Path(b.file).name for b in stage.published]
    # the KVN of each alerting message; its XML copy (next in input order) is not rendered
    assert rendered == ["leo_event_2.kvn", "leo_event_3.kvn", "leo_high_pc.kvn"]
    assert stage.copies == 3
    if workers > 1:
        assert all(b.pid != os.getpid() for b in stage.published)  # rendered by the pool
    else:
        assert all(b.pid == os.getpid() for b in stage.published)
    folders = sorted(p.name for p in (out / "reports").iterdir() if not p.name.startswith("."))
    assert folders == sorted([EVENT, "RMM-EO-3_conj_11820_20270121_073045"])
    result = json.loads((out / "reports" / EVENT / "result.json").read_text())
    assert result["message_id"].endswith("_03")  # the newest message, put in place last
    assert [h["message_id"][-2:] for h in result["history"]] == ["01", "02", "03"]
    assert "history.png" in result["files"]
    assert not [p for p in (out / "reports").iterdir() if ".tmp-" in p.name]


def test_a_copy_arriving_in_a_later_run_is_not_rendered(tmp_path: Path):
    inbox = _inbox(tmp_path / "inbox", ["leo_high_pc.kvn"])
    out = tmp_path / "out"
    first = _stage(out)
    run_batch(inbox, out, workers=2, reports=first)
    assert len(first.published) == 1
    (inbox / "leo_high_pc.xml").write_bytes((FIX / "leo_high_pc.xml").read_bytes())
    # the same message again with other line ends: new bytes, same MESSAGE_ID and creation date
    (inbox / "again.kvn").write_bytes((FIX / "leo_high_pc.kvn").read_bytes().replace(b"\n",
                                                                                    b"\r\n"))
    second = _stage(out)
    summary = run_batch(inbox, out, workers=2, reports=second)
    assert summary.processed == 2 and summary.alerts == 2 and summary.skipped == 1
    assert second.published == [] and second.copies == 2


def test_a_run_killed_between_reports_repeats_none(tmp_path: Path):
    """Rows are committed right after each report is put in place: the rerun renders only the
    reports the killed run had not published."""
    names = ["geo_slow.kvn", "leo_event_2.kvn", "leo_event_3.kvn", "leo_head_on.kvn",
             "leo_high_pc.kvn"]  # input order (sorted paths), all alerting
    inbox = _inbox(tmp_path / "inbox", names)
    out = tmp_path / "out"
    killed = _stage(out, stop_after=2)
    with pytest.raises(KeyboardInterrupt):
        run_batch(inbox, out, workers=2, reports=killed, chunk_size=16)
    assert [Path(b.file).name for b in killed.published] == names[:2]
    db = sqlite3.connect(out / "rmm-state.sqlite")
    done = sorted(Path(p).name for (p,) in db.execute("SELECT path FROM files"))
    db.close()
    assert done == sorted(names[:2])
    rerun = _stage(out)
    run_batch(inbox, out, workers=2, reports=rerun)
    assert [Path(b.file).name for b in rerun.published] == names[2:]
