"""The Dask worker plugin of :class:`balancectl.experiments.engine.DaskEngine`'s local cluster (its
own module: importing it imports ``distributed``)."""

from __future__ import annotations

from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from balancectl.experiments.lifeline import guard_dask_worker, stop_on_signals


class DieWithParent(WorkerPlugin):
    """Each worker process sets the parent-death signal and a PID watchdog, and SIGINT/SIGTERM
    stop the runs in its threads so that they close their logs (:mod:`.lifeline`)."""

    name = "balancectl-die-with-parent"

    def setup(self, worker: Any) -> None:
        guard_dask_worker()
        stop_on_signals()
