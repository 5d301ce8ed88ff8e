"""The quasi-velocity maps of Kanamiya 2018 ("Balance Control With Relative Angular
Momentum/Velocity"), Sec. 2-3, built from the mixed-coordinate model of
:class:`balancectl.model.pinocchio_model.ModelQuantities`.

The paper's generalized velocity is the quasi-velocity q_dot_M = (V_M, theta_dot) with
V_M = [v_C; omega_B]: the CoM velocity [m/s] and the base-link angular velocity [rad/s], both in
world axes. balancectl's model velocity is the mixed nu = [v_B; omega_B; theta_dot] (v_B: world
velocity of the base origin). The two differ only in the linear base part,

    v_C = J_com nu = J_com,b [v_B; omega_B] + J_com,j theta_dot,

so with X = [J_com,b; 0 1] (6x6, = [[1, -S(p_C - p_B)], [0, 1]]):

    [v_B; omega_B] = X^-1 (V_M - [J_com,j; 0] theta_dot).

A frame twist [p_dot; omega] = J_F nu (world-aligned at the frame origin) then reads

    J_F nu = (J_F,b X^-1) V_M + (J_F,j - J_F,b X^-1 [J_com,j; 0]) theta_dot = C^T V_M + J theta_dot,

which is eq. (4) for the frames in contact (C_c, J_c) and eq. (5) for the free end links (C_m, J_m).
For a sole, C^T = [[1, -S(p_F - p_C)], [0, 1]]: the twist of the frame rigidly moving with the CoM
translation and the base rotation. Every map here is a plain function of ``mq``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from balancectl.model.pinocchio_model import ModelQuantities


class TwistMaps(NamedTuple):
    """The pair of eq. (4) or (5): twists = C.T @ V_M + J @ theta_dot."""

    C: np.ndarray  # (6, c) contact (or mobility) map; C.T is (c, 6)
    J: np.ndarray  # (c, n) joint-space Jacobian in those directions


class AngularMomentumSplit(NamedTuple):
    """Eq. (2), angular rows: l_C = I_C omega_B + H_C theta_dot [kg m^2/s], world axes at the CoM."""

    crb: np.ndarray  # (3,) I_C omega_B: the composite-rigid-body part
    coupling: np.ndarray  # (3,) H_C theta_dot: the coupling angular momentum (CAM)


def quasi_velocity(mq: ModelQuantities) -> np.ndarray:
    """V_M = [v_C; omega_B] (6,) [m/s; rad/s] of Sec. 2 at the state of ``mq``."""
    return np.concatenate([mq.v_com, mq.state.omega_base])


def base_velocity_map(mq: ModelQuantities) -> tuple[np.ndarray, np.ndarray]:
    """(X_inv, Q) with [v_B; omega_B] = X_inv V_M + Q theta_dot: the change from the quasi-velocity
    of Kanamiya 2018 (Sec. 2) to balancectl's mixed base velocity. X_inv (6, 6), Q (6, n)."""
    X = np.eye(6)
    X[:3, :] = mq.J_com[:, :6]
    X_inv = np.linalg.inv(X)
    Q = -X_inv[:, :3] @ mq.J_com[:, 6:]
    return X_inv, Q


def twist_maps(mq: ModelQuantities, J_frames: Sequence[np.ndarray]) -> TwistMaps:
    """C and J for the stacked frame Jacobians ``J_frames`` (each (6, 6+n), mixed coordinates):
    the stacked twists equal C.T @ V_M + J @ theta_dot (module docstring)."""
    J_F = np.vstack(J_frames) if len(J_frames) else np.zeros((0, 6 + mq.n))
    X_inv, Q = base_velocity_map(mq)
    C_T = J_F[:, :6] @ X_inv
    J = J_F[:, 6:] + J_F[:, :6] @ Q
    return TwistMaps(np.ascontiguousarray(C_T.T), J)


def contact_maps(mq: ModelQuantities, feet: Sequence[str]) -> TwistMaps:
    """C_c (6, c) and J_c (c, n) of eq. (4) of Kanamiya 2018, C_c^T V_M + J_c theta_dot = 0, for
    the soles ``feet`` in full contact (six constraints each: c = 12 in double stance)."""
    return twist_maps(mq, [mq.feet[side].J for side in feet])


def mobility_maps(mq: ModelQuantities, frames: Sequence[str]) -> TwistMaps:
    """C_m (6, eta) and J_m (eta, n) of eq. (5) of Kanamiya 2018,
    C_m^T V_M + J_m theta_dot = V_bar^m, for the free soles ``frames`` (the swing foot: eta = 6)."""
    return twist_maps(mq, [mq.feet[side].J for side in frames])


def coupling_angular_velocity_jacobian(mq: ModelQuantities) -> np.ndarray:
    """J_omega = I_C^-1 H_C (3, n) of eq. (9) of Kanamiya 2018: J_omega theta_dot = omega_C - omega_B,
    the coupling angular velocity balancing the relative angular velocity (RAV)."""
    return np.linalg.solve(mq.I_com, mq.H_C)


def system_angular_velocity(mq: ModelQuantities) -> np.ndarray:
    """omega_C = I_C^-1 l_C (3,) [rad/s] (Kanamiya 2018, after eq. 9): the angular velocity of the
    whole system, l_C the centroidal angular momentum."""
    return np.linalg.solve(mq.I_com, mq.H[3:])


def angular_momentum_split(mq: ModelQuantities) -> AngularMomentumSplit:
    """The CRB and coupling parts of the centroidal angular momentum, eq. (2) of Kanamiya 2018."""
    s = mq.state
    return AngularMomentumSplit(mq.I_com @ s.omega_base, mq.H_C @ s.dq_j)
