"""``make bench``: performance figures from one run on this machine, printed and written to
results/bench.json. Timings are measured here, never asserted in unit tests.

Figures:

Per engine: the loop figures are keyed by controller for PyBullet (``posture_pd``) and by
controller and engine for the others (``posture_pd@mujoco``); RAM/V runs on its PD joint servo
(sim/actuator.py, through the plant's torque input) on every engine. ``bare_step_ms_idle`` and
``sweep_runs_per_minute`` carry the engine in the same way.

* ``bare_step_ms`` (per controller): the mean PyBullet ``stepSimulation`` of that controller's own
  run, timed inside the loop: the same world, contacts, states and actuation mode (torque, or the
  PD joint servo of RAM/V), so ``loop_ratio`` = ``loop_ms`` / ``bare_step_ms`` is the cost of
  everything around the physics. ``bare_step_ms_idle`` is the older figure: the iCub world alone,
  torque control with zero torques (the robot sinks to the ground).
* ``loop_ms`` (per controller): the full loop per physics step of each controller's scenario
  (state read, model, controller, actuation, step, logging at the scenario's rate), over
  SIM_SECONDS; ``loop_breakdown_ms``: the same per step, split by phase, from a second run with
  every phase timed (the figures come from a run timed at the physics step only: the phase
  timers' own cost, a few microseconds per step, is not in them); ``real_time_factor``.
* ``qp_solve_ms`` (per backend): the median wall time of :func:`solve_wrench_qp` (solve, check,
  fallback) on QP_PROBLEMS contact-wrench QPs recorded from the two-feet momentum controller's
  own run (Nava et al. 2016, eq. 16); ``qp_solve_ms_p90`` and ``qp_ok_fraction`` beside it.
* ``sweep_runs_per_minute`` (per worker count, 1 and all cores) over the same SWEEP_POINTS runs of
  the two-feet momentum scenario on a Dask LocalCluster, workers warmed up (imports) and cluster
  start-up excluded; ``sweep_speedup`` = all cores over one worker. ``sweep_run_wall_s`` (one
  task's wall time inside its worker) and ``sweep_engine_share`` (the part of the sweep's wall time
  not spent in runs) tell contention for the cores from the engine's own overhead.

* ``loop_floor_ms`` and ``loop_floor_ratio``: the same loop on the two-feet momentum world with
  the model and the controller taken out (:func:`loop_floor`): the part of ``loop_ratio`` that no
  controller can remove.
* ``*_median`` beside the loop and floor figures: the median interval between two physics steps
  of the loop and the median physics step (:func:`_step_ticks`), and their ratio. On a shared
  machine the means above take in every preemption; the medians stay near the machine's
  unshared figures (``load_average`` says which applies). The medians are the steps without a
  log row (one in ten at the scenarios' 100 Hz log); the means carry the log rows and the run's
  one-time costs inside the loop (creating the log's datasets at the first row, ~30 ms: 0.1 of
  the floor's ratio over its 2 s).

* ``log_checksum_us_per_row`` (``write``, ``verify``): what the log's checksums cost per log row
  (:func:`log_checksum_cost`): ``write`` = the writer's time per row with Fletcher-32 on every
  time series minus without it (rows of 25 iCub-sized datasets, 500-row blocks, append + flush +
  close, LOG_ROWS rows, the median of LOG_REPEATS alternated pairs); ``verify`` = what
  ``RunLog``'s reading of every dataset at open (each chunk's checksum, each static dataset's
  sha256, the sha256 of the attributes) adds per row. ``log_write_us_per_row`` gives both write
  figures. The scenarios log at 100 Hz, so a loop step carries a tenth of ``write``. ``python -m
  benchmarks.bench --only log_checksum`` measures these alone (``--rows``, ``--repeats``).

* ``plugin_scan_ms``: what finding the plug-ins costs a command (balancectl/plugins.py): the
  median over PLUGIN_SCAN_REPEATS fresh processes of the one scan of the installed
  distributions for the three ``balancectl.*`` entry-point groups, timed after the imports it
  shares with the scenario schema (pydantic brings importlib.metadata); ``plugin_scan_dists`` is
  how many distributions it looked at. ``balancectl --help`` and ``import balancectl`` do not
  scan (tests/test_cli_front.py keeps them light).

* ``tsid_tick_ms`` (per engine): the TSID plug-in's control tick (controller.type tsid,
  plugins/balancectl-tsid: the model quantities and its one quadprog QP, ``Simulation.control``),
  median and p90 over TSID_SECONDS of scenarios/stand.yaml, iCub on two feet; ``tsid_qp_ms``
  the median of the QP alone (its logged ``qp_solve_time``). None when the plug-in is not
  installed.

``load_average`` (1 min, at the start and the end) tells whether the machine was shared.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from balancectl.paths import results_dir

ROOT = Path(__file__).resolve().parents[1]
# controller name -> (scenario, overrides) timed for the loop figures
LOOPS = {
    "posture_pd": ("scenarios/stand.yaml", []),
    "momentum_two_feet": ("scenarios/nava_two_feet.yaml", []),
    "ramv": ("scenarios/ramv_rav_modes.yaml", []),
}
ENGINES = ("pybullet", "mujoco")  # plant.engine of each loop figure
SIM_SECONDS = 3.0
FLOOR_SCENARIO = "scenarios/nava_two_feet.yaml"  # loop_floor: the momentum_two_feet world
FLOOR_SECONDS = 2.0
QP_SCENARIO = "scenarios/nava_two_feet.yaml"  # the two-feet momentum controller's real QPs
QP_PROBLEMS = 300  # recorded over QP_SECONDS, one every QP_SECONDS / QP_PROBLEMS
QP_SECONDS = 3.0
QP_REPEATS = 5  # each problem solved this many times per backend (the median is kept)
TSID_SCENARIO = "scenarios/stand.yaml"  # tsid_tick_ms: iCub on two feet, controller.type tsid
TSID_SECONDS = 2.0
SWEEP_SCENARIO = "scenarios/max_push_two_feet.yaml"
SWEEP_POINTS = 8  # runs per worker count, all alike in length (every push is survived)
SWEEP_SETS = ["duration=1.5", "pushes.0.t_start=0.5"]
SWEEP_GRID = "pushes.0.force.0=" + ",".join(str(5 * i) for i in range(SWEEP_POINTS))


def _key(name: str, engine: str) -> str:
    return name if engine == "pybullet" else f"{name}@{engine}"


def bare_step_ms(steps: int = 3000, engine: str = "pybullet") -> float:
    """The iCub world alone, torque control with zero torques [ms per step]."""
    from balancectl.model.robot import load_robot
    from balancectl.sim.plant import PlantOptions, make_plant

    robot = load_robot("icub")
    world = make_plant(engine, robot, PlantOptions())
    world.reset(robot.standing_state())
    tau = np.zeros(robot.n)
    for _ in range(100):
        world.apply_torques(tau)
        world.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        world.apply_torques(tau)
        world.step()
    dt = (time.perf_counter() - t0) / steps
    world.close()
    return 1e3 * dt


# Phases of the loop timed by wrapping these methods (class attribute -> phase name).
_PHASES = {
    ("balancectl.sim.pybullet_plant", "PyBulletPlant", "step"): "physics step",
    ("balancectl.sim.pybullet_plant", "PyBulletPlant", "read_state"): "state read",
    ("balancectl.sim.mujoco_plant", "MuJoCoPlant", "step"): "physics step",
    ("balancectl.sim.mujoco_plant", "MuJoCoPlant", "read_state"): "state read",
    ("balancectl.runner", "Simulation", "control"): "model + controller",
    ("balancectl.runner", "Simulation", "check_stop"): "stop checks",
    ("balancectl.runner", "Simulation", "actuate"): "actuation",
    ("balancectl.runner", "Simulation", "log_row"): "log row",
    ("balancectl.log.writer", "LogWriter", "append"): "log write",
}


@contextmanager
def _step_ticks() -> Iterator[dict[str, list[float]]]:
    """Per call of the plant's step: its duration, and the interval since the previous call's start
    (one whole physics step of the loop) [s]. Their medians are the loop's and the physics' typical
    costs even on a shared machine, where means take in every preemption."""
    from balancectl.sim.mujoco_plant import MuJoCoPlant
    from balancectl.sim.pybullet_plant import PyBulletPlant

    out: dict[str, list[float]] = {"step": [], "tick": []}
    last = [None]
    saved = []
    for cls in (PyBulletPlant, MuJoCoPlant):
        original = cls.__dict__["step"]
        saved.append((cls, original))

        def step(self: Any, _f: Callable[..., Any] = original) -> None:
            t0 = time.perf_counter()
            _f(self)
            out["step"].append(time.perf_counter() - t0)
            if last[0] is not None:
                out["tick"].append(t0 - last[0])
            last[0] = t0

        cls.step = step  # type: ignore[method-assign]
    try:
        yield out
    finally:
        for cls, original in saved:
            cls.step = original  # type: ignore[method-assign]


def median_ratio(ticks: dict[str, list[float]]) -> tuple[float, float, float]:
    """(median whole step [ms], median physics step [ms], their ratio) of :func:`_step_ticks`
    (NaN when the run took fewer than two PyBullet steps)."""
    if len(ticks["tick"]) < 1:
        return math.nan, math.nan, math.nan
    tick, step = 1e3 * statistics.median(ticks["tick"]), 1e3 * statistics.median(ticks["step"])
    return tick, step, tick / step


@contextmanager
def _timed_phases() -> Iterator[dict[str, float]]:
    """Wrap the loop's methods to add their wall time [s] per phase into the yielded dict."""
    import importlib

    totals: dict[str, float] = defaultdict(float)
    saved = []
    for (module, cls_name, attr), phase in _PHASES.items():
        cls = getattr(importlib.import_module(module), cls_name)
        original = cls.__dict__[attr]
        saved.append((cls, attr, original))

        def wrapper(
            *args: Any, _f: Callable[..., Any] = original, _p: str = phase, **kw: Any
        ) -> Any:
            t0 = time.perf_counter()
            try:
                return _f(*args, **kw)
            finally:
                totals[_p] += time.perf_counter() - t0

        setattr(cls, attr, wrapper)
    try:
        yield totals
    finally:
        for cls, attr, original in saved:
            setattr(cls, attr, original)


