"""Every quantity of the model wrapper against an independent definition (issue 2).

Finite differences on the manifold for Jacobians and J_dot nu (the configuration is moved along the
mixed velocity, see RobotState.integrate), Pinocchio's own momentum for the centroidal map,
Lemma 1 of Nava et al. 2016 (eqs. 3-6) and Kanamiya's momentum equilibrium (eqs. 6-7).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from balancectl.model.rotations import log_so3
from balancectl.model.sampling import aba_mixed, random_state

N_RANDOM = 5
EPS = 1e-6


def _columns(s, f):
    """Central finite difference of f(state) along each unit mixed velocity e_i."""
    cols = []
    for i in range(6 + s.n):
        e = np.zeros(6 + s.n)
        e[i] = 1.0
        cols.append(f(s.integrate(e, EPS), s.integrate(e, -EPS)))
    return np.column_stack(cols)


def test_sole_jacobians_match_finite_differences(icub, rng):
    """Sole twists [p_dot; omega] = J nu: each column of J equals the finite difference of the sole
    position and orientation (log map) along the unit velocity, to 1e-6."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        for side, foot in icub.config.feet.items():

            def fd(sp, sm, name=foot.sole_frame):
                Tp, Tm = icub.model.frame_pose(sp, name), icub.model.frame_pose(sm, name)
                return np.concatenate(
                    [
                        (Tp.translation - Tm.translation) / (2 * EPS),
                        log_so3(Tp.rotation @ Tm.rotation.T) / (2 * EPS),
                    ]
                )

            assert np.abs(_columns(s, fd) - mq.feet[side].J).max() < 1e-6, side


def test_com_jacobian_matches_finite_differences(icub, rng):
    """v_com = J_com nu, each column against the finite difference of the CoM position."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        J_fd = _columns(s, lambda sp, sm: (icub.model.com(sp) - icub.model.com(sm)) / (2 * EPS))
        mq = icub.model.compute(s)
        assert np.abs(J_fd - mq.J_com).max() < 1e-6
        assert np.abs(mq.J_com @ s.nu - mq.v_com).max() < 1e-10


@pytest.mark.parametrize("what", ["feet", "com", "A"])
def test_jdot_nu_matches_finite_differences(icub, rng, what):
    """J_dot nu = d/dt (J(q) nu) along nu with nu held constant (mixed coordinates): central
    differences, to 1e-5 relative."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        nu = s.nu
        mq = icub.model.compute(s)
        mp, mm = icub.model.compute(s.integrate(nu, EPS)), icub.model.compute(s.integrate(nu, -EPS))
        if what == "feet":
            pairs = [
                ((mp.feet[k].J - mm.feet[k].J) @ nu / (2 * EPS), mq.feet[k].Jdot_nu)
                for k in mq.feet
            ]
        elif what == "com":
            pairs = [((mp.J_com - mm.J_com) @ nu / (2 * EPS), mq.Jdot_nu_com)]
        else:
            pairs = [((mp.A - mm.A) @ nu / (2 * EPS), mq.Adot_nu)]
        for fd, ref in pairs:
            assert np.abs(fd - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())


def test_centroidal_momentum_matches_pinocchio_and_mass_times_com_velocity(icub, rng):
    """H = A nu equals pinocchio.computeCentroidalMomentum, and its linear part is m v_com."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        q, v = icub.model.to_pinocchio(s)
        hg = pin.computeCentroidalMomentum(icub.model.model, icub.model.data, q, v)
        assert np.abs(mq.H - hg.np).max() < 1e-10
        assert np.abs(mq.H[:3] - mq.mass * mq.v_com).max() < 1e-10


def test_mass_matrix_is_symmetric_positive_definite_and_h_matches_aba(icub, rng):
    """M = M^T > 0, and M^-1 (B tau - h) equals ABA's acceleration."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        assert np.abs(mq.M - mq.M.T).max() == 0.0
        assert np.linalg.eigvalsh(mq.M).min() > 0.0
        tau = rng.uniform(-5, 5, icub.n)
        B_tau = np.concatenate([np.zeros(6), tau])
        assert np.abs(np.linalg.solve(mq.M, B_tau - mq.h) - aba_mixed(icub, s, tau)).max() < 1e-8


