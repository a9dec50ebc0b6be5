"""`rmm batch` against what else an inbox holds: its own outputs, FIFOs and other non-files,
oversized files, and what a killed run leaves in reports/ and results/. Real processes, real
FIFOs (os.mkfifo) and a timeout on every run that could hang."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from rmm.errors import RmmError
from rmm.fsutil import tidy_folder
from rmm.pipeline.inbox import NotRegularFile, find_cdm_files, read_regular, regular_or_kind

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "fixtures" / "cdm"
AS_ROOT = os.geteuid() == 0
SETPRIV = shutil.which("setpriv")


def rmm(*args, timeout: float = 180, prefix=()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, sys.executable, "-m", "rmm", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_out_and_state_inside_the_inbox_are_never_scanned(tmp_path: Path):
    """The issue's case: --out inside the inbox. The reports (summary.txt has a CDM suffix) and
    the state folder must not be read: two runs in a row exit 1 then 0, never 2, and the second
    run reads nothing new; also when --out is given through a symbolic link."""
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "alert.kvn").write_bytes((FIX / "leo_high_pc.kvn").read_bytes())
    (inbox / "quiet.kvn").write_bytes((FIX / "leo_zero_pc.kvn").read_bytes())
    out, state = inbox / "out", inbox / "state" / "rmm.sqlite"
    first = rmm("batch", inbox, "--out", out, "--state", state)
    assert first.returncode == 1, first.stderr
    assert first.stdout.splitlines()[-1] == "found 2  processed 2  alerts 1  errors 0  skipped 0"
    assert list(out.glob("reports/*/summary.txt"))  # there is something to be fooled by
    link = tmp_path / "link-to-out"
    link.symlink_to(out)
    for where in (out, link):
        again = rmm("batch", inbox, "--out", where, "--state", state)
        assert again.returncode == 0, again.stderr
        assert "summary.txt" not in again.stderr and "Traceback" not in again.stderr
        assert again.stdout.splitlines()[-1] == (
            "found 2  processed 0  alerts 0  errors 0  skipped 2")
    found = find_cdm_files(inbox, skip=[out, state.parent])
    assert [p.name for p in found] == ["alert.kvn", "quiet.kvn"]


def test_fifo_and_other_non_files_are_skipped_with_a_warning(tmp_path: Path):
    """A FIFO named x.kvn hung the run with the lock held. Now: skipped with one warning line,
    the other CDMs processed, the lock released (a second run works)."""
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "quiet.kvn").write_bytes((FIX / "leo_zero_pc.kvn").read_bytes())
    os.mkfifo(inbox / "x.kvn")
    (inbox / "broken.xml").symlink_to(tmp_path / "nowhere")
    (inbox / "null.cdm").symlink_to("/dev/null")
    (inbox / "link.kvn").symlink_to(FIX / "leo_head_on.kvn")  # a link to a CDM is read
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(inbox / "s.kvn"))
    try:
        out = tmp_path / "out"
        proc = rmm("batch", inbox, "--out", out, "--no-reports", timeout=60)
        assert proc.returncode == 1, proc.stderr  # leo_head_on alerts; nothing failed
        warnings = sorted(x for x in proc.stderr.splitlines() if x.startswith("rmm: warning: "))
        assert warnings == sorted([
            f"rmm: warning: {inbox / 'x.kvn'}: not a regular file (a FIFO): skipped",
            f"rmm: warning: {inbox / 'broken.xml'}: not a regular file (a broken symbolic link): "
            "skipped",
            f"rmm: warning: {inbox / 'null.cdm'}: not a regular file (a character device): skipped",
            f"rmm: warning: {inbox / 's.kvn'}: not a regular file (a socket): skipped"])
        assert proc.stdout.splitlines()[-1] == "found 2  processed 2  alerts 1  errors 0  skipped 0"
        again = rmm("batch", inbox, "--out", out, "--no-reports", timeout=60)  # lock released
        assert again.returncode == 0 and "skipped 2" in again.stdout
    finally:
        sock.close()


class _Timeout(Exception):
    pass


def _alarm(seconds: int):
    def ring(signum, frame):
        raise _Timeout(f"blocked for {seconds} s")

    old = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    return old


def test_read_regular_does_not_block_on_a_fifo_and_bounds_the_read(tmp_path: Path):
    fifo = tmp_path / "x.kvn"
    os.mkfifo(fifo)
    old = _alarm(10)
    try:
        with pytest.raises(NotRegularFile, match="a FIFO"):
            read_regular(fifo, 1000)  # a blocking open would wait here for a writer
        assert regular_or_kind(fifo) == "a FIFO"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    big = tmp_path / "big.kvn"
    big.write_bytes(b"x" * 5000)
    assert len(read_regular(big, 1000)) == 1001  # the size is checked first: limit + 1 read
    assert read_regular(big, 10_000) == b"x" * 5000
    with pytest.raises(NotRegularFile, match="a folder"):
        read_regular(tmp_path, 1000)
    assert regular_or_kind(big) is None and regular_or_kind(tmp_path / "gone") is None


def test_a_file_that_became_a_fifo_after_the_scan_is_not_opened_blocking(tmp_path: Path):
    """The worker checks again right before reading (the scan and the read are apart in time):
    a CDM replaced by a FIFO in between gives an error result, not a hang."""
    from rmm.pipeline.batch import assess_chunk

    good = tmp_path / "good.kvn"
    good.write_bytes((FIX / "leo_zero_pc.kvn").read_bytes())
    fifo = tmp_path / "was_a_cdm.kvn"
    os.mkfifo(fifo)
    old = _alarm(60)
    try:
        results = assess_chunk([str(fifo), str(good)], None)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert results[0]["error"] == f"{fifo}: FILE: not a regular file (a FIFO)"
    assert results[1]["error"] is None and results[1]["file"] == str(good)


def test_oversized_cdm_is_recorded_as_an_error_without_reading_it_whole(tmp_path: Path):
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    text = (FIX / "leo_zero_pc.kvn").read_text()
    (inbox / "big.kvn").write_text(text + "COMMENT padding\n" * 2000)
    (inbox / "ok.kvn").write_text(text)
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[cdm]\nmax_file_bytes = {len(text.encode()) + 10}\n")
    proc = rmm("batch", inbox, "--out", tmp_path / "out", "--config", cfg)
    assert proc.returncode == 2, proc.stderr
    [err] = [x for x in proc.stderr.splitlines() if x.startswith("error")]
    assert err.startswith(f"error  {inbox / 'big.kvn'}:") and "-byte limit; refused" in err
    assert "processed 2" in proc.stdout and "errors 1" in proc.stdout
    again = rmm("batch", inbox, "--out", tmp_path / "out", "--config", cfg)
    assert again.returncode == 0 and "skipped 2" in again.stdout  # recorded once, by its bytes


def _leftovers(reports: Path, results: Path, name: str) -> None:
    """What a killed run leaves: a half-built report, replaced copies, a temp result file; and
    a report whose folder is missing with only its .old-* copy left (a kill inside replace_dir's
    two-rename fallback)."""
    (reports / f".{name}.tmp-k1ll3d").mkdir()
    (reports / f".{name}.tmp-k1ll3d" / "bplane.png").write_bytes(b"half")
    (reports / f".{name}.old-1-aaaaaa").mkdir()
    (reports / f".{name}.old-1-aaaaaa" / "summary.txt").write_text("old")
    (reports / ".GONE.old-2-bbbbbb").mkdir()
    (reports / ".GONE.old-2-bbbbbb" / "summary.txt").write_text("the last complete GONE")
    (results / ".abc.json.999-0.tmp").write_text("{")


def test_each_run_leaves_reports_and_results_clean(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    for i in (2, 3):  # two alerts of one event: the second replaces the first's report
        (inbox / f"e{i}.kvn").write_bytes((FIX / f"leo_event_{i}.kvn").read_bytes())
    first = rmm("batch", inbox, "--out", out)
    assert first.returncode == 1, first.stderr
    reports, results = out / "reports", out / "results"
    [folder] = list(reports.iterdir())  # no .old-* copy of the replaced report left behind
    assert hidden(reports) == [] and hidden(results) == []
    _leftovers(reports, results, folder.name)
    again = rmm("batch", inbox, "--out", out)
    assert again.returncode == 0, again.stderr
    assert "warning" not in again.stderr
    assert hidden(reports) == [] and hidden(results) == []
    assert sorted(p.name for p in reports.iterdir()) == sorted(["GONE", folder.name])
    assert (reports / "GONE" / "summary.txt").read_text() == "the last complete GONE"  # recovered
    assert (folder / "summary.eml").is_file()


@pytest.mark.skipif(AS_ROOT and not SETPRIV,
                    reason="running as root without util-linux setpriv: cannot make a leftover "
                           "that root cannot remove")
def test_a_leftover_that_cannot_be_removed_is_named(tmp_path: Path):
    inbox, out = tmp_path / "inbox", tmp_path / "out"
    inbox.mkdir()
    (inbox / "quiet.kvn").write_bytes((FIX / "leo_zero_pc.kvn").read_bytes())
    stuck = out / "reports" / ".X.tmp-stuck"
    stuck.mkdir(parents=True)
    (stuck / "bplane.png").write_bytes(b"half")
    stuck.chmod(0o555)  # its file cannot be unlinked (with the permission bits applying)
    prefix = [SETPRIV, "--bounding-set", "-dac_override,-dac_read_search"] if AS_ROOT else []
    try:
        proc = rmm("batch", inbox, "--out", out, prefix=prefix)
    finally:
        stuck.chmod(0o755)
    assert proc.returncode == 0, proc.stderr
    warnings = [x for x in proc.stderr.splitlines() if x.startswith("rmm: warning: ")]
    assert warnings and all(x.startswith(f"rmm: warning: {stuck}: cannot remove it (") for x in warnings)
    assert "Permission denied" in warnings[0]
    assert len(warnings) == 2  # at the start and at the end of the run


def test_tidy_folder_leaves_other_files_alone(tmp_path: Path):
    (tmp_path / "REPORT").mkdir()
    (tmp_path / "REPORT" / ".x.tmp").write_text("inside a report: not ours to tidy")
    (tmp_path / "notes.txt").write_text("keep")
    (tmp_path / ".keep-me").write_text("hidden, but not one of ours")
    (tmp_path / ".a.json.1-2.tmp").write_text("{")
    assert tidy_folder(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [".keep-me", "REPORT", "notes.txt"]
    assert (tmp_path / "REPORT" / ".x.tmp").exists()
    assert tidy_folder(tmp_path / "missing") == []


def test_find_cdm_files_names_an_unreadable_subfolder(tmp_path: Path, monkeypatch):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.kvn").write_text("x")
    (tmp_path / "b").mkdir()
    real = os.scandir

    def scandir(path):
        if Path(path) == tmp_path / "b":
            raise PermissionError(13, "Permission denied", str(path))
        return real(path)

    monkeypatch.setattr(os, "scandir", scandir)
    said = []
    assert find_cdm_files(tmp_path, warn=said.append) == [tmp_path / "a" / "x.kvn"]
    assert said == [f"{tmp_path / 'b'}: cannot read this folder: Permission denied; its CDMs are "
                    "skipped"]
    monkeypatch.setattr(os, "scandir", lambda p: (_ for _ in ()).throw(
        PermissionError(13, "Permission denied", str(p))))
    with pytest.raises(RmmError, match="inbox: cannot read it: Permission denied"):
        find_cdm_files(tmp_path)


def test_json_mode_keeps_stdout_json_when_warning(tmp_path: Path):
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    (inbox / "quiet.kvn").write_bytes((FIX / "leo_zero_pc.kvn").read_bytes())
    os.mkfifo(inbox / "x.kvn")
    proc = rmm("batch", inbox, "--out", tmp_path / "out", "--json", timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert [json.loads(x)["message_id"] for x in proc.stdout.splitlines()] == [
        "RMM-EO-1_conj_30245_20270125_190217"]
    assert proc.stderr.startswith("rmm: warning: ")
