"""The RAM/V controller of Kanamiya 2018 (balancectl/controllers/ramv.py): the priority structure of
eq. (15), the signs of the RAV inputs (eqs. 19-22), and closed-loop runs in PyBullet through the
stiff joint servo (quiet standing 30 s, RAV modes, single stance, foot roll)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from balancectl.controllers import controller_settings
from balancectl.controllers.base import ControlContext
from balancectl.controllers.quasi_velocity import (
    contact_maps,
    coupling_angular_velocity_jacobian,
    mobility_maps,
)
from balancectl.controllers.ramv import (
    RamvController,
    filtered_pinv,
    joint_limit_gradient,
    resolve_joint_rates,
    sole_tilt,
)
from balancectl.controllers.references import References
from balancectl.log import RunLog
from balancectl.model.rotations import exp_so3, matrix_to_quat, quat_to_matrix
from balancectl.model.state import RobotState
from balancectl.runner import run
from balancectl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
DAMPING = 1e-4
# The closed-loop tests of the law's own properties (eq. 4 held, each RAV mode's conserved
# quantity, the swing task) run on PyBullet's rigid servo, which realises the commanded joint
# rates (balancectl/sim/actuator.py); the PD servo's results are the demo's and the README's.
RIGID = "controller.servo.type=rigid_engine"


def near_standing_state(icub, rng, spread=0.1, velocity=0.5) -> RobotState:
    """The home posture perturbed by +-spread rad, standing on both feet, random velocity."""
    q = icub.config.q_home + rng.uniform(-spread, spread, icub.n)
    s = icub.standing_state(q)
    nu = rng.normal(size=6 + icub.n) * velocity
    return s.with_velocity(nu)


def controller(icub, rav="reaction_null_space", feet=("left", "right"), refs=None):
    ctx = ControlContext(
        icub,
        tuple(feet),
        False,
        1e-3,
        References(refs or {}),
        controller_settings(icub, {"type": "ramv", "rav": rav, "damping": DAMPING}),
    )
    return RamvController(ctx)


# -- the law -----------------------------------------------------------------------------------
@pytest.mark.parametrize("stance", ["double", "single"])
def test_contact_constraint_holds_whatever_the_lower_levels_ask(icub, rng, stance):
    """Priority of eq. (15): the full theta_dot satisfies C_c^T V_M^ref + J_c theta_dot = 0 to 1e-9
    for random CRB references and arbitrary (random, large) swing, RAV and null-space inputs; and
    the swing task (single stance) and the RAV level (double stance), feasible here, are met to
    1e-9 exactly, whatever theta_dot_u asks."""
    feet = ("left", "right") if stance == "double" else ("left",)
    for _ in range(5):
        s = near_standing_state(icub, rng)
        mq = icub.model.compute(s)
        contact = contact_maps(mq, feet)
        J_omega = coupling_angular_velocity_jacobian(mq)
        mobility = mobility_maps(mq, ("right",)) if stance == "single" else None
        V_ref = rng.normal(size=6)
        V_bar = rng.normal(size=6) * 3 if mobility is not None else None
        dw_ref = rng.normal(size=3) * 3
        theta_u = rng.normal(size=icub.n) * 10
        r = resolve_joint_rates(contact, V_ref, J_omega, DAMPING, mobility, V_bar, dw_ref, theta_u)
        assert not r.filtered_c
        assert np.abs(contact.C.T @ V_ref + contact.J @ r.total).max() < 1e-9
        if mobility is not None:
            assert np.abs(mobility.C.T @ V_ref + mobility.J @ r.total - V_bar).max() < 1e-9
        else:
            assert np.abs(J_omega @ r.total - dw_ref).max() < 1e-9
        # the null-space level moves nothing above it
        assert np.abs(contact.J @ r.n).max() < 1e-9
        assert np.abs(J_omega @ r.n).max() < 1e-9


def test_filtered_pinv_is_exact_above_the_threshold_and_bounded_below(rng):
    """J^+ = V diag(sigma / max(sigma^2, delta)) U^T: the exact pseudo-inverse when every
    sigma >= sqrt(delta); with a small singular value, the SVD filter formula, gain <= 1/sqrt(delta);
    the row projector is exact in both cases."""
    J = rng.normal(size=(6, 10))
    exact = np.linalg.pinv(J)
    f = filtered_pinv(J, DAMPING)
    assert not f.filtered and np.abs(f.pinv - exact).max() < 1e-10
    assert np.abs(f.row_projector - exact @ J).max() < 1e-10
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    s[-1] = 1e-3  # below sqrt(delta) = 1e-2
    J2 = (U * s) @ Vt
    f2 = filtered_pinv(J2, DAMPING)
    assert f2.filtered
    assert np.abs(f2.pinv - (Vt.T * (s / np.maximum(s * s, DAMPING))) @ U.T).max() < 1e-9
    assert np.linalg.norm(f2.pinv, 2) <= 1 / np.sqrt(DAMPING) + 1e-9
    assert np.abs(f2.row_projector - np.linalg.pinv(J2) @ J2).max() < 1e-9


def test_joint_limit_gradient_acts_only_near_the_limits():
    """grad U is zero in the inner 80% of each range and points towards the nearer limit outside
    it (so theta_dot_u = -k grad U moves the joint away from that limit)."""
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    g = joint_limit_gradient(np.array([0.0, 0.9, -0.95]), lo, hi)
    assert g[0] == 0.0
    assert g[1] == pytest.approx(0.1) and g[2] == pytest.approx(-0.15)


def test_sole_tilt_is_desired_minus_actual():
    """e_oF = log(R^des R^T) with R^des the levelled sole: a sole pitched toes-down by +4 deg about
    +y (a toe roll, heel up) has e_oF = -4 deg about y; a flat sole has none, whatever its yaw."""
    R = exp_so3(np.array([0.0, np.radians(4.0), 0.0]))
    assert np.allclose(sole_tilt(R), [0.0, -np.radians(4.0), 0.0], atol=1e-12)
    assert np.abs(sole_tilt(exp_so3(np.array([0.0, 0.0, 1.0])))).max() == 0.0


def test_zero_angular_momentum_needs_the_minus_sign_missing_from_eq_19(icub):
    """With the contacts holding (omega_B = omega_B^ref), omega_C = omega_B^ref + J_omega theta_dot.
    Eq. (19) with Delta omega^ref = -omega_B^ref gives omega_C = 0 (to 1e-9); the printed
    Delta omega^ref = +omega_B^ref doubles it instead."""
    s = icub.standing_state()
    mq = icub.model.compute(s)
    contact = contact_maps(mq, ("left", "right"))
    J_omega = coupling_angular_velocity_jacobian(mq)
    V_ref = np.array([0.0, 0.02, 0.0, 0.05, -0.1, 0.3])
    w_B = V_ref[3:]
    for sign, expected in ((-1.0, np.zeros(3)), (1.0, 2 * w_B)):
        r = resolve_joint_rates(contact, V_ref, J_omega, DAMPING, delta_omega_ref=sign * w_B)
        assert np.abs(w_B + J_omega @ r.total - expected).max() < 1e-9


def test_rav_inputs_of_the_modes(icub):
    """Delta omega^ref per mode: eq. (19) -omega_B^ref, eq. (20) 0, eq. (21) -K_oB e_oB (or -K_rav
    e_oB when the scenario sets k_rav), eq. (22) -K_oF e_oF, off: none."""
    w, e_oB, e_oF = (
        np.array([0.1, 0.2, 0.3]),
        np.array([0.01, -0.02, 0.0]),
        np.array([0.0, 0.03, 0]),
    )
    g = icub.config.gains("ramv")
    assert np.allclose(controller(icub, "zero_angular_momentum").delta_omega_ref(w, e_oB, e_oF), -w)
    assert np.allclose(controller(icub, "reaction_null_space").delta_omega_ref(w, e_oB, e_oF), 0)
    c = controller(icub, "roll_noncollocated")
    assert np.allclose(c.delta_omega_ref(w, e_oB, e_oF), -g["k_ob"] * e_oB)
    c.gains = c.gains.__class__(**{**c.gains.__dict__, "k_rav": np.full(3, 30.0)})
    assert np.allclose(c.delta_omega_ref(w, e_oB, e_oF), -30.0 * e_oB)
    c = controller(icub, "roll_collocated")
    assert np.allclose(c.delta_omega_ref(w, e_oB, e_oF), -g["k_of"] * e_oF)
    assert controller(icub, "off").delta_omega_ref(w, e_oB, e_oF) is None


def test_switched_collocated_input_is_eq_22_while_tilted_and_eq_19_when_flat(icub):
    """roll_collocated_switched: -K_oF e_oF while the stance tilt |e_oF| exceeds RAV_SWITCH_DEG
    (0.5 deg), -omega_B^ref (eq. 19) below it."""
    from balancectl.controllers.ramv import RAV_SWITCH_DEG

    g = icub.config.gains("ramv")
    c = controller(icub, "roll_collocated_switched")
    w, e_oB = np.array([0.1, 0.2, 0.3]), np.array([0.01, -0.02, 0.0])
    tilted = np.array([0.0, -np.radians(RAV_SWITCH_DEG) * 1.01, 0.0])
    flat = np.array([np.radians(RAV_SWITCH_DEG) * 0.7, 0.0, 0.0])
    assert np.allclose(c.delta_omega_ref(w, e_oB, tilted), -g["k_of"] * tilted)
    assert np.allclose(c.delta_omega_ref(w, e_oB, flat), -w)


def test_switched_collocated_input_reaches_the_law_of_a_double_stance_tick(icub):
    """The tick itself (evaluate, whatever path serves it) applies roll_collocated_switched: on both
    toe edges at 4 deg, Delta omega^ref = -K_oF e_oF of the stance soles, and the RAV level is on
    (a path that did not know the mode would leave it off: Delta omega^ref NaN)."""
    from balancectl.sim.initial import initial_state

    sc = load_scenario(SCENARIOS / "ramv_foot_roll_at_rest.yaml").scenario
    s = initial_state(icub, sc)
    mq = icub.model.compute(s)
    c = controller(icub, "roll_collocated_switched")
    c.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    c.reset(0.0, s, mq)
    terms = c.evaluate(0.0, s, mq)
    g = icub.config.gains("ramv")
    assert np.all(np.isfinite(terms.delta_omega_ref))
    assert np.allclose(terms.delta_omega_ref, -g["k_of"] * terms.e_oF_stance)
    assert np.abs(terms.rates.am).max() > 0


def test_servo_targets_integrate_the_joint_rates(icub):
    """q_ref(k+1) = q_ref(k) + theta_dot dt from the measured q at reset; dq_ref = theta_dot; the
    signals have the same keys every tick."""
    refs = {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.02, "frequency": 0.5}}
    c = controller(icub, "zero_angular_momentum", refs=refs)
    s = icub.standing_state()
    mq = icub.model.compute(s)
    c.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    c.reset(0.0, s, mq)
    q = s.q_j.copy()
    keys = None
    for k in range(3):
        cmd = c.step(k * 1e-3, s, mq)
        q = q + cmd.dq_ref * 1e-3
        assert np.abs(cmd.q_ref - q).max() < 1e-15
        assert np.abs(cmd.dq_ref).max() > 0
        keys = keys or set(cmd.signals)
        assert set(cmd.signals) == keys


# -- closed loop in PyBullet -------------------------------------------------------------------
def _run(tmp_path_factory, scenario, sets, name):
    out = tmp_path_factory.mktemp(name)
    result = run(load_scenario(SCENARIOS / scenario, sets), out)
    return result, RunLog(result.path)


def _rms(x):
    return float(np.sqrt(np.mean(np.sum(x * x, axis=1))))


def _sole_tilt_deg(log, side):
    z = np.array([quat_to_matrix(q)[:, 2] for q in log[f"contacts/{side}/sole_pose"][:, 3:]])
    return np.degrees(np.arccos(np.clip(z[:, 2], -1.0, 1.0)))


@pytest.mark.slow
def test_quiet_standing_30_s_errors_converge_and_contacts_hold(tmp_path_factory):
    """scenarios/ramv_stand.yaml (30 s, stiff servo): the run completes, both feet are in contact at
    every logged tick, the CoM error and the base-orientation error of eqs. (11)-(12) fall below
    0.5 mm and 0.05 deg after 2 s and stay there, and eq. (4) holds to 1e-9 at every tick."""
    result, log = _run(tmp_path_factory, "ramv_stand.yaml", ["log.rate=50", RIGID], "stand")
    assert result.status == "completed", result.reason
    assert log.time[-1] == pytest.approx(30.0)
    for side in ("left", "right"):
        assert log[f"contacts/{side}/in_contact"].all()
    late = log.time > 2.0
    assert np.abs(log["controller/e_pC"][late]).max() < 5e-4
    assert np.degrees(np.abs(log["controller/e_oB"][late]).max()) < 0.05
    assert log["controller/contact_residual"].max() < 1e-9


@pytest.fixture(scope="module")
def rav_mode_logs(tmp_path_factory):
    sets = ["duration=3", "log.rate=100", RIGID]
    return {
        mode: _run(tmp_path_factory, "ramv_rav_modes.yaml", [*sets, f"controller.rav={mode}"], mode)
        for mode in ("zero_angular_momentum", "reaction_null_space")
    }


@pytest.mark.slow
def test_each_rav_mode_beats_the_other_on_its_own_quantity_by_20(rav_mode_logs):
    """scenarios/ramv_rav_modes.yaml (CoM sway + base yaw sine), 3 s: eq. (19) keeps the centroidal
    angular momentum l_C near zero, eq. (20) the coupling angular momentum H_C theta_dot; each mode's
    RMS of its own quantity (after 1 s) is at least 20x smaller than the other mode's."""
    rms = {}
    for mode, (result, log) in rav_mode_logs.items():
        assert result.status == "completed", (mode, result.reason)
        late = log.time > 1.0
        rms[mode] = (
            _rms(log["momentum/centroidal"][late, 3:]),
            _rms(log["controller/l_coupling"][late]),
        )
    zam, rns = rms["zero_angular_momentum"], rms["reaction_null_space"]
    assert rns[0] > 20 * zam[0]  # l_C
    assert zam[1] > 20 * rns[1]  # coupling angular momentum


