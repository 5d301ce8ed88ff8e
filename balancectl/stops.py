"""The runs in this process that a signal can stop from another thread (issue 20).

Python runs a signal handler in the main thread only, so a run in a Dask worker's thread never
takes Ctrl-C or SIGTERM itself. Each run registers how to stop it (:func:`register`: the runner's
interrupt flag); the worker process's own handler or the parent, through ``Client.run``
(balancectl/experiments/lifeline.py), calls :func:`stop_runs`, and the run ends at its next step
as on Ctrl-C: its log closes as ``interrupted`` with its ``metrics.json``. Standard library only:
it is imported in a worker's signal handler."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable

StopFn = Callable[[int], None]  # called with the signal number: the run ends at its next step
_runs: dict[int, StopFn] = {}  # thread ident -> how to stop the run in that thread
_lock = threading.Lock()


def register(stop: StopFn) -> None:
    """The run in this thread is stopped by ``stop(signum)`` (until :func:`unregister`)."""
    with _lock:
        _runs[threading.get_ident()] = stop


def unregister() -> None:
    """The run in this thread has ended."""
    with _lock:
        _runs.pop(threading.get_ident(), None)


def stop_runs(signum: int, threads: Iterable[int] | None = None) -> int:
    """Stop the registered runs (those in ``threads`` only, if given) as ``signum`` would;
    returns how many were stopped."""
    wanted = None if threads is None else set(threads)
    with _lock:
        stops = [stop for ident, stop in _runs.items() if wanted is None or ident in wanted]
    for stop in stops:
        stop(signum)
    return len(stops)
