"""`rmm batch` and `rmm regress`: the hard parts done for real (processes, locks, SIGKILL)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rmm.errors import RmmError
from rmm.pipeline.batch import LockedError, RunLock, find_cdm_files
from rmm.pipeline.batch import run_batch as pipeline_run_batch
from rmm.pipeline.regress import compare, key_results
from support.quick_settings import QUICK_MC_TOML, quick_mc

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
GOOD = ["leo_head_on.kvn", "leo_high_pc.kvn", "leo_zero_pc.xml", "geo_slow.kvn"]


def _quick_config() -> Path:
    """A config with the decision's Monte Carlo capped (tests/quick_settings.py): geo_slow goes
    through the 3-D step and its Monte Carlo, whose full size (~20 s on the slow encounter) this
    file's plumbing checks do not need."""
    import tempfile

    path = Path(tempfile.gettempdir()) / f"rmm-test-quick-mc-{os.getpid()}.toml"
    if not path.exists():
        path.write_text(QUICK_MC_TOML)
    return path


def run_batch(*args, **kw):
    """rmm.pipeline.batch.run_batch with the quick config unless a test gives its own."""
    kw.setdefault("config_path", _quick_config())
    return pipeline_run_batch(*args, **kw)


def rmm(*args, **kw) -> subprocess.CompletedProcess:
    """`python -m rmm ARGS`; `rmm batch` with the quick config unless the args give one."""
    args = [str(a) for a in args]
    if args and args[0] == "batch" and "--config" not in args:
        args += ["--config", str(_quick_config())]
    return subprocess.run([sys.executable, "-m", "rmm", *args], capture_output=True,
                          text=True, **kw)


def tree_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def with_message_id(text: str, new_id: str) -> str:
    """The same CDM (KVN) under another MESSAGE_ID: different bytes, same physics."""
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.lstrip().startswith("MESSAGE_ID"):
            lines[i] = f"MESSAGE_ID = {new_id}\n"
            return "".join(lines)
    raise AssertionError("no MESSAGE_ID line")


@pytest.fixture
def inbox(tmp_path: Path) -> Path:
    box = tmp_path / "inbox"
    (box / "sub").mkdir(parents=True)
    for name in GOOD:
        (box / name).write_bytes((FIXTURES / name).read_bytes())
    # a duplicate under another name, deeper down: same bytes, must be skipped
    (box / "sub" / "copy_of_head_on.kvn").write_bytes((FIXTURES / "leo_head_on.kvn").read_bytes())
    (box / "sub" / "broken.kvn").write_text("CCSDS_CDM_VERS = 1.0\nCREATION_DATE = nonsense\n")
    (box / ".hidden.kvn").write_text("ignored")
    (box / "notes.md").write_text("not a CDM")
    return box


def test_find_cdm_files_recursive_and_ignores_hidden(inbox: Path):
    names = [p.name for p in find_cdm_files(inbox)]
    assert "broken.kvn" in names and "copy_of_head_on.kvn" in names
    assert ".hidden.kvn" not in names and "notes.md" not in names
    with pytest.raises(RmmError):
        find_cdm_files(inbox / "nope")


def test_find_cdm_files_in_the_order_of_sorted_paths(tmp_path: Path):
    """Files are processed in sorted(Path) order (event keys depend on it), also for names where
    comparing the path text would differ ('-' and '.' sort before '/')."""
    names = ["a/b.kvn", "a-b/c.kvn", "a.b/c.kvn", "a/a/z.kvn", "A/x.kvn", "a b/y.kvn", "ä/q.kvn",
             "a/b-c.kvn", "a/b/c.kvn", "z.kvn", "a0/e.kvn"]
    for name in names:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("x")
    found = find_cdm_files(tmp_path)
    assert found == sorted(tmp_path / n for n in names)
    assert [str(p) for p in found] != sorted(str(tmp_path / n) for n in names)  # a real check