@pytest.mark.slow
def test_single_stance_swing_and_com_errors_converge_stance_foot_flat(tmp_path_factory):
    """scenarios/ramv_single_stance.yaml: on the left foot, the swing foot raised 5 cm over 2 s
    (eq. 14); the run completes, the swing-foot position error is below 1 mm and the CoM error
    below 1 mm from 2.5 s on, and the stance sole stays in contact and flat (tilt < 0.2 deg)."""
    result, log = _run(
        tmp_path_factory, "ramv_single_stance.yaml", ["duration=3.5", RIGID], "single"
    )
    assert result.status == "completed", result.reason
    late = log.time > 2.5
    assert np.abs(log["controller/E_SW"][late, :3]).max() < 1e-3
    assert np.abs(log["controller/e_pC"][late]).max() < 1e-3
    assert log["contacts/left/in_contact"].all()
    assert _sole_tilt_deg(log, "left").max() < 0.2


@pytest.mark.slow
@pytest.mark.parametrize("feedforward", [False, True])
def test_single_stance_through_the_pd_servo_diverges(tmp_path_factory, feedforward):
    """A finding, not the paper's claim: the same scenario through the default PD joint servo
    (iCub's position gains, models/icub.yaml defaults.servo) leaves the joints more than
    stop.max_joint_error from q_j^d before 3 s, with or without the servo's gravity
    feed-forward, where the ideal servo above converges. A fix of the controller or of the servo
    shows here first."""
    result, log = _run(
        tmp_path_factory,
        "ramv_single_stance.yaml",
        ["duration=3", f"controller.servo.gravity_feedforward={str(feedforward).lower()}"],
        f"single_pd_{feedforward}",
    )
    assert result.status == "diverged", result.reason
    assert 1.0 < log.time[-1] < 3.0