def loop_ms(
    scenario: str, overrides: list[str], tmp: Path
) -> tuple[float, float, float, dict[str, float], tuple[float, float, float]]:
    """(ms per physics step of the whole loop, ms per bare physics step inside it, real-time
    factor, ms per physics step by phase, the medians of :func:`median_ratio`) over SIM_SECONDS.

    Two runs of the same scenario: the figures from one whose only instrument is the physics
    step's own timer (:func:`_step_ticks`), the breakdown by phase from a second with every phase
    wrapped (:func:`_timed_phases`: its ~9 wrapped calls per step cost a few microseconds, which
    the first run's figures do not carry)."""
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    loaded = load_scenario(ROOT / scenario, [f"duration={SIM_SECONDS}", *overrides])
    with _step_ticks() as ticks:
        result = run(loaded, tmp / "clean", force=True)
    if result.status != "completed":
        print(
            f"  note: {scenario} ended {result.status} ({result.reason}) at t = {result.t_end:.2f} s"
        )
    steps = max(1, int(round(result.t_end / loaded.scenario.dt_sim)))
    with _timed_phases() as phases:
        timed = run(loaded, tmp / "timed", force=True)
    timed_steps = max(1, int(round(timed.t_end / loaded.scenario.dt_sim)))
    breakdown = {k: 1e3 * v / timed_steps for k, v in phases.items()}
    breakdown["other"] = 1e3 * timed.wall_time / timed_steps - sum(breakdown.values())
    return (
        1e3 * result.wall_time / steps,
        1e3 * sum(ticks["step"]) / steps,
        result.metrics["real_time_factor"],
        breakdown,
        median_ratio(ticks),
    )


