"""``balancectl sweep``: the Cartesian product of scenario values, each point a full run, on Dask.

    from balancectl.experiments.sweep import run_sweep
    result = run_sweep("scenarios/push_forward.yaml",
                       ["pushes.0.force.0=20,40,60", "pushes.0.force.1=0,30"],
                       sets=["duration=2"], out_dir="results/sw", workers=2)
    result.table.rows                 # one SweepRow per point: grid values, status, /metrics
    result.written                    # sweep.csv, sweep.json, sweep_<metric>.png

Grid: each ``KEY=v1,v2,...`` (``--grid``; commas inside ``[...]``/``{...}`` do not split, as for
``compare --vary``; ``KEY=start:stop:step`` is an inclusive numeric range) is one axis; a point is
one value per axis, applied as ``--set`` overrides after ``sets``. A sweep file (YAML) holds the
same: ``scenario`` (relative to the file), ``set``, ``grid`` (key -> list of YAML values),
``workers``, ``scheduler``, ``out``, ``plots``, ``x``, ``y`` (:func:`load_sweep_file`).

Points: each point is validated here; an invalid one is reported (status ``invalid``, with the
scenario error) and never sent. A valid point is named by its *id*, the first 16 hex digits of the
sha256 of its resolved scenario (``LoadedScenario.resolved_yaml()``), and its log is
``<out>/runs/<id>/run.h5`` (``out`` defaults to ``results/<scenario name>/sweep``): two grid
combinations that resolve to the same scenario share one run, and a later sweep of the same
scenario into the same folder reuses every point it has in common. A point whose log is
*complete* (``/status`` completed, fell or diverged, and the same resolved scenario) is skipped,
so re-running an interrupted sweep resumes it; ``force=True`` reruns all.

Engine (:class:`DaskEngine`): with no scheduler address, a ``distributed.LocalCluster`` on the
loopback interface (processes, one thread each, ``workers`` of them, default one per core, no
dashboard: its HTTP server takes an ephemeral loopback port); with
``scheduler="tcp://host:8786"``, that existing cluster (the workers must have balancectl installed
and see ``out`` at the same path: a shared filesystem). A task receives only text: the resolved
scenario, the scenario file as given (written to the log as ``/scenario/source_yaml``, so that
the log is the one ``balancectl run`` writes) and the log path; it builds its scenario, model and
PyBullet client inside the worker (:func:`run_point`).

A worker that dies (a crash in the physics engine, ``os._exit``, the nanny's memory limit) fails
its point with a recorded error, never the sweep: the engine keeps at most one task per worker
thread in flight, so a death touches only the point it was running, and the local scheduler's
``allowed-failures`` is ``allowed_failures`` (default 0: the point fails at the first death, and
re-running the sweep tries it again). An existing scheduler keeps its own ``allowed-failures``.
``run_sweep(..., task=fn)`` replaces :func:`run_point` by ``fn`` (same arguments, importable by
the workers): the tests use it to make a worker exit (``os._exit``) on one point.

Results: the table of every point (:class:`SweepTable`, ``sweep.csv`` and ``sweep.json``), each
number read from its log's ``/metrics`` (never from a worker's return value), plus ``survived``
(status ``completed``); and per metric a figure over the grid (:func:`sweep_figures`): a heatmap
when two keys vary, a line plot when one does (or when more do: one line per combination of the
others).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

from balancectl.errors import BalancectlError, ScenarioError, shorten
from balancectl.experiments.compare import METRIC_ORDER, _csv_value, _json_value, parse_vary
from balancectl.outputs import check_writable

# A log whose /status is one of these is a finished run, and a re-run sweep skips its point.
COMPLETE_STATUSES = ("completed", "fell", "diverged")
# Table statuses of points without a run status: the scenario is invalid, or no log was written.
INVALID, FAILED = "invalid", "failed"
ERROR_CHARS = 160  # [characters] a point's error in the table and the summary
# Metrics plotted when none are asked for.
DEFAULT_PLOTS = ("survived", "joint_error_norm_max", "com_error_rms")
DERIVED_METRICS = ("survived",)  # computed from /status, not stored in /metrics
POINT_ID_CHARS = (
    16  # hex digits of the sha256 that name a point (64 bits: no collision in practice)
)
TASK_SOURCE = "<sweep point>"  # the "file" of an issue found in a point's scenario text

_RANGE = re.compile(r"^\s*(-?[0-9.eE+-]+)\s*:\s*(-?[0-9.eE+-]+)\s*:\s*([0-9.eE+-]+)\s*$")


# ------------------------------------------------------------------------------------ grid
@dataclass(frozen=True)
class GridAxis:
    """One axis of the grid: a dotted scenario key and its values as YAML text."""

    key: str
    values: tuple[str, ...]


def _number_text(x: float) -> str:
    """A range value as short text: 20 rather than 20.0, 0.1 rather than 0.10000000000000001."""
    r = round(x, 12)
    return str(int(r)) if float(r).is_integer() else repr(r)


def parse_grid(text: str) -> GridAxis:
    """``KEY=v1,v2,...`` or ``KEY=start:stop:step`` (inclusive, numeric) -> GridAxis.
    Raises ScenarioError on bad syntax."""
    key, equals, rest = text.partition("=")
    match = _RANGE.match(rest) if equals else None
    if match is None:
        key, values = parse_vary(text)
        return GridAxis(key, tuple(values))
    try:
        start, stop, step = (float(g) for g in match.groups())
    except ValueError:
        raise ScenarioError(f"--grid {text!r}: expected KEY=start:stop:step numbers") from None
    if step <= 0 or stop < start:
        raise ScenarioError(
            f"--grid {text!r}: a range start:stop:step needs step > 0 and stop >= start"
        )
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    return GridAxis(key.strip(), tuple(_number_text(start + i * step) for i in range(n)))


def value_text(value: Any) -> str:
    """A YAML value of a sweep file as override text (JSON is YAML: ``"off"`` stays a string)."""
    return json.dumps(value, separators=(",", ":"))


def _label(text: str) -> str:
    """The value as shown in tables and on axes: the text without JSON quotes."""
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1]
    return text


# ------------------------------------------------------------------------------ sweep file
@dataclass(frozen=True)
class SweepSpec:
    """A sweep as a file or the command line gives it (paths as given)."""

    scenario: Path
    grid: tuple[GridAxis, ...] = ()
    sets: tuple[str, ...] = ()
    workers: int | None = None
    scheduler: str | None = None
    out: Path | None = None
    plots: tuple[str, ...] = ()
    x: str | None = None
    y: str | None = None


_FILE_KEYS = ("scenario", "set", "grid", "workers", "scheduler", "out", "plots", "x", "y")


def is_sweep_file(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a YAML mapping with a ``grid`` key (a scenario has none). Read as
    the scenario loader reads (a regular file, its size and node caps): anything else is not a
    sweep file, and the loader then names what is wrong with it."""
    from balancectl.scenario import parse_yaml
    from balancectl.scenario.yaml_reader import read_capped

    try:
        data, _ = parse_yaml(read_capped(Path(path), str(path)), str(path))
    except ScenarioError:
        return False
    return isinstance(data, dict) and "grid" in data


