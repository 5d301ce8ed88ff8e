"""The loop: read state from the plant -> controller -> actuate -> step -> log (DESIGN.md).

The plant is the engine that ``plant.engine`` names, behind sim/plant.py's interface; nothing here
knows which engine it is.

The physics runs at ``dt_sim``; the controller at ``control_rate`` with a zero-order hold between
its ticks; the log at ``log.rate``. A run always ends with a valid log whose ``/status`` says how it
ended: ``completed``, ``fell`` (base too low, or a link other than a foot on the ground),
``diverged`` (a non-finite value, or |q_j - q_j^d| beyond ``stop.max_joint_error``), ``interrupted``
(Ctrl-C; ``kill -9`` leaves ``interrupted`` too, written by the log writer in advance) or ``error``.
"""

from __future__ import annotations

import datetime as _dt
import difflib
import json
import math
import operator
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from balancectl import signals, stops
from balancectl.analysis.metrics import run_metrics
from balancectl.controllers import controller_class, controller_settings
from balancectl.controllers.base import Command, ControlContext, Controller
from balancectl.controllers.references import References
from balancectl.errors import (
    BalancectlError,
    LogWriteError,
    ScenarioError,
    Terminated,
    UnknownNameError,
)
from balancectl.log import LogWriter, SignalSpec
from balancectl.log.claim import OutputClaim
from balancectl.model.robot import Robot, load_robot
from balancectl.model.state import RobotState, rows_quat
from balancectl.paths import is_plain_name, results_dir
from balancectl.scenario import LoadedScenario
from balancectl.sim.actuator import PDServo, pd_servo_from
from balancectl.sim.initial import initial_state
from balancectl.sim.plant import ContactParameters, Plant, PlantOptions, make_plant

try:  # the stop checks' scan in C (setup.py builds it; Simulation._scan_python is the reference)
    from balancectl.sim import _state_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _state_kernel = None  # type: ignore[assignment]

ProgressFn = Callable[[float, float], None]

# A torque command beyond this multiple of a joint's limit is taken as a diverged controller: the
# plant saturates it anyway, and no sane controller asks for 100x what a motor can give.
TORQUE_DIVERGENCE_RATIO = 100.0


@dataclass
class RunResult:
    path: Path
    status: str
    reason: str
    t_end: float  # [s] simulated
    wall_time: float  # [s]
    metrics: dict[str, Any] = field(default_factory=dict)
    signal: int | None = None  # the signal that interrupted the run (SIGINT, SIGTERM)


class LogExistsError(BalancectlError):
    def __init__(self, path: Path) -> None:
        self.path = path
        super().__init__(f"{path} exists; pass --force to overwrite it, or --out another folder")


def default_log_path(name: str) -> Path:
    """``results/<name>/<stamp>/run.h5``; a ``name`` that is not one plain folder name (the
    scenario's validation refuses those, README "Faults") is refused here too."""
    if not is_plain_name(name):
        raise BalancectlError(
            f"scenario name {name!r} is not a plain folder name; the default log path must stay"
            f" inside {results_dir()}"
        )
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S-%f")
    return results_dir() / name / stamp / "run.h5"


def check_scenario(loaded: LoadedScenario) -> None:
    """What ``run`` refuses of a scenario before its engine starts (names against the robot,
    per-joint gains, the controller's own checks), as InvalidScenarioError with file:line:
    ``balancectl validate``'s second pass, so that a scenario it passes does not fail there."""
    Simulation(loaded, plant=False)


def resolve_log_path(loaded: LoadedScenario, out: Path | None) -> Path:
    if out is not None:
        out = Path(out)
        return out if out.suffix in (".h5", ".hdf5") else out / "run.h5"
    if loaded.scenario.log.path:
        return Path(loaded.scenario.log.path)
    return default_log_path(loaded.scenario.name)


