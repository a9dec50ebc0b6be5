"""Unattended operation: an inbox of CDMs processed exactly once, safely under cron.

- Files are found recursively by suffix and identified by the SHA-256 of their bytes: a renamed
  file is not processed again, a changed one is.
- State lives in SQLite (`--state`, default `OUT/rmm-state.sqlite`). A file's row is committed
  only after its outputs are in place (each written atomically: temp file + rename), so a run
  killed at any moment leaves no partial output and the next run completes the work.
- A lock (`flock` on `STATE.lock`) keeps two runs from processing the same inbox at once; the
  second run waits (`--wait`) or exits with code 4.
- Assessments run in worker processes; outputs and state are written by the parent in input
  order, so results are identical to a serial run.
- Inputs are only ever read.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import functools
import hashlib
import json
import os
import sqlite3
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from rmm.errors import RmmError

CDM_SUFFIXES = (".kvn", ".xml", ".cdm", ".txt")


class LockedError(RmmError):
    """Another run holds the lock on the state file."""

    exit_code = 4


# ---------------------------------------------------------------------------------------------
# Inbox scan


def find_cdm_files(inbox: Path, suffixes: tuple[str, ...] = CDM_SUFFIXES) -> list[Path]:
    """CDM files under `inbox` (recursive), sorted; hidden files and folders are ignored."""
    inbox = Path(inbox)
    if not inbox.is_dir():
        raise RmmError(f"{inbox}: inbox is not a directory")
    found = []
    for root, dirs, files in os.walk(inbox):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in files:
            if not name.startswith(".") and name.lower().endswith(suffixes):
                found.append(Path(root) / name)
    return sorted(found)


def content_hash(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# ---------------------------------------------------------------------------------------------
# State store


SCHEMA = """
CREATE TABLE IF NOT EXISTS files (
    hash TEXT PRIMARY KEY,
    path TEXT NOT NULL,
    status TEXT NOT NULL,            -- 'ok' | 'alert' | 'error'
    error TEXT,
    message_id TEXT,
    event_key TEXT,
    processed_at TEXT NOT NULL,
    result TEXT NOT NULL             -- the assessment as JSON
);
CREATE TABLE IF NOT EXISTS events (
    event_key TEXT NOT NULL,
    hash TEXT NOT NULL,
    object1 TEXT, object2 TEXT,
    tca TEXT, creation_date TEXT,
    PRIMARY KEY (event_key, hash)
);
CREATE TABLE IF NOT EXISTS deliveries (
    hash TEXT PRIMARY KEY,
    status TEXT NOT NULL,            -- 'sent' | 'failed'
    detail TEXT,
    at TEXT NOT NULL
);
"""


class StateStore:
    """The SQLite record of processed files and event history."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        # WAL + NORMAL: a committed row survives the process being killed at any moment (the
        # guarantee cron needs); only an OS crash or power loss could drop the last commits.
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)

    def close(self) -> None:
        self.db.close()

    def seen(self, digest: str) -> bool:
        return self.db.execute("SELECT 1 FROM files WHERE hash=?", (digest,)).fetchone() is not None

    def record(self, digest: str, path: Path, result: dict, event_key: str | None) -> None:
        """Commit one processed file (and its event membership) in one transaction."""
        status = "error" if result.get("error") else ("alert" if result.get("alert") else "ok")
        now = dt.datetime.now(dt.UTC).isoformat().replace("+00:00", "Z")
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.execute(
                "INSERT OR REPLACE INTO files VALUES (?,?,?,?,?,?,?,?)",
                (digest, str(path), status, result.get("error"), result.get("message_id"),
                 event_key, now, json.dumps(result, sort_keys=True)),
            )
            if event_key:
                self.db.execute(
                    "INSERT OR REPLACE INTO events VALUES (?,?,?,?,?,?)",
                    (event_key, digest, result.get("object1"), result.get("object2"),
                     result.get("tca"), result.get("creation_date")),
                )

    def find_event(self, object1: str, object2: str, tca: dt.datetime,
                   tolerance_s: float) -> str | None:
        """The key of a known event of the same pair whose TCA is within the tolerance."""
        rows = self.db.execute(
            "SELECT event_key, tca FROM events WHERE object1=? AND object2=?", (object1, object2)
        ).fetchall()
        best = None
        for key, tca_text in rows:
            gap = abs((parse_time(tca_text) - tca).total_seconds())
            if gap <= tolerance_s and (best is None or gap < best[0]):
                best = (gap, key)
        return best[1] if best else None

    def event_history(self, event_key: str) -> list[dict]:
        """All assessments of one event, oldest CDM first."""
        rows = self.db.execute(
            "SELECT f.result FROM events e JOIN files f ON f.hash = e.hash "
            "WHERE e.event_key=? ORDER BY e.creation_date, e.hash", (event_key,)
        ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def record_delivery(self, digest: str, ok: bool, detail: str | None) -> None:
        now = dt.datetime.now(dt.UTC).isoformat().replace("+00:00", "Z")
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO deliveries VALUES (?,?,?,?)",
                            (digest, "sent" if ok else "failed", detail, now))

    def counts(self) -> dict[str, int]:
        rows = self.db.execute("SELECT status, COUNT(*) FROM files GROUP BY status").fetchall()
        return dict(rows)


def parse_time(text: str) -> dt.datetime:
    return dt.datetime.fromisoformat(text.replace("Z", "+00:00"))


# ---------------------------------------------------------------------------------------------
# Lock