def test_batch_good_bad_duplicate_then_rerun(inbox: Path, tmp_path: Path):
    before = tree_digest(inbox)
    out = tmp_path / "out"
    proc = rmm("batch", inbox, "--out", out)
    assert proc.returncode == 2, proc.stderr  # the broken file is an error; the run went on
    assert "Traceback" not in proc.stderr
    assert "broken.kvn" in proc.stderr and proc.stderr.count("\n") >= 1
    last = proc.stdout.strip().splitlines()[-1]
    assert "processed 5" in last and "errors 1" in last and "skipped 1" in last, last
    assert tree_digest(inbox) == before  # inputs never modified, moved or deleted

    db = sqlite3.connect(out / "rmm-state.sqlite")
    rows = db.execute("SELECT status, path FROM files").fetchall()
    assert len(rows) == 5
    assert sum(s == "error" for s, _ in rows) == 1
    assert len(list((out / "results").glob("*.json"))) == 5

    again = rmm("batch", inbox, "--out", out)
    assert again.returncode == 0, again.stderr
    assert "processed 0" in again.stdout and "skipped 6" in again.stdout

    # a renamed file is not redone; a changed one is
    (inbox / "leo_head_on.kvn").rename(inbox / "renamed.kvn")
    changed = with_message_id((FIXTURES / "leo_head_on.kvn").read_text(), "CHANGED-1")
    (inbox / "sub" / "changed.kvn").write_text(changed)
    third = rmm("batch", inbox, "--out", out, "--json")
    lines = [json.loads(x) for x in third.stdout.splitlines() if x.strip()]
    assert [r["message_id"] for r in lines] == ["CHANGED-1"]


def test_parallel_results_identical_to_serial(inbox: Path, tmp_path: Path):
    serial = run_batch(inbox, tmp_path / "serial", workers=1)
    parallel = run_batch(inbox, tmp_path / "parallel", workers=2)

    def strip(results):
        return [{k: v for k, v in r.items() if k not in ("processed_at",)} for r in results]

    assert strip(serial.results) == strip(parallel.results)
    assert (serial.processed, serial.errors, serial.skipped) == (5, 1, 1)


def test_lock_refuses_second_run(tmp_path: Path):
    lock = tmp_path / "state.sqlite.lock"
    with RunLock(lock):
        with pytest.raises(LockedError):
            with RunLock(lock):
                pass
        # another process sees the lock too, and its exit code says so
        inbox = tmp_path / "inbox"
        inbox.mkdir()
        proc = rmm("batch", inbox, "--out", tmp_path, "--state", tmp_path / "state.sqlite")
        assert proc.returncode == 4
        assert "lock" in proc.stderr and "Traceback" not in proc.stderr
    with RunLock(lock):  # released
        pass


