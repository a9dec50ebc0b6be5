"""Finding and reading the CDMs of an inbox folder without being fooled by what else is in it.

- Only regular files are CDMs (a symbolic link to one counts); a FIFO, socket, device, folder or
  broken link with a CDM name is skipped with a warning, never opened for reading where that
  could block: `read_regular` opens non-blocking and checks the type on the open descriptor.
- Folders that are not the inbox's (`skip`: the output and state folders when they are inside
  it) are never entered, however they are named; hidden files and folders are ignored.
- At most `max_bytes + 1` bytes of a file are read (the size is checked before the read): an
  oversized CDM is refused by the reader later without costing memory here.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable, Iterable
from pathlib import Path

from rmm.errors import RmmError

CDM_SUFFIXES = (".kvn", ".xml", ".cdm", ".txt")

Warn = Callable[[str], None]


class NotRegularFile(OSError):
    """A path that is not a regular file (its kind in `kind`)."""

    def __init__(self, path: str, kind: str):
        super().__init__(f"{path}: not a regular file ({kind})")
        self.path, self.kind = path, kind


def kind_of(mode: int) -> str:
    """A file type in words, for a warning."""
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISDIR, "a folder"), (stat.S_ISLNK, "a symbolic link"),
                       (stat.S_ISREG, "a regular file")):
        if test(mode):
            return name
    return "of unknown type"


def check_inbox(inbox: Path, role: str = "inbox") -> None:
    """An RmmError `INBOX: ROLE: why` when it is missing, not a folder or not readable."""
    try:
        st = os.stat(inbox)
    except FileNotFoundError:
        raise RmmError(f"{inbox}: {role}: no such folder") from None
    except OSError as exc:
        raise RmmError(f"{inbox}: {role}: cannot read it: {exc.strerror or exc}") from None
    if not stat.S_ISDIR(st.st_mode):
        raise RmmError(f"{inbox}: {role}: is {kind_of(st.st_mode)}, not a folder")


def folder_id(path: Path | str) -> tuple[int, int] | None:
    """(device, inode) of a folder, or None when it does not exist: the same folder however it
    is named (relative, through a symbolic link)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISDIR(st.st_mode) else None


def find_cdm_files(inbox: Path | str, suffixes: tuple[str, ...] = CDM_SUFFIXES, *,
                   skip: Iterable[Path | str] = (), warn: Warn | None = None,
                   role: str = "inbox") -> list[Path]:
    """CDM files under `inbox` (recursive), in the order of sorted paths. Hidden files and
    folders are ignored, the folders in `skip` are not entered, and an entry with a CDM name that
    is not a regular file, or a folder that cannot be read, is reported to `warn` and skipped."""
    inbox = Path(inbox)
    check_inbox(inbox, role)
    skip_ids = {i for i in map(folder_id, skip) if i is not None}
    warn = warn or (lambda line: None)
    found: list[Path] = []
    folders = [inbox]
    while folders:
        folder = folders.pop()
        try:
            with os.scandir(folder) as listing:
                entries = list(listing)
        except OSError as exc:
            if folder == inbox:
                raise RmmError(f"{inbox}: {role}: cannot read it: {exc.strerror or exc}") from None
            warn(f"{folder}: cannot read this folder: {exc.strerror or exc}; its CDMs are skipped")
            continue
        for entry in entries:
            if entry.name.startswith("."):
                continue
            try:
                if entry.is_dir(follow_symlinks=False):
                    st = entry.stat(follow_symlinks=False)
                    if (st.st_dev, st.st_ino) not in skip_ids:
                        folders.append(Path(entry.path))
                    continue
                if not entry.name.lower().endswith(suffixes):
                    continue
                if entry.is_file():  # follows a symbolic link: a link to a CDM is read
                    found.append(Path(entry.path))
                    continue
                warn(f"{entry.path}: not a regular file ({_entry_kind(entry)}): skipped")
            except OSError as exc:
                warn(f"{entry.path}: cannot inspect it: {exc.strerror or exc}; skipped")
    found.sort(key=_path_order)
    return found


def _entry_kind(entry: os.DirEntry) -> str:
    try:
        return kind_of(entry.stat().st_mode)
    except FileNotFoundError:
        return "a broken symbolic link"


def _path_order(path: Path) -> tuple[str, ...]:
    """The order of `sorted(paths)` (PurePosixPath compares its parts), as a key: tuples of
    strings compare in C, Path.__lt__ is Python (a few us per comparison on a 10,000-file inbox)."""
    return path.parts


def regular_or_kind(path: Path | str) -> str | None:
    """None when `path` is a regular file now (or cannot be opened: the reader says why), else
    its kind in words. Opened non-blocking, so a FIFO does not make this wait."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        mode = os.fstat(fd).st_mode
    finally:
        os.close(fd)
    return None if stat.S_ISREG(mode) else kind_of(mode)


def read_regular(path: Path | str, max_bytes: int) -> bytes:
    """The bytes of the regular file at `path`, at most `max_bytes + 1` of them. The open is
    non-blocking (a FIFO without a writer would block a plain open for ever) and the type and
    size are taken from the open descriptor before reading. NotRegularFile for anything else."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFile(os.fspath(path), kind_of(st.st_mode))
        want = min(st.st_size, max_bytes) + 1  # +1: sees a file that grew since the fstat
        data = os.read(fd, want)
        if len(data) < want:  # a short read of a regular file is its end
            return data
        parts, n = [data], len(data)
        while n <= max_bytes:  # it grew: go on, up to max_bytes + 1 in all
            part = os.read(fd, min(1 << 20, max_bytes + 1 - n))
            if not part:
                break
            parts.append(part)
            n += len(part)
        return b"".join(parts)
    finally:
        os.close(fd)
