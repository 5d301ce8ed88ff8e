"""The robot state in balancectl's conventions (DESIGN.md), shared by both engines and the log.

* floating base = the URDF root link frame B (never PyBullet's base inertial frame);
* ``quat_world_base`` is ``[x, y, z, w]``, rotating base coordinates into world coordinates;
* the base velocity is *mixed*: ``v_base`` is the world-frame velocity of the origin of B and
  ``omega_base`` the world-frame angular velocity of B (Nava et al. 2016, Sec. II-B:
  nu = (I_p_B_dot, I_omega_B, q_j_dot));
* joints in the order of ``models/<robot>.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from balancectl.model.rotations import exp_so3, matrix_to_quat, quat_to_matrix


@dataclass
class RobotState:
    p_base: np.ndarray  # (3,) [m] world position of the base frame origin
    quat_world_base: np.ndarray  # (4,) [-] xyzw, world <- base
    q_j: np.ndarray  # (n,) [rad]
    v_base: np.ndarray  # (3,) [m/s] mixed: world velocity of the base origin
    omega_base: np.ndarray  # (3,) [rad/s] world angular velocity of the base
    dq_j: np.ndarray  # (n,) [rad/s]
    R_world_base: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.p_base = np.asarray(self.p_base, dtype=float).copy()
        q = np.asarray(self.quat_world_base, dtype=float)
        self.quat_world_base = q / np.linalg.norm(q)
        self.q_j = np.asarray(self.q_j, dtype=float).copy()
        self.v_base = np.asarray(self.v_base, dtype=float).copy()
        self.omega_base = np.asarray(self.omega_base, dtype=float).copy()
        self.dq_j = np.asarray(self.dq_j, dtype=float).copy()
        self.R_world_base = quat_to_matrix(self.quat_world_base)

    @property
    def n(self) -> int:
        return self.q_j.size

    @property
    def nu(self) -> np.ndarray:
        """Mixed generalized velocity nu = [v_B; omega_B; dq_j], (6+n,)."""
        return np.concatenate([self.v_base, self.omega_base, self.dq_j])

    @classmethod
    def at_rest(cls, p_base, R_world_base, q_j) -> RobotState:
        n = len(q_j)
        return cls(
            p_base,
            matrix_to_quat(np.asarray(R_world_base)),
            q_j,
            np.zeros(3),
            np.zeros(3),
            np.zeros(n),
        )

    def with_velocity(self, nu: np.ndarray) -> RobotState:
        return RobotState(self.p_base, self.quat_world_base, self.q_j, nu[:3], nu[3:6], nu[6:])

    def integrate(self, nu: np.ndarray, eps: float) -> RobotState:
        """The configuration reached by following the mixed velocity ``nu`` for ``eps`` seconds
        (base origin moves along nu[:3], base rotates by exp(eps S(nu[3:6])) in the world frame),
        with the velocity kept equal to ``nu``. Used by finite-difference tests."""
        R = exp_so3(eps * nu[3:6]) @ self.R_world_base
        return RobotState(
            self.p_base + eps * nu[:3],
            matrix_to_quat(R),
            self.q_j + eps * nu[6:],
            nu[:3],
            nu[3:6],
            nu[6:],
        )

    def copy(self) -> RobotState:
        return RobotState(
            self.p_base, self.quat_world_base, self.q_j, self.v_base, self.omega_base, self.dq_j
        )
