"""Worker processes that never outlive their parent.

A worker (a loky process, a Dask worker of a local cluster) whose parent is
killed with ``kill -9`` gets no word of it: nothing in the parent runs
again. Left alone it would keep a core and its memory until loky's idle
timeout (300 s) or for ever. :func:`watch_parent` starts, once per process,
a daemon thread that checks every :data:`POLL_S` seconds that the process
is still the child of the parent it started with, and ends it at once
(``os._exit``) when not. The parent is the one multiprocessing recorded
(its pid, taken by the parent when it made the child) or, before the child
knows it, :func:`os.getppid` at the first call: so a child whose parent
died before the watch began exits at the first check too.

The thread needs the GIL only for an instant every tenth of a second, so a
worker busy in numpy or numba (``nogil``) exits all the same. Only the
standard library is imported here: a child imports this module before
anything heavy.

:func:`start_worker`, the initializer of the loky workers, starts the watch
and raises loky's leak bound: loky replaces a worker whose memory grew by
300 MB since its first task, a heuristic for leaks, and the caches of
:mod:`aoi_des.caches` (the orders of the randomized policies, the cycles
of their prefixes, the transmission flights: some 400 MB on a campaign
along T) grow to their bounds by design; a replaced worker would start
again (1-2 s of imports) with them empty.
"""

from __future__ import annotations

import os
import sys
import threading
import time

__all__ = ["POLL_S", "WORKER_MEMORY_GROWTH", "start_worker", "watch_parent"]

#: How often a worker checks that its parent is alive [s].
POLL_S = 0.1
#: Memory growth [bytes] after which loky replaces a worker (loky's default: 300 MB).
WORKER_MEMORY_GROWTH = 2 * 2**30

_lock = threading.Lock()
_parent: list[int] = []


def _recorded_parent() -> int | None:
    """The pid multiprocessing recorded for this process's parent (None outside a child)."""
    mp = sys.modules.get("multiprocessing")
    parent = mp.parent_process() if mp is not None else None
    pid = getattr(parent, "pid", None)
    return pid if isinstance(pid, int) and pid > 0 else None


def _watch() -> None:
    while True:
        time.sleep(POLL_S)
        if os.getppid() != _parent[0]:
            # The parent died without shutting its workers down (kill -9): a
            # worker must not outlive it, holding its pipes and a core.
            os._exit(1)


def watch_parent() -> None:
    """End this process (``os._exit(1)``) within :data:`POLL_S` of its parent's death.

    Idempotent: the first call starts the watch; a later call made once the
    process knows its multiprocessing parent checks against that one. Meant
    for worker processes: never call it in a process whose parent may
    legitimately end first.
    """
    recorded = _recorded_parent()
    with _lock:
        if _parent:
            if recorded is not None and recorded != _parent[0]:
                os._exit(1)  # the parent we watched was not (or no longer) the real one
            return
        _parent.append(recorded if recorded is not None else os.getppid())
    if os.getppid() != _parent[0]:
        os._exit(1)
    threading.Thread(target=_watch, daemon=True, name="aoi-des-orphan-guard").start()


def start_worker() -> None:
    """The initializer of a loky worker: :func:`watch_parent`, and loky's leak bound raised.

    The bound is set to :data:`WORKER_MEMORY_GROWTH` (module docstring) in
    loky's module, which the worker runs, so it is loaded already.
    """
    watch_parent()
    loky = sys.modules.get("joblib.externals.loky.process_executor")
    if loky is not None:
        bound = getattr(loky, "_MAX_MEMORY_LEAK_SIZE", 0)
        loky._MAX_MEMORY_LEAK_SIZE = max(bound, WORKER_MEMORY_GROWTH)  # type: ignore[attr-defined]