def tsid_tick_ms(
    engine: str = "pybullet", seconds: float = TSID_SECONDS
) -> dict[str, float] | None:
    """The TSID plug-in's tick [ms] (``Simulation.control``: model quantities + one QP), median
    and p90 over ``seconds`` of simulated time, and its QP's median; None without the plug-in."""
    from balancectl.controllers import CONTROLLERS, register_controller
    from balancectl.runner import Simulation
    from balancectl.scenario import load_scenario

    if "tsid" not in CONTROLLERS:  # found by its entry point once installed; else by hand
        try:
            from balancectl_tsid import ENTRY
        except ImportError:
            return None
        register_controller("tsid", ENTRY)
    sets = ["controller.type=tsid", f"plant.engine={engine}", f"duration={seconds}"]
    sim = Simulation(load_scenario(ROOT / TSID_SCENARIO, sets))
    ticks: list[float] = []
    qp: list[float] = []
    cmd = None
    try:
        for k in range(sim.n_steps):
            if k % sim.steps_per_control == 0:
                s = sim.plant.read_state()
                t0 = time.perf_counter()
                cmd, _, _ = sim.control(k * sim.dt, s, first=cmd is None)
                ticks.append(time.perf_counter() - t0)
                qp.append(float(cmd.signals["qp_solve_time"]))
            sim.actuate(cmd)
            sim.plant.step()
    finally:
        sim.close()
    ticks_ms = 1e3 * np.asarray(ticks[1:])  # the first tick builds the references
    return {
        "median": float(np.median(ticks_ms)),
        "p90": float(np.percentile(ticks_ms, 90)),
        "qp_median": 1e3 * float(np.median(qp[1:])),
    }


