"""The TSID plug-in (plugins/balancectl-tsid): its QP's solution checked against independent
definitions (Pinocchio's RNEA in Pinocchio's own coordinates, the sole's classical acceleration,
the friction pyramid and the sole rectangle, the torque limits on the torque sent with the damping
compensation), the contact, swing-foot and CoM task residuals with offset references against
Pinocchio, the AM task's matrices against Pinocchio's centroidal momentum by finite differences,
the CoM task's closed loop and steady state on the mock plant, and short runs on both engines, on
iCub and TALOS, one foot and two."""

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


def _controller(robot, feet, settings=None, joint_damping=None):
    ctx = ControlContext(
        robot,
        feet,
        False,
        1e-3,
        References(None),
        settings or TsidSettings(type="tsid"),
        joint_damping,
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


def _pinocchio_at(robot, s, dv):
    """Pinocchio's model and data at the state s with the mixed-coordinate acceleration dv:
    (model, data, q, v, a), kinematics to second order and frame placements computed
    (nu_pin = S nu, a_pin = S dv + S_dot nu)."""
    model = robot.model.model
    data = model.createData()
    q, v = robot.model.to_pinocchio(s)
    a = robot.model.selection(s.R_world_base) @ dv
    a[:3] -= s.R_world_base.T @ np.cross(s.omega_base, s.v_base)
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    return model, data, q, v, a


def _joint_torque_of_qp(robot, s, sol, feet):
    """The actuated rows of RNEA(q, v, a) - sum_k J_k^T w_k (Pinocchio, w_k from the corner
    forces by their definition) and the unactuated rows, which must vanish."""
    model, data, q, v, a = _pinocchio_at(robot, s, sol.dv)
    tau = pin.rnea(model, data, q, v, a)
    for i, side in enumerate(feet):
        fid = model.getFrameId(robot.config.feet[side].sole_frame)
        R = data.oMf[fid].rotation
        f = sol.f[12 * i : 12 * i + 12].reshape(4, 3)
        F = sum(R @ f_i for f_i in f)
        corners = robot.config.feet[side].rectangle.corners
        Mo = sum(
            np.cross(R @ np.array([x, y, 0.0]), R @ f_i)
            for (x, y), f_i in zip(corners, f, strict=True)
        )
        tau -= pin.computeFrameJacobian(model, data, q, fid, _LWA).T @ np.concatenate([F, Mo])
    return tau[robot.model.idx_v], tau[:6]


def test_torque_bounds_hold_for_the_torque_sent_with_damping_compensation():
    """Joint damping compensated (the default) with D qdot_j half the tight limits 0.02 x
    tau_max, at a moving state: the torque step() sends, tau + D qdot_j, is within the limits
    (the bounds active on some joint, where the QP's tau alone is beyond them), and the QP's
    dynamics hold for the torque sent minus the compensation (Pinocchio's RNEA)."""
    robot = load_robot("icub")
    feet = ("left", "right")
    s = random_state(robot, np.random.default_rng(5), velocity=0.3, spread=0.05)
    mq = robot.model.compute(s)
    scaling = 0.02
    limit = scaling * robot.config.tau_max
    dq = np.where(np.abs(s.dq_j) > 1e-3, s.dq_j, 1e-3)
    D = 0.5 * limit / np.abs(dq)  # |D qdot_j| = limit / 2 wherever the joint moves
    settings = TsidSettings(type="tsid", torque_scaling=scaling)
    assert settings.compensate_joint_damping
    ctrl = _controller(robot, feet, settings, joint_damping=D)
    ctrl.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    ctrl.reset(0.0, s, mq)
    sol = ctrl.solve(ctrl.build(0.0, s, mq))
    assert sol.status == 0
    cmd = ctrl.step(0.0, s, mq)
    assert cmd.signals["qp_status"] == 0
    sent = cmd.tau
    assert np.all(np.abs(sent) <= limit + 1e-9)
    assert np.any(np.abs(np.abs(sent) - limit) < 1e-7 * limit)  # a bound is active
    assert np.any(np.abs(cmd.signals["tau"]) > limit * (1 + 1e-3))  # the shift mattered
    tau_a, tau_u = _joint_torque_of_qp(robot, s, sol, feet)
    scale = max(1.0, np.abs(tau_a).max())
    assert np.abs(tau_u).max() < 1e-7 * scale
    assert np.abs(tau_a - (sent - D * s.dq_j)).max() < 1e-7 * scale


@pytest.mark.parametrize("feet", [("left",), ("left", "right")])
def test_task_residuals_with_offset_references_match_pinocchio(feet):
    """References away from the state, so that every position term acts: each contact sole's
    reference pose offset by 2 cm and 0.05 rad, the swing sole's position by 3 cm and its held
    orientation by 0.05 rad, the CoM reference by 2 cm. Independently of the controller's
    quantities (Pinocchio's frame placement, velocity and classical acceleration, LOCAL_WORLD_
    ALIGNED, and its CoM acceleration, at the solved dv): each contact sole's acceleration is
    -K_p e - K_d v with e = [p - p^0; log3(R R^0^T)] (a hard constraint, and K_p e not small), and
    the swing-foot and CoM tasks' residuals a - a^* (a^* = -K_p e - K_d v, the references at rest)
    are the controller's own (J dv + Jdot v - a^*) with the same a^*."""
    robot = load_robot("icub")
    cfg = robot.config
    swing = [k for k in cfg.feet if k not in feet]
    rng = np.random.default_rng(11)
    s = random_state(robot, rng, velocity=0.3, spread=0.1)
    mq = robot.model.compute(s)
    ctrl = _controller(robot, feet)
    g = ctrl.settings.gains
    dc = np.array([0.02, -0.01, 0.01])
    p_swing = mq.feet[swing[0]].p + np.array([0.0, 0.03, 0.02]) if swing else None
    ctrl.ctx.references.reset(0.0, mq.p_com + dc, s.R_world_base, p_swing)
    ctrl.reset(0.0, s, mq)
    refs = {}
    for side in cfg.feet:
        p0, R0 = ctrl.sole_ref[side]
        dp = np.array([0.02, -0.02, 0.01]) if side in feet else np.zeros(3)
        refs[side] = (p0 + dp, R0 @ pin.exp3(np.array([0.05, -0.03, 0.04])))
    ctrl.sole_ref = refs
    problem = ctrl.build(0.0, s, mq)
    sol = ctrl.solve(problem)
    assert sol.status == 0
    model, data, q, v, a = _pinocchio_at(robot, s, sol.dv)

    def sole(side):
        fid = model.getFrameId(cfg.feet[side].sole_frame)
        M = data.oMf[fid]
        vel = pin.getFrameVelocity(model, data, fid, _LWA).vector
        acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector
        return M.translation, M.rotation, vel, acc

    kp_c, kd_c = g.omega_contact**2, 2 * g.zeta_contact * g.omega_contact
    for side in feet:
        p, R, vel, acc = sole(side)
        p0, R0 = refs[side]
        e = np.concatenate([p - p0, pin.log3(R @ R0.T)])
        assert np.abs(kp_c * e).max() > 0.1  # [m/s^2]: the position term is exercised
        assert np.abs(acc - (-kp_c * e - kd_c * vel)).max() < 1e-6 * kp_c
    kp_f, kd_f = g.omega_foot**2, 2 * g.zeta_foot * g.omega_foot
    for side in swing:
        p, R, vel, acc = sole(side)
        e = np.concatenate([p - p_swing, pin.log3(R @ refs[side][1].T)])
        a_star = -kp_f * e - kd_f * vel
        foot = mq.feet[side]
        ours = foot.J @ sol.dv + foot.Jdot_nu - problem.a_foot_star[side]
        assert np.abs(problem.a_foot_star[side] - a_star).max() < 1e-9 * kp_f
        assert np.abs(ours - (acc - a_star)).max() < 1e-6 * kp_f
    pin.centerOfMass(model, data, q, v, a)
    kp, kd = g.omega_com**2, 2 * g.zeta_com * g.omega_com
    a_star = -kp * (data.com[0] - (mq.p_com + dc)) - kd * data.vcom[0]
    ours = mq.J_com @ sol.dv + mq.Jdot_nu_com - problem.a_com_star
    assert np.abs(problem.a_com_star - a_star).max() < 1e-9 * kp
    assert np.abs(ours - (data.acom[0] - a_star)).max() < 1e-6 * kp


def test_the_am_task_matrices_are_pinocchio_centroidal_momentum():
    """A_w nu and A_w dv + Adot_w nu (the AM task's rows of mq.A and mq.Adot_nu) against
    Pinocchio's centroidal angular momentum L (pin.computeCentroidalMomentum, about the CoM,
    world axes) at (q, v) and by a central difference along q(t) = q + (v t + a t^2 / 2),
    v(t) = v + a t (a: Pinocchio's acceleration of a random dv)."""
    robot = load_robot("talos")
    rng = np.random.default_rng(7)
    model = robot.model.model
    data = model.createData()
    for _ in range(3):
        s = random_state(robot, rng, velocity=0.5, spread=0.2)
        mq = robot.model.compute(s)
        A_w, Adot_nu = mq.A[3:6], mq.Adot_nu[3:6]
        dv = rng.normal(size=6 + robot.n)
        _, _, q, v, a = _pinocchio_at(robot, s, dv)

        def L(t, q=q, v=v, a=a):
            qt = pin.integrate(model, q, v * t + 0.5 * a * t * t)
            return pin.computeCentroidalMomentum(model, data, qt, v + a * t).angular.copy()

        L0 = L(0.0)
        assert np.abs(A_w @ s.nu - L0).max() < 1e-9 * max(1.0, np.abs(L0).max())
        h = 1e-5
        dL = (L(h) - L(-h)) / (2 * h)
        scale = max(1.0, np.abs(dL).max())
        assert np.abs(A_w @ dv + Adot_nu - dL).max() < 1e-6 * scale


def test_a_hessian_not_positive_definite_is_its_own_status_and_bad_feet_name_the_key():
    """quadprog's "matrix G is not positive definite" is qp_status 3 (QP_NOT_POSITIVE_DEFINITE,
    the previous torque held), not the infeasible path; contact feet the robot lacks raise
    TsidSetupError naming stance.feet and the robot's feet."""
    from balancectl_tsid.controller import QP_NOT_POSITIVE_DEFINITE, TsidSetupError

    robot = load_robot("icub")
    s = robot.standing_state(robot.config.q_home, support="both")
    mq = robot.model.compute(s)
    ctrl = _controller(robot, ("left", "right"))
    ctrl.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    ctrl.reset(0.0, s, mq)
    problem = ctrl.build(0.0, s, mq)
    problem.H[0, 0] = -1.0
    sol = ctrl.solve(problem)
    assert sol.status == QP_NOT_POSITIVE_DEFINITE == 3
    assert np.array_equal(sol.tau, ctrl.tau_last)
    with pytest.raises(TsidSetupError, match=r"stance\.feet.*\['left', 'right'\]"):
        _controller(robot, ("middle",))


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


def _static_com_fraction(robot, mq, w_com, w_posture, step):
    """The CoM task's steady state, independently of the QP: with the CoM and posture tasks at
    one frequency (K_p alike) and both feet held, the closed loop rests where dv = 0 is the cost's
    optimum, i.e. at the joint displacement dq = N z (N the null space of the stacked sole
    Jacobians) that minimises w_com |J_com dq - step|^2 + w_posture |dq_j|^2 (first order in the
    step); returns J_com dq along the step / |step|."""
    from scipy.linalg import null_space

    N = null_space(np.vstack([mq.feet[k].J for k in ("left", "right")]))
    A = np.vstack([np.sqrt(w_com) * mq.J_com @ N, np.sqrt(w_posture) * N[6:]])
    b = np.concatenate([step, np.zeros(robot.n)])
    z = np.linalg.lstsq(A, b, rcond=None)[0]
    return float(mq.J_com[1] @ N @ z / step[1])


@pytest.mark.parametrize(
    ("omega", "zeta", "w_posture", "documented"),
    [(np.sqrt(10.0), 1.0, None, 0.97), (5.0, 0.7, None, 0.97), (np.sqrt(10.0), 1.0, 0.1, 0.30)],
)
def test_the_com_loop_has_the_documented_frequency_on_the_mock_plant(
    omega, zeta, w_posture, documented
):
    """A 5 mm step of the CoM reference along y, two feet welded (the mock plant): the CoM
    response fits a second-order step response with the settings' natural frequency and damping
    ratio (posture at the same frequency, so that the blend of the two tasks keeps it); its final
    value is the static blend of the CoM and posture tasks (:func:`_static_com_fraction`) within
    1% of the step, and the fraction settings.py's weights.posture and docs/own_controller.md
    state (97% at the default posture weight 1e-3, 30% at TSID demo's 0.1) within 1%."""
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
    if w_posture is not None:
        sets.append(f"controller.weights.posture={w_posture}")
    sim = Simulation(load_scenario(ROOT / "scenarios" / "stand.yaml", sets))
    step = 0.005  # [m]
    sim.references.com = _Step([0.0, step, 0.0])
    ts, ys, cmd, mq0 = [], [], None, None
    try:
        weights = sim.controller.settings.weights
        for k in range(sim.n_steps):
            if k % sim.steps_per_control == 0:
                s = sim.plant.read_state()
                cmd, mq, _ = sim.control(k * sim.dt, s, first=cmd is None)
                mq0 = mq if mq0 is None else mq0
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
    expected = _static_com_fraction(
        sim.robot, mq0, weights.com, weights.posture, np.array([0.0, step, 0.0])
    )
    assert abs(y_ss / step - expected) < 0.01, (y_ss / step, expected)
    assert abs(y_ss / step - documented) < 0.01, y_ss / step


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


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_the_acceptance_command_stands_10_s(tmp_path, engine):
    """Issue 25's command as a user types it: ``balancectl run scenarios/stand.yaml --set
    controller.type=tsid`` for 10 s, found through the plug-in's entry point (the package
    installed, as make setup installs it): completed, every QP solved with its bounds, the CoM
    within 1 mm of its reference over the last 5 s."""
    import subprocess
    import sys

    from balancectl.log import RunLog

    out = tmp_path / "run.h5"
    done = subprocess.run(
        [sys.executable, "-m", "balancectl.cli", "run", str(ROOT / "scenarios" / "stand.yaml"),
         "--set", "controller.type=tsid", "--set", "duration=10",
         "--set", f"plant.engine={engine}", "--out", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    with RunLog(out) as log:
        assert log.status == "completed" and log.attrs["controller"] == "tsid"
        assert log.time[-1] > 9.99
        assert np.all(np.asarray(log["controller/qp_status"]) == 0)
        late = log.time > 5.0
        assert np.abs(np.asarray(log["controller/com_error"])[late]).max() < 1e-3