def joint_damping(sc: Any, robot: Robot) -> np.ndarray:
    """The scenario's ``plant.joint_damping`` as D [N m s/rad] per joint, in the YAML's order:
    'urdf' = the prepared URDF's ``<dynamics damping>``; a number on every joint; a mapping
    overrides the URDF's value of the joints it names (a name that is not a joint of the robot:
    a scenario error naming the key, made file:line by ``check_scenario``)."""
    setting = sc.plant.joint_damping
    if isinstance(setting, str):  # 'urdf' (the schema allows no other string)
        return robot.urdf_joint_damping.copy()
    if isinstance(setting, dict):
        d = robot.urdf_joint_damping.copy()
        joints = list(robot.config.joints)
        for joint, value in setting.items():
            if joint not in joints:
                error = UnknownNameError("joint", joint, joints, where=f"robot {sc.robot}")
                raise ScenarioError(f"plant.joint_damping.{joint}: {error}")
            d[joints.index(joint)] = value
        return d
    return np.full(robot.n, float(setting))


def plant_options(sc: Any, robot: Robot) -> PlantOptions:
    """The scenario's ``dt_sim``, ``contact`` and ``plant`` blocks as the plant's options."""
    c = sc.contact
    return PlantOptions(
        dt=float(sc.dt_sim),
        contact=ContactParameters(
            mu=c.mu,
            restitution=c.restitution,
            rolling_friction=c.rolling_friction,
            spinning_friction=c.spinning_friction,
            stiffness=c.contact_stiffness,
            damping=c.contact_damping,
        ),
        joint_limits=bool(sc.plant.joint_limits),
        joint_damping=tuple(joint_damping(sc, robot).tolist()),
    )


def _versions(plant: Plant) -> dict[str, str]:
    """Versions of the model library and the engine (the log writer adds python, numpy, h5py)."""
    import pinocchio

    return {"pinocchio_version": pinocchio.__version__, **plant.versions()}


def _pushes(robot: Any, sc: Any) -> list[tuple[str, float, float, np.ndarray, np.ndarray]]:
    """The scenario's pushes as (URDF link, t_start, t_end [s], force [N], point [m]); a link
    that is neither an alias nor a URDF link is a scenario error naming the valid ones."""
    cfg = robot.config
    out = []
    for i, p in enumerate(sc.pushes):
        link = cfg.link_aliases.get(p.link, p.link)
        if link not in robot.urdf_link_names:
            names = [*cfg.link_aliases, *robot.urdf_link_names]
            close = difflib.get_close_matches(p.link, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"pushes.{i}.link: unknown link {p.link!r}{hint}; valid: aliases"
                f" {sorted(cfg.link_aliases)} or links {sorted(robot.urdf_link_names)}"
            )
        start = float(p.t_start)
        end = float(p.t_start + p.duration)
        out.append((link, start, end, np.asarray(p.force, float), np.asarray(p.point, float)))
    return out


def controller_signal_specs(settings: Any, feet: list[str]) -> dict[str, SignalSpec]:
    """``controller/<name>`` -> units, per-tick shape and meaning of every signal the controller
    of ``settings`` declares (a ``<foot>`` name once per contact name in ``feet``): what the
    runner gives the log writer."""
    out: dict[str, SignalSpec] = {}
    for declared in getattr(type(settings), "signals", ()):
        names = (
            [declared.name.replace(signals.FOOT, foot) for foot in feet]
            if signals.FOOT in declared.name
            else [declared.name]
        )
        for name in names:
            sig = declared.for_name(name)
            if sig is not None and sig.shape is not None:  # no shape: the writer's table
                out[f"controller/{name}"] = SignalSpec(sig.units, sig.shape, sig.description)
    return out


