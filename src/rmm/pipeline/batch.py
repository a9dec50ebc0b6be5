"""Unattended operation: an inbox of CDMs processed exactly once, safely under cron.

- Files are found recursively by suffix and identified by the SHA-256 of their bytes: a renamed
  file is not processed again, a changed one is.
- State lives in SQLite (`--state`, default `OUT/rmm-state.sqlite`). A file's row is committed
  only after its outputs are in place (each written atomically: temp file + rename), so a run
  killed at any moment leaves no partial output and the next run completes the work. Rows are
  committed once per chunk of files (`batch.chunk_size`), and at once after a file that wrote a
  report (so a killed run never repeats a report or a mail); a file's JSON line / progress line
  is emitted after its row is committed, so each file is reported exactly once.
- A lock (`flock` on `STATE.lock`) keeps two runs from processing the same inbox at once; the
  second run waits (`--wait`) or exits with code 4.
- Workers assess chunks of files (`rmm.assess.assess_files`: one array call per step across the
  chunk); outputs and state are written by the parent in input order, so results are identical
  to a serial run (and to `rmm assess` of the same file).
- Inputs are only ever read, and only regular files among them (rmm.pipeline.inbox): the output and
  state folders are never scanned, even inside the inbox.
- Every failure a user can cause (a path that cannot be used, a state file that is not one) is
  an RmmError: one line naming the path, with what to do where there is something to do.
- Each run starts and ends by tidying results/ and reports/ (temp files, build folders and
  replaced report copies a killed or earlier run left, `rmm.fsutil.tidy_folder`); what it cannot
  remove it names in a warning.
"""

from __future__ import annotations

import collections
import contextlib
import datetime as dt
import fcntl
import functools
import gc
import hashlib
import itertools
import json
import os
import sqlite3
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from rmm.assess import Assessment, assess_files
from rmm.config import load_config
from rmm.errors import RmmError
from rmm.fmt import parse_iso
from rmm.fsutil import tidy_folder, usable_dir, write_atomically
from rmm.pipeline.events import event_key, is_pair_event, nearest_event, pair_of
from rmm.pipeline.inbox import (  # noqa: F401  (CDM_SUFFIXES, find_cdm_files: still imported from here)
    CDM_SUFFIXES,
    NotRegularFile,
    check_inbox,
    find_cdm_files,
    folder_id,
    read_regular,
    regular_or_kind,
)
from rmm.procs import fork_is_safe
from rmm.risk import montecarlo  # noqa: F401  (see below)

# rmm.assess and what it computes with are imported above, and with them the Monte Carlo, which
# rmm.assess imports only for an event that needs one: forked workers inherit all of them instead
# of importing them again (~0.1 s CPU per worker).

# json.dumps(x, sort_keys=True) is _JSON.encode(x) (dumps builds this encoder on every call)
_JSON = json.JSONEncoder(sort_keys=True)