class RunLock:
    """An exclusive `flock` on a lock file beside the state file, released at exit or death."""

    def __init__(self, path: Path, wait: bool = False):
        self.path = Path(path)
        self.wait = wait
        self.fd: int | None = None

    def __enter__(self) -> RunLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(self.fd)
            self.fd = None
            raise LockedError(f"{self.path}: another rmm batch run holds the lock; "
                              "try again later or use --wait") from None
        os.ftruncate(self.fd, 0)
        os.write(self.fd, f"{os.getpid()}\n".encode())
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


# ---------------------------------------------------------------------------------------------
# Atomic writes


def atomic_write_text(path: Path, text: str, *, fsync: bool = True) -> None:
    """Write `text` to `path` via a temp file in the same folder and rename it into place.

    A reader, or a run killed at any moment, sees the old file or the new one, never a part.
    `fsync` also makes the new content survive power loss (costs a disk flush per file).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        if fsync:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, path)


def remove_stale_temps(out: Path) -> None:
    """Delete temp files a killed run left behind (only ours: hidden, '.tmp'; under the lock)."""
    if Path(out).is_dir():
        for tmp in Path(out).rglob(".*.tmp"):
            tmp.unlink(missing_ok=True)


# ---------------------------------------------------------------------------------------------
# Batch run


@dataclass
class WorkItem:
    path: Path
    digest: str


@dataclass
class BatchSummary:
    found: int = 0
    processed: int = 0
    alerts: int = 0
    errors: int = 0
    skipped: int = 0
    delivery_failures: int = 0
    results: list[dict] = field(default_factory=list)


@functools.lru_cache(maxsize=4)
def _settings(config_path: str | None):
    from rmm.config import load_config

    return load_config(config_path)


def assess_path(path_text: str, config_path: str | None) -> dict:
    """Worker: assess one file, returning its JSON result (never raises for bad input)."""
    from rmm.assess import assess_file

    return assess_file(Path(path_text), _settings(config_path)).to_json()


def event_key_for(result: dict, store: StateStore, tolerance_s: float) -> str | None:
    """CONJUNCTION_ID when present, else a known event of the same pair and TCA, else a new key."""
    if result.get("error"):
        return None
    if result.get("conjunction_id"):
        return f"cid:{result['conjunction_id']}"
    o1, o2 = object_ids(result)
    tca = result.get("tca")
    if not (o1 and o2 and tca):
        return None
    known = store.find_event(o1, o2, parse_time(tca), tolerance_s)
    return known or f"pair:{o1}|{o2}|{tca}"


def object_ids(result: dict) -> tuple[str | None, str | None]:
    """Designators (else names) of object 1 and object 2 of an assessment."""
    objects = result.get("objects") or [{}, {}]
    return tuple((o.get("designator") or o.get("name")) for o in objects[:2])


def plan(inbox: Path, store: StateStore) -> tuple[list[WorkItem], int, int]:
    """The files to process now, the number found, and the number skipped (seen before)."""
    items, seen, skipped = [], set(), 0
    files = find_cdm_files(inbox)
    for path in files:
        try:
            digest = content_hash(path.read_bytes())
        except OSError:
            continue  # vanished or unreadable: the next run will see it again
        if digest in seen or store.seen(digest):
            skipped += 1
            continue
        seen.add(digest)
        items.append(WorkItem(path, digest))
    return items, len(files), skipped


def run_batch(inbox: Path, out: Path, *, state_path: Path | None = None,
              config_path: Path | None = None, workers: int = 1, wait: bool = False,
              on_result: Callable[[dict], None] | None = None,
              write_outputs: Callable[[dict, list[dict], Path], None] | None = None,
              event_tolerance_s: float = 300.0) -> BatchSummary:
    """Process every new CDM in `inbox`; see the module docstring for the guarantees."""
    out = Path(out)
    state_path = Path(state_path) if state_path else out / "rmm-state.sqlite"
    summary = BatchSummary()
    with RunLock(state_path.with_name(state_path.name + ".lock"), wait=wait):
        remove_stale_temps(out)
        store = StateStore(state_path)
        try:
            items, summary.found, summary.skipped = plan(Path(inbox), store)
            for item, result in zip(items, _assess_all(items, config_path, workers), strict=True):
                _finish(item, result, store, out, summary, write_outputs, event_tolerance_s)
                if on_result:
                    on_result(result)
        finally:
            store.close()
    return summary


def _assess_all(items: list[WorkItem], config_path: Path | None, workers: int) -> Iterator[dict]:
    cfg = str(config_path) if config_path else None
    if workers <= 1 or len(items) < 2:
        for item in items:
            yield assess_path(str(item.path), cfg)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from pool.map(assess_path, [str(i.path) for i in items], [cfg] * len(items),
                            chunksize=max(1, min(64, len(items) // (workers * 8) or 1)))


def _finish(item: WorkItem, result: dict, store: StateStore, out: Path, summary: BatchSummary,
            write_outputs, tolerance_s: float) -> None:
    result = dict(result, file=str(item.path), sha256=item.digest)
    key = event_key_for(result, store, tolerance_s)
    result["event_key"] = key
    history = store.event_history(key) + [result] if key else [result]
    atomic_write_text(out / "results" / f"{item.digest}.json",
                      json.dumps(result, indent=2, sort_keys=True), fsync=False)
    if write_outputs and not result.get("error"):
        write_outputs(result, history, out)
    store.record(item.digest, item.path, result, key)
    summary.processed += 1
    summary.errors += bool(result.get("error"))
    summary.alerts += bool(result.get("alert"))
    summary.results.append(result)
