"""The MuJoCo plant (sim/mujoco_plant.py) against Pinocchio and against PyBullet.

Pinocchio and MuJoCo are two rigid-body libraries reading the same prepared URDF: they agree to
round-off (1e-12 here, measured 1e-14...1e-16), unlike PyBullet (1e-6...1e-8, its float32 paths and
its own inertial frames). MuJoCo and PyBullet are two contact models: they agree on a standing run
and a push within the contact models' difference (see test_standing_and_push_agree_with_pybullet).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from balancectl.model.robot import load_robot
from balancectl.model.sampling import aba_mixed, random_state
from balancectl.model.state import RobotState
from balancectl.paths import available_robots
from balancectl.scenario import load_scenario
from balancectl.sim import agreement as ag
from balancectl.sim.mujoco_plant import MuJoCoPlant, mujoco  # mujoco as the plant imports it (EGL)
from balancectl.sim.plant import ContactParameters, PlantError, PlantOptions
from tests.test_runner import SCENARIOS

N_RANDOM = 5
TIGHT = 1e-12  # relative (or m): round-off of two double-precision rigid-body libraries


@pytest.fixture(scope="module")
def plant(icub):
    # with the URDF's joint damping (a scenario's default): the dynamics tests include -D dq_j
    p = MuJoCoPlant(icub, PlantOptions(ground=False, joint_damping=tuple(icub.urdf_joint_damping)))
    yield p
    p.close()


def test_mass_and_dimensions_are_pinocchios(icub, plant):
    """33.06 kg (not the 27.97 kg of a root welded to the world), nq/nv = 7 + n / 6 + n, the joint
    damping of the options (here the URDF's) on the controlled joints and none on the free joint,
    explicit (no implicit Euler damping), dt = options.dt."""
    mass, _ = plant.mass_and_com()
    assert mass == pytest.approx(icub.model.mass, rel=TIGHT)
    assert (plant.m.nq, plant.m.nv) == (7 + icub.n, 6 + icub.n)
    np.testing.assert_array_equal(plant.m.dof_damping[plant.idx_v], icub.urdf_joint_damping)
    assert plant.m.dof_damping.sum() == icub.urdf_joint_damping.sum()  # the free joint: none
    assert np.all(plant.m.dof_dampingpoly == 0.0)
    assert plant.m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    assert plant.m.opt.timestep == plant.dt == 1e-3
    assert set(plant.link_names) == set(icub.urdf_link_names)


def test_free_joint_velocity_convention(icub, plant, rng):
    """MuJoCo's own integrator (mj_integratePos) moves the root origin by v_B dt in world axes and
    rotates it by omega_B dt in world axes for read_state's (v_B, omega_B): the conversion of the
    free joint's [world linear; body angular] velocity is right (finite difference, eps 1e-7)."""
    eps = 1e-7
    for _ in range(N_RANDOM):
        s = random_state(icub, rng, velocity=0.5)
        plant.reset(s)
        q1 = plant.d.qpos.copy()
        mujoco.mj_integratePos(plant.m, q1, plant.d.qvel, eps)
        plant.d.qpos[:] = q1
        s1 = plant.read_state()
        np.testing.assert_allclose((s1.p_base - s.p_base) / eps, s.v_base, atol=1e-6)
        W = (s1.R_world_base - s.R_world_base) / eps @ s.R_world_base.T
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], s.omega_base, atol=1e-6)
        np.testing.assert_allclose((s1.q_j - s.q_j) / eps, s.dq_j, atol=1e-6)


