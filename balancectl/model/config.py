"""``models/<robot>.yaml``: what balancectl needs to know of a humanoid beyond its URDF.

The code is robot-agnostic: a second humanoid is one more YAML file. Angles in the file are in
degrees; :class:`RobotConfig` exposes them in radians.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from balancectl.errors import ModelError, UnknownNameError
from balancectl.paths import available_robots, models_dir, robot_file, robot_unavailable


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class UrdfSource(_Strict):
    """Where the URDF comes from: exactly one of two installed-package sources.

    * ``package`` + ``model``: a Python package exposing ``get_model_file(model)`` (icub-models);
    * ``distribution`` + ``file``: a file shipped by an installed distribution, by its path in that
      distribution's file list (``importlib.metadata``), e.g. example-robot-data, which ships no
      Python module, only ``cmeel.prefix/share/example-robot-data/robots/...``.
    """

    package: str | None = Field(
        default=None, description="Python package shipping the URDF (e.g. icub_models)"
    )
    model: str | None = Field(
        default=None, description="model name passed to <package>.get_model_file()"
    )
    distribution: str | None = Field(
        default=None, description="installed distribution shipping the URDF (pip name)"
    )
    file: str | None = Field(
        default=None, description="the URDF's path inside that distribution (its RECORD)"
    )

    @model_validator(mode="after")
    def _one_source(self) -> UrdfSource:
        by_package = self.package is not None or self.model is not None
        by_file = self.distribution is not None or self.file is not None
        if by_package == by_file:
            raise ValueError("expected either 'package' and 'model' or 'distribution' and 'file'")
        if by_package and (self.package is None or self.model is None):
            raise ValueError("expected both 'package' and 'model'")
        if by_file and (self.distribution is None or self.file is None):
            raise ValueError("expected both 'distribution' and 'file'")
        return self

    def describe(self) -> str:
        """One line for reports: where the URDF was taken from."""
        if self.package is not None:
            return f"{self.package}.get_model_file({self.model!r})"
        return f"{self.file} of the distribution {self.distribution}"


class Rectangle(_Strict):
    """Support rectangle of a foot in its sole frame [m]."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    @model_validator(mode="after")
    def _ordered(self) -> Rectangle:
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ValueError("expected x_min < x_max and y_min < y_max")
        return self

    @property
    def corners(self) -> np.ndarray:
        """(4, 2) corners in the sole frame, counter-clockwise [m]."""
        return np.array(
            [
                [self.x_min, self.y_min],
                [self.x_max, self.y_min],
                [self.x_max, self.y_max],
                [self.x_min, self.y_max],
            ]
        )


class FootConfig(_Strict):
    link: str = Field(description="URDF link the sole frame is attached to")
    sole_frame: str = Field(description="name given to the sole contact frame")
    position: tuple[float, float, float] = Field(description="sole origin in the link frame [m]")
    rpy_deg: tuple[float, float, float] = Field(description="sole orientation in the link [deg]")
    rectangle: Rectangle


class RobotConfig(_Strict):
    name: str
    urdf: UrdfSource
    root_link: str
    joints: list[str] = Field(min_length=1)
    limbs: dict[str, list[str]] = Field(
        default_factory=dict,
        description="limb name -> its controlled joints (the plots' per-limb panels)",
    )
    locked_joints: dict[str, float] = Field(default_factory=dict, description="[deg]")
    home_posture: dict[str, float] = Field(description="[deg] per controlled joint")
    torque_limits: dict[str, float] = Field(description="[N m] per controlled joint")
    feet: dict[str, FootConfig] = Field(description="'left' and/or 'right'")
    allowed_contact_links: list[str] = Field(default_factory=list)
    link_aliases: dict[str, str] = Field(
        default_factory=dict, description="short names for links, e.g. torso: chest"
    )
    defaults: dict[str, dict[str, Any]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self) -> RobotConfig:
        if len(set(self.joints)) != len(self.joints):
            raise ValueError("joints: a joint is listed twice")
        for key in ("home_posture", "torque_limits"):
            given = getattr(self, key)
            missing = [j for j in self.joints if j not in given]
            extra = [j for j in given if j not in self.joints]
            if missing or extra:
                raise ValueError(f"{key}: missing joints {missing}, unknown joints {extra}")
        grouped = [j for limb in self.limbs.values() for j in limb]
        unknown = [j for j in grouped if j not in self.joints]
        twice = sorted({j for j in grouped if grouped.count(j) > 1})
        if unknown or twice:
            raise ValueError(f"limbs: unknown joints {unknown}, joints in two limbs {twice}")
        if any(v <= 0 for v in self.torque_limits.values()):
            raise ValueError("torque_limits: expected positive numbers")
        if not set(self.feet) <= {"left", "right"} or not self.feet:
            raise ValueError("feet: expected keys 'left' and/or 'right'")
        return self

    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return len(self.joints)

    @cached_property
    def q_home(self) -> np.ndarray:
        """Home posture [rad], in joint order."""
        return np.radians([self.home_posture[j] for j in self.joints])

    @cached_property
    def tau_max(self) -> np.ndarray:
        """Torque limits [N m], in joint order."""
        return np.array([self.torque_limits[j] for j in self.joints], dtype=float)

    def joint_index(self, name: str) -> int:
        """Index of a controlled joint in balancectl's joint order."""
        try:
            return self.joints.index(name)
        except ValueError:
            raise UnknownNameError("joint", name, self.joints, where=f"robot {self.name}") from None

    def foot(self, side: str) -> FootConfig:
        try:
            return self.feet[side]
        except KeyError:
            raise UnknownNameError("foot", side, self.feet, where=f"robot {self.name}") from None

    def locked_radians(self) -> dict[str, float]:
        return {k: math.radians(v) for k, v in self.locked_joints.items()}

    def gains(self, controller: str) -> dict[str, Any]:
        """This robot's default gains of a controller (empty when none are given)."""
        return dict(self.defaults.get(controller, {}))


def load_robot_config(robot: str | Path) -> RobotConfig:
    """Read ``models/<robot>.yaml``, a plug-in robot's YAML (balancectl.plugins), or the YAML at
    a path."""
    path = Path(robot)
    if path.suffix not in (".yaml", ".yml"):
        found = robot_file(str(robot))
        if found is None:
            raise UnknownNameError(
                "robot",
                str(robot),
                available_robots(),
                where=str(models_dir()),
                why=robot_unavailable(str(robot)),
            )
        path = found
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ModelError(f"{path}: cannot read robot description: {exc}") from exc
    try:
        config = RobotConfig.model_validate(data)
    except ValidationError as exc:
        lines = [
            f"{path}: {'.'.join(str(p) for p in err['loc']) or '<root>'}: {err['msg']}"
            for err in exc.errors()
        ]
        raise ModelError("\n".join(lines)) from exc
    if path != Path(robot) and path.parent != models_dir() and config.name != str(robot):
        raise ModelError(  # a plug-in's robot: the entry point's name is the robot's
            f"{path}: name: {config.name!r}, expected {str(robot)!r}: the name of its"
            " balancectl.robots entry point"
        )
    return config