def loop_floor(scenario: str, tmp: Path) -> tuple[float, float, str]:
    """The runner's loop on ``scenario`` with the model and the controller taken out: the scenario
    is run once, recording what each control tick returned, then again with every control tick
    replaying its recording (PyBullet is deterministic, so the replay follows the same states and
    contacts). What is left is the state read, the stop checks, the logging, the actuation and the
    physics. (ms per step of the replay, ms per physics step inside it, how it ended) over
    FLOOR_SECONDS: the floor under any controller in this loop."""
    from balancectl.runner import Simulation, run
    from balancectl.scenario import load_scenario

    loaded = load_scenario(ROOT / scenario, [f"duration={FLOOR_SECONDS}"])
    original = Simulation.control
    recorded: list[Any] = []

    def record(self: Any, t: float, s: Any, first: bool) -> Any:
        out = original(self, t, s, first)
        _ = out[1].p_com, out[1].H  # what the log rows read, computed now
        recorded.append(out)
        return out

    replayed = iter(recorded)

    def replay(self: Any, t: float, s: Any, first: bool) -> Any:
        return next(replayed)

    try:
        Simulation.control = record  # type: ignore[method-assign]
        first = run(loaded, tmp / "record", force=True)
        Simulation.control = replay  # type: ignore[method-assign]
        with _step_ticks() as ticks:  # the physics step's own timer only (see loop_ms)
            result = run(loaded, tmp / "replay", force=True)
    finally:
        Simulation.control = original  # type: ignore[method-assign]
    from balancectl.log import RunLog

    with RunLog(first.path) as a, RunLog(result.path) as b:
        same = all(
            np.array_equal(a[k], b[k]) for k in ("state/joint_positions", "state/base_position")
        )
        kernels = b.attrs.get("kernel_path", "?")  # e.g. state=c-api: the plant I/O in C
    status = f"{result.status}, {kernels}" + (
        "" if same else "; the replay left the recorded states"
    )
    steps = max(1, int(round(result.t_end / loaded.scenario.dt_sim)))
    mean = (1e3 * result.wall_time / steps, 1e3 * sum(ticks["step"]) / steps)
    return mean, median_ratio(ticks), status


def record_qps(seconds: float = QP_SECONDS, problems: int = QP_PROBLEMS) -> list[Any]:
    """``problems`` wrench QPs of the two-feet momentum controller over ``seconds``, copied as its
    reference tick builds them (the C fast tick fills the same rows in place, to rounding, without
    calling the builder: it is turned off here, so that every QP goes through ``build``)."""
    from balancectl.controllers.wrench_qp import TorqueMap, build_wrench_qp
    from balancectl.runner import Simulation
    from balancectl.scenario import load_scenario

    sim = Simulation(load_scenario(ROOT / QP_SCENARIO, [f"duration={seconds}"]))
    sim.controller._fast = False  # type: ignore[attr-defined]
    builder = sim.controller._builder  # type: ignore[attr-defined]  # the controller's own
    build = builder.build
    every = max(1, int(round(seconds / sim.dt / sim.steps_per_control / problems)))
    recorded: list[Any] = []
    ticks = [0]

    def capture(
        torque_map: Any, G: Any, wrench_target: Any, C: Any, d: Any, filled: bool = False
    ) -> Any:
        qp = build(torque_map, G, wrench_target, C, d, filled=filled)
        if ticks[0] % every == 0:
            copy = TorqueMap(torque_map.tau_c.copy(), torque_map.T_f.copy())
            recorded.append(
                build_wrench_qp(
                    copy,
                    G.copy(),
                    wrench_target.copy(),
                    C.copy(),
                    d.copy(),
                    builder.tau_max,
                    builder.regularization,
                )
            )
        ticks[0] += 1
        return qp

    builder.build = capture  # type: ignore[method-assign]
    try:
        cmd = None
        for k in range(sim.n_steps):
            t = k * sim.dt
            if k % sim.steps_per_control == 0:
                s = sim.plant.read_state()
                cmd, _, _ = sim.control(t, s, first=cmd is None)
            sim.actuate(cmd)
            sim.plant.step()
    finally:
        sim.close()
    return recorded


