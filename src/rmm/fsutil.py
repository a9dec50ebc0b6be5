"""Atomic file-system helpers: nothing is ever written half.

- `atomic_write_bytes` / `atomic_write_text`: write to a temp file in the same folder, fsync, then
  `os.replace` onto the target. A reader sees the old file or the new one, never a partial one; a crash
  leaves at most a hidden `.NAME.*.tmp` file beside the target (never the target half-written).
- `replace_dir(new, target)`: put a fully built folder `new` (a sibling of `target`) in place of
  `target` as a whole. On Linux it uses `renameat2(RENAME_EXCHANGE)`, which swaps the two names in one
  atomic step: a reader listing `target` sees the complete old folder or the complete new one. Where
  that call is missing (other kernels, some file systems) it falls back to two renames: `target` ->
  hidden sibling `.NAME.old-*`, then `new` -> `target`. In that fallback there is a short window in
  which `target` does not exist (a reader sees "absent", never a mixture), and a crash inside that
  window leaves the old folder intact under its `.old-*` name: `recover_dir(target)` (called by the
  report writer before each write) renames it back.
  The replaced folder is not emptied while someone may still be listing it: it is moved aside to
  `.NAME.old-*` and deleted by a later call once older than a grace period (a reader holding the old
  folder open during the swap would otherwise see it shrink file by file).
"""

from __future__ import annotations

import ctypes
import itertools
import os
import shutil
import sys
import tempfile
import time
import uuid
from pathlib import Path

from rmm.errors import RmmError

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path | str, data: bytes, *, fsync: bool = True) -> Path:
    """Write `data` to `path` atomically (temp file in the same folder + os.replace).

    A reader, or a process killed at any moment, sees the old file or the new one, never a part;
    `fsync` also makes the new content survive power loss (a disk flush per file). The file gets
    the usual permissions (0o666 minus the umask, as `open` gives), not mkstemp's private 0o600.
    """
    write_atomically(os.fspath(path), data, fsync=fsync)
    return path if isinstance(path, Path) else Path(path)


def write_atomically(path: str, data: bytes, *, fsync: bool = True) -> None:
    """`atomic_write_bytes` of a path given as text, in plain os calls (open, write, close,
    rename): `rmm batch` writes one such file per CDM."""
    head, name = os.path.split(path)
    fd, tmp = _create_temp(head, name)
    try:
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            if fsync:
                os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


_TEMP_FLAGS = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC
_temp_serial = itertools.count()


def _create_temp(folder: str, name: str) -> tuple[int, str]:
    """A new hidden `.NAME.PID-N.tmp` in `folder`, open for writing (O_EXCL: never an existing
    file, e.g. one a killed process of the same pid left behind; the next name is tried)."""
    while True:
        tmp = os.path.join(folder, f".{name}.{os.getpid()}-{next(_temp_serial)}.tmp")
        try:
            return os.open(tmp, _TEMP_FLAGS, 0o666), tmp
        except FileExistsError:
            continue