class Simulation:
    """One scenario, built and ready to step (the runner's state, reusable by benchmarks)."""

    def __init__(self, loaded: LoadedScenario, plant: bool = True) -> None:
        """``plant`` False: everything but the engine (``check_scenario``). A scenario the robot
        refuses (a push link, a posture joint, a per-joint gain it does not have) raises
        InvalidScenarioError at the file and line of the key."""
        try:
            self._prepare(loaded)
        except (ScenarioError, UnknownNameError) as exc:
            raise loaded.located(exc) from exc
        if plant:
            self._start_plant()

    def _prepare(self, loaded: LoadedScenario) -> None:
        sc = loaded.scenario
        self.loaded = loaded
        self.sc = sc
        self.robot = robot = load_robot(sc.robot)
        cfg = robot.config
        self.dt = float(sc.dt_sim)
        self.steps_per_control = sc.steps_per_control
        self.steps_per_log = sc.steps_per_log
        self.n_steps = int(round(sc.duration / self.dt))
        self.s0 = initial_state(robot, sc)
        # Checked before the plant exists, so that a bad name costs no engine start.
        self.pushes = _pushes(robot, sc)
        feet = sc.stance.feet
        self.contact_feet: tuple[str, ...] = ("left", "right") if feet == "both" else (feet,)
        self.welded = sc.stance.stance_contact == "welded" and feet != "both"
        unknown = sorted(set(cfg.allowed_contact_links) - robot.urdf_link_names)
        if unknown:
            raise ScenarioError(
                f"models/{cfg.name}.yaml allowed_contact_links: unknown links {unknown}; "
                f"valid: {sorted(robot.urdf_link_names)}"
            )
        self.allowed_links = {f.link for f in robot.config.feet.values()}
        self.allowed_links |= set(cfg.allowed_contact_links)
        self.references = References(sc.references)
        self.ctx = ControlContext(
            robot,
            self.contact_feet,
            self.welded,
            self.dt * self.steps_per_control,
            self.references,
            controller_settings(robot, sc.controller),
            joint_damping=joint_damping(sc, robot),
        )
        self.controller: Controller = controller_class(sc.controller.type)(self.ctx)
        self.tau_max = np.ascontiguousarray(cfg.tau_max, dtype=float)
        self._tau_max_list = np.asarray(cfg.tau_max, dtype=float).tolist()
        self._tau_max_positive = all(t > 0 for t in self._tau_max_list)
        self._tau_min = -self.tau_max
        self.servo = getattr(sc.controller, "servo", None)
        self._pd_servo = self._build_pd_servo()

    def _start_plant(self) -> None:
        # The plant last: what can fail without it has failed by now, and what fails after it
        # closes it (an engine client left open would outlive the run).
        sc, robot, feet = self.sc, self.robot, self.sc.stance.feet
        self.plant: Plant = make_plant(sc.plant.engine, robot, plant_options(sc, robot))
        try:
            self.plant.reset(self.s0)
            if self.welded:
                self.plant.weld_foot(feet)
            self.plant.refresh_contacts()  # so that t = 0 already has its contact points
        except BaseException:
            self.plant.close()
            raise

    def kernel_path(self) -> str:
        """Which per-tick code path produced the run: the controller's (``c`` or ``python``, see
        controller.kernel) and the plant's state conversion, e.g. ``controller=c state=c``."""
        controller = getattr(self.controller, "kernel_name", "python")
        state = getattr(self.plant, "kernel_name", "python")
        return f"controller={controller} state={state}"

    def close(self) -> None:
        self.plant.close()

    # -- one control tick ------------------------------------------------------------------
    def control(self, t: float, s: RobotState, first: bool) -> tuple[Command, Any, float]:
        mq = self.robot.model.compute(s)
        t0 = time.perf_counter()
        if first:
            swing = None
            if len(self.contact_feet) == 1:
                other = "right" if self.contact_feet[0] == "left" else "left"
                swing = mq.feet[other].p
            self.references.reset(t, mq.p_com, s.R_world_base, swing)
            self.controller.reset(t, s, mq)
        cmd = self.controller.step(t, s, mq)
        return cmd, mq, time.perf_counter() - t0

    def actuate(
        self, cmd: Command, s: RobotState | None = None, mq: Any = None
    ) -> np.ndarray | None:
        """Send the command to the plant; returns the torques sent (torque actuation and the PD
        servo of sim/actuator.py), None for the engine's own servo (``rigid_engine``).

        ``s`` (and its ``mq``): the state read at this physics step, if the loop read one; the PD
        servo reads the plant's state itself otherwise."""
        if self.controller.actuation == "torque":
            if cmd.tau is None:
                raise BalancectlError(f"controller {self.controller.type_name} returned no torques")
            tau = np.minimum(np.maximum(cmd.tau, self._tau_min), self.tau_max)  # np.clip, cheaper
            self.plant.apply_torques(tau)
            return tau
        if self.servo is None:
            raise BalancectlError(
                f"controller {self.controller.type_name} actuates by servo but its settings have none"
            )
        if cmd.q_ref is None:
            raise BalancectlError(
                f"controller {self.controller.type_name} returned no joint position references"
            )
        dq_ref = cmd.dq_ref if cmd.dq_ref is not None else np.zeros(self.robot.n)
        pd = self.pd_servo()
        if pd is not None:
            if s is None:
                s, mq = self.plant.read_state(), None
            tau_ff = None
            if pd.gravity_feedforward:
                tau_ff = (mq if mq is not None else self.robot.model.compute(s)).g[6:]
            tau = pd.torques(cmd.q_ref, dq_ref, s.q_j, s.dq_j, tau_ff)
            self.plant.apply_torques(tau)
            return tau
        self.plant.apply_position_servo(
            cmd.q_ref, dq_ref, self.servo.kp, self.servo.kd, self.tau_max
        )
        return None

    def pd_servo(self) -> PDServo | None:
        """The PD joint servo of ``controller.servo`` (type ``pd``); None for the engine's servo
        (``rigid_engine``) and for torque-controlled controllers."""
        return self._pd_servo

    def _build_pd_servo(self) -> PDServo | None:
        servo = self.servo
        if self.controller.actuation == "servo" and servo is not None and servo.type == "pd":
            cfg = self.robot.config
            return pd_servo_from(servo, cfg.gains("servo"), list(cfg.joints), self.tau_max)
        return None

    def apply_pushes(self, t: float) -> None:
        for link, t_start, t_stop, force, point in self.pushes:
            if t_start - 1e-12 <= t < t_stop - 1e-12:
                self.plant.apply_wrench(link, force, point)

    def _scan_python(
        self, s: RobotState, tau: np.ndarray | None, q_d: np.ndarray
    ) -> tuple[bool, float, float]:
        """(finite, max |tau| / tau_max, |q_j - q_d|): the reference of _state_kernel.scan."""
        arrays = [s.p_base, s.v_base, s.omega_base, s.q_j, s.dq_j] + (
            [tau] if tau is not None else []
        )
        # Finite iff each sum is (a sum may also overflow: then the elementwise test decides); on
        # Python floats, as numpy's reductions cost more at this size.
        finite = math.isfinite(sum([sum(a.tolist()) for a in arrays])) or all(
            np.all(np.isfinite(a)) for a in arrays
        )
        ratio = 0.0
        if tau is not None:
            if finite and self._tau_max_positive:
                ratio = max(map(operator.truediv, map(abs, tau.tolist()), self._tau_max_list))
            else:  # NaN (and x / 0) propagate through numpy, not through Python's max
                ratio = float(np.max(np.abs(tau) / self.tau_max))
        d = s.q_j - q_d
        return finite, ratio, math.sqrt(d.dot(d))  # np.linalg.norm(d), without its overhead

    def check_stop(self, s: RobotState, cmd: Command, q_d: np.ndarray) -> tuple[str, str] | None:
        stop = self.sc.stop
        tau = cmd.tau
        scanned = None
        if _state_kernel is not None and self._tau_max_positive:
            arrays = (s.p_base, s.v_base, s.omega_base, s.q_j, s.dq_j)
            try:
                scanned = _state_kernel.scan(arrays, tau, self.tau_max, s.q_j, q_d)
            except (TypeError, ValueError):  # arrays it does not take (not float64): numpy's path
                pass
        if scanned is None or not scanned[0]:  # a non-finite value: numpy's NaN rules decide
            scanned = self._scan_python(s, tau, q_d)
        finite, ratio, err = scanned
        if stop.nonfinite and not finite:
            return "diverged", "a non-finite value in the state or the command"
        if tau is not None and ratio > TORQUE_DIVERGENCE_RATIO:
            return "diverged", (
                f"the controller asks for {ratio:.3g} times a joint's torque limit "
                f"(more than {TORQUE_DIVERGENCE_RATIO:g}x: its output has diverged)"
            )
        if err > stop.max_joint_error:
            return (
                "diverged",
                f"|q_j - q_j^d| = {err:.3f} rad > stop.max_joint_error = {stop.max_joint_error}",
            )
        if not self.welded and s.p_base[2] < stop.min_base_height:
            return (
                "fell",
                f"base height {s.p_base[2]:.3f} m < stop.min_base_height = {stop.min_base_height}",
            )
        if stop.non_foot_contact:
            bad = self.plant.ground_contact_links() - self.allowed_links
            if bad:
                return "fell", f"non-foot link(s) on the ground: {sorted(bad)}"
        return None

    # -- logging ---------------------------------------------------------------------------
    def log_row(
        self,
        s: RobotState,
        mq: Any,
        cmd: Command,
        tau: np.ndarray,
        solve_time: float,
        q_d: np.ndarray,
    ) -> dict[str, Any]:
        row: dict[str, Any] = {
            "state/base_position": s.p_base,
            "state/base_orientation": s.quat_world_base,
            "state/base_linear_velocity": s.v_base,
            "state/base_angular_velocity": s.omega_base,
            "state/joint_positions": s.q_j,
            "state/joint_velocities": s.dq_j,
            "com/position": mq.p_com,
            "com/position_desired": cmd.com_desired
            if cmd.com_desired is not None
            else np.full(3, np.nan),
            "momentum/centroidal": mq.H,
            "momentum/desired": cmd.momentum_desired
            if cmd.momentum_desired is not None
            else np.full(6, np.nan),
            "control/joint_torques": tau,
            "control/joint_positions_desired": q_d,
            "control/solve_time": solve_time,
        }
        for side in self.robot.config.feet:
            cw = self.plant.foot_contact(side)
            p_sole, R_sole = cw.p_sole, cw.R_sole
            row[f"contacts/{side}/wrench"] = cw.wrench
            row[f"contacts/{side}/wrench_desired"] = cmd.wrench_desired.get(
                side, np.full(6, np.nan)
            )
            row[f"contacts/{side}/cop"] = cw.cop
            row[f"contacts/{side}/in_contact"] = cw.in_contact
            # rotations.matrix_to_quat on Python floats (the same bits)
            row[f"contacts/{side}/sole_pose"] = np.array(
                [*p_sole.tolist(), *rows_quat(R_sole.tolist())]
            )
        for key, value in cmd.signals.items():
            row[f"controller/{key}"] = value
        return row


