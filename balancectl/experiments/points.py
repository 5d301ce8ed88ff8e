"""The points of a sweep (or of a max-push search): each one a full run, named by its resolved
scenario, planned, validated, skipped when its log is already complete, and run on a batch engine.

A valid point is named by its *id*, the first 16 hex digits of the sha256 of its resolved scenario
(``LoadedScenario.resolved_yaml()``), and its log is ``<out>/runs/<id>/run.h5``: two grid
combinations that resolve to the same scenario share one run, and a later sweep of the same
scenario into the same folder reuses every point it has in common. A point whose log is
*complete* is skipped: the log is the same run by the run cache's rule
(:func:`balancectl.experiments.cache.reusable`: the run ended by itself -- completed, fell or
diverged --, its ``/metrics`` are there, and the same resolved scenario run by the same code, the
same Python, ``BALANCECTL_*`` environment and installed versions); a log made by other code is
run again.
A task (:func:`run_point`) receives only text: the resolved scenario, the scenario file as given
(written to the log as ``/scenario/source_yaml``) and the log path.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any

from balancectl.errors import BalancectlError, ScenarioError
from balancectl.experiments import cache
from balancectl.experiments.engine import BatchEngine, Task, TaskResult
from balancectl.experiments.grid import GridAxis, parse_grid, value_label

# The statuses of a run that ended by itself (a log with another is run again; the run cache's).
COMPLETE_STATUSES = cache.REUSABLE_STATUSES
# Table statuses of points without a run status: the scenario is invalid, or no log was written.
INVALID, FAILED = "invalid", "failed"
POINT_ID_CHARS = (
    16  # hex digits of the sha256 that name a point (64 bits: no collision in practice)
)
TASK_SOURCE = "<sweep point>"  # the "file" of an issue found in a point's scenario text


# ---------------------------------------------------------------------------------- points
@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its grid values, its resolved scenario (None when invalid), its log."""

    index: int
    assignments: tuple[tuple[str, str], ...]  # (KEY, value text), one per axis
    overrides: tuple[str, ...]  # sets, then the assignments, as KEY=VALUE
    id: str  # sha256 of the resolved scenario (of the overrides when invalid), POINT_ID_CHARS
    resolved_yaml: str | None
    source_yaml: str
    log_path: Path | None
    error: str | None = None  # why the scenario is invalid

    @property
    def valid(self) -> bool:
        return self.resolved_yaml is not None

    @property
    def label(self) -> str:
        names = short_names([k for k, _ in self.assignments])
        return ", ".join(
            f"{n}={value_label(v)}" for n, (_, v) in zip(names, self.assignments, strict=True)
        )


def short_names(keys: Sequence[str]) -> list[str]:
    """Each dotted key by its shortest tail that tells it apart and is not only a list index:
    ``pushes.0.force.0``, ``pushes.0.force.1`` -> ``force.0``, ``force.1``."""
    parts = [k.split(".") for k in keys]
    names = []
    for p in parts:
        for n in range(1, len(p) + 1):
            tail = p[-n:]
            if tail[0].isdigit() and n < len(p):
                continue
            if sum(q[-n:] == tail for q in parts) == 1:
                break
        names.append(".".join(tail))
    return names


def point_id(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:POINT_ID_CHARS]


def make_point(
    scenario: str | os.PathLike[str],
    overrides: Sequence[str],
    out_dir: str | os.PathLike[str],
    index: int = 0,
    assignments: Sequence[tuple[str, str]] = (),
) -> SweepPoint:
    """Validate one point; an invalid scenario gives a point with ``error`` set (never raises
    for the scenario's content)."""
    from balancectl.scenario import load_scenario

    try:
        loaded = load_scenario(Path(scenario), list(overrides))
    except ScenarioError as exc:
        pid = point_id("\n".join([str(scenario), *overrides]))
        return SweepPoint(
            index, tuple(assignments), tuple(overrides), pid, None, "", None, str(exc)
        )
    resolved = loaded.resolved_yaml()
    pid = point_id(resolved)
    log = Path(out_dir) / "runs" / pid / "run.h5"
    return SweepPoint(
        index, tuple(assignments), tuple(overrides), pid, resolved, loaded.source_yaml, log
    )


