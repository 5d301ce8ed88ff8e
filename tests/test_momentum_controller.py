"""The momentum-based controllers of Nava et al. 2016 (balancectl/controllers/momentum.py): the
Lemma 1 coordinates they work in, eqs. (11), (13), (15) against direct evaluations, the closed loop
in PyBullet, and what the runner relies on (gains, signals)."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.analysis.linearize import WeldedClosedLoop
from balancectl.controllers import controller_class, controller_settings
from balancectl.controllers.base import ControlContext
from balancectl.controllers.momentum import MomentumController, bar_quantities, lambda_and_pinv
from balancectl.controllers.references import References
from balancectl.controllers.wrench_qp import QPStatus
from balancectl.errors import ScenarioError
from balancectl.model.sampling import random_state

SIGNALS = {
    "H_tilde",
    "I_H",
    "Hdot_star",
    "Hdot_residual",
    "tau_0",
    "qp_status",
    "qp_solve_time",
    "tau_saturated",
}


def _controller(robot, feet, welded, variant, state, gains=None, **options):
    refs = References(None)
    q_d = options.pop("q_j_desired", None)
    block = {"type": "momentum", "variant": variant, **options, "gains": gains or {}}
    ctx = ControlContext(robot, feet, welded, 1e-3, refs, controller_settings(robot, block))
    ctrl = MomentumController(ctx, q_j_desired=q_d)
    mq = robot.model.compute(state)
    refs.reset(0.0, mq.p_com, state.R_world_base)
    ctrl.reset(0.0, state, mq)
    return ctrl


def _welded_state(robot, rng, q_d):
    """A state near q_d with the left sole fixed at the origin and a consistent velocity."""
    loop = WeldedClosedLoop(robot, "left", None)  # type: ignore[arg-type]
    return loop.state(q_d + rng.normal(size=robot.n) * 0.05, rng.normal(size=robot.n) * 0.3)


def test_registered_as_momentum():
    """``controller.type: momentum`` resolves to this class, a torque controller."""
    assert controller_class("momentum") is MomentumController
    assert MomentumController.actuation == "torque"


def test_bar_quantities_equal_lemma1(icub, rng):
    """The lean closed forms of BarQuantities equal Lemma 1 of Nava et al. 2016 as the model layer
    computes it (T^-T M T^-1 etc.), at random states, both feet, to 1e-9."""
    for _ in range(5):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        L = mq.lemma1
        bar = bar_quantities(mq, ("left", "right"))
        M_b = L.M_bar_b
        assert np.abs(bar.M_bar_j - L.M_bar_j).max() < 1e-9
        assert np.abs(bar.h_bar_j - L.h_bar[6:]).max() < 1e-9
        for i, side in enumerate(("left", "right")):
            rows = slice(6 * i, 6 * i + 6)
            assert np.abs(bar.J_bar_b[rows] - L.J_bar[side][:, :6]).max() < 1e-12
            assert np.abs(bar.J_bar_j[rows] - L.J_bar[side][:, 6:]).max() < 1e-9
            drift = L.J_bar[side][:, :6] @ np.linalg.solve(M_b, L.h_bar[:6]) - L.Jdot_nu_bar[side]
            assert np.abs(bar.a_drift[rows] - drift).max() < 1e-9 * max(1.0, np.abs(drift).max())
        assert np.abs(bar.I_com_inv @ mq.I_com - np.eye(3)).max() < 1e-12


def test_lambda_is_the_constraint_map_only_in_lemma1_coordinates(icub, rng):
    """Remark 1: Lambda = J_bar_j M_bar_j^-1 is the map from torques to constraint accelerations,
    J M^-1 B (mixed coordinates), to 1e-9; the same formula with the ordinary M_j, J_j is not: it
    has zero columns for the joints outside the stance leg (torso, arms, other leg), which do
    accelerate the sole through the floating base (entries > 0.1 in J M^-1 B). Hence eq. (15a) must be
    evaluated in the coordinates of Lemma 1."""
    s = random_state(icub, rng)
    mq = icub.model.compute(s)
    bar = bar_quantities(mq, ("left",))
    Lambda, Lambda_pinv = lambda_and_pinv(bar.M_bar_j, bar.J_bar_j)
    JMinvB = np.linalg.solve(mq.M, mq.feet["left"].J.T).T[:, 6:]
    assert np.abs(Lambda - JMinvB).max() < 1e-9 * np.abs(JMinvB).max()
    assert np.abs(Lambda @ Lambda_pinv - np.eye(6)).max() < 1e-10
    ordinary = mq.feet["left"].J[:, 6:] @ np.linalg.inv(mq.M[6:, 6:])
    others = [
        i
        for i, j in enumerate(icub.config.joints)
        if not j.startswith("l_") or "shoulder" in j or "elbow" in j
    ]
    assert np.abs(ordinary[:, others]).max() == 0.0
    assert np.abs(JMinvB[:, others]).max() > 0.1


@pytest.mark.parametrize("variant", ["classical", "corrected"])
@pytest.mark.parametrize("feet", [("left",), ("left", "right")])
def test_torques_are_eq_15a_in_lemma1_coordinates(icub, rng, variant, feet):
    """tau = Lambda^+ (J_bar M_bar^-1 (h_bar - J_bar^T f) - J_bar_dot nu_bar) + N_Lambda tau_0,
    tau_0 = h_bar_j - J_bar_j^T f - u_0 (eqs. 15a, 15c), evaluated literally with the model's Lemma 1
    matrices and numpy's pinv, equals the controller's torques for its own f, to 1e-8 relative."""
    q_d = icub.config.q_home
    s0 = icub.standing_state(q_d, support="both" if len(feet) == 2 else feet[0])
    ctrl = _controller(icub, feet, len(feet) == 1, variant, s0, q_j_desired=q_d)
    s = random_state(icub, rng)
    mq = icub.model.compute(s)
    terms = ctrl.evaluate(0.0, s, mq)
    L = mq.lemma1
    J_bar = np.vstack([L.J_bar[k] for k in feet])
    Jdot = np.concatenate([L.Jdot_nu_bar[k] for k in feet])
    J_j = J_bar[:, 6:]
    M_j = L.M_bar_j
    Lam = J_j @ np.linalg.inv(M_j)
    Lp = np.linalg.pinv(Lam)
    N = np.eye(icub.n) - Lp @ Lam
    e, dq = s.q_j - q_d, s.dq_j
    g = ctrl.gains
    if variant == "corrected":
        u_0 = np.diag(g.kbar_p) @ N @ M_j @ e + np.diag(g.kbar_d) @ N @ M_j @ dq
    else:
        u_0 = g.kp_postural * e + ctrl.kd_postural * dq
    f = terms.f
    tau_0 = L.h_bar[6:] - J_j.T @ f - u_0
    tau = Lp @ (J_bar @ np.linalg.solve(L.M_bar, L.h_bar - J_bar.T @ f) - Jdot) + N @ tau_0
    assert np.abs(terms.tau - tau).max() < 1e-8 * max(1.0, np.abs(tau).max())
    assert np.abs(terms.tau_0 - tau_0).max() < 1e-8 * max(1.0, np.abs(tau_0).max())


@pytest.mark.parametrize("variant", ["classical", "corrected"])
def test_eq13_wrench_reproduces_the_momentum_rate_on_one_welded_foot(icub, rng, variant):
    """One foot welded (Assumption 1): with the torques of eq. (15a), the constrained forward
    dynamics (mixed coordinates, the foot fixed) produce exactly the contact wrench f of eq. (13) and
    the momentum rate Hdot = A nu_dot + A_dot nu = Hdot* of eq. (11a), at random moving states."""
    q_d = icub.config.q_home
    ctrl = _controller(
        icub, ("left",), True, variant, icub.standing_state(q_d, support="left"), q_j_desired=q_d
    )
    for _ in range(3):
        s = _welded_state(icub, rng, q_d)
        mq = icub.model.compute(s)
        terms = ctrl.evaluate(0.0, s, mq)
        assert terms.solution.status == QPStatus.NOT_USED
        foot = mq.feet["left"]
        n6 = 6 + icub.n
        K = np.zeros((n6 + 6, n6 + 6))
        K[:n6, :n6], K[:n6, n6:], K[n6:, :n6] = mq.M, -foot.J.T, foot.J
        rhs = np.concatenate([-mq.h, -foot.Jdot_nu])
        rhs[6:n6] += terms.tau
        sol = np.linalg.solve(K, rhs)
        nu_dot, f_c = sol[:n6], sol[n6:]
        scale = max(1.0, np.abs(terms.f).max())
        assert np.abs(f_c - terms.f).max() < 1e-7 * scale
        Hdot = mq.A @ nu_dot + mq.Adot_nu
        assert np.abs(Hdot - terms.Hdot_star).max() < 1e-7 * scale


def test_momentum_reference_and_integrals(icub):
    """Eq. (11): H~ = H - [m v^d; 0]; I_H = [m (x_com - x_com^d); I_w]; the corrected I_w is
    J_G^w(q^d) (q_j - q_j^d) (eq. 22 integrated), the classical one integrates H~_w (eq. 11b) with the
    control period and is not used by Hdot* (eq. 12). At q_j = q_j^d at rest everything is zero."""
    q_d = icub.config.q_home
    s0 = icub.standing_state(q_d, support="left")
    for variant in ("classical", "corrected"):
        ctrl = _controller(icub, ("left",), True, variant, s0, q_j_desired=q_d)
        mq = icub.model.compute(s0)
        terms = ctrl.evaluate(0.0, s0, mq)
        assert np.abs(terms.H_tilde).max() < 1e-12 and np.abs(terms.I_H).max() < 1e-12
        assert np.abs(terms.Hdot_star).max() < 1e-12
    loop = WeldedClosedLoop(icub, "left", None)  # type: ignore[arg-type]
    dq = np.zeros(icub.n)
    dq[0] = 0.5  # torso pitch
    s = loop.state(q_d + 0.01 * dq, dq)
    mq = icub.model.compute(s)
    ctrl = _controller(icub, ("left",), True, "corrected", s0, q_j_desired=q_d)
    terms = ctrl.evaluate(0.0, s, mq)
    assert np.allclose(terms.I_H[3:], ctrl.JG_omega_d @ (s.q_j - q_d), atol=1e-14)
    assert np.allclose(
        terms.I_H[:3], mq.mass * (mq.p_com - icub.model.compute(s0).p_com), atol=1e-12
    )
    assert np.allclose(ctrl.JG_omega_d @ dq, mq.H[3:], rtol=1e-2)  # J_G^w(q^d) qdot ~ H_w near q^d
    classical = _controller(icub, ("left",), True, "classical", s0, q_j_desired=q_d)
    classical.step(0.0, s, mq)
    classical.step(1e-3, s, mq)
    assert np.allclose(classical._I_omega, 2e-3 * mq.H[3:], atol=1e-14)
    assert classical.gains.K_i[3:].tolist() == [0.0, 0.0, 0.0]


def test_gains_resolution(icub):
    """Robot defaults (models/icub.yaml) resolve to the paper's public iCub values; absent dampings
    are critical: kd_com = 2 sqrt(kp_com), kbar_d = 2 sqrt(kbar_p), kd_postural = 2 sqrt(kp M_bar_jj);
    a joint-name mapping works; a missing gain or a bad variant is an error that says which."""
    s0 = icub.standing_state(support="left")
    ctrl = _controller(icub, ("left",), True, "corrected", s0)
    g = ctrl.gains
    assert g.K_i.tolist() == [50, 50, 10, 0.25, 0.25, 0.25]
    assert np.allclose(g.K_p, [2 * np.sqrt(50), 2 * np.sqrt(50), 2 * np.sqrt(10), 1, 1, 1])
    assert g.kp_postural.tolist()[:3] == [10, 30, 20]
    assert np.allclose(g.kbar_d, 2 * np.sqrt(g.kbar_p))
    M_jj = np.diag(bar_quantities(icub.model.compute(s0), ("left",)).M_bar_j)
    classical = _controller(icub, ("left",), True, "classical", s0)
    assert np.allclose(classical.kd_postural, 2 * np.sqrt(classical.gains.kp_postural * M_jj))
    gains = dict(
        icub.config.gains("momentum"),
        kp_postural={j: 7.0 for j in icub.config.joints},
        kd_postural=1.0,
    )
    c2 = _controller(icub, ("left",), True, "classical", s0, gains=gains)
    assert np.all(c2.gains.kp_postural == 7.0) and np.all(c2.kd_postural == 1.0)
    from balancectl.controllers.momentum import resolve_gains
    from balancectl.controllers.momentum_settings import MomentumGainSettings

    # a gain neither the scenario nor the robot gives (a robot without momentum defaults)
    with pytest.raises(ScenarioError, match=r"controller\.gains\.kp_com: no value"):
        resolve_gains(icub, MomentumGainSettings(), "classical")
    with pytest.raises(ScenarioError, match=r"controller\.variant: .*'classical' or 'corrected'"):
        _controller(icub, ("left",), True, "fancy", s0)


@pytest.mark.parametrize("feet,welded", [(("left",), True), (("left", "right"), False)])
def test_command_and_signals_every_tick(icub, feet, welded):
    """step() returns torques, q_j^d, the CoM and momentum references and one desired wrench per
    contact foot, and the same signal keys with the same shapes at every tick."""
    s0 = icub.standing_state(support="both" if len(feet) == 2 else feet[0])
    ctrl = _controller(icub, feet, welded, "corrected", s0)
    shapes = None
    rng = np.random.default_rng(3)
    for k in range(3):
        s = s0.copy()
        s.dq_j = rng.normal(size=icub.n) * 0.1
        cmd = ctrl.step(k * 1e-3, s, icub.model.compute(s))
        assert cmd.tau.shape == (icub.n,) and np.all(np.isfinite(cmd.tau))
        assert set(cmd.wrench_desired) == set(feet)
        assert cmd.com_desired.shape == (3,) and cmd.momentum_desired.shape == (6,)
        assert set(cmd.signals) == SIGNALS
        now = {key: np.shape(v) for key, v in cmd.signals.items()}
        assert shapes is None or now == shapes
        shapes = now
    assert cmd.signals["qp_status"] == (QPStatus.NOT_USED if welded else QPStatus.OK)
    assert shapes["H_tilde"] == (6,) and shapes["tau_0"] == (icub.n,)


@pytest.mark.slow
def test_two_feet_quiet_standing_measured_wrenches_match_desired(icub):
    """Two feet on the PyBullet ground, corrected variant, public gains, 1 s: every tick's QP is
    solved (status OK), the robot stays put, and over the last 0.5 s PyBullet's measured contact
    wrench of each foot matches the controller's desired one within 5% (|f_meas - f_des| / |f_des|)."""
    from balancectl.sim.pybullet_plant import PyBulletPlant

    s0 = icub.standing_state()
    world = PyBulletPlant(icub)
    try:
        world.reset(s0)
        ctrl = _controller(icub, ("left", "right"), False, "corrected", s0)
        errors, status = [], []
        prev: dict[str, np.ndarray] = {}
        for k in range(1000):
            s = world.read_state()
            cmd = ctrl.step(k * 1e-3, s, icub.model.compute(s))
            status.append(cmd.signals["qp_status"])
            if k >= 500:  # the wrench measured after the previous step answers the previous command
                for side in ("left", "right"):
                    meas = world.foot_contact(side).wrench
                    errors.append(np.linalg.norm(meas - prev[side]) / np.linalg.norm(prev[side]))
            prev = {k2: v.copy() for k2, v in cmd.wrench_desired.items()}
            world.apply_torques(np.clip(cmd.tau, -icub.config.tau_max, icub.config.tau_max))
            world.step()
        s = world.read_state()
    finally:
        world.close()
    assert set(status) == {int(QPStatus.OK)}
    assert max(errors) < 0.05, max(errors)
    assert np.linalg.norm(s.q_j - s0.q_j) < 0.02