def run(
    loaded: LoadedScenario,
    out: Path | None = None,
    force: bool = False,
    progress: ProgressFn | None = None,
) -> RunResult:
    """Simulate one scenario and write its log. Fall and divergence are results, not errors.

    The log path is claimed (``log/claim.py``) before anything else and until the log is
    closed: a second run on the same path raises ``OutputBusyError``. A failed log write
    (disk full) ends the run with status ``error`` and raises ``LogWriteError`` after the log
    is closed."""
    path = resolve_log_path(loaded, out)
    with OutputClaim(path) as claim:
        return _run_claimed(loaded, path, force, progress, claim)


@dataclass
class _Ending:
    """How a run ends, filled as it goes: its status and reason, the last time stepped [s], and
    the errors raised once the log is closed (a failed write; a scenario refused while running)."""

    status: str = "completed"
    reason: str = ""
    t: float = 0.0
    write_error: LogWriteError | None = None
    bad_input: ScenarioError | None = None  # raised once the log is closed, like write_error


def _run_claimed(
    loaded: LoadedScenario,
    path: Path,
    force: bool,
    progress: ProgressFn | None,
    claim: OutputClaim,
) -> RunResult:
    if path.exists() and not force:
        raise LogExistsError(path)
    # Ctrl-C and SIGTERM are flags from here on: one during the start-up (the plant, the model,
    # the log's header written to run.h5.part and renamed) ends the run before it writes a log
    # or, once the log exists, at its first step; neither lands inside a write (no .part left).
    interrupt = _InterruptFlag()
    sim, writer = _start(loaded, path, claim, interrupt)
    end = _Ending()
    wall0 = time.perf_counter()
    try:
        _step_loop(sim, writer, interrupt, progress, end)
    except KeyboardInterrupt:
        end.status, end.reason = "interrupted", interrupt.reason
    except LogWriteError as exc:
        end.status, end.reason, end.write_error = "error", str(exc), exc
    except ScenarioError as exc:  # the scenario, refused only once running: bad input (exit 2)
        end.status, end.reason, end.bad_input = "error", str(exc), loaded.located(exc)
    except BalancectlError as exc:
        end.status, end.reason = "error", str(exc)
    except Exception as exc:  # the log must still close with a status
        end.status, end.reason = "error", f"{type(exc).__name__}: {exc}"
    finally:
        wall = time.perf_counter() - wall0
        try:
            metrics = _close_log(sim.robot, writer, end, wall)
        finally:
            interrupt.restore()
            sim.close()
    if end.write_error is not None:
        raise end.write_error
    if end.bad_input is not None:
        raise end.bad_input
    return RunResult(path, end.status, end.reason, end.t, wall, metrics, interrupt.signum)