@pytest.fixture(scope="module")
def single_roll_logs(tmp_path_factory):
    sets = ["duration=3", RIGID]
    return {
        mode: _run(
            tmp_path_factory,
            "ramv_foot_roll_single_at_rest.yaml",
            [*sets, f"controller.rav='{mode}'"],
            mode,
        )
        for mode in ("off", "roll_collocated")
    }


@pytest.mark.slow
def test_single_stance_foot_roll_persists_without_rav_and_is_recovered_collocated(
    single_roll_logs,
):
    """scenarios/ramv_foot_roll_single_at_rest.yaml (left foot rolled 3 deg onto its toe edge, at
    rest), rigid engine servo, 3 s: with
    rav = off the foot keeps rocking (tilt above 1 deg again after 2 s); with eq. (22)
    (roll_collocated, K_oF of models/icub.yaml) the sole is flat (tilt < 0.1 deg) from 2 s on and
    the robot stands (run completed, base height kept)."""
    off, off_log = single_roll_logs["off"]
    col, col_log = single_roll_logs["roll_collocated"]
    assert col.status == "completed", col.reason
    late_off = off_log.time > 2.0
    assert off.status != "completed" or _sole_tilt_deg(off_log, "left")[late_off].max() > 1.0
    late = col_log.time > 2.0
    assert _sole_tilt_deg(col_log, "left")[late].max() < 0.1
    z = col_log["state/base_position"][:, 2]
    assert z[late].min() > z[0] - 0.02