@pytest.mark.parametrize("feet", [("left",), ("left", "right")])
def test_com_following_map(icub, feet):
    """Q of posture_reference: follow_com, against central differences of the kinematics with the
    left sole held at the origin: q_j^d + Q dx moves the CoM by dx, keeps the right sole (two feet)
    in place and makes no angular momentum (J_G^w(q_j^d) Q = 0, so eq. 22's integral is unchanged)."""
    from balancectl.controllers.momentum import centroidal_joint_map, com_following_map

    q_d = icub.config.q_home
    s_d = icub.standing_state(q_d, support="both" if len(feet) == 2 else "left")
    Q = com_following_map(bar_quantities(icub.model.compute(s_d), feet))
    assert Q.shape == (icub.n, 3)
    JG = centroidal_joint_map(icub, q_d, "left")
    assert np.abs(JG[3:] @ Q).max() < 1e-9 * np.abs(JG[3:]).max() * np.abs(Q).max()
    eps = 1e-4
    right = icub.config.feet["right"].sole_frame
    for i in range(3):
        dx = np.zeros(3)
        dx[i] = eps
        plus, minus = (icub.standing_state(q_d + sgn * Q @ dx, support="left") for sgn in (1, -1))
        dcom = (icub.model.com(plus) - icub.model.com(minus)) / (2 * eps)
        assert np.allclose(dcom, np.eye(3)[i], atol=1e-5), (i, dcom)
        if len(feet) == 2:
            Tp, Tm = (icub.model.frame_pose(s, right) for s in (plus, minus))
            assert np.abs(Tp.translation - Tm.translation).max() / (2 * eps) < 1e-5
            assert np.abs(Tp.rotation - Tm.rotation).max() / (2 * eps) < 1e-5


