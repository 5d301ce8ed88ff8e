"""Posture adjustment for initial states: a small damped Gauss-Newton inverse kinematics.

Used to lift the swing foot clear in one-foot stance, and to recentre the CoM over the support
(Kanamiya-style foot-roll starts). The base pose is not a variable: it follows from the support
sole(s) lying flat on the ground (``Robot.standing_state``), so every task is relative to them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from balancectl.errors import BalancectlError
from balancectl.model.robot import Robot
from balancectl.model.rotations import log_so3


@dataclass(frozen=True)
class PostureTargets:
    support: str  # 'both', 'left' or 'right'
    swing_lift: float = 0.0  # [m] raise of the non-support sole (one-foot support)
    com_over_support: bool = False  # put the CoM's ground projection at the support centre


def _residual(
    robot: Robot, q: np.ndarray, q0: np.ndarray, t: PostureTargets, ref: dict
) -> np.ndarray:
    s = robot.standing_state(q, support=t.support)
    model, cfg = robot.model, robot.config
    res = []
    if t.support == "both":
        # keep the two soles where they are relative to each other (coplanar, flat)
        Tl, Tr = (model.frame_pose(s, cfg.feet[k].sole_frame) for k in ("left", "right"))
        rel_p = Tl.rotation.T @ (Tr.translation - Tl.translation)
        res += [rel_p - ref["rel_p"], log_so3(Tl.rotation.T @ Tr.rotation)]
        centre = 0.5 * (Tl.translation + Tr.translation)
    else:
        swing = "right" if t.support == "left" else "left"
        Ts = model.frame_pose(s, cfg.feet[t.support].sole_frame)
        Tw = model.frame_pose(s, cfg.feet[swing].sole_frame)
        target = ref["swing_p"] + np.array([0.0, 0.0, t.swing_lift])
        res += [Tw.translation - target, log_so3(Tw.rotation)]
        centre = Ts.translation
    if t.com_over_support:
        res.append(10.0 * (model.com(s)[:2] - centre[:2]))
    res.append(1e-4 * (q - q0))  # stay near the given posture (regularisation)
    return np.concatenate(res)


def adjust_posture(
    robot: Robot, q0: np.ndarray, targets: PostureTargets, iterations: int = 30
) -> np.ndarray:
    """Joint angles near ``q0`` that meet ``targets`` (within joint limits)."""
    m = robot.model.model
    lo, hi = m.lowerPositionLimit[robot.model.idx_q], m.upperPositionLimit[robot.model.idx_q]
    s0 = robot.standing_state(q0, support="both")
    cfg = robot.config
    Tl, Tr = (robot.model.frame_pose(s0, cfg.feet[k].sole_frame) for k in ("left", "right"))
    swing = "right" if targets.support == "left" else "left"
    ref = {"rel_p": Tl.rotation.T @ (Tr.translation - Tl.translation)}
    if targets.support != "both":
        # swing sole target in the frame of the support sole (which standing_state puts at the origin)
        s1 = robot.standing_state(q0, support=targets.support)
        pose = robot.model.frame_pose(s1, cfg.feet[swing].sole_frame)  # held: .translation is a
        ref["swing_p"] = pose.translation.copy()  # view into it, not an owner of its memory
    q = q0.copy()
    eps = 1e-6
    for _ in range(iterations):
        r = _residual(robot, q, q0, targets, ref)
        n_task = r.size - q.size
        if np.abs(r[:n_task]).max() < 1e-7:
            break
        J = np.empty((r.size, q.size))
        for i in range(q.size):
            dq = np.zeros(q.size)
            dq[i] = eps
            J[:, i] = (_residual(robot, q + dq, q0, targets, ref) - r) / eps
        step = -np.linalg.solve(J.T @ J + 1e-8 * np.eye(q.size), J.T @ r)
        q = np.clip(q + step, lo, hi)
    r = _residual(robot, q, q0, targets, ref)
    if np.abs(r[: r.size - q.size]).max() > 1e-4:
        raise BalancectlError(
            f"cannot reach the initial posture targets {targets} (residual {np.abs(r[: -q.size]).max():.2e})"
        )
    return q
