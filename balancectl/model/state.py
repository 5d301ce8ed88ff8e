"""The robot state in balancectl's conventions (DESIGN.md), shared by both engines and the log.

* floating base = the URDF root link frame B (never PyBullet's base inertial frame);
* ``quat_world_base`` is ``[x, y, z, w]``, rotating base coordinates into world coordinates;
* the base velocity is *mixed*: ``v_base`` is the world-frame velocity of the origin of B and
  ``omega_base`` the world-frame angular velocity of B (Nava et al. 2016, Sec. II-B:
  nu = (I_p_B_dot, I_omega_B, q_j_dot));
* joints in the order of ``models/<robot>.yaml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from balancectl.model.rotations import exp_so3, matrix_to_quat, quat_to_matrix

Quat = tuple[float, float, float, float]
Rows3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


# rotations.quat_to_matrix and matrix_to_quat on Python floats, for PyBulletPlant.read_state (each numpy call
# costs 1-4 us here, these ~1 us). Same operations in the same order, hence the same bits: the norm
# is the square root of the sum of squares taken in order, as numpy's dot of 4 elements (checked
# bit for bit against the numpy versions on random input). Finite, nonzero input only.
def unit_quat(x: float, y: float, z: float, w: float) -> Quat:
    """q / |q| (np.linalg.norm)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def quat_rows(q: Quat) -> Rows3:
    """The rows of rotations.quat_to_matrix(q)."""
    x, y, z, w = unit_quat(*q)
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def rows_quat(R: Rows3 | list[list[float]]) -> Quat:
    """rotations.matrix_to_quat of a rotation matrix given by its rows."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    tr = r00 + r11 + r22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, s / 4)
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = (s / 4, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s)
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = ((r01 + r10) / s, s / 4, (r12 + r21) / s, (r02 - r20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = ((r02 + r20) / s, (r12 + r21) / s, s / 4, (r10 - r01) / s)
    x, y, z, w = unit_quat(*q)
    return (x, y, z, w) if w >= 0 else (-x, -y, -z, -w)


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

    @classmethod
    def from_rotation(
        cls,
        p_base: np.ndarray,
        R_world_base: Rows3 | list[list[float]],
        q_j: np.ndarray,
        v_base: np.ndarray,
        omega_base: np.ndarray,
        dq_j: np.ndarray,
    ) -> RobotState:
        """RobotState(p_base, matrix_to_quat(R), q_j, v_base, omega_base, dq_j) with the same bits,
        faster (PyBulletPlant.read_state, every tick): the arrays are taken as they are (fresh float
        arrays the caller gives away), the rotation (finite) as rows of Python floats."""
        q = unit_quat(*rows_quat(R_world_base))  # __post_init__ normalises once more
        s = cls.__new__(cls)
        s.p_base = p_base
        s.quat_world_base = np.array(q)
        s.q_j = q_j
        s.v_base = v_base
        s.omega_base = omega_base
        s.dq_j = dq_j
        s.R_world_base = np.array(quat_rows(q))
        return s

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
