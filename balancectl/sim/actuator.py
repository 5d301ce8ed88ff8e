"""Joint actuators: how a position/velocity command (q_ref, dq_ref) becomes joint torques.

The RAM/V controller of Kanamiya 2018 commands joint *rates* (eq. 15); the runner integrates them
into a servo reference and an actuator turns that into motion. Two actuators
(``controller.servo.type``):

* ``pd`` (default): an explicit, engine-neutral torque-level PD servo computed in the loop at every
  physics step and applied through ``Plant.apply_torques``:

      tau = sat(K (q_ref - q) + D (dq_ref - dq) [+ g_j(q)]),   sat: |tau_i| <= tau_max,i

  with per-joint stiffness K [N m/rad], damping D [N m s/rad], the motor torque limits of
  ``models/<robot>.yaml`` and optionally the model's joint gravity torques g_j(q) (the joint rows of
  Pinocchio's generalized gravity at the measured state: the torques that hold each joint's
  distal subtree against gravity with the base fixed). A joint under a static load tau_load
  deflects by tau_load / K (tests/test_actuator.py).

  iCub's defaults (``models/icub.yaml`` ``defaults.servo``) are the position-control PID gains of
  iCub's own simulation model, robotology/icub-models ``iCub/conf/gazebo_icub_left_leg.ini``,
  ``gazebo_icub_right_leg.ini``, ``gazebo_icub_torso.ini``, ``gazebo_icub_left_arm_no_hand.ini``
  (``[POSITION_CONTROL]``, ``controlUnits metric_units``, i.e. per degree): legs kp 17.453 N m/deg
  = 1000 N m/rad, torso and arms kp 1.745 N m/deg = 100 N m/rad, kd 0.174 N m s/deg = 10 N m s/rad
  everywhere (their ki of 0.174 is left out: a PD, no integral). No gravity feed-forward there.

* ``rigid_engine``: the engine's own position servo (PyBullet's POSITION_CONTROL, which Bullet
  solves as a velocity constraint: rigid up to the torque limit whatever its gains), kept as a
  named option to compare with; only engines that have one (``Plant.apply_position_servo``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from balancectl.controllers.base import broadcast_gain
from balancectl.errors import ScenarioError

ACTUATOR_TYPES = ("pd", "rigid_engine")


@dataclass(frozen=True)
class PDServo:
    """tau = sat(K (q_ref - q) + D (dq_ref - dq) + tau_ff) (module docstring)."""

    stiffness: np.ndarray  # (n,) K [N m/rad]
    damping: np.ndarray  # (n,) D [N m s/rad]
    tau_max: np.ndarray  # (n,) [N m] > 0
    gravity_feedforward: bool = False
    _tau_min: np.ndarray = field(init=False, repr=False, compare=False)  # -tau_max

    def __post_init__(self) -> None:
        n = self.tau_max.shape[0]
        for name in ("stiffness", "damping"):
            a = getattr(self, name)
            if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ScenarioError(
                    f"controller.servo.{name}: expected {n} finite numbers >= 0, got {a.tolist()}"
                )
        object.__setattr__(self, "_tau_min", -self.tau_max)  # once, not every physics step

    def torques(
        self,
        q_ref: np.ndarray,
        dq_ref: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        tau_ff: np.ndarray | None = None,
    ) -> np.ndarray:
        """The saturated joint torques (n,) [N m]; ``tau_ff`` the feed-forward (gravity) or None."""
        tau = self.stiffness * (q_ref - q) + self.damping * (dq_ref - dq)
        if tau_ff is not None:
            tau = tau + tau_ff
        return np.minimum(np.maximum(tau, self._tau_min), self.tau_max)  # np.clip, cheaper


def pd_servo_from(
    servo: Any, defaults: dict[str, Any], joints: list[str], tau_max: np.ndarray
) -> PDServo:
    """The PD servo of a scenario's ``controller.servo`` block, its null gains taken from the
    robot's ``defaults.servo`` (``models/<robot>.yaml``)."""
    n = len(joints)
    gains = {}
    for key in ("stiffness", "damping"):
        value = getattr(servo, key, None)
        if value is None:
            value = defaults.get(key)
        if value is None:
            raise ScenarioError(
                f"controller.servo.{key}: no value, and the robot has no default "
                "(models/<robot>.yaml defaults.servo)"
            )
        gains[key] = broadcast_gain(value, n, joints, what=f"controller.servo.{key}")
    return PDServo(
        gains["stiffness"],
        gains["damping"],
        np.asarray(tau_max, dtype=float),
        bool(getattr(servo, "gravity_feedforward", False)),
    )
