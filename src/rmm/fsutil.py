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
  report writer before each write) renames it back and removes stale temp siblings.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import uuid
from pathlib import Path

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


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write `data` to `path` atomically (temp file in the same folder + os.replace)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: Path | str, text: str, encoding: str = "utf-8") -> Path:
    """Write `text` to `path` atomically."""
    return atomic_write_bytes(path, text.encode(encoding))


def temp_sibling_dir(target: Path | str) -> Path:
    """A new empty hidden folder beside `target`, to build a replacement in."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.tmp-"))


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


def replace_dir(new: Path | str, target: Path | str) -> Path:
    """Put the complete folder `new` (same parent as `target`) in place of `target` as a whole.

    The old folder, if any, is removed after the swap. See the module docstring for the crash behaviour.
    """
    new, target = Path(new), Path(target)
    _fsync_dir(new)
    if not target.exists():
        os.rename(new, target)
        _fsync_dir(target.parent)
        return target
    if _exchange(new, target):
        old = new  # after the exchange the old content lives under the temp name
    else:
        old = target.parent / f".{target.name}.old-{uuid.uuid4().hex[:8]}"
        os.rename(target, old)
        os.rename(new, target)
    _fsync_dir(target.parent)
    shutil.rmtree(old, ignore_errors=True)
    return target


def recover_dir(target: Path | str) -> None:
    """Clean up after a crashed `replace_dir`/build for `target`.

    If `target` is missing but an `.old-*` sibling exists (crash between the two fallback renames), the
    newest one is renamed back. Stale `.tmp-*` build folders and remaining `.old-*` folders are removed.
    Only call this while no other writer works on `target`.
    """
    target = Path(target)
    parent = target.parent
    if not parent.is_dir():
        return
    olds = sorted(parent.glob(f".{target.name}.old-*"), key=lambda p: p.stat().st_mtime)
    if not target.exists() and olds:
        os.rename(olds.pop(), target)
    for stale in [*olds, *parent.glob(f".{target.name}.tmp-*")]:
        shutil.rmtree(stale, ignore_errors=True)
