"""Do Pinocchio (the controller's model) and a plant's engine describe the same robot?

Each function returns one figure of agreement at one state, through the plant interface
(sim/plant.py) and its optional ``mass_and_com`` / ``joint_mass_matrix`` / ``kinetic_energy`` /
``joint_gravity_torques``; :func:`agreement_report` gathers them over seeded random states for
``balancectl model info`` and the tests assert them (issue 2), for any engine.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from balancectl.model.robot import Robot
from balancectl.model.sampling import aba_mixed, random_state
from balancectl.model.state import RobotState
from balancectl.sim.plant import Plant, PlantOptions, make_plant

__all__ = ["aba_mixed", "random_state", "agreement_report", "AgreementReport"]


def com_error(plant: Plant, s: RobotState) -> float:
    """|CoM_engine - CoM_pinocchio|_inf [m]."""
    plant.reset(s)
    return float(np.abs(plant.mass_and_com()[1] - plant.robot.model.com(s)).max())


def joint_mass_matrix_error(plant: Plant, s: RobotState) -> float:
    """Max relative error of the joint block M_j (the same in every base representation: the
    kinetic energy of joint motion with the base at rest)."""
    plant.reset(s)
    M_engine = plant.joint_mass_matrix()
    M_pin = plant.robot.model.compute(s).M[6:, 6:]
    return float(np.abs(M_engine - M_pin).max() / np.abs(M_pin).max())


def kinetic_energy_error(plant: Plant, s: RobotState) -> float:
    """Relative error of 1/2 nu^T M nu (Pinocchio, whole mass matrix, base blocks included)
    against the engine's own kinetic energy (PyBullet: summed over its links' velocities)."""
    plant.reset(s)
    ke = plant.kinetic_energy()
    nu = s.nu
    ke_pin = 0.5 * nu @ plant.robot.model.compute(s).M @ nu
    return float(abs(ke_pin - ke) / abs(ke))


def gravity_error(plant: Plant, s: RobotState) -> float:
    """Max relative error of the engine's joint gravity torques against Pinocchio's g_j."""
    g_pin = plant.robot.model.compute(s).g[6:]
    g_engine = plant.joint_gravity_torques(s, g_pin)
    return float(np.abs(g_engine - g_pin).max() / np.abs(g_pin).max())


def forward_dynamics_error(plant: Plant, s: RobotState, tau: np.ndarray) -> tuple[float, float]:
    """One engine step (no contact, gravity on) from ``s`` under ``tau``: relative error of the
    finite-difference acceleration against ABA with the plant's joint damping, tau - D dq_j
    (joints only, all coordinates)."""
    plant.reset(s)
    plant.apply_torques(tau)
    plant.step()
    fd = (plant.read_state().nu - s.nu) / plant.dt
    ref = aba_mixed(plant.robot, s, tau - plant.joint_damping * s.dq_j)
    scale = np.abs(ref).max()
    return float(np.abs(fd[6:] - ref[6:]).max() / scale), float(np.abs(fd - ref).max() / scale)


def round_trip_error(plant: Plant, s: RobotState) -> float:
    """state -> engine -> state, max abs difference (quaternion sign-invariant)."""
    plant.reset(s)
    s2 = plant.read_state()
    errs = [
        np.abs(getattr(s2, a) - getattr(s, a)).max()
        for a in ("p_base", "q_j", "v_base", "omega_base", "dq_j")
    ]
    dq = min(
        np.abs(s2.quat_world_base - s.quat_world_base).max(),
        np.abs(s2.quat_world_base + s.quat_world_base).max(),
    )
    return float(max(*errs, dq))


def free_flight_drift(
    robot: Robot, s0: RobotState, dt: float, duration: float, engine: str = "pybullet"
) -> float:
    """No gravity, no ground, zero torque: max |H(t) - H(0)| [SI] over ``duration``."""
    with make_plant(engine, robot, PlantOptions(dt=dt, gravity=0.0, ground=False)) as w:
        w.reset(s0)
        w.apply_torques(np.zeros(robot.n))
        H0 = robot.model.compute(w.read_state()).H
        drift = 0.0
        for _ in range(int(round(duration / dt))):
            w.step()
            drift = max(drift, float(np.abs(robot.model.compute(w.read_state()).H - H0).max()))
        return drift


@dataclass(frozen=True)
class AgreementReport:
    engine: str
    n_states: int
    mass_pinocchio: float  # [kg]
    mass_engine: float  # [kg]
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


def agreement_report(
    robot: Robot, n_states: int = 5, seed: int = 0, engine: str = "pybullet"
) -> AgreementReport:
    rng = np.random.default_rng(seed)
    with make_plant(engine, robot, PlantOptions(ground=False)) as plant:
        states = [random_state(robot, rng) for _ in range(n_states)]
        mass_engine, _ = plant.mass_and_com()
        com = max(com_error(plant, s) for s in states)
        mj = max(joint_mass_matrix_error(plant, s) for s in states)
        ke = max(kinetic_energy_error(plant, s) for s in states)
        fd_joint = max(
            forward_dynamics_error(plant, s, rng.uniform(-5, 5, robot.n))[0] for s in states
        )
        rest = [s.with_velocity(np.zeros(6 + robot.n)) for s in states]
        fd_full = max(
            forward_dynamics_error(plant, s, rng.uniform(-5, 5, robot.n))[1] for s in rest
        )
        grav = max(gravity_error(plant, s) for s in rest)
        rt = max(round_trip_error(plant, s) for s in states)
    s0 = random_state(robot, rng, velocity=0.5)
    d1 = free_flight_drift(robot, s0, 1e-3, 0.5, engine)
    d2 = free_flight_drift(robot, s0, 5e-4, 0.5, engine)
    return AgreementReport(
        engine,
        n_states,
        robot.model.mass,
        mass_engine,
        com,
        mj,
        ke,
        grav,
        fd_joint,
        fd_full,
        rt,
        d1,
        d2,
    )