def qp_solve_ms(problems: list[Any]) -> dict[str, dict[str, float]]:
    """Per installed backend: median and p90 [ms] and the fraction solved without fallback."""
    import qpsolvers

    from balancectl.controllers.wrench_qp import QPStatus, solve_wrench_qp

    out = {}
    for solver in sorted(qpsolvers.available_solvers):
        try:
            solve_wrench_qp(problems[0], solver)
        except Exception as exc:  # a backend that cannot take this problem at all
            print(f"  {solver}: skipped ({type(exc).__name__}: {exc})")
            continue
        times, ok = [], 0
        for qp in problems:
            runs = []
            for _ in range(QP_REPEATS):
                sol = solve_wrench_qp(qp, solver)
                runs.append(sol.solve_time)
            times.append(statistics.median(runs))
            ok += sol.status == QPStatus.OK
        out[solver] = {
            "median": 1e3 * statistics.median(times),
            "p90": 1e3 * float(np.percentile(times, 90)),
            "ok": ok / len(problems),
        }
    return out


def sweep_throughput(
    worker_counts: list[int], plant_engine: str = "pybullet"
) -> dict[int, dict[str, float]]:
    """Per LocalCluster size: runs per minute of the same SWEEP_POINTS runs, the mean wall time
    of one task inside its worker [s] (set-up, loop, log; longer with more workers when the runs
    compete for the cores or the machine is shared) and the engine's share of the sweep's wall
    time (1 - the tasks' total over workers x the sweep's: Dask's own overhead and idle
    workers)."""
    from balancectl.experiments.engine import DaskEngine
    from balancectl.experiments.points import plan_sweep, run_points

    rates = {}
    for n in worker_counts:
        with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
            sets = [*SWEEP_SETS, f"plant.engine={plant_engine}"]
            plan = plan_sweep(ROOT / SWEEP_SCENARIO, [SWEEP_GRID], sets, tmp)
            t0 = time.perf_counter()
            with DaskEngine(workers=n) as engine:
                engine.warm_up()
                started = time.perf_counter()
                outcomes = run_points(engine, plan.points, force=True)
                wall = time.perf_counter() - started
            statuses = sorted({o.status or f"error: {o.error}" for o in outcomes})
            task_wall = [o.task_time for o in outcomes]
            rates[n] = {
                "runs_per_minute": 60.0 * len(plan.points) / wall,
                "run_wall_s": statistics.mean(task_wall),
                "engine_share": 1.0 - sum(task_wall) / (n * wall),
            }
            setup = statistics.mean(o.task_time - o.wall_time for o in outcomes)
            print(
                f"sweep ({plant_engine}) on {n} worker(s): {len(plan.points)} runs in {wall:.1f} s"
                f" = {rates[n]['runs_per_minute']:.1f} runs/min; one run"
                f" {rates[n]['run_wall_s']:.2f} s in its worker ({setup:.2f} s of it set-up);"
                f" engine share {100 * rates[n]['engine_share']:.1f}% (cluster start + warm-up"
                f" {started - t0:.1f} s; statuses {statuses})"
            )
    return rates


