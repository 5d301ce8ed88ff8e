"""The initial state of a scenario: posture, stance, base offset and foot roll (issue 3).

A foot-roll start rotates the whole standing robot rigidly about one edge of the rolled foot (or
the common toe/heel edge line of both feet), so that it starts at rest on that edge: the heel lifts
for a ``toe`` roll, the toes for ``heel``, the outer edge for ``inner`` and the inner edge for
``outer``. The robot faces +x at home (toes at +x, left foot at +y).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from balancectl.errors import ScenarioError, UnknownNameError
from balancectl.model.ik import PostureTargets, adjust_posture
from balancectl.model.robot import Robot
from balancectl.model.rotations import matrix_to_quat, rotation_about_axis
from balancectl.model.state import RobotState


def initial_posture(robot: Robot, scenario: Any) -> np.ndarray:
    """Home posture with the scenario's overrides [deg -> rad], then the stance adjustments."""
    cfg = robot.config
    q = cfg.q_home.copy()
    for name, deg in scenario.initial_state.posture.items():
        if name not in cfg.joints:
            raise ScenarioError(
                f"initial_state.posture.{name}: {UnknownNameError('joint', name, cfg.joints)}"
            )
        q[cfg.joint_index(name)] = np.radians(deg)
    feet = scenario.stance.feet
    recentre = bool(scenario.initial_state.recentre_com)
    if feet == "both":
        if recentre:
            q = adjust_posture(robot, q, PostureTargets("both", com_over_support=True))
    else:
        welded = scenario.stance.stance_contact == "welded"
        q = adjust_posture(
            robot,
            q,
            PostureTargets(
                feet,
                swing_lift=float(scenario.stance.swing_clearance),
                com_over_support=recentre or not welded,
            ),
        )
    return q


def foot_roll_pivot(
    robot: Robot, s: RobotState, feet: str, edge: str
) -> tuple[np.ndarray, np.ndarray, float]:
    """(point on the edge line, unit axis, sign) of the roll: rotating by +angle*sign about the axis
    through the point lifts the foot off everything but that edge."""
    cfg = robot.config
    sides = ["left", "right"] if feet == "both" else [feet]
    if feet == "both" and edge in ("inner", "outer"):
        raise ScenarioError(
            "initial_state.foot_roll.edge: both feet can roll only onto their 'toe' or 'heel' edges "
            f"(the two {edge} edges are not on one line), got {edge!r}"
        )
    points, axes = [], []
    for side in sides:
        T = robot.model.frame_pose(s, cfg.feet[side].sole_frame)
        r = cfg.feet[side].rectangle
        if edge in ("toe", "heel"):
            x = r.x_max if edge == "toe" else r.x_min
            local = np.array([x, 0.5 * (r.y_min + r.y_max), 0.0])
            axes.append(T.rotation[:, 1])
        else:
            # inner edge: towards the other foot (-y for the left foot, +y for the right one)
            inner_y = r.y_min if side == "left" else r.y_max
            outer_y = r.y_max if side == "left" else r.y_min
            y = inner_y if edge == "inner" else outer_y
            local = np.array([0.5 * (r.x_min + r.x_max), y, 0.0])
            axes.append(T.rotation[:, 0])
        points.append(T.translation + T.rotation @ local)
    axis = np.mean(axes, axis=0)
    axis /= np.linalg.norm(axis)
    # sign: rotation about +y by +angle lifts the points behind the pivot (-x) -> toe edge roll;
    # rotation about +x by +angle lifts points at +y relative to the pivot.
    if edge == "toe":
        sign = 1.0
    elif edge == "heel":
        sign = -1.0
    else:
        lifted_side_positive_y = (edge == "inner") == (sides[0] == "left")
        sign = 1.0 if lifted_side_positive_y else -1.0
    return np.mean(points, axis=0), axis, sign


def initial_state(robot: Robot, scenario: Any) -> RobotState:
    """The state at t = 0 in balancectl's conventions (at rest, but for a foot roll's rate)."""
    q = initial_posture(robot, scenario)
    sigma = float(getattr(scenario.initial_state, "perturbation", 0.0))
    if sigma > 0:  # an ensemble member: seeded, so that every run is reproducible
        q = q + np.random.default_rng(int(scenario.seed)).normal(0.0, sigma, q.shape)
    support = scenario.stance.feet
    s = robot.standing_state(q, support=support)
    roll = scenario.initial_state.foot_roll
    if roll is not None:
        pivot, axis, sign = foot_roll_pivot(robot, s, roll.feet, roll.edge)
        R = rotation_about_axis(axis, sign * np.radians(roll.angle_deg))
        p = pivot + R @ (s.p_base - pivot)
        # a roll under way: the rigid body turning about the edge line, omega = rate * sign * axis,
        # so every point moves as omega x (point - pivot) (the edge itself stays put)
        omega = np.radians(float(getattr(roll, "rate_deg_s", 0.0))) * sign * axis
        v = np.cross(omega, p - pivot)
        s = RobotState(p, matrix_to_quat(R @ s.R_world_base), s.q_j, v, omega, s.dq_j)
    offset = np.asarray(scenario.initial_state.base_offset, dtype=float)
    if np.any(offset):
        s = RobotState(s.p_base + offset, s.quat_world_base, s.q_j, s.v_base, s.omega_base, s.dq_j)
    return s
