"""Which CDM reader runs: a compiled accelerator or the pure-Python reference.

setup.py compiles the Cython modules (rmm.cdm._kvn_fast, ...) when Cython and a C compiler are
there at install time; without them rmm installs and runs as pure Python. The compiled reader
handles the common case itself and hands everything unusual to the Python code, so every model,
error and warning is the one the Python reader gives (tests/test_cdm_compiled.py checks that).

RMM_PURE_PYTHON=1 in the environment forces the pure-Python reader (rmm.accel, the switch of all
compiled modules).
"""

from __future__ import annotations

from rmm.accel import forced_pure, load, pure_twin  # noqa: F401  (forced_pure: part of this module's API)

kvn = load("rmm.cdm._kvn_fast")   # parse_kvn(data, name, lenient, warnings) -> Cdm | None


def reader() -> str:
    """'compiled' or 'pure Python' (what `rmm --version` prints)."""
    return "compiled" if kvn is not None else "pure Python"


def pure_python():
    """Run the block with the pure-Python reader (tests and bench/parse.py compare the two)."""
    return pure_twin(globals(), "kvn")