def loop_figures(figures: dict, out: Path, engines: tuple[str, ...] = ENGINES) -> None:
    """The loop figures of every controller on every engine (see the module docstring)."""
    for engine in engines:
        for name, (scenario, overrides) in LOOPS.items():
            key = _key(name, engine)
            if not (ROOT / scenario).exists():
                print(f"{key:<28} skipped: {scenario} does not exist yet")
                continue
            ms, bare, rtf, breakdown, med = loop_ms(
                scenario, [*overrides, f"plant.engine={engine}"], out / "bench_runs" / key
            )
            figures["loop_ms"][key] = ms
            figures["bare_step_ms"][key] = bare
            figures["loop_ratio"][key] = ms / bare
            figures["loop_ms_median"][key] = med[0]
            figures["bare_step_ms_median"][key] = med[1]
            figures["loop_ratio_median"][key] = med[2]
            figures["real_time_factor"][key] = rtf
            figures["loop_breakdown_ms"][key] = breakdown
            parts = ", ".join(
                f"{k} {v:.3f}" for k, v in sorted(breakdown.items(), key=lambda x: -x[1])
            )
            print(
                f"{key:<28} full loop {ms:.3f} ms/step   bare step {bare:.3f} ms"
                f"   ratio {ms / bare:.2f}   real-time factor {rtf:.2f}   medians:"
                f" {med[0]:.3f} / {med[1]:.3f} ms, ratio {med[2]:.2f}"
                f"\n{'':<28} per step [ms]: {parts}"
            )


LOG_ROWS = 20_000  # rows per timed log (200 s of a run logged at 100 Hz)
LOG_REPEATS = 5
LOG_JOINTS = 23  # iCub's controlled joints
# name -> per-row width (0: a scalar), the datasets of an iCub two-feet run
LOG_WIDTHS = {
    "state/base_position": 3,
    "state/base_orientation": 4,
    "state/base_linear_velocity": 3,
    "state/base_angular_velocity": 3,
    "state/joint_positions": LOG_JOINTS,
    "state/joint_velocities": LOG_JOINTS,
    "com/position": 3,
    "com/position_desired": 3,
    "momentum/centroidal": 6,
    "momentum/desired": 6,
    "control/joint_torques": LOG_JOINTS,
    "control/solve_time": 0,
    **{
        f"contacts/{foot}/{name}": w
        for foot in ("l_sole", "r_sole")
        for name, w in [("wrench", 6), ("wrench_desired", 6), ("cop", 2), ("sole_pose", 7)]
    },
}


def _timed_log(path: Path, rows: int, fletcher32: bool) -> float:
    """[s] Writing ``rows`` rows of LOG_WIDTHS to a new log, closed."""
    from balancectl.log import LogWriter

    rng = np.random.default_rng(0)
    samples = [
        {
            k: (rng.standard_normal(w) if w else float(rng.standard_normal()))
            for k, w in LOG_WIDTHS.items()
        }
        for _ in range(64)
    ]
    writer = LogWriter(
        path,
        attrs=dict(
            robot="icub",
            controller="bench",
            scenario_name="bench",
            dt_sim=1e-3,
            dt_control=1e-3,
            seed=0,
        ),
        joint_names=[f"j{i}" for i in range(LOG_JOINTS)],
        foot_names=["l_sole", "r_sole"],
        scenario_resolved_yaml="name: bench\n",
        scenario_source_yaml="name: bench\n",
        urdf="<robot/>",
        pushes=[],
        flush_seconds=3600.0,
        fletcher32=fletcher32,
    )
    t0 = time.perf_counter()
    for i in range(rows):
        writer.append(i * 1e-2, samples[i % len(samples)])
    writer.close("completed")
    return time.perf_counter() - t0


def _timed_open(path: Path, verify: bool) -> float:
    from balancectl.log import RunLog

    t0 = time.perf_counter()
    with RunLog(path, verify=verify):
        pass
    return time.perf_counter() - t0


def log_checksum_cost(
    tmp: Path, rows: int = LOG_ROWS, repeats: int = LOG_REPEATS
) -> dict[str, Any]:
    """[us per log row] The write and the verify cost of the log's checksums (see the module
    docstring), each the median over ``repeats`` alternated pairs (with, without)."""
    import h5py

    tmp.mkdir(parents=True, exist_ok=True)
    on, off, verify = [], [], []
    for k in range(repeats):
        with_path, without_path = tmp / f"with{k}.h5", tmp / f"without{k}.h5"
        for p in (with_path, without_path):
            p.unlink(missing_ok=True)
        on.append(_timed_log(with_path, rows, True))
        off.append(_timed_log(without_path, rows, False))
        with h5py.File(with_path, "r") as f, h5py.File(without_path, "r") as g:
            if not f["control/joint_torques"].fletcher32 or g["control/joint_torques"].fletcher32:
                raise RuntimeError("the benchmark's logs do not differ by their checksum")
        verify.append(_timed_open(with_path, True) - _timed_open(with_path, False))
    us = 1e6 / rows
    return {
        "write": statistics.median(a - b for a, b in zip(on, off, strict=True)) * us,
        "verify": statistics.median(verify) * us,
        "write_with": statistics.median(on) * us,
        "write_without": statistics.median(off) * us,
    }


