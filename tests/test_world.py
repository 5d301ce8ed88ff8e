"""The PyBullet world's actuation modes and contact sensing."""

from __future__ import annotations

import numpy as np

from balancectl.sim.world import World


def test_stiff_servo_holds_the_standing_posture_within_1e_3_rad(icub):
    """Servo actuation (position gain 0.5, velocity gain 1, model torque limits) keeps iCub standing
    on two feet at its home posture, every joint within 1e-3 rad, over 2 s at dt = 1 ms."""
    w = World(icub)
    try:
        s0 = icub.standing_state()
        w.set_state(s0)
        worst = 0.0
        for k in range(2000):
            w.apply_servo(s0.q_j, np.zeros(icub.n), 0.5, 1.0, icub.config.tau_max)
            w.step()
            if k > 200:
                worst = max(worst, float(np.abs(w.get_state().q_j - s0.q_j).max()))
        assert worst < 1e-3
        assert w.get_state().p_base[2] > 0.55
        assert np.abs(w.joint_torques_applied()).max() > 0.1  # the servo does work against gravity
    finally:
        w.close()


def test_uncontrolled_robot_falls(icub):
    """Physical sanity: with zero torques iCub collapses (its base drops by more than 10 cm in 2 s)."""
    w = World(icub)
    try:
        s0 = icub.standing_state()
        w.set_state(s0)
        for _ in range(2000):
            w.apply_torques(np.zeros(icub.n))
            w.step()
        assert w.get_state().p_base[2] < s0.p_base[2] - 0.1
    finally:
        w.close()


def test_welded_foot_stays_put_under_gravity(icub):
    """A welded foot (Assumption 1 of Nava et al.) does not move while the robot sags about it."""
    w = World(icub)
    try:
        s0 = icub.standing_state(support="left")
        w.set_state(s0)
        w.weld_foot("left")
        p0, R0 = w.sole_pose("left")
        for _ in range(500):
            w.apply_torques(np.zeros(icub.n))
            w.step()
        p1, R1 = w.sole_pose("left")
        assert np.abs(p1 - p0).max() < 1e-3 and np.abs(R1 - R0).max() < 1e-2
    finally:
        w.close()


def test_joint_limits_can_be_turned_off(icub):
    """plant.joint_limits: by default PyBullet stops a joint at its URDF limit; with the limits
    off the same torque drives it far beyond (the measurement of what the limits do)."""
    import pybullet

    ends = {}
    for limits in (True, False):
        w = World(icub, ground=False, gravity=0.0, joint_limits=limits)
        try:
            w.set_state(icub.standing_state())
            upper = pybullet.getJointInfo(w.body, w.joint_indices[0], physicsClientId=w.p._client)[
                9
            ]
            tau = np.zeros(icub.n)
            tau[0] = 20.0
            for _ in range(1500):
                w.apply_torques(tau)
                w.step()
            ends[limits] = float(w.get_state().q_j[0])
        finally:
            w.close()
    assert abs(ends[True] - upper) < 0.02, (ends, upper)
    assert ends[False] > upper + 1.0, (ends, upper)
