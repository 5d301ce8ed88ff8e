"""The robot model: ``models/<robot>.yaml``, the prepared URDF, the Pinocchio wrapper."""

from balancectl.model.config import RobotConfig, load_robot_config
from balancectl.model.state import RobotState

__all__ = ["RobotConfig", "RobotState", "load_robot_config"]