def test_rigid_body_quantities_agree_with_pinocchio_to_round_off(icub, plant, rng):
    """CoM, joint mass matrix, whole mass matrix (kinetic energy: base blocks and the velocity
    conversion), gravity torques and the state round trip: <= 1e-12."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng, velocity=0.5)
        assert ag.com_error(plant, s) < TIGHT
        assert ag.joint_mass_matrix_error(plant, s) < TIGHT
        assert ag.kinetic_energy_error(plant, s) < TIGHT
        assert ag.round_trip_error(plant, s) < TIGHT
        assert ag.gravity_error(plant, s.with_velocity(np.zeros(6 + icub.n))) < TIGHT


def test_forward_dynamics_agrees_with_aba_to_round_off(icub, plant, rng):
    """mj_forward's qacc as a mixed acceleration equals pinocchio.aba with the joint damping's
    torque, tau - D dq_j (random velocities, base included), and so does one mj_step's finite
    difference: MuJoCo's semi-implicit Euler updates qvel by dt qacc (its implicit damping off) and
    omega = R w_local is unchanged by the rotation exp(dt w) itself."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng, velocity=0.5)
        tau = rng.uniform(-5.0, 5.0, icub.n)
        ref = aba_mixed(icub, s, tau - plant.joint_damping * s.dq_j)
        acc = plant.mixed_acceleration(s, tau)
        assert np.abs(acc - ref).max() < TIGHT * np.abs(ref).max()
        joint_err, full_err = ag.forward_dynamics_error(plant, s, tau)
        assert joint_err < 1e-11 and full_err < 1e-11, (joint_err, full_err)


@pytest.mark.parametrize("name", [r for r in available_robots() if r != "icub"])
def test_every_other_robot_agrees_with_pinocchio_to_round_off(name, rng):
    """The robots of models/ beyond iCub (TALOS: its URDF's joint friction is taken out, as
    PyBullet and Pinocchio have none; its URDF's joint damping is kept), 2 random states: the same
    figures to 1e-12, ABA with tau - D dq_j."""
    robot = load_robot(name)
    damping = tuple(robot.urdf_joint_damping)
    with MuJoCoPlant(robot, PlantOptions(ground=False, joint_damping=damping)) as p:
        assert p.mass_and_com()[0] == pytest.approx(robot.model.mass, rel=TIGHT)
        for _ in range(2):
            s = random_state(robot, rng, velocity=0.5)
            assert ag.com_error(p, s) < TIGHT
            assert ag.joint_mass_matrix_error(p, s) < TIGHT
            assert ag.kinetic_energy_error(p, s) < TIGHT
            assert ag.round_trip_error(p, s) < TIGHT
            assert ag.gravity_error(p, s.with_velocity(np.zeros(6 + robot.n))) < TIGHT
            tau = rng.uniform(-5.0, 5.0, robot.n)
            ref = aba_mixed(robot, s, tau - p.joint_damping * s.dq_j)
            assert np.abs(p.mixed_acceleration(s, tau) - ref).max() < TIGHT * np.abs(ref).max()
            joint_err, _ = ag.forward_dynamics_error(p, s, tau)
            assert joint_err < 1e-11


def test_free_flight_conserves_centroidal_momentum(icub, rng):
    """No gravity, no ground, zero torque, 0.5 s: |H(t) - H(0)| (Pinocchio's H of MuJoCo's states)
    stays below 1% of |H| and shrinks at least by half when dt halves (first-order integrator)."""
    s0 = random_state(icub, rng, velocity=0.5)
    d1 = ag.free_flight_drift(icub, s0, 1e-3, 0.5, "mujoco")
    d2 = ag.free_flight_drift(icub, s0, 5e-4, 0.5, "mujoco")
    H0 = np.abs(icub.model.compute(s0).H).max()
    assert H0 > 1.0
    assert 0.0 < d1 < 1e-2 * H0
    assert d2 <= 0.55 * d1, (d1, d2)


def _pinocchio_acceleration(icub, s, nu_dot):
    """Pinocchio's a for a mixed acceleration (the inverse of aba_mixed's map)."""
    S = icub.model.selection(s.R_world_base)
    a0 = np.zeros(6 + icub.n)
    a0[:3] = -s.R_world_base.T @ np.cross(s.omega_base, s.v_base)
    return S @ nu_dot + a0


