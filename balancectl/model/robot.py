"""A robot ready for both engines: its YAML, the prepared URDF, the Pinocchio model, and the home
configuration standing on the ground."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import pinocchio as pin

from balancectl.model.config import RobotConfig, load_robot_config
from balancectl.model.pinocchio_model import PinocchioModel
from balancectl.model.state import RobotState
from balancectl.model.urdf import PreparedUrdf, prepare_urdf, urdf_joint_dynamics


@dataclass
class Robot:
    config: RobotConfig
    urdf: PreparedUrdf
    model: PinocchioModel

    @cached_property
    def urdf_link_names(self) -> frozenset[str]:
        """The links of the prepared URDF (Pinocchio's BODY frames): what pushes and contacts name."""
        m = self.model.model
        return frozenset(f.name for f in m.frames if f.type == pin.FrameType.BODY)

    @cached_property
    def urdf_joint_damping(self) -> np.ndarray:
        """Each controlled joint's ``<dynamics damping>`` of the prepared URDF [N m s/rad], in
        the YAML's joint order (iCubGazeboV2_5: 1.0 everywhere; TALOS: 1.0 torso and arms, 0 legs)."""
        return urdf_joint_dynamics(self.urdf.text, self.config.joints, "damping")

    @property
    def n(self) -> int:
        return self.config.n

    def standing_state(self, q_j: np.ndarray | None = None, support: str = "both") -> RobotState:
        """Base pose that puts the sole(s) flat on the ground plane z = 0 at posture ``q_j``.

        The robot faces +x: the mean sole frame is aligned with the world (sole x axis = toes
        direction = world +x, z up), and the world origin lies midway between the soles on the
        ground (``support`` = 'both'), or under the one sole given ('left' or 'right').
        """
        q_j = self.config.q_home if q_j is None else np.asarray(q_j, dtype=float)
        s0 = RobotState.at_rest(np.zeros(3), np.eye(3), q_j)
        sides = list(self.config.feet) if support == "both" else [support]
        poses = [self.model.frame_pose(s0, self.config.feet[k].sole_frame) for k in sides]
        # Average orientation of the soles in the base frame (they are parallel at a sensible
        # standing posture; the mean is taken on SO(3) through the log).
        R0 = poses[0].rotation
        w = np.mean([pin.log3(R0.T @ p.rotation) for p in poses], axis=0)
        R_base_sole = R0 @ pin.exp3(w)
        R_world_base = R_base_sole.T
        p_mid_base = np.mean([p.translation for p in poses], axis=0)
        p_base = -R_world_base @ p_mid_base
        return RobotState.at_rest(p_base, R_world_base, q_j)


@lru_cache(maxsize=8)
def load_robot(name: str = "icub") -> Robot:
    """Load (and cache) a robot by name: ``models/<name>.yaml``."""
    config = load_robot_config(name)
    urdf = prepare_urdf(config)
    return Robot(config, urdf, PinocchioModel(config, urdf))