def _start(
    loaded: LoadedScenario, path: Path, claim: OutputClaim, interrupt: _InterruptFlag
) -> tuple[Simulation, LogWriter]:
    """The simulation and its log, opened with Ctrl-C and SIGTERM as flags (``interrupt``); one
    raised during the start-up ends the run here, before any log is written."""
    try:
        sim = Simulation(loaded)
    except BaseException:
        interrupt.restore()
        raise
    if interrupt.raised:  # during the start-up: nothing written yet
        sim.close()
        interrupt.restore()
        if threading.current_thread() is not threading.main_thread():
            # a Dask worker's thread: a KeyboardInterrupt there would end the worker process
            raise BalancectlError(f"{path}: {interrupt.reason} before the log was written")
        raise Terminated if interrupt.signum == signal.SIGTERM else KeyboardInterrupt
    try:
        writer = _open_log(path, loaded, sim, claim)
    except BaseException:
        sim.close()
        interrupt.restore()
        raise
    return sim, writer


def _step_loop(
    sim: Simulation,
    writer: LogWriter,
    interrupt: _InterruptFlag,
    progress: ProgressFn | None,
    end: _Ending,
) -> None:
    """The physics steps: control at the control rate, a log row at the log rate (and at a
    stop), actuation and pushes every step. ``end.t`` follows the time; a stop (fall,
    divergence) sets ``end.status``; Ctrl-C (a flag) raises KeyboardInterrupt between steps."""
    robot, sc = sim.robot, sim.sc
    cmd: Command | None = None
    tau = np.zeros(robot.n)
    solve_time = 0.0
    q_d = robot.config.q_home
    mq = None
    plant, model = sim.plant, robot.model
    steps_per_control, steps_per_log = sim.steps_per_control, sim.steps_per_log
    # the engine's own servo reports its torques after the step; the PD servo's are its own
    engine_servo = sim.controller.actuation == "servo" and sim.pd_servo() is None
    for k in range(sim.n_steps + 1):
        t = end.t = k * sim.dt
        control_tick = k % steps_per_control == 0
        log_tick = k % steps_per_log == 0
        fresh = control_tick or log_tick or cmd is None
        if fresh:
            s = plant.read_state()
        if control_tick or cmd is None:
            cmd, mq, solve_time = sim.control(t, s, first=cmd is None)
            q_d = cmd.q_j_desired if cmd.q_j_desired is not None else q_d
            stop = sim.check_stop(s, cmd, q_d)
        elif log_tick:
            mq = model.compute(s)
            stop = None
        else:
            stop = None
        if log_tick or stop:
            row = sim.log_row(s, mq, cmd, tau, solve_time, q_d)
            writer.append(t, row)
        if stop:
            end.status, end.reason = stop
            return
        if k == sim.n_steps:
            return
        if interrupt.raised:
            raise KeyboardInterrupt
        applied = sim.actuate(cmd, s, mq) if fresh else sim.actuate(cmd)
        tau = applied if applied is not None else tau
        if sim.pushes:
            sim.apply_pushes(t)
        plant.step()
        if engine_servo:
            tau = plant.applied_torques()
        if progress is not None and k % 100 == 0:
            progress(t, float(sc.duration))