def many_cdms(folder: Path, n: int) -> None:
    """n distinct CDMs of a no-alert encounter (no report folders: keeps these runs quick)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = (FIXTURES / "leo_zero_pc.kvn").read_text()
    for i in range(n):
        (folder / f"cdm_{i:04d}.kvn").write_text(with_message_id(text, f"MANY-{i:04d}"))


def test_two_batches_at_once_process_each_file_once(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    many_cdms(inbox, 30)
    cmd = [sys.executable, "-m", "rmm", "batch", str(inbox), "--out", str(out), "--wait", "--json"]
    logs = [tmp_path / "a.jsonl", tmp_path / "b.jsonl"]  # files, not pipes: the waiting run must not block
    runs = []
    for log in logs:
        with open(log, "w") as fh:
            runs.append(subprocess.Popen(cmd, stdout=fh, stderr=subprocess.DEVNULL))
    for run in runs:
        run.wait(timeout=300)
    text = "".join(log.read_text() for log in logs)
    ids = [json.loads(x)["message_id"] for x in text.splitlines() if x.strip()]
    assert sorted(ids) == sorted(f"MANY-{i:04d}" for i in range(30))  # exactly once overall


def test_sigkill_mid_run_then_rerun_completes_exactly_once(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    n = 120
    many_cdms(inbox, n)
    proc = subprocess.Popen([sys.executable, "-m", "rmm", "batch", str(inbox), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    results = out / "results"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.is_dir() and len(list(results.glob("*.json"))) >= 10:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    for f in results.glob("*.json"):  # nothing half-written is visible
        json.loads(f.read_text())
    done_before = sqlite3.connect(out / "rmm-state.sqlite").execute(
        "SELECT COUNT(*) FROM files").fetchone()[0]
    assert done_before < n, "the run finished before it was killed; make it longer"

    rerun = rmm("batch", inbox, "--out", out)
    assert rerun.returncode == 0, rerun.stderr
    assert "errors 0" in rerun.stdout
    db = sqlite3.connect(out / "rmm-state.sqlite")
    assert db.execute("SELECT COUNT(*), COUNT(DISTINCT hash) FROM files").fetchone() == (n, n)
    assert len(list(results.glob("*.json"))) == n
    assert not [p for p in out.rglob("*.tmp")], "stale temp files left behind"


def test_events_grouped_for_history(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    for i in (1, 2, 3):
        name = f"leo_event_{i}.kvn"
        (inbox / name).write_bytes((FIXTURES / name).read_bytes())
    summary = run_batch(inbox, out)
    keys = {r["event_key"] for r in summary.results}
    assert len(keys) == 1 and None not in keys


def with_tca_shift(text: str, new_id: str, seconds: float) -> str:
    """A later CDM of the same pair: new MESSAGE_ID, TCA moved by `seconds` (under a minute)."""
    out = []
    for line in with_message_id(text, new_id).splitlines(keepends=True):
        key, _, value = line.partition("=")
        if key.strip() == "TCA":
            stamp = value.strip()
            sec = float(stamp[17:]) + seconds
            line = f"TCA = {stamp[:17]}{sec:06.3f}\n"
        out.append(line)
    return "".join(out)


def test_events_grouped_by_pair_and_tca_without_conjunction_id(tmp_path: Path):
    """CDM 1.0 has no CONJUNCTION_ID: same objects with TCAs within the tolerance are one event."""
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    text = (FIXTURES / "leo_head_on.kvn").read_text()
    (inbox / "a.kvn").write_text(with_tca_shift(text, "EVENT-A", 0.0))
    (inbox / "b.kvn").write_text(with_tca_shift(text, "EVENT-B", 0.4))
    (inbox / "c.kvn").write_text((FIXTURES / "leo_high_pc.kvn").read_text())  # another pair
    first = run_batch(inbox, out)
    keys = {r["message_id"]: r["event_key"] for r in first.results}
    assert keys["EVENT-A"] == keys["EVENT-B"]
    assert len(set(keys.values())) == 2
    # a later run still finds the event from the state store
    (inbox / "d.kvn").write_text(with_tca_shift(text, "EVENT-D", 0.8))
    second = run_batch(inbox, out)
    assert [r["event_key"] for r in second.results] == [keys["EVENT-A"]]


def test_batch_reads_sender_quirks_by_default_and_strict_refuses(tmp_path: Path):
    """Real senders put [m] on relative velocities: batch reads it by default with a warning (JSON
    `warnings`, the log), --strict / batch.strict (or the former batch.lenient = false) records an
    error; --lenient is accepted as the default spelled out."""
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    text = (FIXTURES / "leo_head_on.kvn").read_text()
    quirky = "".join(
        line.replace("[m/s]", "[m]") if line.startswith("RELATIVE_VELOCITY_R") else line
        for line in text.splitlines(keepends=True))
    assert quirky != text
    (inbox / "quirky.kvn").write_text(quirky)
    strict = rmm("batch", inbox, "--out", tmp_path / "strict", "--strict")
    assert strict.returncode == 2 and "RELATIVE_VELOCITY_R" in strict.stderr
    for name, body in (("strict.toml", "[batch]\nstrict = true\n"),
                       ("old.toml", "[batch]\nlenient = false\n")):
        (tmp_path / name).write_text(body)
        proc = rmm("batch", inbox, "--out", tmp_path / f"out-{name}", "--config", tmp_path / name)
        assert proc.returncode == 2 and "RELATIVE_VELOCITY_R" in proc.stderr, name
    for flag in ([], ["--lenient"]):
        out = tmp_path / f"lenient{len(flag)}"
        lenient = rmm("batch", inbox, "--out", out, "--json", *flag)
        assert lenient.returncode == 1, lenient.stderr  # read, assessed, an alert (Pc 4e-4)
        result = json.loads(lenient.stdout)
        assert result["error"] is None
        assert any("RELATIVE_VELOCITY_R: unit [m] is not a speed" in w
                   for w in result["warnings"])
    log = rmm("batch", inbox, "--out", tmp_path / "log")
    assert log.returncode == 1, log.stderr
    assert any(ln.startswith("warning  ") and "RELATIVE_VELOCITY_R" in ln
               for ln in log.stderr.splitlines()), log.stderr


def test_batch_writes_reports_for_alerts_with_event_history(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    for i in (1, 2, 3):  # one event: Pc 5.8e-6 (GREEN), 1.7e-5 (YELLOW), 2.1e-4 (RED)
        (inbox / f"leo_event_{i}.kvn").write_bytes((FIXTURES / f"leo_event_{i}.kvn").read_bytes())
    proc = rmm("batch", inbox, "--out", out)
    assert proc.returncode == 1, proc.stderr  # alerts, no errors
    assert "alerts 2" in proc.stdout
    reports = [p for p in (out / "reports").iterdir() if not p.name.startswith(".")]
    assert len(reports) == 1  # one event, one folder, replaced by the newest alerting CDM
    folder = reports[0]
    for name in ("bplane.png", "maneuver_epoch.png", "summary.eml", "result.json", "history.png"):
        assert (folder / name).is_file(), name
    result = json.loads((folder / "result.json").read_text())
    assert result["assessment"]["message_id"].endswith("_03")  # the report is of the newest CDM
    assert sorted(h["message_id"][-2:] for h in result["history"]) == ["01", "02", "03"]
    quiet = rmm("batch", inbox, "--out", tmp_path / "quiet", "--no-reports")
    assert quiet.returncode == 1 and not (tmp_path / "quiet" / "reports").exists()


def test_batch_report_is_of_the_cdm_just_processed(tmp_path: Path):
    """An alerting CDM gets its report even when an earlier CDM of its event (not alerting) has a
    newer CREATION_DATE: the report is of the CDM processed, the rest is its history."""
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    green = (FIXTURES / "leo_event_1.kvn").read_text()
    stamp = "2027-05-15T09:26:41.730"
    assert stamp in green
    (inbox / "a_green.kvn").write_text(green.replace(stamp, "2027-05-18T00:00:00.000"))
    (inbox / "b_red.kvn").write_bytes((FIXTURES / "leo_event_3.kvn").read_bytes())
    proc = rmm("batch", inbox, "--out", out)
    assert proc.returncode == 1, proc.stderr
    assert "no event at or above" not in proc.stderr
    folders = [p for p in (out / "reports").iterdir() if not p.name.startswith(".")]
    assert len(folders) == 1
    result = json.loads((folders[0] / "result.json").read_text())
    assert result["assessment"]["message_id"].endswith("_03")
    assert sorted(h["message_id"][-2:] for h in result["history"]) == ["01", "03"]


def test_batch_on_a_terminal_shows_a_progress_bar(tmp_path: Path):
    """On a tty: a rich progress bar, alert lines above it, and the final summary line."""
    import pty

    inbox = tmp_path / "inbox"
    many_cdms(inbox, 3)
    (inbox / "alert.kvn").write_bytes((FIXTURES / "leo_head_on.kvn").read_bytes())
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "rmm", "batch", str(inbox), "--out",
                             str(tmp_path / "out"), "--no-reports"],
                            stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert proc.wait(timeout=120) == 1  # one alert
    text = b"".join(chunks).decode(errors="replace")
    assert "assessing" in text  # the bar was drawn
    assert "ALERT" in text and "RMM-EO-1_conj_34427" in text  # the alert line, unwrapped
    assert "found 4  processed 4  alerts 1  errors 0  skipped 0" in text


def test_regress_compare_detects_changes():
    base = {"a.kvn": {"pc.foster": 1e-4, "short_term_valid": True},
            "b.kvn": {"pc.foster": 2e-3}}
    same = {"a.kvn": {"pc.foster": 1e-4 * (1 + 1e-9), "short_term_valid": True},
            "b.kvn": {"pc.foster": 2e-3}}
    assert compare(base, same, rtol=1e-6) == []
    moved = {"a.kvn": {"pc.foster": 1.1e-4, "short_term_valid": False}}
    diffs = compare(base, moved, rtol=1e-6)
    assert {(d.file, d.field) for d in diffs} == {
        ("a.kvn", "pc.foster"), ("a.kvn", "short_term_valid"), ("b.kvn", "(file)")}
    assert key_results({"pc": {"foster": 1.0}, "miss_distance_m": 3.0, "x": 1}) == {
        "pc.foster": 1.0, "miss_distance_m": 3.0}


def test_regress_cli_update_then_check_then_detect(tmp_path: Path):
    fixtures = tmp_path / "fx"
    fixtures.mkdir()
    for name in GOOD[:2]:
        (fixtures / name).write_bytes((FIXTURES / name).read_bytes())
    baseline = tmp_path / "baseline.json"
    assert rmm("regress", fixtures, "--baseline", baseline, "--update").returncode == 0
    ok = rmm("regress", fixtures, "--baseline", baseline)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    data = json.loads(baseline.read_text())
    first = next(iter(data["results"]))
    data["results"][first]["pc.foster"] *= 1.5
    baseline.write_text(json.dumps(data))
    bad = rmm("regress", fixtures, "--baseline", baseline)
    assert bad.returncode == 1 and "pc.foster" in bad.stdout and first in bad.stdout


def test_regress_committed_baseline_matches_fixtures():
    """The project's own regression check over fixtures/cdm/ (the CI regression gate)."""
    proc = rmm("regress", FIXTURES, "--baseline", ROOT / "tests" / "regress_baseline.json")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_state_committed_at_once_after_a_report(tmp_path: Path):
    """Rows are committed per chunk, but at once after a file that wrote a report: a run that dies
    in the next report leaves the earlier reports recorded, so a rerun does not repeat them."""
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    for i in range(6):  # alerts (Pc ~1e-3), one chunk
        text = with_message_id((FIXTURES / "leo_high_pc.kvn").read_text(), f"ALERT-{i}")
        (inbox / f"a{i}.kvn").write_text(text)
    reported = []

    def write_outputs(result, history, out_dir):
        if len(reported) == 2:
            raise KeyboardInterrupt  # "killed" while writing the third report
        reported.append(result["message_id"])
        return True

    with pytest.raises(KeyboardInterrupt):
        run_batch(inbox, out, write_outputs=write_outputs, chunk_size=64)
    db = sqlite3.connect(out / "rmm-state.sqlite")
    done = sorted(r[0] for r in db.execute("SELECT message_id FROM files"))
    assert done == sorted(reported) == ["ALERT-0", "ALERT-1"]
    again = []
    run_batch(inbox, out, write_outputs=lambda r, h, o: again.append(r["message_id"]) or True)
    assert sorted(again) == [f"ALERT-{i}" for i in range(2, 6)]  # no report repeated