@dataclass
class SweepPlan:
    scenario: Path
    axes: tuple[GridAxis, ...]
    sets: tuple[str, ...]
    out_dir: Path
    points: list[SweepPoint]

    @property
    def valid(self) -> list[SweepPoint]:
        return [p for p in self.points if p.valid]

    @property
    def invalid(self) -> list[SweepPoint]:
        return [p for p in self.points if not p.valid]


def default_out_dir(scenario: str | os.PathLike[str], name: str | None = None) -> Path:
    """``results/<scenario name>/sweep``: the same folder for every sweep of a scenario, so that
    a re-run resumes and grids that share points share their runs."""
    from balancectl.paths import results_dir

    return results_dir() / (name or Path(scenario).stem) / "sweep"


def plan_sweep(
    scenario: str | os.PathLike[str],
    grid: Sequence[str | GridAxis],
    sets: Sequence[str] = (),
    out_dir: str | os.PathLike[str] | None = None,
) -> SweepPlan:
    """Every point of the grid, validated. Raises ScenarioError for a bad ``--grid``, and the
    scenario error itself when no point at all is valid."""
    from balancectl.scenario import load_scenario

    axes = tuple(g if isinstance(g, GridAxis) else parse_grid(g) for g in grid)
    if not axes:
        raise ScenarioError("sweep needs at least one --grid KEY=v1,v2,...")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"--grid: a key is given twice ({keys})")
    scenario = Path(scenario)
    if not scenario.is_file():  # a FIFO, a device, a folder: the loader names what it is
        if scenario.exists():
            load_scenario(scenario)
        raise ScenarioError(f"{scenario}: no such scenario file")
    combos = list(product(*[[(a.key, v) for v in a.values] for a in axes]))
    if out_dir is None:
        # The folder is named after the scenario as the sweep sets it (an invalid base scenario
        # with every point valid is possible: then the first valid point names it).
        name = None
        try:
            name = load_scenario(scenario, list(sets)).scenario.name
        except ScenarioError:
            pass
        out_dir = default_out_dir(scenario, name)
    out = Path(out_dir)
    points = [
        make_point(scenario, (*sets, *(f"{k}={v}" for k, v in combo)), out, i, combo)
        for i, combo in enumerate(combos)
    ]
    if not any(p.valid for p in points):
        raise ScenarioError(
            f"no point of the sweep is a valid scenario; the first: {points[0].error}"
        )
    return SweepPlan(scenario.resolve(), axes, tuple(sets), out, points)


def log_is_complete(path: Path | None, resolved_yaml: str | None) -> bool:
    """The log at ``path`` is a finished run of this resolved scenario by the code running now
    (:func:`.cache.reusable` against :func:`.cache.resolved_key`: module docstring)."""
    if path is None or resolved_yaml is None:
        return False
    return cache.reusable(path, cache.resolved_key(resolved_yaml)).ok


# ----------------------------------------------------------------------------------- tasks
def loaded_from_text(resolved_yaml: str, source_yaml: str = "") -> Any:
    """A ``LoadedScenario`` from a point's resolved scenario text (no file, no ``extends``).
    Raises InvalidScenarioError located in TASK_SOURCE."""
    from pydantic import ValidationError

    from balancectl.scenario import InvalidScenarioError, LoadedScenario, Scenario, parse_yaml
    from balancectl.scenario.loader import issues_from_validation_error

    data, lines = parse_yaml(resolved_yaml, TASK_SOURCE)
    if not isinstance(data, dict):
        raise ScenarioError(f"{TASK_SOURCE}: expected a mapping")
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise InvalidScenarioError(issues_from_validation_error(exc, data, lines)) from exc
    return LoadedScenario(scenario, Path(TASK_SOURCE), source_yaml or resolved_yaml, data, ())


