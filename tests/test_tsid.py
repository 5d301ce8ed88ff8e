"""The TSID plug-in (plugins/balancectl-tsid): its QP's solution checked against independent
definitions (Pinocchio's RNEA in Pinocchio's own coordinates, the sole's classical acceleration,
the friction pyramid and the sole rectangle, the torque limits), the CoM task's closed loop on the
mock plant, and short runs on both engines, on iCub and TALOS, one foot and two."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from balancectl.controllers import CONTROLLERS, register_controller, unregister_controller
from balancectl.controllers.base import ControlContext
from balancectl.controllers.references import References, Sample
from balancectl.model.robot import load_robot
from balancectl.model.sampling import random_state

ROOT = Path(__file__).resolve().parents[1]
try:
    import balancectl_tsid
except ImportError:  # a checkout where make setup has not installed the plug-in yet
    sys.path.insert(0, str(ROOT / "plugins" / "balancectl-tsid" / "src"))
    import balancectl_tsid

from balancectl_tsid.controller import TsidController  # noqa: E402
from balancectl_tsid.settings import TsidSettings  # noqa: E402

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module", autouse=True)
def tsid_registered():
    """controller.type tsid in the registry (by its entry point once balancectl loads them)."""
    added = "tsid" not in CONTROLLERS
    if added:
        register_controller("tsid", balancectl_tsid.ENTRY)
    yield
    if added:
        unregister_controller("tsid")


def _controller(robot, feet, settings=None):
    ctx = ControlContext(
        robot,
        feet,
        False,
        1e-3,
        References(None),
        settings or TsidSettings(type="tsid"),
    )
    return TsidController(ctx)


@pytest.mark.parametrize(
    ("robot_name", "feet"),
    [("icub", ("left", "right")), ("icub", ("left",)), ("talos", ("left", "right"))],
)
def test_the_qp_solution_meets_the_dynamics_contacts_friction_and_torque_bounds(robot_name, feet):
    """At random states: M dv + h = S^T tau + sum J^T w by Pinocchio's RNEA in its own
    coordinates (w from the corner forces by its own definition); each contact sole's classical
    acceleration (Pinocchio) is the contact task's -K_d v; every corner force in the pyramid of
    friction coefficient mu, the total normal force in [f_min, f_max], the CoP in the sole
    rectangle, |tau| <= tau_max."""
    robot = load_robot(robot_name)
    model, data = robot.model.model, robot.model.model.createData()
    cfg = robot.config
    rng = np.random.default_rng(3)
    for _ in range(3):
        s = random_state(robot, rng, velocity=0.3, spread=0.15)
        mq = robot.model.compute(s)
        ctrl = _controller(robot, feet)
        swing = [k for k in cfg.feet if k not in feet]
        p_swing = mq.feet[swing[0]].p if swing else None
        ctrl.ctx.references.reset(0.0, mq.p_com, s.R_world_base, p_swing)
        ctrl.reset(0.0, s, mq)
        problem = ctrl.build(0.0, s, mq)
        sol = ctrl.solve(problem)
        assert sol.status == 0
        # Pinocchio's coordinates: nu_pin = S nu, a_pin = S dv + S_dot nu
        q, v = robot.model.to_pinocchio(s)
        S = robot.model.selection(s.R_world_base)
        a0 = np.zeros(model.nv)
        a0[:3] = -s.R_world_base.T @ np.cross(s.omega_base, s.v_base)
        a = S @ sol.dv + a0
        tau_pin = pin.rnea(model, data, q, v, a)
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        settings = ctrl.settings
        kp_c, kd_c = settings.gains.omega_contact**2, 2 * settings.gains.omega_contact
        mu = settings.contact.mu
        for i, side in enumerate(feet):
            fid = model.getFrameId(cfg.feet[side].sole_frame)
            R = data.oMf[fid].rotation
            corners = cfg.feet[side].rectangle.corners
            f = sol.f[12 * i : 12 * i + 12].reshape(4, 3)  # sole frame
            F = sum(R @ f_i for f_i in f)
            Mo = sum(
                np.cross(R @ np.array([x, y, 0.0]), R @ f_i)
                for (x, y), f_i in zip(corners, f, strict=True)
            )
            J = pin.computeFrameJacobian(model, data, q, fid, _LWA)
            tau_pin -= J.T @ np.concatenate([F, Mo])
            acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
            vel = pin.getFrameVelocity(model, data, fid, _LWA).vector
            assert np.abs(acc - (-kd_c * vel)).max() < 1e-6 * max(1.0, kp_c)
            assert np.all(np.abs(f[:, :2]) <= mu * f[:, 2:3] + 1e-7)
            fz = f[:, 2].sum()
            assert settings.contact.f_min - 1e-7 <= fz <= settings.contact.f_max + 1e-7
            w_sole = np.concatenate([R.T @ F, R.T @ Mo])
            cop = np.array([-w_sole[4], w_sole[3]]) / w_sole[2]
            r = cfg.feet[side].rectangle
            assert r.x_min - 1e-9 <= cop[0] <= r.x_max + 1e-9
            assert r.y_min - 1e-9 <= cop[1] <= r.y_max + 1e-9
        scale = max(1.0, np.abs(tau_pin).max())
        assert np.abs(tau_pin[:6]).max() < 1e-7 * scale  # the base is unactuated
        assert np.abs(tau_pin[robot.model.idx_v] - sol.tau).max() < 1e-7 * scale
        assert np.all(np.abs(sol.tau) <= cfg.tau_max + 1e-6)


def test_tight_torque_bounds_are_met_and_active():
    """Torque limits of 1e-3 x the robot's, standing at home: every |tau| within them, the
    torque rows in quadprog's active set, the contact forces still in their constraints (the
    robot then falls: dv is free, so the QP stays feasible)."""
    robot = load_robot("icub")
    s = robot.standing_state(robot.config.q_home, support="both")
    mq = robot.model.compute(s)
    settings = TsidSettings(type="tsid", torque_scaling=1e-3)
    ctrl = _controller(robot, ("left", "right"), settings)
    ctrl.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    ctrl.reset(0.0, s, mq)
    cmd = ctrl.step(0.0, s, mq)
    assert cmd.signals["qp_status"] == 0
    assert np.all(np.abs(cmd.signals["tau"]) <= 1e-3 * robot.config.tau_max + 1e-9)
    assert cmd.signals["qp_active"] >= robot.n // 2
    fz = cmd.signals["f_left"][2::3].sum() + cmd.signals["f_right"][2::3].sum()
    assert fz >= 2 * settings.contact.f_min - 1e-9


def test_f_min_above_f_max_is_refused():
    """contact.f_min > contact.f_max: a validation error naming both."""
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="f_min.*f_max"):
        TsidSettings.model_validate({"type": "tsid", "contact": {"f_min": 50, "f_max": 10}})


class _Step:
    """A CoM reference that steps by ``offset`` at t = 0 and holds (not a scenario reference)."""

    def __init__(self, offset):
        self.offset = np.asarray(offset, dtype=float)

    def reset(self, t0, anchor):
        self.anchor = np.array(anchor, dtype=float)

    def __call__(self, t):
        zero = np.zeros(3)
        return Sample(self.anchor + self.offset, zero, zero)


def _second_order_step(t, omega, zeta, y_ss):
    """The step response from rest of ydd + 2 zeta omega yd + omega^2 y = omega^2 y_ss."""
    if abs(zeta - 1.0) < 1e-9:
        return y_ss * (1 - (1 + omega * t) * np.exp(-omega * t))
    if zeta < 1:
        wd = omega * np.sqrt(1 - zeta**2)
        decay = np.exp(-zeta * omega * t)
        return y_ss * (1 - decay * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t)))
    r = np.sqrt(zeta**2 - 1)
    s1, s2 = -omega * (zeta - r), -omega * (zeta + r)
    return y_ss * (1 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2))


@pytest.mark.parametrize(("omega", "zeta"), [(np.sqrt(10.0), 1.0), (5.0, 0.7)])
def test_the_com_loop_has_the_documented_frequency_on_the_mock_plant(omega, zeta):
    """A 5 mm step of the CoM reference along y, two feet welded (the mock plant): the CoM
    response fits a second-order step response with the settings' natural frequency and damping
    ratio (posture at the same frequency, so that the blend of the two tasks keeps it), and with
    the default weights it reaches > 95% of the step."""
    from scipy.optimize import least_squares

    from balancectl.runner import Simulation
    from balancectl.scenario import load_scenario

    sets = [
        "controller.type=tsid",
        "plant.engine=mock",
        f"duration={max(1.2, 6.0 / omega):.2f}",  # (1 + w t) e^(-w t) = 1.7% at w t = 6
        f"controller.gains.omega_com={omega}",
        f"controller.gains.omega_posture={omega}",
        f"controller.gains.zeta_com={zeta}",
        f"controller.gains.zeta_posture={zeta}",
    ]
    sim = Simulation(load_scenario(ROOT / "scenarios" / "stand.yaml", sets))
    step = 0.005  # [m]
    sim.references.com = _Step([0.0, step, 0.0])
    ts, ys, cmd = [], [], None
    try:
        for k in range(sim.n_steps):
            if k % sim.steps_per_control == 0:
                s = sim.plant.read_state()
                cmd, mq, _ = sim.control(k * sim.dt, s, first=cmd is None)
                assert cmd.signals["qp_status"] == 0
                ts.append(k * sim.dt)
                ys.append(mq.p_com[1])
            sim.actuate(cmd)
            sim.plant.step()
    finally:
        sim.close()
    t, y = np.array(ts), np.array(ys) - ys[0]
    fit = least_squares(
        lambda p: _second_order_step(t, *p) - y,
        [2.0, 0.8, step],
        bounds=([0.1, 0.2, 0], [50, 5, 1]),
    )
    w_fit, z_fit, y_ss = fit.x
    assert abs(w_fit / omega - 1) < 0.03, fit.x
    assert abs(z_fit / zeta - 1) < 0.05, fit.x
    assert np.sqrt(np.mean(fit.fun**2)) < 0.01 * step
    assert y_ss > 0.95 * step


def _run(tmp_path, scenario, *sets):
    from balancectl import load_scenario, run
    from balancectl.log import RunLog

    result = run(
        load_scenario(ROOT / "scenarios" / scenario, ["controller.type=tsid", *sets]),
        tmp_path / "run.h5",
    )
    with RunLog(result.path) as log:
        status = np.asarray(log["controller/qp_status"])
        metrics = dict(log.metrics)
        metrics["com_error_end"] = float(np.abs(np.asarray(log["controller/com_error"])[-1]).max())
    metrics["log"] = result.path
    return result.status, metrics, status


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_tsid_stands_and_recovers_a_push_on_both_engines(tmp_path, engine):
    """push_forward.yaml (40 N for 0.1 s on the torso at t = 1 s), 2.5 s: completed, every QP
    solved with its torque bounds, the CoM back within 2 mm of its reference at the end."""
    status, metrics, qp = _run(
        tmp_path, "push_forward.yaml", f"plant.engine={engine}", "duration=2.5"
    )
    assert status == "completed" and not metrics["fell"]
    assert np.all(qp == 0)
    assert metrics["com_error_max"] > 0.005  # the push did move it
    assert metrics["com_error_end"] < 0.002
    if engine == "pybullet":  # its declared figure, found as balancectl plot finds it
        from balancectl.analysis.plots.data import RunData
        from balancectl.log import RunLog

        with RunLog(metrics["log"]) as log:
            run = RunData(log)
            (plot,) = [p for p in run.controller_plots() if p.name == "tsid"]
            assert run.signal("com_error") is not None
            fig = plot.draw if callable(plot.draw) else None
            if fig is None:
                import importlib

                module, name = str(plot.draw).split(":")
                fig = getattr(importlib.import_module(module), name)
            figure = fig(run)
            ax_fz = figure.axes[1]
            assert {line.get_label() for line in ax_fz.lines} == {"left", "right"}
            figure.savefig(tmp_path / "tsid.png")
        assert (tmp_path / "tsid.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("scenario", "sets"),
    [
        ("stand.yaml", ("stance.feet=left",)),
        ("stand.yaml", ("stance.feet=right", "stance.stance_contact=welded")),
        ("talos_stand.yaml", ()),
    ],
)
def test_tsid_one_foot_and_talos_run_short(tmp_path, scenario, sets):
    """One foot on the ground, one foot welded, TALOS on two feet: 1 s,
    completed, every QP solved."""
    status, metrics, qp = _run(tmp_path, scenario, "duration=1", *sets)
    assert status == "completed" and not metrics["fell"]
    assert np.all(qp == 0)


def test_the_benchmark_times_real_tsid_ticks():
    """benchmarks/bench.py tsid_tick_ms times the plug-in's ticks (make bench's business is the
    values): finite, p90 >= median, the QP a part of the tick."""
    from benchmarks import bench

    got = bench.tsid_tick_ms("pybullet", seconds=0.05)
    assert got is not None
    assert 0 < got["median"] <= got["p90"]
    assert 0 < got["qp_median"] < got["median"]
