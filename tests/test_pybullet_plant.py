"""The PyBullet plant's actuation modes and contact sensing."""

from __future__ import annotations

import numpy as np

from balancectl.sim.plant import PlantOptions
from balancectl.sim.pybullet_plant import PyBulletPlant


def test_stiff_servo_holds_the_standing_posture_within_1e_3_rad(icub):
    """Servo actuation (position gain 0.5, velocity gain 1, model torque limits) keeps iCub standing
    on two feet at its home posture, every joint within 1e-3 rad, over 2 s at dt = 1 ms."""
    w = PyBulletPlant(icub)
    try:
        s0 = icub.standing_state()
        w.reset(s0)
        worst = 0.0
        for k in range(2000):
            w.apply_position_servo(s0.q_j, np.zeros(icub.n), 0.5, 1.0, icub.config.tau_max)
            w.step()
            if k > 200:
                worst = max(worst, float(np.abs(w.read_state().q_j - s0.q_j).max()))
        assert worst < 1e-3
        assert w.read_state().p_base[2] > 0.55
        assert np.abs(w.applied_torques()).max() > 0.1  # the servo does work against gravity
    finally:
        w.close()


def test_uncontrolled_robot_falls(icub):
    """Physical sanity: with zero torques iCub collapses (its base drops by more than 10 cm in 2 s)."""
    w = PyBulletPlant(icub)
    try:
        s0 = icub.standing_state()
        w.reset(s0)
        for _ in range(2000):
            w.apply_torques(np.zeros(icub.n))
            w.step()
        assert w.read_state().p_base[2] < s0.p_base[2] - 0.1
    finally:
        w.close()


def test_welded_foot_stays_put_under_gravity(icub):
    """A welded foot (Assumption 1 of Nava et al.) does not move while the robot sags about it."""
    w = PyBulletPlant(icub)
    try:
        s0 = icub.standing_state(support="left")
        w.reset(s0)
        w.weld_foot("left")
        c0 = w.foot_contact("left")
        for _ in range(500):
            w.apply_torques(np.zeros(icub.n))
            w.step()
        c1 = w.foot_contact("left")
        assert np.abs(c1.p_sole - c0.p_sole).max() < 1e-3
        assert np.abs(c1.R_sole - c0.R_sole).max() < 1e-2
    finally:
        w.close()


def test_joint_limits_can_be_turned_off(icub):
    """plant.joint_limits: by default PyBullet stops a joint at its URDF limit; with the limits
    off the same torque drives it far beyond (the measurement of what the limits do)."""
    import pybullet

    ends = {}
    for limits in (True, False):
        w = PyBulletPlant(icub, PlantOptions(ground=False, gravity=0.0, joint_limits=limits))
        try:
            w.reset(icub.standing_state())
            upper = pybullet.getJointInfo(w.body, w.joint_indices[0], physicsClientId=w.p._client)[
                9
            ]
            tau = np.zeros(icub.n)
            tau[0] = 20.0
            for _ in range(1500):
                w.apply_torques(tau)
                w.step()
            ends[limits] = float(w.read_state().q_j[0])
        finally:
            w.close()
    assert abs(ends[True] - upper) < 0.02, (ends, upper)
    assert ends[False] > upper + 1.0, (ends, upper)


def test_one_contact_query_per_step_gives_the_per_link_sums(icub):
    """The plant queries the robot's ground contacts once per step and filters them per foot; the
    foot wrench equals the sum over PyBullet's own per-link query (linkIndexA, a numpy sum here:
    1e-12), the cache is renewed by every step, and the links in contact are PyBullet's."""
    import pybullet

    w = PyBulletPlant(icub)
    try:
        w.reset(icub.standing_state())
        for _ in range(50):
            w.apply_torques(np.zeros(icub.n))
            w.step()
        cid = w._cid
        before = w.foot_contact("left").wrench
        w.apply_torques(np.zeros(icub.n))
        w.step()  # the robot sinks: the contact forces change, and the cache with them
        assert not np.array_equal(w.foot_contact("left").wrench, before)
        for side in ("left", "right"):
            got = w.foot_contact(side)
            pts = pybullet.getContactPoints(
                bodyA=w.body, bodyB=w.plane, linkIndexA=w.foot_link[side], physicsClientId=cid
            )
            assert len(pts) == got.n_points > 0
            f = np.zeros(3)
            m = np.zeros(3)
            for c in pts:
                force = c[9] * np.array(c[7]) + c[10] * np.array(c[11]) + c[12] * np.array(c[13])
                f += force
                m += np.cross(np.array(c[6]) - got.p_sole, force)
            np.testing.assert_allclose(got.wrench, np.concatenate([f, m]), rtol=1e-12, atol=1e-9)
        links = {
            pybullet.getJointInfo(w.body, c[3], physicsClientId=cid)[12].decode()
            for c in pybullet.getContactPoints(bodyA=w.body, bodyB=w.plane, physicsClientId=cid)
        }
        assert w.ground_contact_links() == links == {"l_foot", "r_foot"}
    finally:
        w.close()


def test_quat_rows_is_quat_to_matrix_to_the_bit():
    """The link-pose read (PyBulletPlant._link_frame_pose) takes state.quat_rows for
    rotations.quat_to_matrix: the same operations in the same order (np.linalg.norm of 4 values
    sums them in order), hence the same bits, on random and on near-unit quaternions."""
    from balancectl.model.rotations import quat_to_matrix
    from balancectl.model.state import quat_rows

    rng = np.random.default_rng(7)
    for scale in (1.0, 1e-3, 1e3):
        for _ in range(2000):
            q = rng.normal(size=4) * scale
            for qq in (q, q / np.linalg.norm(q)):
                assert np.array_equal(np.array(quat_rows(tuple(qq.tolist()))), quat_to_matrix(qq))
