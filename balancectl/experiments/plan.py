"""A plan of runs, of one scenario or of many: every run known before any starts, the ones the run
cache (:mod:`.cache`) already holds taken from it, the others sent to one batch engine longest
first, so that the last run to start is a short one and no core waits on a long run begun late;
a run planned twice (two compares sharing a variant: the same key) is simulated once.

    from balancectl.experiments.plan import plan_runs, run_plan
    runs = plan_runs([(scenario, variant), ...])      # keys and estimates
    outcomes = run_plan(runs, engine, reuse=True, progress=ProgressLine(runs, engine.slots()))

The estimate of a run's wall time is its physics steps (``duration / dt_sim``) times its plant
engine's cost per step, :data:`STEP_COST_MS` (``make bench``: the whole loop per physics step, by
the mean, two-feet momentum controller, README "Performance"), plus a fixed cost per run
(:data:`RUN_OVERHEAD_S`); it orders the runs and gives the time left, nothing else.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from balancectl.experiments.cache import RunKey, planned_key, reusable
from balancectl.experiments.engine import BatchEngine, Task, TaskResult
from balancectl.experiments.variants import Variant, VariantOutcome, run_variant

# [ms] wall time per physics step by plant engine (``make bench``, momentum_two_feet, whole loop,
# mean, on the 2-core machine: README "Performance"); an engine not listed gets DEFAULT_STEP_COST_MS.
STEP_COST_MS = {"pybullet": 0.42, "mujoco": 0.30}
DEFAULT_STEP_COST_MS = 0.5
# [s] per run whatever its length: a worker loads the model and the plant and creates the log
# (about 1 s a run in the demo at BALANCECTL_DEMO_SCALE=0.01, 98 runs on 2 cores).
RUN_OVERHEAD_S = 1.0

ProgressFn = Callable[[VariantOutcome, int, int], None]


@dataclass(frozen=True)
class PlannedRun:
    """One run of a plan: the scenario file, the variant (overrides, log path), its estimated
    wall time and its run cache key."""

    scenario: str  # absolute path
    variant: Variant
    estimate: float  # [s] estimated wall time
    key: RunKey


def estimate_wall(scenario: Any) -> float:
    """[s] the estimated wall time of a run of ``scenario`` (a validated Scenario): its physics
    steps times its engine's cost per step, plus RUN_OVERHEAD_S."""
    cost = STEP_COST_MS.get(scenario.plant.engine, DEFAULT_STEP_COST_MS)
    return RUN_OVERHEAD_S + scenario.duration / scenario.dt_sim * cost * 1e-3


def plan_runs(items: Sequence[tuple[str | os.PathLike[str], Variant]]) -> list[PlannedRun]:
    """The planned runs of ``(scenario file, variant)`` pairs, each loaded (validated) once."""
    from balancectl.scenario import load_scenario

    out = []
    for scenario, variant in items:
        path = str(Path(scenario).resolve())
        loaded = load_scenario(path, list(variant.overrides))
        out.append(PlannedRun(path, variant, estimate_wall(loaded.scenario), planned_key(loaded)))
    return out