def _reference_results(inbox: Path) -> dict[str, dict]:
    """{sha256: result} made without the pipeline: the files in plan order (sorted, first of each
    content), assessed as the one chunk run_batch makes of so few files, converted with
    dataclasses.asdict + NaN->None, plus the keys batch adds (event_key is filled in later)."""
    import dataclasses

    from rmm.assess import assess_files
    from rmm.config import Settings
    from support.json_reference import reference

    paths, digests = [], []
    for p in find_cdm_files(inbox):
        digest = hashlib.sha256(p.read_bytes()).hexdigest()
        if digest not in digests:
            paths.append(p)
            digests.append(digest)
    assert len(paths) <= 16  # one chunk (rmm.pipeline.batch.split): the same nc3d_many call as batch
    done = assess_files(paths, quick_mc(Settings()))
    return {d: dict(reference(dataclasses.asdict(a)), file=str(p), sha256=d)
            for p, d, a in zip(paths, digests, done, strict=True)}


def test_outputs_are_the_plain_encoding_of_the_results(inbox: Path, tmp_path: Path):
    """Every observable output of a file, serial and parallel, against an encoding made without
    the pipeline: results/SHA.json is json.dumps(result, sort_keys=True) byte for byte, the state
    row holds the same text and fields, --json prints the same text, the log line its summary."""
    expected = _reference_results(inbox)
    runs = {}
    for workers in (1, 2):
        out = tmp_path / f"out{workers}"
        proc = rmm("batch", inbox, "--out", out, "--workers", workers, "--json", "--no-reports")
        assert proc.returncode == 2, proc.stderr  # the broken file
        runs[workers] = out
        lines = proc.stdout.splitlines()
        db = sqlite3.connect(out / "rmm-state.sqlite")
        rows = {r[0]: r for r in db.execute(
            "SELECT hash, path, status, error, message_id, event_key, result FROM files")}
        assert sorted(rows) == sorted(expected)
        assert sorted(lines) == sorted(rows[d][6] for d in rows)  # --json: each file's text once
        for digest, want in expected.items():
            _, path, status, error, message_id, event_key, text = rows[digest]
            want = dict(want, event_key=event_key)
            assert text == json.dumps(want, sort_keys=True)
            assert (out / "results" / f"{digest}.json").read_text() == text
            assert (path, error, message_id) == (want["file"], want["error"], want["message_id"])
            assert status == ("error" if want["error"] else "alert" if want["alert"] else "ok")
            assert (event_key is None) == bool(want["error"])
    assert tree_digest(runs[1] / "results") == tree_digest(runs[2] / "results")

    log = rmm("batch", inbox, "--out", tmp_path / "log", "--workers", 2, "--no-reports")
    want_lines = []
    for want in expected.values():
        if not want["error"]:
            tag = "ALERT" if want["alert"] else "ok   "
            pc = want["pc"]["recommended"]
            pc_text = "n/a" if pc is None else ("0" if pc == 0 else f"{pc:.3e}")
            want_lines.append(f"{tag}  {want['file']}  {want['message_id']}  Pc={pc_text}")
    got = log.stdout.splitlines()
    assert got[:-1] == want_lines  # in plan order
    alerts = sum(bool(w["alert"]) for w in expected.values())
    assert got[-1] == f"found 6  processed 5  alerts {alerts}  errors 1  skipped 1"
    # stderr: each result's warnings (geo_slow's 3-D step has some), then the broken file's error
    warned = [f"warning  {w}" for want in expected.values() for w in want["warnings"] or ()]
    lines = log.stderr.splitlines()
    assert sorted(x for x in lines if x.startswith("warning")) == sorted(warned)
    assert [x.split("  ")[0] for x in lines if not x.startswith("warning")] == ["error"]


