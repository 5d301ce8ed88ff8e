"""The quasi-velocity maps of Kanamiya 2018 (balancectl/controllers/quasi_velocity.py), eqs. (2),
(4), (5), (9), against the model wrapper and against independent definitions (finite differences
of the sole poses, Pinocchio's own centroidal momentum), at seeded random states."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from balancectl.controllers.quasi_velocity import (
    angular_momentum_split,
    base_velocity_map,
    contact_maps,
    coupling_angular_velocity_jacobian,
    mobility_maps,
    quasi_velocity,
    system_angular_velocity,
)
from balancectl.model.rotations import log_so3, skew
from balancectl.model.sampling import random_state

N_RANDOM = 5
EPS = 1e-6


def test_contact_map_reproduces_both_sole_twists(icub, rng):
    """Eq. (4): for both soles (c = 12), C_c^T V_M + J_c theta_dot equals the stacked sole twists
    J_F nu of the model, to 1e-9, at random states with random velocities."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        maps = contact_maps(mq, ("left", "right"))
        assert maps.C.shape == (6, 12) and maps.J.shape == (12, icub.n)
        twists = np.concatenate([mq.feet[k].J @ s.nu for k in ("left", "right")])
        assert np.abs(maps.C.T @ quasi_velocity(mq) + maps.J @ s.dq_j - twists).max() < 1e-9


def test_mobility_map_reproduces_the_swing_sole_twist_by_finite_differences(icub, rng):
    """Eq. (5): C_m^T V_M + J_m theta_dot for one sole equals its twist [p_dot; omega] measured by
    central finite differences of its pose along the motion (an independent definition), to 1e-7."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        for side, foot in icub.config.feet.items():
            maps = mobility_maps(mq, (side,))
            Tp = icub.model.frame_pose(s.integrate(s.nu, EPS), foot.sole_frame)
            Tm = icub.model.frame_pose(s.integrate(s.nu, -EPS), foot.sole_frame)
            fd = np.concatenate(
                [
                    (Tp.translation - Tm.translation) / (2 * EPS),
                    log_so3(Tp.rotation @ Tm.rotation.T) / (2 * EPS),
                ]
            )
            assert np.abs(maps.C.T @ quasi_velocity(mq) + maps.J @ s.dq_j - fd).max() < 1e-7


def test_contact_map_is_the_rigid_transport_from_the_com(icub, rng):
    """C^T of a sole is [[1, -S(p_F - p_C)], [0, 1]] (the twist the sole would have moving rigidly
    with the CoM velocity and the base angular velocity), to 1e-9."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        for side in ("left", "right"):
            C_T = contact_maps(mq, (side,)).C.T
            expected = np.eye(6)
            expected[:3, 3:] = -skew(mq.feet[side].p - mq.p_com)
            assert np.abs(C_T - expected).max() < 1e-9


def test_base_velocity_map_recovers_the_mixed_base_velocity(icub, rng):
    """[v_B; omega_B] = X^-1 V_M + Q theta_dot (the change from Kanamiya's quasi-velocity to the
    mixed base velocity), to 1e-9."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        X_inv, Q = base_velocity_map(mq)
        nu_b = X_inv @ quasi_velocity(mq) + Q @ s.dq_j
        assert np.abs(nu_b - s.nu[:6]).max() < 1e-9


def test_coupling_angular_velocity_balances_the_relative_angular_velocity(icub, rng):
    """Eq. (9): J_omega theta_dot = omega_C - omega_B, with omega_C = I_C^-1 l_C and l_C from
    Pinocchio's computeCentroidalMomentum (independent of the centroidal map A), to 1e-9."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        q, v = icub.model.to_pinocchio(s)
        l_C = pin.computeCentroidalMomentum(icub.model.model, icub.model.data, q, v).angular
        omega_C = np.linalg.solve(mq.I_com, l_C)
        J_omega = coupling_angular_velocity_jacobian(mq)
        assert J_omega.shape == (3, icub.n)
        assert np.abs(J_omega @ s.dq_j - (omega_C - s.omega_base)).max() < 1e-9
        assert np.abs(system_angular_velocity(mq) - omega_C).max() < 1e-9


def test_angular_momentum_is_crb_plus_coupling(icub, rng):
    """Eq. (2), angular rows: l_C = I_C omega_B + H_C theta_dot (CRB part + coupling part), against
    Pinocchio's centroidal momentum, to 1e-9; with the joints locked the coupling part vanishes."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        q, v = icub.model.to_pinocchio(s)
        l_C = pin.computeCentroidalMomentum(icub.model.model, icub.model.data, q, v).angular
        split = angular_momentum_split(mq)
        assert np.abs(split.crb + split.coupling - l_C).max() < 1e-9
        locked = s.with_velocity(np.concatenate([s.nu[:6], np.zeros(icub.n)]))
        assert np.abs(angular_momentum_split(icub.model.compute(locked)).coupling).max() == 0.0
