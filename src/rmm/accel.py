"""The switch for rmm's optional compiled modules (setup.py `COMPILED`).

Each compiled module has a pure-Python/numpy twin that stays the reference. A module is used when
it was built at install time and RMM_PURE_PYTHON is not set; RMM_PURE_PYTHON=1 forces the pure
code everywhere (the tests use it; it is also the way out should compiled code misbehave).
Nothing else is imported here, so any module may ask without slowing its own import.
"""

from __future__ import annotations

import importlib
import os
from contextlib import contextmanager


def forced_pure() -> bool:
    """True when RMM_PURE_PYTHON asks for the pure-Python code."""
    return os.environ.get("RMM_PURE_PYTHON", "") not in ("", "0")


def load(module: str):
    """The compiled module, or None when it is not built or pure Python is forced."""
    if forced_pure():
        return None
    try:
        return importlib.import_module(module)
    except ImportError:
        return None


@contextmanager
def pure_twin(namespace: dict, name: str):
    """Run the block with the module global `name` of `namespace` (a module's globals(), holding
    what `load` gave) set to None, i.e. with that module's pure-Python/numpy twin."""
    saved, namespace[name] = namespace[name], None
    try:
        yield
    finally:
        namespace[name] = saved