def run_point(resolved_yaml: str, source_yaml: str, log_path: str) -> dict[str, Any]:
    """The task: one point, run in the worker (its own PyBullet client). Returns plain data:
    the run's status, reason and loop ``wall_time`` [s], and ``task_time`` [s], the whole task
    (scenario, world and controller set-up, the loop, closing the log). Every error is returned,
    not raised (an exception might not unpickle on the client)."""
    t0 = time.perf_counter()
    data: dict[str, Any] = {"status": None, "reason": "", "error": None, "wall_time": math.nan}
    try:
        from balancectl.runner import run

        result = run(loaded_from_text(resolved_yaml, source_yaml), Path(log_path), force=True)
        data.update(status=result.status, reason=result.reason, wall_time=result.wall_time)
    except BalancectlError as exc:
        data["error"] = str(exc)
    except Exception as exc:
        data["error"] = f"{type(exc).__name__}: {exc}"
    data["task_time"] = time.perf_counter() - t0
    return data


TaskFn = Callable[[str, str, str], dict[str, Any]]


@dataclass
class PointOutcome:
    """What became of a point: skipped (log already complete), run (its status), or an error."""

    point: SweepPoint
    status: str | None = None  # the run's status, None without a log
    reason: str = ""
    error: str | None = None
    wall_time: float = math.nan  # [s] the run's loop (RunResult.wall_time)
    skipped: bool = False
    task_time: float = math.nan  # [s] the whole task in its worker, set-up included

    @property
    def table_status(self) -> str:
        if not self.point.valid:
            return INVALID
        return self.status or FAILED


ProgressFn = Callable[[PointOutcome, int, int], None]


def point_outcome(point: SweepPoint, result: TaskResult) -> PointOutcome:
    """A point's outcome from its task's result (an error: the task raised or its worker died)."""
    if result.data is None:
        return PointOutcome(point, error=result.error or "no result")
    data = result.data
    return PointOutcome(
        point,
        data["status"],
        data.get("reason", ""),
        data["error"],
        data["wall_time"],
        task_time=data.get("task_time", math.nan),
    )


def run_points(
    engine: BatchEngine,
    points: Sequence[SweepPoint],
    force: bool = False,
    progress: ProgressFn | None = None,
    task: TaskFn | None = None,
) -> list[PointOutcome]:
    """Skip the points whose logs are complete (:func:`log_is_complete`: the same run by the
    code running now; unless ``force``), run the others once each
    (points that share an id share the run) on ``engine`` with ``task`` (default
    :func:`run_point`); outcomes in the order of ``points``."""
    total = len(points)
    done = 0

    def tick(outcome: PointOutcome) -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(outcome, done, total)

    by_id: dict[str, PointOutcome] = {}
    to_run: list[SweepPoint] = []
    seen: set[str] = set()
    for p in points:
        if not p.valid:
            tick(PointOutcome(p, error=p.error))
            continue
        if p.id in seen:
            continue
        seen.add(p.id)
        if not force and log_is_complete(p.log_path, p.resolved_yaml):
            from balancectl.log import RunLog

            with RunLog(p.log_path) as log:  # type: ignore[arg-type]
                by_id[p.id] = PointOutcome(p, log.status, log.reason, skipped=True)
            tick(by_id[p.id])
        else:
            to_run.append(p)
    fn = task or run_point
    tasks = [
        Task(fn, (p.resolved_yaml, p.source_yaml, str(p.log_path)), f"sweep-point-{p.id}", "point")
        for p in to_run
    ]

    def finished(i: int, result: TaskResult) -> None:
        by_id[to_run[i].id] = outcome = point_outcome(to_run[i], result)
        tick(outcome)

    engine.run(tasks, finished)
    result = []
    for p in points:
        if not p.valid:
            result.append(PointOutcome(p, error=p.error))
            continue
        o = by_id[p.id]
        if o.point is not p:  # a duplicate: same run, reported once in the progress
            o = PointOutcome(p, o.status, o.reason, o.error, o.wall_time, o.skipped)
            tick(o)
        result.append(o)
    return result
