"""rmm.fsutil.atomic_write_*: what a reader and a killed writer may see, checked on the file system
(permissions against the umask, the temp file's name and cleanup, a failed write)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from rmm import fsutil
from rmm.pipeline.batch import remove_stale_temps


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_new_and_replaced_files_get_the_umask_mode(tmp_path: Path, umask: int):
    old = os.umask(umask)
    try:
        p = tmp_path / "a.json"
        fsutil.atomic_write_text(p, "one")
        os.chmod(p, 0o600)  # replaced files get the usual mode again, as a fresh file would
        fsutil.atomic_write_bytes(p, b"two", fsync=False)
    finally:
        os.umask(old)
    assert p.read_bytes() == b"two"
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert os.listdir(tmp_path) == ["a.json"]


def test_str_and_relative_paths(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert fsutil.atomic_write_text("rel.txt", "é") == Path("rel.txt")
    assert fsutil.atomic_write_text(str(tmp_path / "abs.txt"), "x") == tmp_path / "abs.txt"
    assert (tmp_path / "rel.txt").read_text(encoding="utf-8") == "é"
    assert sorted(os.listdir(tmp_path)) == ["abs.txt", "rel.txt"]


def test_large_content_written_whole(tmp_path: Path):
    data = os.urandom(3 << 20)
    fsutil.atomic_write_bytes(tmp_path / "big.bin", data)
    assert (tmp_path / "big.bin").read_bytes() == data


def test_a_leftover_temp_name_is_not_reused_and_is_cleaned_later(tmp_path: Path, monkeypatch):
    """A temp file a killed process of the same pid left behind (same name) is neither opened
    nor overwritten: the write takes the next name. remove_stale_temps finds such leftovers."""
    serial = iter(range(5))
    monkeypatch.setattr(fsutil, "_temp_serial", serial)
    stale = tmp_path / f".r.json.{os.getpid()}-0.tmp"
    stale.write_text("left by a killed run")
    fsutil.atomic_write_text(tmp_path / "r.json", "new")
    assert (tmp_path / "r.json").read_text() == "new"
    assert stale.read_text() == "left by a killed run"
    assert next(serial) == 2  # names 0 (taken) and 1 were tried
    remove_stale_temps(tmp_path)
    assert os.listdir(tmp_path) == ["r.json"]


def test_failed_write_keeps_the_old_file_and_no_temp(tmp_path: Path, monkeypatch):
    p = tmp_path / "r.json"
    fsutil.atomic_write_text(p, "old")

    def disk_full(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fsutil.os, "write", disk_full)
    with pytest.raises(OSError, match="No space"):
        fsutil.atomic_write_text(p, "new" * 1000)
    monkeypatch.undo()
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["r.json"]


def test_temp_file_is_hidden_beside_the_target_while_writing(tmp_path: Path, monkeypatch):
    seen = []
    real_replace = os.replace

    def replace(src, dst):
        seen.append((Path(src), sorted(os.listdir(tmp_path))))
        real_replace(src, dst)

    monkeypatch.setattr(fsutil.os, "replace", replace)
    fsutil.atomic_write_text(tmp_path / "t.json", "x")
    (src, listing), = seen
    assert src.parent == tmp_path and src.name.startswith(".t.json.") and src.name.endswith(".tmp")
    assert listing == [src.name]  # the target does not exist before the rename