PLUGIN_SCAN_REPEATS = 7
_PLUGIN_SCAN = (
    "import time, pydantic; from importlib import metadata; from balancectl import plugins;"
    " t = time.perf_counter(); plugins.entry_points(plugins.CONTROLLERS_GROUP);"
    " print((time.perf_counter() - t) * 1e3, len(list(metadata.distributions())))"
)


def plugin_scan_ms(repeats: int = PLUGIN_SCAN_REPEATS) -> tuple[float, int]:
    """The median plug-in scan [ms] of ``repeats`` fresh processes, and the distributions seen."""
    import subprocess
    import sys

    times, dists = [], 0
    for _ in range(repeats):
        proc = subprocess.run(
            [sys.executable, "-c", _PLUGIN_SCAN],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        )
        ms, n = proc.stdout.split()
        times.append(float(ms))
        dists = int(n)
    return statistics.median(times), dists


def _load() -> float:
    return os.getloadavg()[0]


def _arguments(argv: list[str] | None) -> Any:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench",
        description="balancectl's performance figures -> results/bench.json (make bench); on a"
        " quiet machine only (load_average says whether it was).",
    )
    parser.add_argument(
        "--only",
        choices=["log_checksum"],
        help="measure this figure alone (log_checksum_us_per_row and log_write_us_per_row),"
        " printed and written to results/bench_log_checksum.json",
    )
    parser.add_argument(
        "--rows", type=int, default=LOG_ROWS, help=f"rows per timed log (default {LOG_ROWS})"
    )
    parser.add_argument(
        "--repeats", type=int, default=LOG_REPEATS, help=f"pairs timed (default {LOG_REPEATS})"
    )
    return parser.parse_args(argv)


def log_checksum_figures(
    figures: dict[str, Any], tmp: Path, rows: int = LOG_ROWS, repeats: int = LOG_REPEATS
) -> None:
    """``log_checksum_us_per_row`` and ``log_write_us_per_row`` into ``figures``, printed."""
    cost = log_checksum_cost(tmp, rows, repeats)
    figures["log_checksum_us_per_row"] = {"write": cost["write"], "verify": cost["verify"]}
    figures["log_write_us_per_row"] = {
        "fletcher32": cost["write_with"],
        "no_checksum": cost["write_without"],
    }
    print(
        f"log checksums: +{cost['write']:.2f} us/row written ({cost['write_without']:.2f} ->"
        f" {cost['write_with']:.2f}), +{cost['verify']:.2f} us/row verified at open"
        f" ({rows} rows of {len(LOG_WIDTHS)} datasets, {repeats} pair(s))"
    )


