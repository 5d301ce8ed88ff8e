"""Do Pinocchio (the controller's model) and PyBullet (the plant) describe the same robot?

Each function returns one figure of agreement at one state; :func:`agreement_report` gathers them
over seeded random states for ``balancectl model info`` and the tests assert them (issue 2).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from balancectl.model.robot import Robot
from balancectl.model.rotations import exp_so3, matrix_to_quat
from balancectl.model.state import RobotState
from balancectl.sim.quiet import c_output_silenced
from balancectl.sim.world import (
    World,
    pybullet,  # imported quietly there
)


def random_state(
    robot: Robot, rng: np.random.Generator, velocity: float = 1.0, spread: float = 0.4
) -> RobotState:
    """A random state: posture within the joint limits (10% margin: PyBullet enforces limits as
    constraints), random base pose around standing height, random mixed velocity of scale ``velocity``."""
    m = robot.model.model
    lo, hi = m.lowerPositionLimit[robot.model.idx_q], m.upperPositionLimit[robot.model.idx_q]
    margin = 0.1 * (hi - lo)
    q = np.clip(
        robot.config.q_home + rng.uniform(-spread, spread, robot.n), lo + margin, hi - margin
    )
    R = exp_so3(rng.normal(size=3) * 0.5)
    p = rng.normal(size=3) * 0.2 + np.array([0.0, 0.0, 0.8])
    nu = rng.normal(size=6 + robot.n) * velocity
    return RobotState(p, matrix_to_quat(R), q, nu[:3], nu[3:6], nu[6:])


def pybullet_mass_and_com(world: World) -> tuple[float, np.ndarray]:
    """Total mass [kg] and CoM [m] from PyBullet's links and their inertial frames."""
    p = world.p
    pos, _ = p.getBasePositionAndOrientation(world.body)
    total = p.getDynamicsInfo(world.body, -1)[0]
    moment = total * np.asarray(pos)
    for i in range(p.getNumJoints(world.body)):
        m = p.getDynamicsInfo(world.body, i)[0]
        total += m
        moment = moment + m * np.asarray(
            p.getLinkState(world.body, i, computeForwardKinematics=True)[0]
        )
    return total, moment / total


def com_error(world: World, s: RobotState) -> float:
    """|CoM_pybullet - CoM_pinocchio|_inf [m]."""
    world.set_state(s)
    return float(np.abs(pybullet_mass_and_com(world)[1] - world.robot.model.com(s)).max())


def pybullet_joint_mass_matrix(world: World, body: int, n_base: int) -> np.ndarray:
    """PyBullet's joint-space mass matrix block in balancectl's joint order."""
    p = world.p
    order = [
        i for i in range(p.getNumJoints(body)) if p.getJointInfo(body, i)[2] != pybullet.JOINT_FIXED
    ]
    q = [p.getJointState(body, i)[0] for i in order]
    with c_output_silenced():  # b3Warning lines about non-unit (normalised) joint axes
        M = np.array(p.calculateMassMatrix(body, q))
    perm = [n_base + order.index(j) for j in world.joint_indices]
    return M[np.ix_(perm, perm)]


def joint_mass_matrix_error(world: World, s: RobotState) -> float:
    """Max relative error of the joint block M_j (the same in every base representation: the
    kinetic energy of joint motion with the base at rest)."""
    world.set_state(s)
    M_pb = pybullet_joint_mass_matrix(world, world.body, 6)
    M_pin = world.robot.model.compute(s).M[6:, 6:]
    return float(np.abs(M_pb - M_pin).max() / np.abs(M_pin).max())


def kinetic_energy_error(world: World, s: RobotState) -> float:
    """Relative error of 1/2 nu^T M nu (Pinocchio, whole mass matrix, base blocks included)
    against the kinetic energy summed over PyBullet's links from PyBullet's own link velocities."""
    p = world.p
    world.set_state(s)
    ke = 0.0
    for link in [-1, *range(p.getNumJoints(world.body))]:
        m, _, inertia_diag = p.getDynamicsInfo(world.body, link)[:3]
        if link == -1:
            _, orn = p.getBasePositionAndOrientation(world.body)
            v, w = map(np.asarray, p.getBaseVelocity(world.body))
        else:
            ls = p.getLinkState(
                world.body, link, computeLinkVelocity=True, computeForwardKinematics=True
            )
            orn, v, w = ls[1], np.asarray(ls[6]), np.asarray(ls[7])
        R = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        w_local = R.T @ w  # PyBullet's inertial frames are principal: diagonal inertia
        ke += 0.5 * m * v @ v + 0.5 * w_local @ (np.asarray(inertia_diag) * w_local)
    nu = s.nu
    ke_pin = 0.5 * nu @ world.robot.model.compute(s).M @ nu
    return float(abs(ke_pin - ke) / abs(ke))


