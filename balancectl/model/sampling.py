"""Random states and Pinocchio's forward dynamics in balancectl's coordinates: the model-side
references of the engine-agreement checks (sim/agreement.py), of the mock plant and of the
controller tests, none of which needs an engine."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from balancectl.model.robot import Robot
from balancectl.model.rotations import exp_so3, matrix_to_quat
from balancectl.model.state import RobotState


def random_state(
    robot: Robot, rng: np.random.Generator, velocity: float = 1.0, spread: float = 0.4
) -> RobotState:
    """A random state: posture within the joint limits (10% margin: engines enforce limits as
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


def aba_mixed(robot: Robot, s: RobotState, tau: np.ndarray) -> np.ndarray:
    """Pinocchio's forward dynamics (ABA) with no contact, as the mixed-coordinate acceleration
    nu_dot = d/dt [v_B; omega_B; dq_j] (v_B the world velocity of the base origin)."""
    model = robot.model
    q, v = model.to_pinocchio(s)
    S = model.selection(s.R_world_base)
    tau_pin = np.zeros(model.model.nv)
    tau_pin[model.idx_v] = tau
    a_pin = pin.aba(model.model, model.data, q, v, tau_pin)
    a0 = np.zeros(model.model.nv)  # S_dot nu
    a0[:3] = -s.R_world_base.T @ np.cross(s.omega_base, s.v_base)
    return S.T @ (a_pin - a0)