def test_reference_anti_windup_clamps_to_range_and_tracking_error(icub):
    """q_ref(k+1) = q_ref(k) + theta_dot dt, then clamped into [q_lo + m, q_hi - m] (dq_ref 0 on
    those joints) and into q +- e_max (dq_ref kept); off: the raw integral, as before."""
    c = controller(icub)
    c.q_ref = icub.config.q_home.copy()
    m, e = np.radians(1.0), np.radians(10.0)
    theta = np.zeros(icub.n)
    i_hi, i_err = icub.config.joint_index("l_knee"), icub.config.joint_index("torso_yaw")
    theta[i_hi] = 1e3  # drives the knee reference past its upper limit (0 rad) in one tick
    theta[i_err] = 1.0
    q = icub.config.q_home.copy()
    q[i_err] -= np.radians(9.99)  # the yaw reference is 9.99 deg ahead, + 1 mrad this tick
    q[i_hi] = c.q_upper[i_hi] - np.radians(0.5)  # the knee 0.5 deg from its limit
    q_ref, dq_ref, clamped = c.integrate_reference(theta, q)
    assert q_ref[i_hi] == pytest.approx(c.q_upper[i_hi] - m, abs=1e-15) and dq_ref[i_hi] == 0.0
    assert q_ref[i_err] == pytest.approx(q[i_err] + e, abs=1e-15) and dq_ref[i_err] == 1.0
    free = np.ones(icub.n, bool)
    free[[i_hi, i_err]] = False
    assert np.all(q_ref[free] == c.q_ref[free]) and not clamped[free].any()
    assert clamped[i_hi] == clamped[i_err] == 1.0
    c.anti_windup = False
    raw, dq, _ = c.integrate_reference(theta, q)
    assert np.array_equal(raw, c.q_ref + theta * 1e-3) and dq is theta