def gravity_error(world: World, s: RobotState) -> float:
    """Max relative error of the joint gravity torques, PyBullet's read from its forward dynamics.

    A copy of the URDF with its root welded at the state's base pose gets tau = g_pin for one step
    from rest; its joint accelerations a give PyBullet's gravity torques g_pb = g_pin - M_pb a.
    (PyBullet's calculateInverseDynamics was found to give wrong torques for this model.)
    """
    p = world.p
    g_pin = world.robot.model.compute(s).g[6:]
    fb = p.loadURDF(
        str(world.robot.urdf.path),
        basePosition=s.p_base.tolist(),
        baseOrientation=s.quat_world_base.tolist(),
        useFixedBase=True,
        flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
    )
    try:
        for i in range(-1, p.getNumJoints(fb)):
            p.changeDynamics(fb, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        for j, q in zip(world.joint_indices, s.q_j, strict=True):
            p.resetJointState(fb, j, float(q), 0.0)
        p.setJointMotorControlArray(
            fb, world.joint_indices, pybullet.TORQUE_CONTROL, forces=g_pin.tolist()
        )
        p.resetBasePositionAndOrientation(world.body, [0, 0, 50], [0, 0, 0, 1])  # out of the way
        world.apply_torques(np.zeros(world.robot.n))
        p.stepSimulation()
        a = np.array([p.getJointState(fb, j)[1] for j in world.joint_indices]) / world.dt
        g_pb = g_pin - pybullet_joint_mass_matrix(world, fb, 0) @ a
    finally:
        p.removeBody(fb)
    return float(np.abs(g_pb - g_pin).max() / np.abs(g_pin).max())


def aba_mixed(robot: Robot, s: RobotState, tau: np.ndarray) -> np.ndarray:
    """Pinocchio's forward dynamics (ABA), as the mixed-coordinate acceleration nu_dot."""
    model = robot.model
    q, v = model.to_pinocchio(s)
    S = model.selection(s.R_world_base)
    tau_pin = np.zeros(model.model.nv)
    tau_pin[model.idx_v] = tau
    a_pin = pin.aba(model.model, model.data, q, v, tau_pin)
    a0 = np.zeros(model.model.nv)  # S_dot nu
    a0[:3] = -s.R_world_base.T @ np.cross(s.omega_base, s.v_base)
    return S.T @ (a_pin - a0)


def forward_dynamics_error(world: World, s: RobotState, tau: np.ndarray) -> tuple[float, float]:
    """One PyBullet step (no contact, gravity on) from ``s`` under ``tau``: relative error of the
    finite-difference acceleration against ABA, (joints only, all coordinates)."""
    world.set_state(s)
    world.apply_torques(tau)
    world.step()
    fd = (world.get_state().nu - s.nu) / world.dt
    ref = aba_mixed(world.robot, s, tau)
    scale = np.abs(ref).max()
    return float(np.abs(fd[6:] - ref[6:]).max() / scale), float(np.abs(fd - ref).max() / scale)


def round_trip_error(world: World, s: RobotState) -> float:
    """state -> PyBullet -> state, max abs difference (quaternion sign-invariant)."""
    world.set_state(s)
    s2 = world.get_state()
    errs = [
        np.abs(getattr(s2, a) - getattr(s, a)).max()
        for a in ("p_base", "q_j", "v_base", "omega_base", "dq_j")
    ]
    dq = min(
        np.abs(s2.quat_world_base - s.quat_world_base).max(),
        np.abs(s2.quat_world_base + s.quat_world_base).max(),
    )
    return float(max(*errs, dq))


def free_flight_drift(robot: Robot, s0: RobotState, dt: float, duration: float) -> float:
    """No gravity, no ground, zero torque: max |H(t) - H(0)| [SI] over ``duration``."""
    w = World(robot, dt=dt, gravity=0.0, ground=False)
    try:
        w.set_state(s0)
        w.apply_torques(np.zeros(robot.n))
        H0 = robot.model.compute(w.get_state()).H
        drift = 0.0
        for _ in range(int(round(duration / dt))):
            w.step()
            drift = max(drift, float(np.abs(robot.model.compute(w.get_state()).H - H0).max()))
        return drift
    finally:
        w.close()


@dataclass(frozen=True)
class AgreementReport:
    n_states: int
    mass_pinocchio: float  # [kg]
    mass_pybullet: float  # [kg]
    com_error_max: float  # [m]
    joint_mass_matrix_rel_error_max: float
    kinetic_energy_rel_error_max: float
    gravity_rel_error_max: float
    aba_joint_rel_error_max: float  # random velocities
    aba_full_rel_error_max: float  # from rest, base included
    round_trip_error_max: float
    free_flight_drift_dt1ms: float  # [kg m/s or kg m^2/s] over 0.5 s
    free_flight_drift_dt05ms: float

    def as_dict(self) -> dict:
        return asdict(self)


def agreement_report(robot: Robot, n_states: int = 5, seed: int = 0) -> AgreementReport:
    rng = np.random.default_rng(seed)
    world = World(robot, ground=False)
    try:
        states = [random_state(robot, rng) for _ in range(n_states)]
        mass_pb, _ = pybullet_mass_and_com(world)
        com = max(com_error(world, s) for s in states)
        mj = max(joint_mass_matrix_error(world, s) for s in states)
        ke = max(kinetic_energy_error(world, s) for s in states)
        fd_joint = max(
            forward_dynamics_error(world, s, rng.uniform(-5, 5, robot.n))[0] for s in states
        )
        rest = [s.with_velocity(np.zeros(6 + robot.n)) for s in states]
        fd_full = max(
            forward_dynamics_error(world, s, rng.uniform(-5, 5, robot.n))[1] for s in rest
        )
        grav = max(gravity_error(world, s) for s in rest)
        rt = max(round_trip_error(world, s) for s in states)
    finally:
        world.close()
    s0 = random_state(robot, rng, velocity=0.5)
    d1 = free_flight_drift(robot, s0, 1e-3, 0.5)
    d2 = free_flight_drift(robot, s0, 5e-4, 0.5)
    return AgreementReport(
        n_states, robot.model.mass, mass_pb, com, mj, ke, grav, fd_joint, fd_full, rt, d1, d2
    )