def _close_log(robot: Any, writer: LogWriter, end: _Ending, wall: float) -> dict[str, Any]:
    """The summary metrics from the rows as written (read back: the loop pays nothing per row
    for them), then the log closed with ``end``'s status; returns the metrics. Runs with Ctrl-C
    and SIGTERM still flags, so that they cannot land inside these HDF5 reads and writes."""
    metrics: dict[str, Any] = {}
    try:
        try:
            metrics = run_metrics(robot, writer.written, end.status, end.t, wall)
        except LogWriteError as exc:
            # the last rows' flush (written() flushes first) met a full disk: the run ends as
            # one whose block failed in the loop, its metrics from the rows kept
            end.status, end.reason = "error", str(exc)
            end.write_error = end.write_error or exc
            metrics = run_metrics(robot, writer.written, end.status, end.t, wall)
        writer.set_metrics(metrics)
    except Exception as exc:  # a log that cannot be read back still closes with its status
        why = f"the summary metrics failed: {type(exc).__name__}: {exc}"
        if end.status == "completed":
            end.status, end.reason = "error", why
        else:
            end.reason = f"{end.reason}; {why}" if end.reason else why
    writer.close(end.status, end.reason)
    return metrics


def _open_log(path: Path, loaded: LoadedScenario, sim: Simulation, claim: OutputClaim) -> LogWriter:
    """The run's log, its static part written (status ``interrupted`` until the run closes it)."""
    sc, robot = sim.sc, sim.robot
    attrs: dict[str, Any] = {
        "robot": robot.config.name,
        "controller": sc.controller.type,
        "scenario_name": sc.name,
        "dt_sim": sim.dt,
        "dt_control": sim.dt * sim.steps_per_control,
        "seed": int(sc.seed),
        "actuation": sim.controller.actuation,
        "plant_engine": sim.plant.engine,
        # the plant's joint damping: the setting as written, and D per joint [N m s/rad]
        "joint_damping": _damping_setting(sc.plant.joint_damping),
        "joint_damping_values": json.dumps(
            dict(zip(robot.config.joints, sim.plant.joint_damping.tolist(), strict=True))
        ),
        "kernel_path": sim.kernel_path(),
        **_versions(sim.plant),
    }
    pushes = [
        {
            "link": p.link,
            "t_start": p.t_start,
            "duration": p.duration,
            "force": list(p.force),
            "point": list(p.point),
        }
        for p in sc.pushes
    ]
    writer = LogWriter(
        path,
        attrs=attrs,
        joint_names=robot.config.joints,
        foot_names=list(robot.config.feet),
        scenario_resolved_yaml=loaded.resolved_yaml(),
        scenario_source_yaml=loaded.source_yaml,
        urdf=robot.urdf.text,
        pushes=pushes,
        claim=claim,
        signal_specs=controller_signal_specs(sc.controller, list(robot.config.feet)),
        overrides=loaded.overrides,  # the --set texts, kept apart in /provenance
    )
    return writer


