"""``balancectl sweep``: the Cartesian product of scenario values, each point a full run.

    from balancectl.experiments.sweep import run_sweep
    result = run_sweep("scenarios/push_forward.yaml",
                       ["pushes.0.force.0=20,40,60", "pushes.0.force.1=0,30"],
                       sets=["duration=2"], out_dir="results/sw", workers=2)
    result.rows.rows                  # one SweepRow per point: grid values, status, /metrics
    result.written                    # sweep.csv, sweep.json, sweep_<metric>.png

The sweep's parts, one module each: the grid and the sweep file (:mod:`.grid`); the points, their
ids, logs and tasks (:mod:`.points`: ``<out>/runs/<id>/run.h5``, ``out`` defaulting to
``results/<scenario name>/sweep``; a point whose log is complete -- the same run by the run
cache's rule, :func:`.cache.reusable`: the same resolved scenario and code, ended by itself -- is
skipped, so re-running an interrupted sweep resumes it and a sweep after a code change runs again;
``force=True`` reruns all); the batch engine (:mod:`.engine`); the
figures (:mod:`.sweep_figures`). This module reads the table and drives the whole.

Engine: by default ``workers`` local processes (one per core); ``scheduler="dask"`` a local Dask
cluster (loopback, TLS); ``scheduler="tcp://host:8786"`` (or ``tls://``) that existing cluster (the
workers must have balancectl installed and see ``out`` at the same path: a shared filesystem). A
worker that dies (a crash in the physics engine, ``os._exit``, the nanny's memory limit) fails its
point with a recorded error, never the sweep; the local Dask scheduler's ``allowed-failures`` is
``allowed_failures`` (default 0). ``run_sweep(..., task=fn)`` replaces :func:`.points.run_point`
by ``fn`` (same arguments, importable by the workers): the tests use it to make a worker exit
(``os._exit``) on one point. Ctrl-C or SIGTERM stops the runs: each interrupted point's log closes
as ``interrupted`` (with its ``metrics.json``), and re-running the command resumes.

Results: the table of every point (:class:`SweepRows`, ``sweep.csv`` and ``sweep.json``), each
number read from its log's ``/metrics`` (never from a worker's return value), plus ``survived``
(status ``completed``); and per metric a figure over the grid (:func:`.sweep_figures.sweep_figures`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from balancectl.experiments.engine import BatchEngine, DaskEngine, LocalEngine, make_engine
from balancectl.experiments.grid import (
    GridAxis,
    SweepSpec,
    is_sweep_file,
    load_sweep_file,
    parse_grid,
    value_text,
)
from balancectl.experiments.points import (
    COMPLETE_STATUSES,
    FAILED,
    INVALID,
    PointOutcome,
    ProgressFn,
    SweepPlan,
    SweepPoint,
    TaskFn,
    log_is_complete,
    make_point,
    plan_sweep,
    point_id,
    run_point,
    run_points,
)
from balancectl.experiments.sweep_figures import DEFAULT_PLOTS, check_metrics, sweep_figures
from balancectl.experiments.sweep_table import SweepRow, SweepRows, read_table
from balancectl.outputs import check_writable

# The sweep's API, from the modules it is made of.
__all__ = [
    "COMPLETE_STATUSES",
    "DEFAULT_PLOTS",
    "FAILED",
    "INVALID",
    "BatchEngine",
    "DaskEngine",
    "GridAxis",
    "LocalEngine",
    "PointOutcome",
    "SweepPlan",
    "SweepPoint",
    "SweepResult",
    "SweepRow",
    "SweepRows",
    "SweepSpec",
    "check_writable",
    "is_sweep_file",
    "load_sweep_file",
    "log_is_complete",
    "make_engine",
    "make_point",
    "parse_grid",
    "plan_sweep",
    "point_id",
    "read_table",
    "run_point",
    "run_points",
    "run_sweep",
    "value_text",
]


# --------------------------------------------------------------------------------- driver
@dataclass
class SweepResult:
    plan: SweepPlan
    outcomes: list[PointOutcome]
    rows: SweepRows  # rows.table(): the ResultTable
    written: list[Path]

    @property
    def invalid(self) -> list[PointOutcome]:
        return [o for o in self.outcomes if not o.point.valid]

    @property
    def failed(self) -> list[PointOutcome]:
        """Valid points without a finished log: the task failed, the worker died, or the run
        ended in ``error`` or ``interrupted``."""
        return [
            o
            for o in self.outcomes
            if o.point.valid and (o.error is not None or o.status not in COMPLETE_STATUSES)
        ]

    @property
    def skipped(self) -> list[PointOutcome]:
        return [o for o in self.outcomes if o.skipped]


def run_sweep(
    scenario: str | os.PathLike[str],
    grid: Sequence[str | GridAxis],
    sets: Sequence[str] = (),
    out_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    plots: Iterable[str] = DEFAULT_PLOTS,
    formats: str | Iterable[str] = ("png",),
    x: str | None = None,
    y: str | None = None,
    progress: ProgressFn | None = None,
    on_plan: Callable[[SweepPlan, BatchEngine], None] | None = None,
    engine: BatchEngine | None = None,
    allowed_failures: int = 0,
    task: TaskFn | None = None,
) -> SweepResult:
    """Plan, run (skipping complete points), then write the table and the figures into the
    output folder. ``engine``: an engine to reuse (else one is made here, started only if a point
    needs running, and closed)."""
    from balancectl.analysis.plots import parse_formats, save_figures

    plots = check_metrics(plots)  # a bad metric or format fails before the runs
    fmts = parse_formats(formats) if plots else []
    plan = plan_sweep(scenario, grid, sets, out_dir)
    check_writable(plan.out_dir / "runs")  # before a cluster starts
    own = engine is None
    engine = engine or make_engine(workers, scheduler, allowed_failures)
    try:
        if on_plan is not None:
            on_plan(plan, engine)
        outcomes = run_points(engine, plan.points, force, progress, task)
    finally:
        if own:
            engine.close()
    rows = read_table(plan, outcomes)
    written = rows.table().write(plan.out_dir)
    if plots and any(r.log for r in rows.rows):
        figs = sweep_figures(rows, plots, x, y)
        written += save_figures(figs, plan.out_dir, fmts)
    return SweepResult(plan, outcomes, rows, written)