def test_foot_wrenches_obey_newton_euler(icub):
    """Standing on the ground with gravity-compensating torques, 100 steps: each step's change of
    centroidal momentum (Pinocchio's computeCentroidalMomentumTimeVariation at the step's exact
    acceleration) equals m g + the feet's measured ground-on-robot wrenches moved to the CoM:
    the contact force of mj_contactForce, its frame, sign and point of application are right."""
    p = MuJoCoPlant(icub, PlantOptions())
    s = icub.standing_state()
    p.reset(s)
    p.refresh_contacts()
    model = icub.model.model
    data = model.createData()
    mass = icub.model.mass
    g = icub.model.compute(s).g[6:]
    worst, in_contact = 0.0, 0
    for _ in range(100):
        s0 = p.read_state()
        p.apply_torques(g + 300.0 * (s.q_j - s0.q_j) - 10.0 * s0.dq_j)  # a stiff posture PD
        p.step()
        s1 = p.read_state()
        q, v = icub.model.to_pinocchio(s0)
        a = _pinocchio_acceleration(icub, s0, (s1.nu - s0.nu) / p.dt)
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, a)
        c = data.com[0]
        f, m = np.zeros(3), np.zeros(3)
        for side in ("left", "right"):
            fc = p.foot_contact(side)
            in_contact += fc.n_points
            f += fc.wrench[:3]
            m += fc.wrench[3:] + np.cross(fc.p_sole - c, fc.wrench[:3])
        # the sole pose is read after the step (as PyBullet's): its motion over one step is the
        # only difference, O(dt |v_sole| |f|)
        err = max(
            np.abs(dh.linear - (f + np.array([0, 0, -9.81 * mass]))).max(),
            np.abs(dh.angular - m).max(),
        )
        worst = max(worst, err / (mass * 9.81))
    # the plant's vectorised contact forces are MuJoCo's mj_contactForce, contact by contact
    contacts = p._ground_contacts()
    k = 0
    f6 = np.zeros(6)
    for i in range(p.d.ncon):
        if p.d.contact.efc_address[i] < 0:
            continue
        mujoco.mj_contactForce(p.m, p.d, i, f6)
        frame = p.d.contact.frame[i].reshape(3, 3)
        sign = 1.0 if p.d.contact.geom1[i] == p.floor else -1.0
        wrench = np.asarray(contacts[k][2])
        np.testing.assert_allclose(wrench[:3], sign * frame.T @ f6[:3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(wrench[3:], sign * frame.T @ f6[3:], rtol=0, atol=1e-12)
        k += 1
    assert k == len(contacts) > 0
    assert in_contact >= 0.95 * 100 * 2 * 4  # both soles down (box on plane: 4 points each)
    assert worst < 1e-9, worst  # measured 7e-11
    assert p.ground_contact_links() == {"l_foot", "r_foot"}
    p.step()  # the per-tick path (geom ids only) gives the bodies of the forces' path
    fresh = p.ground_contact_links()
    p.foot_contact("left")
    assert fresh == {p._body_name[c[0]] for c in p._ground_contacts()} == {"l_foot", "r_foot"}


def test_welded_foot_holds(icub):
    """Left foot welded, no ground, zero torques, 0.3 s: the robot hangs from the weld (the base
    drops), the sole stays within 1e-4 m and 1e-3 rad (MuJoCo's weld is a stiff soft constraint)."""
    p = MuJoCoPlant(icub, PlantOptions(ground=False))
    s0 = icub.standing_state(support="left")
    p.reset(s0)
    p.weld_foot("left")
    p0, R0 = p.sole_pose("left")
    for _ in range(300):
        p.apply_torques(np.zeros(icub.n))
        p.step()
    p1, R1 = p.sole_pose("left")
    assert np.abs(p1 - p0).max() < 1e-4
    assert np.abs(R1 - R0).max() < 1e-3
    assert p.read_state().p_base[2] < s0.p_base[2] - 0.01


def test_push_is_the_generalised_force_of_the_wrench(icub, rng):
    """One step with a push at a point of the chest changes the step's mixed acceleration by ABA's
    response to J^T [f; r x f] (Pinocchio's LOCAL_WORLD_ALIGNED chest Jacobian): xfrc_applied at
    the CoM with the moment (p - c) x f is the same force at the point. It lasts one step."""
    s = random_state(icub, rng, velocity=0.0)
    tau = rng.uniform(-2, 2, icub.n)
    force, point = np.array([50.0, -20.0, 10.0]), np.array([0.05, 0.0, 0.1])
    p = MuJoCoPlant(icub, PlantOptions(ground=False))
    acc = []
    for push in (False, True, False):
        p.reset(s)
        p.apply_torques(tau)
        if push:
            p.apply_wrench("chest", force, point)
        p.step()
        acc.append((p.read_state().nu - s.nu) / p.dt)
    m = icub.model
    q, _ = m.to_pinocchio(s)
    data = m.model.createData()
    fid = m.model.getFrameId("chest")
    pin.framesForwardKinematics(m.model, data, q)
    r = data.oMf[fid].rotation @ point
    J = pin.computeFrameJacobian(m.model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    M = pin.crba(m.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    da_pin = np.linalg.solve(M, J.T @ np.concatenate([force, np.cross(r, force)]))
    da_mixed = icub.model.selection(s.R_world_base).T @ da_pin  # from rest: no S_dot term
    assert np.abs(acc[1] - acc[0] - da_mixed).max() < 1e-10 * np.abs(da_mixed).max()
    assert np.array_equal(acc[2], acc[0])  # the push is gone after its step


def test_joint_limits_on_and_off(icub):
    """joint_limits: MuJoCo limit constraints on the hinge joints, or none."""
    on = MuJoCoPlant(icub, PlantOptions(ground=False))
    off = MuJoCoPlant(icub, PlantOptions(ground=False, joint_limits=False))
    assert on.m.jnt_limited[on.m.dof_jntid[on.idx_v]].all()
    assert not off.m.jnt_limited[off.m.dof_jntid[off.idx_v]].any()


def test_unsupported_contact_options_are_refused(icub):
    with pytest.raises(PlantError, match="contact_stiffness"):
        MuJoCoPlant(icub, PlantOptions(contact=ContactParameters(stiffness=1e5, damping=1e3)))
    with pytest.raises(PlantError, match="restitution"):
        MuJoCoPlant(icub, PlantOptions(contact=ContactParameters(restitution=0.5)))
    with pytest.raises(PlantError, match="position servo"):
        MuJoCoPlant(icub, PlantOptions()).apply_position_servo(
            np.zeros(icub.n), np.zeros(icub.n), 1.0, 1.0, np.ones(icub.n)
        )


# MuJoCo against PyBullet: the posture baseline pushed forward (40 N for 0.1 s at t = 1 s),
# 1.6 s. Measured: CoM and base trajectories differ by <= 2.1e-5 m, of which ~1e-5 m in z is
# the two contact models' steady penetration (MuJoCo's soles ~0.8 um into the ground, PyBullet's
# ~10 um: `balancectl compare scenarios/push_forward.yaml --set duration=1.6
# --vary plant.engine=pybullet,mujoco`) and the rest the friction
# and solver difference (elliptic cone vs two clamped directions) through the push on a compliant
# posture loop. Tolerance 2e-4 m: ten times the measured difference, 1% of the push's ~19 mm CoM
# excursion (an engine that loses the push, or doubles it, fails).
ENGINE_AGREEMENT_M = 2e-4


@pytest.mark.slow
def test_standing_and_push_agree_with_pybullet(tmp_path):
    from balancectl.log import RunLog
    from balancectl.runner import run

    logs = {}
    for engine in ("pybullet", "mujoco"):
        loaded = load_scenario(
            SCENARIOS / "push_forward.yaml", ["duration=1.6", f"plant.engine={engine}"]
        )
        result = run(loaded, tmp_path / engine)
        assert result.status == "completed", result.reason
        with RunLog(result.path) as log:
            assert log.attrs["plant_engine"] == engine
            keys = ("time", "com/position", "state/base_position", "momentum/centroidal")
            logs[engine] = {k: log[k] for k in keys}
            logs[engine]["state"] = [
                RobotState(*row)
                for row in zip(
                    *(
                        log[f"state/{k}"]
                        for k in (
                            "base_position",
                            "base_orientation",
                            "joint_positions",
                            "base_linear_velocity",
                            "base_angular_velocity",
                            "joint_velocities",
                        )
                    ),
                    strict=True,
                )
            ]
    pb, mj = logs["pybullet"], logs["mujoco"]
    np.testing.assert_array_equal(pb["time"], mj["time"])
    excursion = np.abs(pb["com/position"][:, 0] - pb["com/position"][0, 0]).max()
    assert excursion > 10 * ENGINE_AGREEMENT_M  # the push moves the robot
    for key in ("com/position", "state/base_position"):
        assert np.abs(pb[key] - mj[key]).max() < ENGINE_AGREEMENT_M, key
    # the centroidal momentum in the MuJoCo log is Pinocchio's of the logged MuJoCo states
    icub = load_robot("icub")
    H = np.array([icub.model.compute(s).H for s in mj["state"]])
    np.testing.assert_allclose(mj["momentum/centroidal"], H, rtol=0, atol=1e-9)


def test_mujoco_scene_camera_is_pybullets(icub):
    """The MuJoCo render scene's view and projection matrices equal PyBullet's for the same orbit
    camera (the overlays are projected with them), and MuJoCo's own camera sits at that eye."""
    from balancectl.sim.mujoco_plant import MuJoCoScene
    from balancectl.sim.pybullet_plant import PyBulletScene

    why = MuJoCoScene.available()
    if why:
        pytest.skip(why)
    mj, pb = MuJoCoScene.for_robot(icub), PyBulletScene.for_robot(icub)
    try:
        s = icub.standing_state()
        mj.pose(s)
        args = dict(target=(0.1, -0.2, 0.5), distance=2.5, yaw=30.0, pitch=-12.0)
        np.testing.assert_allclose(mj.view(**args), pb.view(**args), atol=1e-6)
        proj = dict(fov=45.0, aspect=4 / 3, near=0.05, far=30.0)
        np.testing.assert_allclose(mj.projection(**proj), pb.projection(**proj), atol=1e-6)
        rgb = mj.image(64, 48, mj.view(**args), mj.projection(**proj))
        assert rgb.shape == (48, 64, 3) and rgb.std() > 10
        V = np.array(mj.view(**args)).reshape(4, 4).T
        cam = mj._renderer.scene.camera
        eye = (np.array(cam[0].pos) + np.array(cam[1].pos)) / 2
        np.testing.assert_allclose(eye, -V[:3, :3].T @ V[:3, 3], atol=1e-5)
        p_foot, _ = mj.link_pose("l_foot")
        np.testing.assert_allclose(
            p_foot, icub.model.frame_pose(s, "l_foot").translation, atol=1e-9
        )
    finally:
        mj.close()
        pb.close()


def test_render_says_which_renderer_drew(tmp_path):
    """render_log draws with MuJoCo where it can render offscreen, with PyBullet when asked."""
    from balancectl.analysis.render import render_log
    from balancectl.runner import run
    from balancectl.sim.mujoco_plant import MuJoCoScene

    log = run(load_scenario(SCENARIOS / "stand.yaml", ["duration=0.1"]), tmp_path / "run").path
    pb = render_log(log, tmp_path / "pb.gif", fps=10.0, size=(64, 48), renderer="pybullet")
    assert pb.renderer == "pybullet" and pb.frames == 2
    auto = render_log(log, tmp_path / "auto.gif", fps=10.0, size=(64, 48))
    assert auto.renderer == ("pybullet" if MuJoCoScene.available() else "mujoco")


_STATE_FIELDS = ("p_base", "quat_world_base", "R_world_base", "v_base", "omega_base", "q_j", "dq_j")


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")
def test_c_state_read_equals_the_python_path(icub, rng):
    """read_state's C conversion (_state_kernel.mujoco_state) gives its Python reference's bits on
    random qpos / qvel (the quaternion not unit), a state of fresh arrays each call; a non-finite
    or zero quaternion takes the reference path (NaNs as numpy makes them)."""
    from balancectl.sim import mujoco_plant as module

    assert module._state_kernel is not None  # CI builds the extension
    p = MuJoCoPlant(icub, PlantOptions(ground=False))
    try:
        assert p.kernel_name == "c"
        assert MuJoCoPlant(icub, PlantOptions(ground=False), kernel=False).kernel_name == "python"
        for trial in range(20):
            p.reset(random_state(icub, rng, velocity=2.0, spread=0.5))
            p.d.qpos[3:7] *= 0.5 + rng.random()  # MuJoCo's quaternion drifts from unit length
            c, py = p.read_state(), p._read_state_python()
            for name in _STATE_FIELDS:
                a, b = getattr(c, name), getattr(py, name)
                assert a.shape == b.shape and a.tobytes() == b.tobytes(), (trial, name)
            again = p.read_state()
            assert not np.shares_memory(again.q_j, c.q_j)  # a state the caller keeps stays
        for bad in (np.nan, np.inf):
            p.d.qvel[p.idx_v[2]] = bad
            c, py = p.read_state(), p._read_state_python()
            for name in _STATE_FIELDS:
                np.testing.assert_array_equal(getattr(c, name), getattr(py, name))
        p.d.qvel[:] = 0.0
        p.d.qpos[3:7] = 0.0  # a zero quaternion: the reference path's NaN rotation
        c, py = p.read_state(), p._read_state_python()
        np.testing.assert_array_equal(c.omega_base, py.omega_base)
        assert np.isnan(c.omega_base).all()
    finally:
        p.close()


def test_c_state_read_rejects_bad_arguments(icub):
    """Wrong sizes, dtypes or addresses raise (never a read past a buffer)."""
    from balancectl.sim import _state_kernel as k

    n = icub.n
    qpos, qvel, out = np.zeros(7 + n), np.zeros(6 + n), np.zeros(25 + 2 * n)
    iq, iv = np.arange(7, 7 + n, dtype=np.int64), np.arange(6, 6 + n, dtype=np.int64)
    qpos[3] = 1.0
    assert k.mujoco_state(qpos, qvel, 0, 0, iq, iv, out)
    with pytest.raises(ValueError, match="sizes"):
        k.mujoco_state(qpos, qvel, 0, 0, iq, iv, out[:-1])
    with pytest.raises(ValueError, match="sizes"):
        k.mujoco_state(qpos, qvel, 1 + n, 0, iq, iv, out)
    with pytest.raises(ValueError, match="out of range"):
        k.mujoco_state(qpos, qvel, 0, 0, iq + 1, iv, out)
    with pytest.raises(TypeError, match="int64"):
        k.mujoco_state(qpos, qvel, 0, 0, iq.astype(float), iv, out)
    with pytest.raises(TypeError, match="7 arguments"):
        k.mujoco_state(qpos, qvel, 0, 0, iq, iv)


def test_torques_written_by_the_gather_equal_the_scatter(icub, rng):
    """apply_torques' gather into qfrc_applied's joint block (the joints fill it in the iCub
    model) writes what the scatter by idx_v writes; other inputs take the scatter."""
    p = MuJoCoPlant(icub, PlantOptions(ground=False))
    try:
        assert p._torque_order is not None
        for _ in range(5):
            tau = rng.normal(size=icub.n)
            p.apply_torques(tau)
            fast = p.d.qfrc_applied.copy()
            p.d.qfrc_applied[:] = 0.0
            p.d.qfrc_applied[p.idx_v] = tau
            assert fast.tobytes() == p.d.qfrc_applied.tobytes()
            np.testing.assert_array_equal(p.applied_torques(), tau)
        p.apply_torques(np.arange(icub.n))  # integers: the scatter converts them
        np.testing.assert_array_equal(p.applied_torques(), np.arange(icub.n))
        with pytest.raises(ValueError):
            p.apply_torques(np.zeros(icub.n - 1))
    finally:
        p.close()


def _links_scanned(p):
    """The robot bodies in active contact with the ground, from d.contact by its definition."""
    d, floor = p.d, p.floor
    out = set()
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if c.efc_address >= 0 and floor in (g1, g2):
            out.add(p._body_name[p._geom_body[g2 if g1 == floor else g1]])
    return out


def test_ground_contact_links_reuse_only_the_same_contacts(icub):
    """The stop check's contact links are reused only for byte-identical contacts (geom pairs and
    constraint rows): after every step of a drop and a kick they equal a scan by definition, the
    reuse taken most steps and left when the contacts change."""
    p = MuJoCoPlant(icub, PlantOptions())
    try:
        s = icub.standing_state(support="both")
        s.p_base = s.p_base + np.array([0.0, 0.0, 0.02])  # dropped: the contacts change
        p.reset(s)
        p.refresh_contacts()
        keys, hits = set(), 0
        for k in range(400):
            p.apply_torques(np.zeros(icub.n))
            if 200 <= k < 220:  # a kick lifts the left foot
                p.apply_wrench(
                    icub.config.feet["left"].link, np.array([0.0, 0.0, 400.0]), np.zeros(3)
                )
            p.step()
            before = p._last_links
            assert p.ground_contact_links() == _links_scanned(p), k
            hits += p._last_links is before and before is not None
            if p._last_links is not None:
                keys.add(p._last_links[0])
        assert len(keys) > 1 and hits > 200  # reused, and left when the contacts changed
    finally:
        p.close()