def main(argv: list[str] | None = None) -> None:
    args = _arguments(argv)
    out = results_dir()
    out.mkdir(parents=True, exist_ok=True)
    if args.only == "log_checksum":
        figures: dict[str, Any] = {"load_average": {"start": _load()}}
        log_checksum_figures(figures, out / "bench_runs" / "log_checksum", args.rows, args.repeats)
        figures["load_average"]["end"] = _load()
        (out / "bench_log_checksum.json").write_text(json.dumps(figures, indent=2))
        print(f"wrote {out / 'bench_log_checksum.json'}")
        return
    cores = os.cpu_count() or 1
    figures = {
        "bare_step_ms": {},
        "bare_step_ms_idle": None,
        "loop_ms": {},
        "loop_ratio": {},
        "loop_ms_median": {},
        "bare_step_ms_median": {},
        "loop_ratio_median": {},
        "loop_breakdown_ms": {},
        "real_time_factor": {},
        "qp_solve_ms": {},
        "qp_solve_ms_p90": {},
        "qp_ok_fraction": {},
        "sweep_runs_per_minute": {},
        "sweep_speedup": None,
        "loop_floor_ms": None,
        "loop_floor_ratio": None,
        "loop_floor_ms_median": None,
        "loop_floor_ratio_median": None,
        "cpu_count": cores,
        "load_average": {"start": _load()},
    }
    print(f"{cores} core(s), load average (1 min) {_load():.2f}")
    figures["bare_step_ms_idle"] = {}
    for engine in ENGINES:
        idle = bare_step_ms(engine=engine)
        figures["bare_step_ms_idle"][engine] = idle
        print(f"bare {engine} step (iCub alone, zero torques): {idle:.3f} ms")
    loop_figures(figures, out)
    (floor_ms, floor_bare), med, floor_status = loop_floor(
        FLOOR_SCENARIO, out / "bench_runs" / "floor"
    )
    figures["loop_floor_ms"] = floor_ms
    figures["loop_floor_ratio"] = floor_ms / floor_bare
    figures["loop_floor_ms_median"], _, figures["loop_floor_ratio_median"] = med
    print(
        f"{'loop floor':<20} {floor_ms:.3f} ms/step   bare step {floor_bare:.3f} ms"
        f"   ratio {floor_ms / floor_bare:.2f}   medians: {med[0]:.3f} / {med[1]:.3f} ms,"
        f" ratio {med[2]:.2f}   (two feet, no model or controller; {floor_status})"
    )
    figures["tsid_tick_ms"] = {}
    figures["tsid_tick_ms_p90"] = {}
    figures["tsid_qp_ms"] = {}
    for engine in ENGINES:
        tsid = tsid_tick_ms(engine)
        if tsid is None:
            print("tsid: the plug-in balancectl-tsid is not installed (make setup installs it)")
            break
        figures["tsid_tick_ms"][engine] = tsid["median"]
        figures["tsid_tick_ms_p90"][engine] = tsid["p90"]
        figures["tsid_qp_ms"][engine] = tsid["qp_median"]
        print(
            f"TSID tick ({engine}) median {tsid['median']:.3f} ms   p90 {tsid['p90']:.3f} ms"
            f"   QP median {tsid['qp_median']:.3f} ms"
        )
    problems = record_qps()
    for solver, fig in qp_solve_ms(problems).items():
        figures["qp_solve_ms"][solver] = fig["median"]
        figures["qp_solve_ms_p90"][solver] = fig["p90"]
        figures["qp_ok_fraction"][solver] = fig["ok"]
        print(
            f"QP {solver:<10} median {fig['median']:.3f} ms   p90 {fig['p90']:.3f} ms"
            f"   solved without fallback {100 * fig['ok']:.0f}%  ({len(problems)} real problems)"
        )
    counts = sorted({1, cores})
    rates = sweep_throughput(counts)
    figures["sweep_runs_per_minute"] = {str(n): r["runs_per_minute"] for n, r in rates.items()}
    figures["sweep_run_wall_s"] = {str(n): r["run_wall_s"] for n, r in rates.items()}
    figures["sweep_engine_share"] = {str(n): r["engine_share"] for n, r in rates.items()}
    rate = figures["sweep_runs_per_minute"]
    figures["sweep_speedup"] = rate[str(cores)] / rate["1"]
    print(f"sweep speedup, {cores} workers over 1: {figures['sweep_speedup']:.2f}x")
    for engine in ENGINES[1:]:  # the other engines on all cores only (the same runs)
        for n, r in sweep_throughput([cores], engine).items():
            figures["sweep_runs_per_minute"][_key(str(n), engine)] = r["runs_per_minute"]
            figures["sweep_run_wall_s"][_key(str(n), engine)] = r["run_wall_s"]
    log_checksum_figures(figures, out / "bench_runs" / "log_checksum", args.rows, args.repeats)
    scan_ms, scanned = plugin_scan_ms()
    figures["plugin_scan_ms"], figures["plugin_scan_dists"] = scan_ms, scanned
    print(
        f"plug-in scan: {scan_ms:.2f} ms ({scanned} installed distributions, median of"
        f" {PLUGIN_SCAN_REPEATS} processes)"
    )
    figures["load_average"]["end"] = _load()
    print(f"load average (1 min) at the end {_load():.2f}")
    (out / "bench.json").write_text(json.dumps(figures, indent=2))
    print(f"wrote {out / 'bench.json'}")


if __name__ == "__main__":
    main()