def run_plan(
    runs: Sequence[PlannedRun],
    engine: BatchEngine,
    force: bool = False,
    progress: ProgressFn | None = None,
    reuse: bool = False,
) -> list[VariantOutcome]:
    """Every planned run's outcome, in the order of ``runs``: with ``reuse``, a run whose log is
    reusable (:func:`.cache.reusable`) is taken from the cache (``outcome.cached``, reported
    first); the others go to ``engine`` longest estimate first, each run once: runs planned at
    several paths with the same key are simulated at the first and copied to the others
    (``outcome.same_as``). With ``reuse`` a stale log at a run's path is overwritten (it is the
    same run's place); without, that needs ``force``."""
    outcomes: list[VariantOutcome | None] = [None] * len(runs)
    done = 0

    def report(i: int, outcome: VariantOutcome) -> None:
        nonlocal done
        outcomes[i] = outcome
        done += 1
        if progress is not None:
            progress(outcome, done, len(runs))

    todo = []
    for i, r in enumerate(runs):
        hit = reusable(r.variant.log_path, r.key) if reuse else None
        if hit is not None and hit.ok:
            report(i, VariantOutcome(r.variant, hit.status, None, math.nan, cached=True))
        else:
            todo.append(i)
    todo.sort(key=lambda i: -runs[i].estimate)  # stable: equal estimates keep the plan's order
    # Planned runs with the same key are one run (a variant two compares share): it is simulated
    # once, and its log is copied to the others' paths once it has ended (:func:`copy_log`).
    first: dict[str, int] = {}
    same: dict[int, list[int]] = {}
    for i in todo:
        leader = first.setdefault(runs[i].key.digest, i)
        if leader != i:
            same.setdefault(leader, []).append(i)
    todo = [i for i in todo if first[runs[i].key.digest] == i]
    tasks = [
        Task(
            run_variant,
            (
                runs[i].scenario,
                runs[i].variant.overrides,
                str(runs[i].variant.log_path),
                force or reuse,
            ),
            "variant",
            "variant",
        )
        for i in todo
    ]

    def record(k: int, result: TaskResult) -> None:
        data = result.data or {"status": None, "error": result.error, "wall_time": math.nan}
        v = runs[todo[k]].variant
        report(todo[k], VariantOutcome(v, data["status"], data["error"], data["wall_time"]))
        for j in same.get(todo[k], ()):
            w, error = runs[j].variant, data["error"]
            if data["status"] is not None and w.log_path.exists() and not (force or reuse):
                from balancectl.runner import LogExistsError

                error = str(LogExistsError(w.log_path))  # as the run itself would say
            elif data["status"] is not None:
                try:
                    copy_log(v.log_path, w.log_path)
                except OSError as exc:
                    error = f"{w.log_path}: cannot copy the log of the same run {v.log_path}: {exc}"
            status = data["status"] if error is None else None
            report(j, VariantOutcome(w, status, error, data["wall_time"], same_as=v.log_path))

    engine.run(tasks, record)
    return [o for o in outcomes if o is not None]


def copy_log(src: Path, dst: Path) -> None:
    """The log of a run (``run.h5`` and ``metrics.json`` beside it) at ``src``, copied to the
    path ``dst`` of the same run (the same key: nothing in a log names its path), each file
    whole or not at all (a copy beside it, renamed over it)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    pairs = [(src, dst), (src.with_name("metrics.json"), dst.with_name("metrics.json"))]
    for a, b in pairs:
        if not a.is_file():
            continue
        part = b.with_name(b.name + ".copying")
        try:
            shutil.copy2(a, part)
            os.replace(part, b)
        finally:
            part.unlink(missing_ok=True)


class ProgressLine:
    """A progress line for a whole plan: ``[demo] 12/80 runs (30 from the cache), 3.2 min,
    ~6.1 min left``; the time left is the estimate of the distinct runs not done yet over the
    slots, scaled by how the runs simulated so far took against their estimates (each run's own
    wall time: a figure that does not depend on how many ran side by side)."""

    def __init__(
        self,
        runs: Sequence[PlannedRun],
        slots: int,
        prefix: str = "[plan]",
        stream: TextIO | None = None,
    ) -> None:
        self.keys = {r.variant.log_path: r.key.digest for r in runs}
        self.estimates = {r.key.digest: r.estimate for r in runs}  # [s] of each distinct run
        self.left = dict(self.estimates)  # those not done yet
        self.slots = max(1, slots)
        self.prefix = prefix
        self.stream = stream or sys.stdout
        self.t0 = time.perf_counter()
        self.cached = 0
        self.ran_estimate = 0.0  # [s] the estimates of the runs simulated so far
        self.ran_wall = 0.0  # [s] and their wall times

    def __call__(self, outcome: VariantOutcome, done: int, total: int) -> None:
        digest = self.keys.get(outcome.variant.log_path)
        self.left.pop(digest, None)  # type: ignore[arg-type]
        if outcome.cached:
            self.cached += 1
        elif outcome.same_as is None and math.isfinite(outcome.wall_time):
            self.ran_estimate += self.estimates.get(digest, 0.0)  # type: ignore[arg-type]
            self.ran_wall += outcome.wall_time
        elapsed = time.perf_counter() - self.t0
        rate = self.ran_wall / self.ran_estimate if self.ran_estimate > 0 else 1.0
        left = sum(self.left.values()) / self.slots * rate
        what = outcome.status or f"no log: {outcome.error}"
        print(
            f"{self.prefix} {done}/{total} runs ({self.cached} from the cache), "
            f"{elapsed / 60:.1f} min, ~{left / 60:.1f} min left: {outcome.variant.log_path} "
            f"{what}{' (cache)' if outcome.cached else ''}"
            + (f" (the same run as {outcome.same_as})" if outcome.same_as else ""),
            file=self.stream,
            flush=True,
        )