def test_eq_21_is_eq_19_under_a_constant_base_reference(tmp_path):
    """With omega_B^des = 0 (a constant base reference), eq. (19), Delta omega^ref = -omega_B^ref =
    -(0 + K_oB e_oB), and eq. (21), -K_oB e_oB, are the same numbers: the two closed-loop runs of
    the falling foot roll (0.15 s, PD servo) are bit-identical in every logged state and command."""
    logs = {}
    for mode in ("zero_angular_momentum", "roll_noncollocated"):
        sets = ["duration=0.15", f"controller.rav={mode}"]
        result = run(load_scenario(SCENARIOS / "ramv_foot_roll.yaml", sets), tmp_path / mode)
        logs[mode] = RunLog(result.path)
    a, b = logs.values()
    keys = [
        "state/joint_positions",
        "state/base_position",
        "state/base_orientation",
        "control/joint_torques",
        "controller/delta_omega_ref",
        "controller/q_ref",
    ]
    for key in keys:
        assert np.array_equal(a[key], b[key]), key
    assert np.abs(a["controller/delta_omega_ref"]).max() > 0.1  # a real RAV input, not zeros


@pytest.mark.slow
def test_falling_foot_roll_falls_without_the_rav_term(tmp_path):
    """scenarios/ramv_foot_roll.yaml (4 deg onto both toe edges, rolling on at 20 deg/s), PD
    servo, rav = off (eq. 13, no theta_dot^am): the robot falls (status fell) within 2 s, as
    Sec. 7 says of a roll under way."""
    result = run(
        load_scenario(SCENARIOS / "ramv_foot_roll.yaml", ["duration=2", "controller.rav=off"]),
        tmp_path / "off",
    )
    assert result.status == "fell", result.reason


def test_foot_yaw_adds_the_stance_soles_yaw_error_to_eq_22(icub):
    """controller.foot_yaw: e_oF gains a z part, the stance soles' yaw at reset minus now (the
    paper is silent on yaw): the robot turned by +0.1 rad about z has e_oF_z = -0.1 and so
    Delta omega^ref_z = +K_oF 0.1; without it e_oF is the tilt only (z = 0)."""
    s0 = icub.standing_state()
    R = exp_so3(np.array([0.0, 0.0, 0.1]))
    s1 = RobotState(
        R @ s0.p_base,
        matrix_to_quat(R @ s0.R_world_base),
        s0.q_j,
        s0.v_base,
        s0.omega_base,
        s0.dq_j,
    )
    for yaw in (True, False):
        c = controller(icub, "roll_collocated")
        c.foot_yaw = yaw
        mq0 = icub.model.compute(s0)
        c.ctx.references.reset(0.0, mq0.p_com, s0.R_world_base)
        c.reset(0.0, s0, mq0)
        terms = c.evaluate(0.0, s1, icub.model.compute(s1))
        expected = -0.1 if yaw else 0.0
        assert terms.e_oF_stance[2] == pytest.approx(expected, abs=1e-12)
        assert terms.delta_omega_ref[2] == pytest.approx(-c.gains.k_of[2] * expected, abs=1e-12)