class LockedError(RmmError):
    """Another run holds the lock on the state file."""

    exit_code = 4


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
        if self.path.is_dir():
            raise RmmError(f"{self.path}: state file: is a folder, not a file")
        usable_dir(self.path.parent, "state folder")
        self.db = None
        try:
            self.db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
            self._check_tables()  # first: another program's database must not be changed
            # WAL + NORMAL: a committed row survives the process being killed at any moment (the
            # guarantee cron needs); only an OS crash or power loss could drop the last commits.
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.executescript(SCHEMA)
            self._check_writable()
        except sqlite3.Error as exc:
            self.close()
            raise state_error(self.path, exc) from None
        except RmmError:
            self.close()
            raise
        self._pairs: dict[tuple, dict[str, tuple[str, dt.datetime]]] = {}

    def _check_writable(self) -> None:
        """Fail now, not after the first report, when the state cannot be written (a read-only
        file, -wal file or folder): a write that is rolled back."""
        version = int(self.db.execute("PRAGMA user_version").fetchone()[0])
        self.db.execute("BEGIN IMMEDIATE")
        try:
            self.db.execute(f"PRAGMA user_version = {version}")
        finally:
            self.db.execute("ROLLBACK")

    def _check_tables(self) -> None:
        """Refuse an SQLite file that is not an rmm state file (another program's database, or
        an rmm state of another layout) instead of adding tables to it or failing mid-run."""
        tables = {name: {c[1] for c in self.db.execute(f"PRAGMA table_info('{name}')")}
                  for (name,) in self.db.execute(
                      "SELECT name FROM sqlite_master WHERE type = 'table' "
                      "AND name NOT LIKE 'sqlite_%'")}
        if not tables:
            return  # new, empty: SCHEMA creates the tables
        ours = {"files": FILE_COLUMNS, "events": EVENT_COLUMNS, "deliveries": DELIVERY_COLUMNS}
        if not set(tables) <= set(ours) or any(tables[t] != ours[t] for t in tables):
            raise RmmError(f"{self.path}: state file: an SQLite database, but not an rmm state "
                           f"file (tables: {', '.join(sorted(tables))}); {MOVE_ASIDE}")

    def close(self) -> None:
        if self.db is not None:
            self.db.close()
            self.db = None

    def seen(self, digest: str) -> bool:
        return self.db.execute("SELECT 1 FROM files WHERE hash=?", (digest,)).fetchone() is not None

    def begin(self) -> None:
        """Open a transaction: the `record`s that follow are committed together by `commit`."""
        if not self.db.in_transaction:
            self.db.execute("BEGIN IMMEDIATE")

    def commit(self) -> None:
        if self.db.in_transaction:
            self.db.commit()

    def rollback(self) -> None:
        """Drop the `record`s since `begin` (the in-memory event lookup keeps their keys: they
        are recorded again with the same keys)."""
        if self.db.in_transaction:
            self.db.rollback()

    def record(self, digest: str, path: Path, result: dict, event_key: str | None,
               text: str | None = None) -> None:
        """Record one processed file (and its event membership): inside the transaction `begin`
        opened, else in a transaction of its own. `text`: the result as JSON, if already made."""
        status = "error" if result.get("error") else ("alert" if result.get("alert") else "ok")
        now = dt.datetime.now(dt.UTC).isoformat().replace("+00:00", "Z")
        own = not self.db.in_transaction
        self.begin()
        self.db.execute(
            "INSERT OR REPLACE INTO files VALUES (?,?,?,?,?,?,?,?)",
            (digest, str(path), status, result.get("error"), result.get("message_id"),
             event_key, now, text or json.dumps(result, sort_keys=True)),
        )
        if event_key:
            self.db.execute(
                "INSERT OR REPLACE INTO events VALUES (?,?,?,?,?,?)",
                (event_key, digest, *object_ids(result),
                 result.get("tca"), result.get("creation_date")),
            )
        if own:
            self.commit()
        if event_key:
            pair = object_ids(result)
            tca_text = result.get("tca")
            if (pair in self._pairs and tca_text and tca_text not in self._pairs[pair]
                    and is_pair_event(event_key)):
                self._pairs[pair][tca_text] = (event_key, parse_iso(tca_text))

    def find_event(self, object1: str, object2: str, tca: dt.datetime,
                   tolerance_s: float) -> str | None:
        """The key of a known event of the same pair (without CONJUNCTION_ID) whose TCA is within
        the tolerance, the nearest (rmm.pipeline.events)."""
        return nearest_event(self._pair_events(object1, object2).values(), tca, tolerance_s)

    def _pair_events(self, object1: str, object2: str) -> dict[str, tuple[str, dt.datetime]]:
        """{TCA text: (first event key with it, parsed TCA)} of a pair, read once per run and kept
        up to date by `record` (the run lock makes this process the only writer). Without it every
        file re-read and re-parsed all rows of its pair: quadratic in the CDMs per pair."""
        pair = (object1, object2)
        known = self._pairs.get(pair)
        if known is None:
            known = {}
            for key, tca_text in self.db.execute(
                    "SELECT event_key, tca FROM events WHERE object1=? AND object2=?", pair):
                if tca_text not in known and is_pair_event(key):
                    known[tca_text] = (key, parse_iso(tca_text))
            self._pairs[pair] = known
        return known

    def event_history(self, event_key: str) -> list[dict]:
        """All assessments of one event, oldest CDM first."""
        rows = self.db.execute(
            "SELECT f.result FROM events e JOIN files f ON f.hash = e.hash "
            "WHERE e.event_key=? ORDER BY e.creation_date, e.hash", (event_key,)
        ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def record_delivery(self, digest: str, ok: bool, detail: str | None) -> None:
        now = dt.datetime.now(dt.UTC).isoformat().replace("+00:00", "Z")
        own = not self.db.in_transaction
        self.begin()
        self.db.execute("INSERT OR REPLACE INTO deliveries VALUES (?,?,?,?)",
                        (digest, "sent" if ok else "failed", detail, now))
        if own:
            self.commit()

    def counts(self) -> dict[str, int]:
        rows = self.db.execute("SELECT status, COUNT(*) FROM files GROUP BY status").fetchall()
        return dict(rows)


FILE_COLUMNS = {"hash", "path", "status", "error", "message_id", "event_key", "processed_at",
                "result"}
EVENT_COLUMNS = {"event_key", "hash", "object1", "object2", "tca", "creation_date"}
DELIVERY_COLUMNS = {"hash", "status", "detail", "at"}
MOVE_ASIDE = ("move it aside (with its -wal and -shm files, if any) to start a new state: the "
              "next run then assesses every CDM in the inbox again")


def state_error(path: Path, exc: sqlite3.Error) -> RmmError:
    """An SQLite error on the state file as one line that says what to do."""
    name = getattr(exc, "sqlite_errorname", "") or ""
    why = " ".join(str(exc).split())
    if name in ("SQLITE_NOTADB",) or name.startswith("SQLITE_CORRUPT") or "not a database" in why:
        return RmmError(f"{path}: state file: not an rmm state file ({why}); {MOVE_ASIDE}")
    if name.startswith("SQLITE_READONLY") or "readonly" in why:
        return RmmError(f"{path}: state file: cannot write it ({why}); check the permissions of "
                        "the file, its -wal and -shm files and its folder")
    if name.startswith(("SQLITE_BUSY", "SQLITE_LOCKED")):
        return RmmError(f"{path}: state file: in use by another program ({why})")
    if name.startswith("SQLITE_FULL"):
        return RmmError(f"{path}: state file: cannot write it: the disk is full")
    return RmmError(f"{path}: state file: {why}")


# ---------------------------------------------------------------------------------------------
# Lock


class RunLock:
    """An exclusive `flock` on a lock file beside the state file, released at exit or death."""

    def __init__(self, path: Path, wait: bool = False):
        self.path = Path(path)
        self.wait = wait
        self.fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise RmmError(f"{self.path}: lock file: cannot open it: {exc.strerror or exc}") from None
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
    warnings: list[str] = field(default_factory=list)


@functools.lru_cache(maxsize=4)
def _settings(config_path: str | None):
    return load_config(config_path)


def assess_path(path_text: str, config_path: str | None, lenient: bool = False) -> dict:
    """Assess one file, returning its JSON result (never raises for bad input)."""
    return assess_chunk([path_text], config_path, lenient)[0]


def assess_chunk(path_texts: list[str], config_path: str | None,
                 lenient: bool = False) -> list[dict]:
    """Worker: assess a chunk of files together (rmm.assess.assess_files), JSON results in order
    (element i is `assess_path(path_texts[i])`; never raises for bad input)."""
    # the scan read only regular files, but a file can be replaced by a FIFO since: look again
    # (non-blocking) right before the reader's plain open, which would wait for a writer
    odd = {k: kind for k, p in enumerate(path_texts) if (kind := regular_or_kind(p))}
    keep = [Path(p) for k, p in enumerate(path_texts) if k not in odd]
    done = iter(assess_files(keep, _settings(config_path), lenient=lenient))
    return [Assessment(file=p, error=f"{p}: FILE: not a regular file ({odd[k]})").to_json()
            if k in odd else next(done).to_json() for k, p in enumerate(path_texts)]


def event_key_for(result: dict, store: StateStore, tolerance_s: float) -> str | None:
    """The event of one result by rmm.pipeline.events' rule, against the events in the store."""
    if result.get("error"):
        return None
    return event_key(result.get("conjunction_id"), object_ids(result), result.get("tca"),
                     lambda pair, tca: store.find_event(*pair, tca, tolerance_s))


def object_ids(result: dict) -> tuple[str | None, str | None]:
    """Designators (else names) of object 1 and object 2 of an assessment."""
    return pair_of(result.get("objects"))


def plan(inbox: Path, store: StateStore, *, skip: tuple[Path, ...] = (),
         max_bytes: int = 10_000_000,
         warn: Callable[[str], None] | None = None) -> tuple[list[WorkItem], int, int]:
    """The files to process now, the number found, and the number skipped (seen before).
    Only regular files are read (non-blocking open, type and size checked first, at most
    max_bytes + 1 bytes: an oversized CDM is identified by its first bytes and refused by the
    reader); anything else is named to `warn`."""
    items, seen, skipped = [], set(), 0
    warn = warn or (lambda line: None)
    files = find_cdm_files(inbox, skip=skip, warn=warn)
    found = len(files)
    for path in files:
        try:
            digest = content_hash(read_regular(path, max_bytes))
        except NotRegularFile as exc:
            warn(f"{path}: not a regular file ({exc.kind}): skipped")
            found -= 1
            continue
        except FileNotFoundError:
            found -= 1
            continue  # vanished since the scan
        except OSError as exc:
            warn(f"{path}: cannot read it: {exc.strerror or exc}; skipped (tried again next run)")
            continue
        if digest in seen or store.seen(digest):
            skipped += 1
            continue
        seen.add(digest)
        items.append(WorkItem(path, digest))
    return items, found, skipped


def check_paths(inbox: Path, out: Path, state_path: Path) -> tuple[Path, ...]:
    """Check the inbox, the output folder (created when missing) and the state file's place
    before anything is done; return the folders of ours that the inbox scan must not enter (the
    output and state folders, when they lie inside the inbox). RmmError naming the path."""
    check_inbox(inbox)
    if folder_id(out) == folder_id(inbox):  # before usable_dir writes its probe into it
        raise RmmError(f"{out}: output folder: is the inbox itself; give the outputs a folder of "
                       "their own (it may be inside the inbox)")
    usable_dir(out, "output folder")
    usable_dir(out / "results", "results folder")
    if (out / "reports").exists():
        usable_dir(out / "reports", "reports folder")
    if state_path.is_dir():
        raise RmmError(f"{state_path}: state file: is a folder, not a file")
    usable_dir(state_path.parent, "state folder")
    if folder_id(state_path.parent) == folder_id(inbox):
        return (out,)  # the state files themselves have no CDM suffix
    return (out, state_path.parent)


def tidy_outputs(out: Path, warn: Callable[[str], None]) -> None:
    """Leave results/ and reports/ with nothing hidden of ours in them (rmm.fsutil.tidy_folder:
    temp files, report build folders, replaced report copies); name what could not go."""
    for name in ("results", "reports"):
        for line in tidy_folder(out / name):
            warn(line)


def run_batch(inbox: Path, out: Path, *, state_path: Path | None = None,
              config_path: Path | None = None, workers: int = 1, wait: bool = False,
              on_result: Callable[[dict], None] | None = None,
              write_outputs: Callable[[dict, Callable[[], list[dict]], Path], bool | None] | None = None,
              event_tolerance_s: float = 300.0, lenient: bool = False,
              on_start: Callable[[int], None] | None = None,
              chunk_size: int = 128,
              on_json: Callable[[str], None] | None = None,
              on_warning: Callable[[str], None] | None = None,
              max_file_bytes: int = 10_000_000,
              reports=None) -> BatchSummary:
    """Process every new CDM in `inbox`; see the module docstring for the guarantees.

    `write_outputs(result, history, out)` returns True when it wrote a report (the state is then
    committed at once); `history()` gives the event's results, oldest CDM first and this one last,
    read from the state store only when called (call it during `write_outputs`).
    `on_result(result)` and then `on_json(text)` are called for each file after its row is
    committed; `text` is `json.dumps(result, sort_keys=True)`, the content of its results/SHA.json
    (made once: `--json` prints it). `on_warning(line)` gets each `PATH: why` warning (a
    skipped entry of the inbox, a leftover that could not be removed); they are also kept in
    `summary.warnings`.

    `reports` (rmm.pipeline.reports.BatchReports): the report stage, rendered by the same worker pool
    as the assessment; see `_Finisher.chunk`. Use it or `write_outputs`, not both."""
    inbox, out = Path(inbox), Path(out)
    state_path = Path(state_path) if state_path else out / "rmm-state.sqlite"
    summary = BatchSummary()

    def warn(line: str) -> None:
        summary.warnings.append(line)
        if on_warning:
            on_warning(line)

    skip = check_paths(inbox, out, state_path)
    with RunLock(state_path.with_name(state_path.name + ".lock"), wait=wait):
        tidy_outputs(out, warn)
        store = StateStore(state_path)
        try:
            items, summary.found, summary.skipped = plan(inbox, store, skip=skip,
                                                         max_bytes=max_file_bytes, warn=warn)
            if on_start:
                on_start(len(items))
            chunks = split(items, chunk_size)
            finish = _Finisher(store, out, summary, write_outputs, event_tolerance_s, on_result,
                               on_json)
            with _gc_frozen() as frozen, _WorkerPool(workers, frozen) as pool:
                finish.reports, finish.pool = reports, pool
                assessed = _assess_chunks(chunks, config_path, workers, lenient, frozen, pool)
                for chunk, results in zip(chunks, assessed, strict=True):
                    finish.chunk(chunk, results)
        except sqlite3.Error as exc:  # e.g. the disk filled up under the state file
            raise state_error(state_path, exc) from None
        finally:
            store.close()
        tidy_outputs(out, warn)
    return summary


@contextlib.contextmanager
def _gc_frozen() -> Iterator[bool]:
    """The objects alive now (modules, numpy, settings, the plan) kept out of the cyclic garbage
    collector's way while the batch runs (gc.freeze, undone at the end): without it every full
    collection walks them all again, ~50 us per CDM in a serial run, and in forked workers it also
    writes to (so copies) the parent's pages. Frozen objects are still freed when their last
    reference goes; only reference cycles among them wait for the end. Nothing is done when the
    caller already froze objects itself (or disabled the collector): yields False."""
    if gc.get_freeze_count() or not gc.isenabled():
        yield False
        return
    gc.freeze()
    try:
        yield True
    finally:
        gc.unfreeze()


_worker_chunks = 0  # chunks this worker process has assessed (_worker_chunk)


def _worker_chunk(path_texts: list[str], config_path: str | None, lenient: bool) -> list[dict]:
    """assess_chunk in a pool worker. When the parent froze its objects before forking (see
    _gc_frozen), the worker freezes again before its second chunk: what its first one imported
    and cached (scipy, compiled tables) is long-lived too."""
    global _worker_chunks
    if _worker_chunks == 1 and gc.get_freeze_count():
        gc.freeze()
    _worker_chunks += 1
    return assess_chunk(path_texts, config_path, lenient)


def split(items: list, chunk_size: int) -> list[list]:
    """Chunks of at most `chunk_size` items, at least 8 chunks when there are few items (so that
    every worker has work and the last chunk is not a long tail). The chunks depend on the items
    only, not on the number of workers: nc3d_many's results can depend on an event's chunk (within
    its 1e-9 contract), and a parallel run must equal a serial one exactly."""
    if not items:
        return []
    size = max(16, min(chunk_size, -(-len(items) // 8)))
    return [items[k:k + size] for k in range(0, len(items), size)]


def _assess_chunks(chunks: list[list[WorkItem]], config_path: Path | None, workers: int,
                   lenient: bool, frozen: bool = False,
                   pool: _WorkerPool | None = None) -> Iterator[list[dict]]:
    """The results of each chunk, in order. `frozen`: run_batch froze the objects alive at its
    start (_gc_frozen); a serial run freezes again after its first chunk, as a worker does, and
    a parallel one after preloading the workers' modules (_WorkerPool). At most two chunks per
    worker are queued ahead of the one handed back, so the report jobs the caller submits for a
    chunk (to the same pool) are not queued behind the whole inbox."""
    cfg = str(config_path) if config_path else None
    paths = [[str(i.path) for i in chunk] for chunk in chunks]
    if workers <= 1 or len(chunks) < 2 or pool is None:
        for k, p in enumerate(paths):
            if k == 1 and frozen:
                gc.freeze()
            yield assess_chunk(p, cfg, lenient)
        return
    ahead: collections.deque = collections.deque()
    todo = iter(paths)
    for p in itertools.islice(todo, 2 * workers):
        ahead.append(pool.submit(_worker_chunk, p, cfg, lenient))
    while ahead:
        done = ahead.popleft().result()
        nxt = next(todo, None)
        if nxt is not None:
            ahead.append(pool.submit(_worker_chunk, nxt, cfg, lenient))
        yield done


class _WorkerPool:
    """The batch's worker processes, started on first use (and shared by the assessment and the
    report stage); with one worker, jobs run here, in the parent."""

    def __init__(self, workers: int, frozen: bool = False):
        self.workers, self.frozen = workers, frozen
        self.executor: ProcessPoolExecutor | None = None

    def submit(self, fn, *args) -> Future:
        if self.workers <= 1:
            done: Future = Future()
            done.set_result(fn(*args))  # an exception propagates here, as in a serial run
            return done
        if self.executor is None:
            context = _pool_context()
            if context.get_start_method() == "fork" and self.frozen:
                gc.freeze()  # the imported modules too, in the parent and the workers
            self.executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
        return self.executor.submit(fn, *args)

    def __enter__(self) -> _WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None


def _pool_context():
    """Fork the workers from a single-threaded process without a JVM (the `rmm batch` CLI): they
    inherit the parent's imports. Anywhere else (a library caller with threads, a test runner
    that loaded Orekit's JVM) a forked child can deadlock on a lock another thread held at the
    fork (seen: both workers asleep on a futex): the workers then come from a forkserver."""
    import multiprocessing as mp

    methods = mp.get_all_start_methods()
    if fork_is_safe():
        return mp.get_context("fork")
    return mp.get_context("forkserver" if "forkserver" in methods else "spawn")


class _Finisher:
    """The parent's side: outputs, then state, then the per-file callback, for each chunk."""

    def __init__(self, store: StateStore, out: Path, summary: BatchSummary, write_outputs,
                 tolerance_s: float, on_result: Callable[[dict], None] | None,
                 on_json: Callable[[str], None] | None = None):
        self.store, self.out, self.summary = store, out, summary
        self.write_outputs, self.tolerance_s, self.on_result = write_outputs, tolerance_s, on_result
        self.on_json = on_json
        self.results_dir = out / "results"
        self.results_folder = str(self.results_dir)
        self.pending: list[tuple[dict, str]] = []  # (result, its JSON text), not yet committed
        self.reports = None  # rmm.pipeline.reports.BatchReports, or None
        self.pool: _WorkerPool | None = None

    def chunk(self, items: list[WorkItem], results: list[dict]) -> None:
        """One transaction per chunk; committed early after a file that wrote a report."""
        self.results_dir.mkdir(parents=True, exist_ok=True)
        if self.reports is not None:
            return self._chunk_with_reports(items, results)
        self.store.begin()
        for item, result in zip(items, results, strict=True):
            if self.file(item, result):
                self.flush()
                self.store.begin()
        self.flush()

    def _chunk_with_reports(self, items: list[WorkItem], results: list[dict]) -> None:
        """The report stage: the chunk's files are recorded in order once to learn their event
        keys and histories and which of them get a report (rmm.pipeline.reports.BatchReports.job),
        that pass is rolled back, the reports are handed to the worker pool all at once, and
        the files are recorded again in order: each report is put in place (and mailed) when
        its worker has built it, and the rows up to it are committed right after, as the serial
        path does. So the reports of a chunk render in parallel, the folders and the state
        change in input order, and a run killed at any moment repeats no report."""
        self.store.begin()
        planned = []  # (item, result, text, job or None)
        for item, result in zip(items, results, strict=True):
            result, text = self._result(item, result)
            job = self.reports.job(result, functools.partial(self._history,
                                                             result["event_key"], result))
            self.store.record(item.digest, item.path, result, result["event_key"], text)
            planned.append((item, result, text, job))
        if not any(job for *_, job in planned):
            self.store.commit()
            self.pending += [(r, t) for _, r, t, _ in planned]
            return self.flush()
        self.store.rollback()
        built = [self.pool.submit(self.reports.render, job) if job else None
                 for *_, job in planned]
        self.store.begin()
        for (item, result, text, _), report in zip(planned, built, strict=True):
            if report is not None:
                self.reports.publish(report.result())
            self.store.record(item.digest, item.path, result, result["event_key"], text)
            self.pending.append((result, text))
            if report is not None:
                self.flush()
                self.store.begin()
        self.flush()

    def _result(self, item: WorkItem, result: dict) -> tuple[dict, str]:
        """The result with file, sha256 and event_key, its JSON text, its results file written."""
        result = dict(result, file=str(item.path), sha256=item.digest)
        result["event_key"] = event_key_for(result, self.store, self.tolerance_s)
        text = _JSON.encode(result)
        write_atomically(f"{self.results_folder}/{item.digest}.json", text.encode(), fsync=False)
        return result, text

    def flush(self) -> None:
        """Commit, then report the committed files (so none is reported twice after a kill)."""
        self.store.commit()
        for result, text in self.pending:
            self.summary.processed += 1
            self.summary.errors += bool(result.get("error"))
            self.summary.alerts += bool(result.get("alert"))
            self.summary.results.append(result)
            if self.on_result:
                self.on_result(result)
            if self.on_json:
                self.on_json(text)
        self.pending.clear()

    def file(self, item: WorkItem, result: dict) -> bool:
        """Write one file's outputs and record it (uncommitted); True when a report was written."""
        result = dict(result, file=str(item.path), sha256=item.digest)
        key = event_key_for(result, self.store, self.tolerance_s)
        result["event_key"] = key
        # one line, sorted keys: json's C encoder (indent= would select its pure-Python one,
        # which made this dump most of the parent's time per file)
        text = _JSON.encode(result)
        write_atomically(f"{self.results_folder}/{item.digest}.json", text.encode(), fsync=False)
        reported = False
        if self.write_outputs and not result.get("error"):
            # the history is read only when a report needs it (history() of an alert): it grows
            # with the event, and reading it for every file made a long batch quadratic in the
            # number of CDMs per event
            history = functools.partial(self._history, key, result)
            reported = bool(self.write_outputs(result, history, self.out))
        self.store.record(item.digest, item.path, result, key, text)
        self.pending.append((result, text))
        return reported

    def _history(self, key: str | None, result: dict) -> list[dict]:
        """The event's results as the state store has them (this file not yet), then this one."""
        return self.store.event_history(key) + [result] if key else [result]
