"""When rmm may fork worker processes: one rule for the Monte Carlo's pool, the figure renderer
and `rmm batch`'s workers.

A child forked while another thread of the parent holds a lock (an import, logging, an SMTP or
test-runner thread) can deadlock on it: seen under pytest-xdist, both workers asleep on a futex,
in a worker that had started Orekit's JVM (jpype: dozens of native threads). numpy's BLAS
threads are idle pools with fork handlers and do not count. A process that is itself a
multiprocessing worker (an `rmm batch --workers N` worker) keeps its cores busy already: a pool
inside it would only fight the other workers for them.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import threading

__all__ = ["fork_is_safe", "in_pool_worker"]


def fork_is_safe() -> bool:
    """fork exists, no other Python thread runs and no JVM is loaded."""
    return ("fork" in mp.get_all_start_methods() and threading.active_count() == 1
            and "_jpype" not in sys.modules)


def in_pool_worker() -> bool:
    """This process was started by multiprocessing (a pool worker)."""
    return mp.parent_process() is not None