def test_lemma1_block_diagonal_mass_matrix(icub, rng):
    """Lemma 1, eq. (6a): M_bar = T^-T M T^-1 is block diagonal to 1e-9 with
    M_bar_b = diag(m 1_3, I(q)), I the locked inertia about the CoM (Pinocchio's Ig)."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        L = mq.lemma1
        assert np.abs(L.M_bar[:6, 6:]).max() < 1e-9
        q, _ = icub.model.to_pinocchio(s)
        pin.ccrba(icub.model.model, icub.model.data, q, np.zeros(icub.model.model.nv))
        Ig = icub.model.data.Ig.matrix()
        expected = np.zeros((6, 6))
        expected[:3, :3] = mq.mass * np.eye(3)
        expected[3:, 3:] = Ig[3:, 3:]
        assert np.abs(L.M_bar_b - expected).max() < 1e-9
        assert np.abs(L.T @ L.T_inv - np.eye(6 + icub.n)).max() < 1e-12


def test_lemma1_centroidal_momentum_matrix_and_gravity(icub, rng):
    """J_G T^-1 = [M_bar_b 0] (Sec. IV), G_bar = T^-T G = m g e_3 (eq. 6c), nu_bar = (v_com, omega_avg, dq)
    and the sole Jacobians' base block has the form of eq. (6d)."""
    from balancectl.model.rotations import skew

    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        L = mq.lemma1
        JG_bar = mq.A @ L.T_inv
        assert np.abs(JG_bar[:, :6] - L.M_bar_b).max() < 1e-9
        assert np.abs(JG_bar[:, 6:]).max() < 1e-9
        G_bar = L.T_inv.T @ mq.g
        e3 = np.zeros(6 + icub.n)
        e3[2] = mq.mass * 9.81
        assert np.abs(G_bar - e3).max() < 1e-9
        assert np.abs(L.nu_bar[:3] - mq.v_com).max() < 1e-10
        assert np.abs(L.nu_bar[3:6] - np.linalg.solve(mq.I_com, mq.H[3:])).max() < 1e-10
        for k, f in mq.feet.items():
            Jb = np.eye(6)
            Jb[:3, 3:] = -skew(f.p - mq.p_com)
            assert np.abs(L.J_bar[k][:, :6] - Jb).max() < 1e-9


def test_lemma1_dynamics_h_bar_predicts_nu_bar_dot(icub, rng):
    """Eq. (5): M_bar nu_bar_dot + h_bar = B tau. The prediction nu_bar_dot = M_bar^-1 (B tau - h_bar)
    equals the finite difference of nu_bar = T(q) nu along the true motion (ABA, central
    difference), to 1e-5 relative; and J_bar_dot nu_bar is the drift of J_bar nu_bar = J nu."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        tau = rng.uniform(-5, 5, icub.n)
        mq = icub.model.compute(s)
        L = mq.lemma1
        B_tau = np.concatenate([np.zeros(6), tau])
        pred = np.linalg.solve(L.M_bar, B_tau - L.h_bar)
        nu_dot = aba_mixed(icub, s, tau)

        def moved(eps, s=s, nu_dot=nu_dot):
            return s.integrate(s.nu, eps).with_velocity(s.nu + eps * nu_dot)

        mp, mm = icub.model.compute(moved(EPS)), icub.model.compute(moved(-EPS))
        fd = (mp.lemma1.nu_bar - mm.lemma1.nu_bar) / (2 * EPS)
        assert np.abs(fd - pred).max() <= 1e-5 * np.abs(pred).max()
        # constraint drift: d/dt (J nu) = J nu_dot + J_dot nu = J_bar nu_bar_dot + J_bar_dot nu_bar
        for k, f in mq.feet.items():
            lhs = f.J @ nu_dot + f.Jdot_nu
            rhs = L.J_bar[k] @ pred + L.Jdot_nu_bar[k]
            assert np.abs(lhs - rhs).max() < 1e-8


def test_kanamiya_momentum_equilibrium(icub, rng):
    """Kanamiya 2018, eqs. (6)-(7): H_CM dtheta = M_C V_C - M_C V_M with V_C = [v_C; omega_C],
    V_M = [v_C; omega_B], omega_C = I_C^-1 l_C, to 1e-9 (l_C from Pinocchio's own momentum)."""
    for _ in range(N_RANDOM):
        s = random_state(icub, rng)
        mq = icub.model.compute(s)
        q, v = icub.model.to_pinocchio(s)
        hg = pin.computeCentroidalMomentum(icub.model.model, icub.model.data, q, v).np
        M_C = np.zeros((6, 6))
        M_C[:3, :3] = mq.mass * np.eye(3)
        M_C[3:, 3:] = mq.I_com
        omega_C = np.linalg.solve(mq.I_com, hg[3:])
        V_C = np.concatenate([mq.v_com, omega_C])
        V_M = np.concatenate([mq.v_com, s.omega_base])
        H_CM = np.vstack([np.zeros((3, icub.n)), mq.H_C])
        lhs = H_CM @ s.dq_j
        assert np.abs(lhs - (M_C @ V_C - M_C @ V_M)).max() < 1e-9
        # eq. (7) and (9): the coupling angular velocity J_omega dtheta = omega_C - omega_B
        J_omega = np.linalg.solve(mq.I_com, mq.H_C)
        assert np.abs(J_omega @ s.dq_j - (omega_C - s.omega_base)).max() < 1e-9


def test_home_posture_stands_flat_on_the_ground(icub):
    """At the home posture both soles are flat (z up) on z = 0, the robot faces +x, and the CoM lies
    above the support polygon."""
    s = icub.standing_state()
    mq = icub.model.compute(s)
    for f in mq.feet.values():  # the two soles of the model are parallel to ~1e-5 rad
        assert abs(f.p[2]) < 2e-5
        assert np.abs(f.R - np.eye(3)).max() < 1e-4
    ys = sorted(f.p[1] for f in mq.feet.values())
    assert ys[0] < mq.p_com[1] < ys[1]
    assert abs(mq.p_com[0] - mq.feet["left"].p[0]) < 0.08