def test_event_history_read_only_for_the_reports_that_use_it(tmp_path: Path, monkeypatch):
    """write_outputs gets history() (the event so far, this CDM last) and the state store is read
    only when it is called: a batch of quiet CDMs does not re-read its events' history per file."""
    from rmm.pipeline.batch import StateStore

    inbox = tmp_path / "inbox"
    inbox.mkdir()
    for i in (1, 2, 3):  # one event: GREEN, then two alerts
        (inbox / f"leo_event_{i}.kvn").write_bytes((FIXTURES / f"leo_event_{i}.kvn").read_bytes())
    reads, seen = [], []
    real = StateStore.event_history
    monkeypatch.setattr(StateStore, "event_history",
                        lambda self, key: reads.append(key) or real(self, key))

    def write_outputs(result, history, out_dir):
        if result["alert"]:
            seen.append([h["message_id"][-2:] for h in history()])
        return bool(result["alert"])

    summary = run_batch(inbox, tmp_path / "out", write_outputs=write_outputs)
    assert summary.alerts == 2
    assert seen == [["01", "02"], ["01", "02", "03"]]
    assert len(reads) == 2 and len(set(reads)) == 1


def test_batch_leaves_the_garbage_collector_as_it_found_it(inbox: Path, tmp_path: Path):
    """run_batch freezes the objects alive at its start (gc.freeze) and unfreezes them at the end,
    also when it fails; it leaves a caller's own freeze alone."""
    import gc

    if gc.get_freeze_count():
        pytest.skip("objects already frozen in this test process")
    for workers in (1, 2):
        run_batch(inbox, tmp_path / f"w{workers}", workers=workers)
        assert gc.get_freeze_count() == 0 and gc.isenabled()
    seen = []

    def interrupt(result):
        seen.append(gc.get_freeze_count())
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(inbox, tmp_path / "killed", on_result=interrupt)
    assert seen[0] > 0 and gc.get_freeze_count() == 0
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        run_batch(inbox, tmp_path / "caller", workers=1)
        # not unfrozen, nothing more frozen (a frozen object still goes when it is freed)
        assert frozen - 100 < gc.get_freeze_count() <= frozen
    finally:
        gc.unfreeze()