def test_follow_com_posture_reference_in_pybullet(tmp_path):
    """The README's explanation of the corrected runs, 8 s in PyBullet on nava_one_foot: with
    q_j^d = q_j(0) and the URDF joint limits the momentum error is large; removing either cause,
    by a q_j^d(t) consistent with the CoM reference (posture_reference: follow_com, not in the
    paper) or by turning PyBullet's joint limits off, brings it to the classical loop's level.
    The logged q_j^d moves with the CoM only with follow_com."""
    from pathlib import Path

    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "nava_one_foot.yaml"
    cases = {
        "fixed": ["controller.posture_reference=fixed"],
        "follow_com": ["controller.posture_reference=follow_com"],
        "no_limits": ["plant.joint_limits=false"],
    }
    rms = {}
    for name, sets in cases.items():
        loaded = load_scenario(scenario, ["duration=8", "controller.variant=corrected", *sets])
        result = run(loaded, tmp_path / name)
        assert result.status == "completed", result.reason
        rms[name] = result.metrics["momentum_error_rms"]
        with RunLog(result.path) as log:
            q_d = log["control/joint_positions_desired"]
            moved = float(np.abs(q_d - q_d[0]).max())
        assert (moved > 0.05) if name == "follow_com" else (moved == 0.0), (name, moved)
    assert rms["follow_com"] < 0.01 and rms["no_limits"] < 0.02, rms
    assert rms["fixed"] > 10 * max(rms["follow_com"], rms["no_limits"]), rms
