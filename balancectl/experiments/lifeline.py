"""Worker processes that die with their parent (issue 20): Linux's parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGTERM)``, through ctypes) and a watchdog thread, on a pipe whose other
end only the parent holds (local workers) or on the parent's PID (Dask workers). An orphan gets
SIGTERM, so that its run closes its log as ``interrupted``, and exits :data:`ORPHAN_GRACE_S` later
whatever the run does. No import beyond the standard library: it runs first in a fresh worker.

A run in a Dask worker's thread cannot take a signal itself (Python runs handlers in the main
thread only): the worker's handler (:func:`stop_on_signals`) or the parent (:func:`stop_tasks`,
through ``Client.run``) stops it through :mod:`balancectl.stops`, and it closes its log as
``interrupted`` with its ``metrics.json`` as a run in the main thread does."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Iterable
from typing import Any

ORPHAN_GRACE_S = 5.0  # [s] an orphaned worker's run has this long to close its log, then it exits
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(signum: int = signal.SIGTERM) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent dies (``PR_SET_PDEATHSIG``);
    False where that is not available (not Linux)."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _orphaned() -> None:
    """The parent is gone: end the run as SIGTERM does (its log closes ``interrupted``), then
    exit whatever the run does."""
    try:
        os.kill(os.getpid(), signal.SIGTERM)
    finally:
        time.sleep(ORPHAN_GRACE_S)
        os._exit(1)


def _watch_pipe(reader: Any) -> None:
    """Block until the parent's end of the pipe closes (only the parent holds it)."""
    try:
        reader.recv()
    except (EOFError, OSError):
        pass
    _orphaned()


def _watch_pid(parent: int, period: float = 0.5) -> None:
    """Poll the parent's PID: a re-parented process (to init or a subreaper) is an orphan."""
    while os.getppid() == parent:
        time.sleep(period)
    _orphaned()


def guard(parent: int, reader: Any | None) -> None:
    """Parent-death signal and watchdog thread; exits at once if the parent is already gone."""
    die_with_parent()
    if os.getppid() != parent:  # it died before prctl took effect
        os._exit(1)
    target, args = (_watch_pipe, (reader,)) if reader is not None else (_watch_pid, (parent,))
    threading.Thread(target=target, args=args, name="parent-watchdog", daemon=True).start()


def guard_dask_worker() -> None:
    """In a local Dask worker process: die with the process that started the cluster."""
    guard(os.getppid(), None)


# --------------------------------------------------------------------- runs a signal can stop
def stop_tasks(keys: Iterable[str], signum: int, dask_worker: Any = None) -> int:
    """In a Dask worker (``Client.run``): stop the runs of the tasks ``keys`` that it is running,
    as ``signum`` would (:mod:`balancectl.stops`); another client's tasks on a shared cluster go
    on. Returns how many were stopped."""
    from balancectl.stops import stop_runs

    wanted = set(keys)
    active = dict(getattr(dask_worker, "active_threads", {}))
    return stop_runs(signum, [ident for ident, key in active.items() if key in wanted])


def stop_on_signals() -> None:
    """In a Dask worker process's main thread: SIGINT and SIGTERM (a terminal's Ctrl-C reaches
    every process of its group; the parent-death signal) stop the runs in its threads, which
    then close their logs; with no run to stop, the signal does what it did before."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGINT, signal.SIGTERM):
        previous = signal.getsignal(signum)
        if previous is signal.SIG_IGN:
            continue

        def handler(signum: int, frame: Any, previous: Any = previous) -> None:
            from balancectl.stops import stop_runs

            if stop_runs(signum):
                return
            if callable(previous):
                previous(signum, frame)
                return
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)

        signal.signal(signum, handler)
