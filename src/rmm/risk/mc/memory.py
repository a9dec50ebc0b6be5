"""Keep freed heap memory in the process while the Monte Carlo runs (glibc only).

The Monte Carlo allocates and frees tens of arrays of 256 kB per block. With glibc's defaults
the freed top of the heap is given back to the kernel each time and the next block's arrays
page-fault their memory in again: measured on the 2-core development machine, that doubled the
time per sample pair (1180 → 650 ns, bench/montecarlo.py). `keep_heap` sets M_MMAP_THRESHOLD to
32 MiB (the largest value glibc's own adaptive threshold reaches) and M_TRIM_THRESHOLD to
128 MiB, so up to 128 MiB of freed memory stays mapped for reuse. Process-wide and idempotent; a
no-op where glibc's mallopt is not available."""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False


def keep_heap() -> bool:
    """Apply the settings once; True if glibc accepted them."""
    global _done
    if _done:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = bool(mallopt(_M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(_M_TRIM_THRESHOLD, 128 << 20))
    _done = ok
    return ok
