"""Which CDM reader runs: a compiled accelerator or the pure-Python reference.

setup.py compiles the Cython modules (rmm.cdm._kvn_fast, ...) when Cython and a C compiler are
there at install time; without them rmm installs and runs as pure Python. The compiled reader
handles the common case itself and hands everything unusual to the Python code, so every model,
error and warning is the one the Python reader gives (tests/test_cdm_compiled.py checks that).

RMM_PURE_PYTHON=1 in the environment forces the pure-Python reader (the tests use it, and it is
the way out should the compiled one ever misbehave).
"""

from __future__ import annotations

import importlib
import os
from contextlib import contextmanager


def forced_pure() -> bool:
    """True when RMM_PURE_PYTHON asks for the pure-Python reader."""
    return os.environ.get("RMM_PURE_PYTHON", "") not in ("", "0")


def _load(module: str):
    """The compiled module, or None when it is not built or pure Python is forced."""
    if forced_pure():
        return None
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


kvn = _load("rmm.cdm._kvn_fast")   # parse_kvn(data, name, lenient, warnings) -> Cdm | None


def reader() -> str:
    """'compiled' or 'pure Python' (what `rmm --version` prints)."""
    return "compiled" if kvn is not None else "pure Python"


@contextmanager
def pure_python():
    """Run the block with the pure-Python reader (tests and bench/parse.py compare the two)."""
    global kvn
    saved, kvn = kvn, None
    try:
        yield
    finally:
        kvn = saved