def load_sweep_file(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a sweep file (module docstring). Raises ScenarioError with the file and key."""
    from balancectl.scenario import parse_yaml
    from balancectl.scenario.loader import display_path

    path = Path(path)
    where = display_path(path)
    from balancectl.scenario.yaml_reader import read_capped

    text = read_capped(path, where)  # a regular file, at most MAX_FILE_BYTES, never blocks
    data, lines = parse_yaml(text, where)

    def bad(key: str, message: str) -> ScenarioError:
        line = lines.get((key,), (where, None))[1] if key else None
        return ScenarioError(f"{where}:{line or '?'} {key}: {message}")

    if not isinstance(data, dict):
        raise bad("", "expected a mapping with scenario and grid")
    unknown = sorted(set(data) - set(_FILE_KEYS), key=str)
    if unknown:
        raise bad(str(unknown[0]), f"unknown key; valid keys: {list(_FILE_KEYS)}")
    if not isinstance(data.get("scenario"), str) or not data["scenario"]:
        raise bad("scenario", "expected the scenario file (relative to this file)")
    grid = data.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise bad("grid", "expected a mapping KEY: [value, ...] with at least one key")
    axes = []
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise bad("grid", f"{key}: expected a non-empty list of values, got {values!r}")
        texts = tuple(value_text(v) for v in values)
        if len(set(texts)) != len(texts):
            raise bad("grid", f"{key}: a value is repeated")
        axes.append(GridAxis(str(key), texts))
    sets = data.get("set") or []
    if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
        raise bad("set", "expected a list of KEY=VALUE strings")
    workers = data.get("workers")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise bad("workers", f"expected a whole number >= 1, got {workers!r}")
    plots = data.get("plots") or []
    if not isinstance(plots, list) or not all(isinstance(p, str) for p in plots):
        raise bad("plots", "expected a list of metric names")
    for key in ("scheduler", "out", "x", "y"):
        if data.get(key) is not None and not isinstance(data[key], str):
            raise bad(key, f"expected a string, got {data[key]!r}")
    out = data.get("out")
    return SweepSpec(
        scenario=Path(os.path.normpath(path.parent / data["scenario"])),
        grid=tuple(axes),
        sets=tuple(sets),
        workers=workers,
        scheduler=data.get("scheduler"),
        out=Path(os.path.normpath(path.parent / out)) if out else None,
        plots=tuple(plots),
        x=data.get("x"),
        y=data.get("y"),
    )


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
            f"{n}={_label(v)}" for n, (_, v) in zip(names, self.assignments, strict=True)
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
    """The log at ``path`` ended (completed, fell or diverged) and holds this scenario."""
    if path is None or not path.is_file():
        return False
    from balancectl.log import RunLog

    try:
        with RunLog(path) as log:
            return log.status in COMPLETE_STATUSES and log.resolved_yaml == resolved_yaml
    except (BalancectlError, OSError):
        return False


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


# ---------------------------------------------------------------------------------- engine
class DaskEngine:
    """A Dask client on a ``LocalCluster`` it starts (or on an existing scheduler), running
    points at most one per worker thread at a time (module docstring). A context manager."""

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        allowed_failures: int = 0,
        task: TaskFn | None = None,
    ) -> None:
        if workers is not None and workers < 1:
            raise BalancectlError(f"workers must be at least 1, got {workers}")
        if allowed_failures < 0:
            raise BalancectlError(f"allowed_failures must be >= 0, got {allowed_failures}")
        self.workers = workers or os.cpu_count() or 1
        self.scheduler = scheduler
        self.allowed_failures = allowed_failures
        self.task = task or run_point
        self.client: Any = None
        self.cluster: Any = None

    def __enter__(self) -> DaskEngine:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        import logging

        import dask
        from distributed import Client, LocalCluster

        if self.client is not None:
            return
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout="10s")
            except Exception as exc:  # OSError, TimeoutError, ValueError for a bad address
                raise BalancectlError(
                    f"cannot reach the Dask scheduler at {self.scheduler}: {exc}"
                ) from exc
            return
        # One BLAS thread per worker process: distributed's nanny sets OMP_NUM_THREADS,
        # OPENBLAS_NUM_THREADS and MKL_NUM_THREADS to 1 (distributed.nanny.pre-spawn-environ).
        config = {
            "distributed.scheduler.allowed-failures": self.allowed_failures,
            # One task per thread on a worker: a death then touches one point only.
            "distributed.scheduler.worker-saturation": 1.0,
        }
        with dask.config.set(config):
            self.cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",  # loopback only
                dashboard_address="127.0.0.1:0",  # an ephemeral loopback port, never 8787
                silence_logs=logging.CRITICAL,  # a dead worker is reported per point instead
            )
            self.client = Client(self.cluster)
            self.client.wait_for_workers(self.workers, timeout=120)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    @property
    def description(self) -> str:
        if self.scheduler:
            return f"Dask scheduler {self.scheduler}"
        return f"a local Dask cluster of {self.workers} worker process(es)"

    def threads(self) -> int:
        """Worker threads now connected (at least 1, so that a point is always in flight)."""
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:  # the scheduler is busy or restarting a worker: keep one in flight
            return 1

    def warm_up(self) -> None:
        """Import the runner (pinocchio, pybullet) on every worker, so timings exclude it."""
        self.client.run(_import_runner)

    def run(
        self,
        points: Sequence[SweepPoint],
        progress: Callable[[PointOutcome], None] | None = None,
        task: TaskFn | None = None,
    ) -> list[PointOutcome]:
        """Run every (valid) point with ``task`` (default: the engine's, :func:`run_point`);
        outcomes in the order of ``points``. A point whose task raised or whose worker died
        gets ``error``; the others go on. Ctrl-C cancels the tasks and raises KeyboardInterrupt
        (closing a local cluster then stops its workers, whose logs say ``interrupted``)."""
        from distributed import as_completed

        outcomes: dict[int, PointOutcome] = {}
        todo = [p for p in points if p.valid]
        if not todo:  # a sweep whose points are all done starts no cluster
            return [PointOutcome(p, error=p.error) for p in points]
        self.start()
        pending = list(reversed(todo))
        in_flight: dict[Any, SweepPoint] = {}
        queue = as_completed()

        def submit_more() -> None:
            limit = self.threads()
            while pending and len(in_flight) < limit:
                p = pending.pop()
                future = self.client.submit(
                    task or self.task,
                    p.resolved_yaml,
                    p.source_yaml,
                    str(p.log_path),
                    pure=False,
                    key=f"sweep-point-{p.id}-{os.urandom(4).hex()}",
                )
                in_flight[future] = p
                queue.add(future)

        try:
            submit_more()
            for future in queue:
                p = in_flight.pop(future)
                outcome = _outcome(p, future)
                outcomes[id(p)] = outcome
                if progress is not None:
                    progress(outcome)
                submit_more()
        except BaseException:
            for future in in_flight:
                future.cancel()
            raise
        return [outcomes.get(id(p)) or PointOutcome(p, error=p.error) for p in points]


def _import_runner() -> None:
    import balancectl.runner  # noqa: F401


def _outcome(point: SweepPoint, future: Any) -> PointOutcome:
    from distributed import KilledWorker

    try:
        data = future.result()
    except KilledWorker as exc:
        return PointOutcome(point, error=f"the worker running this point died ({exc})")
    except Exception as exc:
        return PointOutcome(point, error=f"{type(exc).__name__}: {exc}")
    return PointOutcome(
        point,
        data["status"],
        data.get("reason", ""),
        data["error"],
        data["wall_time"],
        task_time=data.get("task_time", math.nan),
    )


def run_points(
    engine: DaskEngine,
    points: Sequence[SweepPoint],
    force: bool = False,
    progress: ProgressFn | None = None,
    task: TaskFn | None = None,
) -> list[PointOutcome]:
    """Skip the points whose logs are complete (unless ``force``), run the others once each
    (points that share an id share the run); outcomes in the order of ``points``."""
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
    for outcome in engine.run(to_run, tick, task):
        by_id[outcome.point.id] = outcome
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


# ----------------------------------------------------------------------------------- table
@dataclass
class SweepRow:
    """One point of the table: grid values, how it ended, and its log's /metrics."""

    index: int
    id: str
    values: dict[str, str]  # key -> value text
    status: str
    reason: str
    error: str | None
    log: Path | None
    metrics: dict[str, Any]
    overrides: tuple[str, ...] = ()

    def value(self, metric: str) -> Any:
        """A metric, or ``survived`` (status completed; None for a point without a log)."""
        if metric == "survived":
            return None if self.log is None else self.status == "completed"
        return self.metrics.get(metric)


@dataclass
class SweepTable:
    """Every point's parameters and metrics: one row per point."""

    keys: list[str]
    rows: list[SweepRow]
    scenario: str = ""
    metric_names: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.metric_names:
            names = {k for r in self.rows for k in r.metrics} - {"status"}
            first = [k for k in METRIC_ORDER if k in names]
            self.metric_names = first + sorted(names - set(first))

    def column(self, metric: str) -> list[Any]:
        return [r.value(metric) for r in self.rows]

    def to_json_data(self) -> dict[str, Any]:
        from balancectl.scenario import parse_override

        def parsed(key: str, text: str) -> Any:
            try:
                return _json_value(parse_override(f"{key}={text}").value)
            except BalancectlError:
                return text

        return {
            "scenario": self.scenario,
            "keys": list(self.keys),
            "metrics": ["survived", *self.metric_names],
            "points": [
                {
                    "index": r.index,
                    "id": r.id,
                    "params": {k: parsed(k, v) for k, v in r.values.items()},
                    "overrides": list(r.overrides),
                    "status": r.status,
                    "reason": r.reason,
                    "error": r.error,
                    "log": None if r.log is None else str(r.log),
                    "survived": r.value("survived"),
                    "metrics": {k: _json_value(v) for k, v in r.metrics.items()},
                }
                for r in self.rows
            ],
        }

    def to_csv_text(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        head = ["index", "id", *self.keys, "status", "reason", "log", "survived"]
        writer.writerow([*head, *self.metric_names])
        for r in self.rows:
            writer.writerow(
                [
                    r.index,
                    r.id,
                    *(_label(r.values.get(k, "")) for k in self.keys),
                    r.status,
                    r.error or r.reason,
                    "" if r.log is None else str(r.log),
                    _csv_value(r.value("survived")),
                    *(_csv_value(r.metrics.get(m)) for m in self.metric_names),
                ]
            )
        return buf.getvalue()

    def write(self, out_dir: str | os.PathLike[str], stem: str = "sweep") -> list[Path]:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        csv_path, json_path = out / f"{stem}.csv", out / f"{stem}.json"
        csv_path.write_text(self.to_csv_text(), encoding="utf-8")
        text = json.dumps(self.to_json_data(), indent=2, allow_nan=False)
        json_path.write_text(text + "\n", encoding="utf-8")
        return [csv_path, json_path]

    def to_rich(self, max_rows: int = 60) -> Any:
        from rich.table import Table

        from balancectl.experiments.compare import _cell

        shown = ["joint_error_norm_max", "com_error_rms", "t_end"]
        shown = [m for m in shown if m in self.metric_names]
        table = Table(title=f"sweep: {len(self.rows)} point(s), /metrics of each log")
        for name in short_names(self.keys):
            table.add_column(name, justify="right")
        table.add_column("status")
        for m in shown:
            table.add_column(m, justify="right")
        table.add_column("id / error", overflow="fold")
        for r in self.rows[:max_rows]:
            table.add_row(
                *(_label(r.values.get(k, "")) for k in self.keys),
                _cell("status", r.status),
                *(_cell(m, r.metrics.get(m)) for m in shown),
                r.error or r.id,
            )
        if len(self.rows) > max_rows:
            table.caption = f"... {len(self.rows) - max_rows} more in sweep.csv"
        return table


def read_table(plan: SweepPlan, outcomes: Sequence[PointOutcome]) -> SweepTable:
    """The table: every number from each point's log (``/metrics``, ``/status``)."""
    from balancectl.log import RunLog

    rows = []
    for o in outcomes:
        p = o.point
        status, reason, metrics, log = o.table_status, o.reason, {}, None
        if o.error is not None:  # a dead worker's message runs to hundreds of characters
            o.error = shorten(o.error, ERROR_CHARS)
        # A log, even of a task that failed (its worker died), says how the run ended: the
        # table shows its status (``interrupted`` for a killed worker), the error beside it.
        if p.valid and p.log_path is not None and p.log_path.is_file():
            try:
                with RunLog(p.log_path) as run_log:
                    status, reason, metrics = run_log.status, run_log.reason, run_log.metrics
                log = p.log_path
            except BalancectlError as exc:
                if o.error is None:
                    status, o.error = FAILED, f"unreadable log: {shorten(exc, ERROR_CHARS)}"
        rows.append(
            SweepRow(
                p.index,
                p.id,
                dict(p.assignments),
                status,
                reason,
                o.error,
                log,
                metrics,
                p.overrides,
            )
        )
    return SweepTable([a.key for a in plan.axes], rows, str(plan.scenario))


# --------------------------------------------------------------------------------- figures
def _numeric(text: str) -> float | None:
    try:
        x = float(_label(text))
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _as_float(v: Any) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


PLOTTABLE = (*DERIVED_METRICS, *(m for m in METRIC_ORDER if m != "status"))


def check_metrics(metrics: Iterable[str], table: SweepTable | None = None) -> list[str]:
    """The metrics asked for, checked against those a run writes (and those of ``table``);
    raises BalancectlError listing the valid ones."""
    valid = list(dict.fromkeys([*PLOTTABLE, *(table.metric_names if table else [])]))
    names = list(dict.fromkeys(metrics))
    bad = [m for m in names if m not in valid]
    if bad:
        raise BalancectlError(f"unknown metric(s) {bad}; available metrics: {valid}")
    return names


def sweep_figures(
    table: SweepTable,
    metrics: Iterable[str] = DEFAULT_PLOTS,
    x: str | None = None,
    y: str | None = None,
) -> dict[str, Any]:
    """One figure per metric (stem ``sweep_<metric>``) over the grid: a heatmap of ``x`` by ``y``
    when two keys vary (default: the first two that do), a line plot over ``x`` otherwise (one
    line per combination of the other keys). Points without a log are marked, not hidden."""
    varying = [k for k in table.keys if len({r.values.get(k) for r in table.rows}) > 1]
    for name, key in (("x", x), ("y", y)):
        if key is not None and key not in table.keys:
            raise BalancectlError(f"--{name} {key!r}: not a grid key; grid keys: {table.keys}")
    if not varying:
        return {}
    x = x or varying[0]
    if y is None and len(varying) == 2:
        y = next(k for k in varying if k != x)
    figs = {}
    for metric in check_metrics(metrics, table):
        if y is not None and y != x:
            figs[f"sweep_{metric}"] = _heatmap(table, metric, x, y)
        else:
            figs[f"sweep_{metric}"] = _lines(table, metric, x)
    return figs


def _axis_values(table: SweepTable, key: str) -> list[str]:
    return list(dict.fromkeys(r.values[key] for r in table.rows))


def _short_key(key: str) -> str:
    return key if len(key) <= 28 else "…" + key[-27:]


def _title(table: SweepTable, metric: str) -> str:
    statuses: dict[str, int] = {}
    for r in table.rows:
        statuses[r.status] = statuses.get(r.status, 0) + 1
    counts = ", ".join(f"{n} {s}" for s, n in statuses.items())
    return f"{metric} over the sweep of {Path(table.scenario).name}\n{len(table.rows)} points: {counts}"


def _heatmap(table: SweepTable, metric: str, x: str, y: str) -> Any:
    import numpy as np

    from balancectl.analysis import plots

    xs, ys = _axis_values(table, x), _axis_values(table, y)
    Z = np.full((len(ys), len(xs)), np.nan)
    notes: dict[tuple[int, int], str] = {}
    others = [k for k in table.keys if k not in (x, y)]
    for r in table.rows:
        i, j = ys.index(r.values[y]), xs.index(r.values[x])
        v = _as_float(r.value(metric))
        if r.log is None:
            notes[(i, j)] = r.status
        elif math.isfinite(v):
            worst = min if metric == "survived" else max  # over the keys not on the axes
            Z[i, j] = v if math.isnan(Z[i, j]) else worst(Z[i, j], v)
    fig = plots.new_figure(max(6.0, 1.0 + 0.7 * len(xs)), max(4.5, 1.5 + 0.45 * len(ys)))
    ax = fig.subplots()
    boolean = metric in DERIVED_METRICS or all(
        isinstance(r.value(metric), bool) for r in table.rows if r.log is not None
    )
    import matplotlib

    name = "viridis" if not boolean else "RdYlGn" if metric == "survived" else "RdYlGn_r"
    cmap = matplotlib.colormaps[name].with_extremes(bad="0.85")  # grey: no value
    vmin, vmax = (0.0, 1.0) if boolean else (None, None)
    image = ax.imshow(
        np.ma.masked_invalid(Z), origin="lower", aspect="auto", cmap=cmap, vmin=vmin, vmax=vmax
    )
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs], rotation=45 if len(xs) > 8 else 0)
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
    ax.set_xlabel(_short_key(x))
    ax.set_ylabel(_short_key(y))
    bar = fig.colorbar(image, ax=ax)
    bar.set_label(metric + (" (1 = yes)" if boolean else ""))
    if len(xs) * len(ys) <= 400:
        for i in range(len(ys)):
            for j in range(len(xs)):
                if (i, j) in notes and math.isnan(Z[i, j]):
                    text = notes[(i, j)]
                elif math.isnan(Z[i, j]):
                    text = "nan"
                elif boolean:
                    text = (
                        ("yes" if Z[i, j] else "no")
                        if metric != "survived"
                        else ("ok" if Z[i, j] else "lost")
                    )
                else:
                    text = f"{Z[i, j]:.3g}"
                shade = float(np.asarray(image.norm(Z[i, j]))) if math.isfinite(Z[i, j]) else 1.0
                dark = not boolean and shade < 0.45
                color = "white" if dark else "black"  # readable on viridis' dark end
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    if others:
        ax.set_title(f"worst over {', '.join(others)}", fontsize=9)
    fig.suptitle(_title(table, metric))
    return fig


def _lines(table: SweepTable, metric: str, x: str) -> Any:
    from balancectl.analysis import plots

    xs = _axis_values(table, x)
    numeric = all(_numeric(v) is not None for v in xs)
    pos = {v: (_numeric(v) if numeric else float(i)) for i, v in enumerate(xs)}
    others = [k for k in table.keys if k != x and len({r.values[k] for r in table.rows}) > 1]
    groups: dict[tuple[str, ...], list[SweepRow]] = {}
    for r in table.rows:
        groups.setdefault(tuple(r.values[k] for k in others), []).append(r)
    fig = plots.new_figure(8.0, 5.0)
    ax = fig.subplots()
    from balancectl.experiments.compare import key_label

    for n, (combo, rows) in enumerate(list(groups.items())[:20]):
        rows = sorted(rows, key=lambda r: pos[r.values[x]])  # type: ignore[arg-type,return-value]
        px = [float(pos[r.values[x]] or 0.0) for r in rows]
        py = [_as_float(r.value(metric)) for r in rows]
        label = key_label(others, [_label(v) for v in combo]) if others else metric
        color = f"C{n % 10}"
        ax.plot(px, py, "-o", color=color, lw=1.3, ms=4, label=label)
        bad = [(a, b) for a, b, r in zip(px, py, rows, strict=True) if r.status != "completed"]
        if bad and metric != "survived":
            ax.plot(*zip(*bad, strict=True), "x", color=plots.FALL_COLOR, ms=8, mew=2)
    if not numeric:
        ax.set_xticks(range(len(xs)), [_label(v) for v in xs], rotation=30)
    missing = [r for r in table.rows if r.log is None]
    if missing:
        plots.note(ax, f"{len(missing)} point(s) without a log (invalid or failed): not drawn")
    ax.set_xlabel(_short_key(x))
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    if others or any(r.status != "completed" for r in table.rows):
        from matplotlib.lines import Line2D

        handles, _ = ax.get_legend_handles_labels()
        if any(r.status != "completed" for r in table.rows) and metric != "survived":
            handles.append(
                Line2D([], [], ls="", marker="x", color=plots.FALL_COLOR, label="not completed")
            )
        ax.legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(_title(table, metric))
    return fig


# --------------------------------------------------------------------------------- driver
@dataclass
class SweepResult:
    plan: SweepPlan
    outcomes: list[PointOutcome]
    table: SweepTable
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
    on_plan: Callable[[SweepPlan, DaskEngine], None] | None = None,
    engine: DaskEngine | None = None,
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
    engine = engine or DaskEngine(workers, scheduler, allowed_failures)
    try:
        if on_plan is not None:
            on_plan(plan, engine)
        outcomes = run_points(engine, plan.points, force, progress, task)
    finally:
        if own:
            engine.close()
    table = read_table(plan, outcomes)
    written = table.write(plan.out_dir)
    if plots and any(r.log for r in table.rows):
        figs = sweep_figures(table, plots, x, y)
        written += save_figures(figs, plan.out_dir, fmts)
    return SweepResult(plan, outcomes, table, written)