def usable_dir(path: Path | str, role: str = "output folder") -> Path:
    """Create the folder `path` (and its parents) when missing and check that a file can be
    created in it, so that a command fails before its work, not after it. An RmmError
    `PATH: ROLE: why` otherwise (a file in the way, a parent missing or read-only, no permission)."""
    path = Path(path)
    try:
        if path.is_file():
            raise RmmError(f"{path}: {role}: is a file, not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except RmmError:
        raise
    except (FileExistsError, NotADirectoryError):
        raise RmmError(f"{path}: {role}: cannot create it: a file is in the way") from None
    except OSError as exc:
        raise RmmError(f"{path}: {role}: cannot create it: {exc.strerror or exc}") from None
    try:
        fd, probe = _create_temp(os.fspath(path), "rmm-write-check")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise RmmError(f"{path}: {role}: cannot write in it: {exc.strerror or exc}") from None
    return path


def atomic_write_text(path: Path | str, text: str, encoding: str = "utf-8", *,
                      fsync: bool = True) -> Path:
    """Write `text` to `path` atomically."""
    return atomic_write_bytes(path, text.encode(encoding), fsync=fsync)


def temp_sibling_dir(target: Path | str) -> Path:
    """A new empty hidden folder beside `target`, to build a replacement in."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private (0o700)
    return tmp


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap the names `a` and `b` (Linux renameat2); False when not available."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


def replace_dir(new: Path | str, target: Path | str, *, grace_s: float = 0.0) -> Path:
    """Put the complete folder `new` (same parent as `target`) in place of `target` as a whole.

    The old folder is then moved aside to a hidden `.NAME.old-*` sibling and deleted once it is
    older than `grace_s` (by a later call): a reader that is listing the old folder at the moment of
    the swap keeps seeing it complete. With grace_s = 0 it is deleted at once, and such a reader may
    see it being emptied. See the module docstring for the crash behaviour.
    """
    new, target = Path(new), Path(target)
    _fsync_dir(new)
    if not target.exists():
        os.rename(new, target)
        _fsync_dir(target.parent)
        purge_old(target, grace_s)
        return target
    aside = target.parent / f".{target.name}.old-{time.time_ns()}-{uuid.uuid4().hex[:6]}"
    if _exchange(new, target):
        os.rename(new, aside)  # after the exchange the old content lives under the temp name
    else:
        os.rename(target, aside)
        os.rename(new, target)
    _fsync_dir(target.parent)
    if grace_s > 0:
        os.utime(aside)  # the grace period counts from the swap
    else:
        shutil.rmtree(aside, ignore_errors=True)
    purge_old(target, grace_s)
    return target


def purge_old(target: Path | str, grace_s: float) -> None:
    """Delete the `.NAME.old-*` folders of earlier swaps older than `grace_s`."""
    target = Path(target)
    now = time.time()
    for old in target.parent.glob(f".{target.name}.old-*"):
        try:
            if now - old.stat().st_mtime >= grace_s:
                shutil.rmtree(old, ignore_errors=True)
        except FileNotFoundError:
            pass


def recover_dir(target: Path | str) -> bool:
    """After a crash inside the two-rename fallback `target` is missing while its last complete
    version sits in an `.old-*` sibling: rename the newest one back. True when it did.
    Only call this while no other writer works on `target`.
    """
    target = Path(target)
    if target.exists() or not target.parent.is_dir():
        return False
    olds = sorted(target.parent.glob(f".{target.name}.old-*"), key=lambda p: p.stat().st_mtime)
    if not olds:
        return False
    os.rename(olds[-1], target)
    return True


def tidy_folder(folder: Path | str) -> list[str]:
    """Remove what interrupted or earlier writes left in `folder` (not below it): hidden temp files
    `.NAME.*.tmp` (`atomic_write_*`), hidden build folders `.NAME.tmp-*` (`temp_sibling_dir`) and
    the replaced folders `.NAME.old-*` that `replace_dir` keeps for its grace period. An `.old-*`
    folder whose NAME is missing is the last complete version (a crash inside the two-rename
    fallback) and is renamed back instead (`recover_dir`). Only for a caller that is the folder's
    only writer (`rmm batch` under its lock). Returns `PATH: why` for each thing it could not
    remove (nothing is raised)."""
    folder = Path(folder)
    failed: list[str] = []
    try:
        with os.scandir(folder) as listing:
            names = sorted(e.name for e in listing if e.name.startswith("."))
    except FileNotFoundError:
        return failed
    except OSError as exc:
        return [f"{folder}: cannot list it: {exc.strerror or exc}"]
    for name in names:
        if ".old-" in name and not os.path.exists(folder / name[1:name.rindex(".old-")]):
            try:
                recover_dir(folder / name[1:name.rindex(".old-")])
            except OSError as exc:
                failed.append(f"{folder / name}: cannot rename it back: {exc.strerror or exc}")
    with os.scandir(folder) as listing:
        leftovers = sorted((e.name, e.is_dir(follow_symlinks=False)) for e in listing
                           if e.name.startswith(".") and (
                               ".old-" in e.name or ".tmp-" in e.name or e.name.endswith(".tmp")))
    for name, is_dir in leftovers:
        path = folder / name
        errors: list[str] = []
        try:
            if is_dir:
                _rmtree(path, errors)
            else:
                os.unlink(path)
        except FileNotFoundError:
            continue
        except OSError as exc:
            errors.append(f"{path}: {exc.strerror or exc}")
        if errors:
            failed.append(f"{path}: cannot remove it ({errors[0]})")
    return failed


def _rmtree(path: Path, errors: list[str]) -> None:
    """shutil.rmtree that goes on past what it cannot remove, listing each as `PATH: why`."""
    def note(_func, where, exc):
        exc = exc[1] if isinstance(exc, tuple) else exc  # onerror passes exc_info
        if not isinstance(exc, FileNotFoundError):
            errors.append(f"{where}: {getattr(exc, 'strerror', None) or exc}")

    if sys.version_info >= (3, 12):
        shutil.rmtree(path, onexc=note)
    else:
        shutil.rmtree(path, onerror=note)