def _damping_setting(setting: Any) -> str:
    """plant.joint_damping as the log's root attribute: 'urdf', the number, or the mapping's JSON."""
    if isinstance(setting, str):
        return setting
    return json.dumps(setting) if isinstance(setting, dict) else repr(float(setting))


class _InterruptFlag:
    """Ctrl-C and SIGTERM (``timeout``, a batch scheduler) as a flag checked once per physics
    step, so that neither lands inside an HDF5 write (a KeyboardInterrupt raised in h5py's
    internals can be lost or leave a block half written)."""

    REASONS: dict[int, str] = {
        signal.SIGINT: "interrupted by the user (Ctrl-C)",
        signal.SIGTERM: "terminated by SIGTERM (timeout, a batch scheduler or kill)",
    }

    def __init__(self) -> None:
        self.raised = False
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for signum in self.REASONS:
                self._previous[signum] = signal.signal(signum, self._handler)
        # in another thread (a Dask worker's) the signal reaches the run through stops.stop_runs
        stops.register(self.stop)

    def _handler(self, signum: int, frame: Any) -> None:
        self.stop(signum)

    def stop(self, signum: int) -> None:
        """End the run at its next step as ``signum`` would (any thread)."""
        self.signum = self.signum or signum
        self.raised = True

    @property
    def reason(self) -> str:
        return self.REASONS.get(self.signum or int(signal.SIGINT), self.REASONS[signal.SIGINT])

    def restore(self) -> None:
        stops.unregister()
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}
