"""The controller interface the runner drives (DESIGN.md: controllers are pure functions of the
model and the state; they never import pybullet).

A controller declares its actuation: ``torque`` (PyBullet TORQUE_CONTROL, the torque-controlled
robot of Nava et al. 2016) or ``servo`` (a stiff joint position/velocity servo force-limited by the
model's torque limits, the position-controlled robot of Kanamiya 2018). Each control tick the runner
calls :meth:`Controller.step` with the measured state and the model quantities computed once for
that state, and holds the returned :class:`Command` until the next tick (zero-order hold).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from balancectl.fields import SettingsModel
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.robot import Robot
from balancectl.model.state import RobotState

Actuation = Literal["torque", "servo"]


@dataclass
class Command:
    """What a controller asks for at one tick, and the desired values the log compares against."""

    tau: np.ndarray | None = None  # (n,) [N m] joint torques (torque actuation)
    q_ref: np.ndarray | None = None  # (n,) [rad] servo position targets (servo actuation)
    dq_ref: np.ndarray | None = None  # (n,) [rad/s] servo velocity targets
    q_j_desired: np.ndarray | None = None  # (n,) [rad] the postural reference q_j^d
    com_desired: np.ndarray | None = None  # (3,) [m]
    momentum_desired: np.ndarray | None = None  # (6,) H^d [kg m/s; kg m^2/s]
    wrench_desired: dict[str, np.ndarray] = field(default_factory=dict)  # foot -> (6,) [N; N m]
    signals: dict[str, Any] = field(default_factory=dict)  # logged under /controller/<key>


@dataclass(frozen=True)
class ControlContext:
    """What a controller knows of the experiment at reset.

    ``settings`` is the controller's validated settings model (``Controller.settings_model``) as
    the scenario gave it, with ``gains`` resolved: the robot's defaults (``models/<robot>.yaml``
    ``defaults.<type>``) where the scenario leaves a gain null, validated by the same model
    (:func:`balancectl.controllers.controller_settings` builds it). A controller reads typed
    attributes (``settings.friction.mu``); every default lives in the settings model's fields."""

    robot: Robot
    contact_feet: tuple[str, ...]  # feet in contact with the ground (or welded)
    welded: bool  # Assumption 1 of Nava et al. 2016: the (single) stance foot is fixed to the world
    dt_control: float  # [s]
    references: Any  # balancectl.controllers.references.References
    settings: SettingsModel  # the controller's settings, gains resolved
    # the plant's viscous joint damping D [N m s/rad] per joint (plant.joint_damping resolved), for
    # a controller that compensates it; None: none
    joint_damping: np.ndarray | None = None


class Controller(ABC):
    """One balance controller: ``type_name`` is its scenario ``controller.type``, ``settings_model``
    the pydantic model of its settings (balancectl/controllers/<name>_settings.py). The registry
    (balancectl/controllers/__init__.py CONTROLLERS) names both; the runner finds the class with
    :func:`balancectl.controllers.controller_class`. What it logs under ``/controller`` and the
    figures that draw it are declared beside its settings model (``signals``, ``plots``:
    balancectl/signals.py); the log schema, ``plot`` and ``compare`` ask for them."""

    type_name: ClassVar[str]
    settings_model: ClassVar[type[SettingsModel]]
    actuation: ClassVar[Actuation] = "torque"

    def __init__(self, ctx: ControlContext) -> None:
        if not isinstance(ctx.settings, self.settings_model):
            raise TypeError(
                f"{type(self).__name__}: settings of type {type(ctx.settings).__name__}, expected "
                f"{self.settings_model.__name__} (balancectl.controllers.controller_settings)"
            )
        self.ctx = ctx
        self.robot = ctx.robot
        self.n = ctx.robot.n

    @abstractmethod
    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        """Called once, at the first tick, before :meth:`step`."""

    @abstractmethod
    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        """The command for the tick at time ``t`` [s]."""


def broadcast_gain(
    value: Any, n: int, names: list[str] | None = None, what: str = "gain"
) -> np.ndarray:
    """A scalar, a list of length ``n`` or (with ``names``) a name -> value mapping, as (n,) floats."""
    from balancectl.errors import ScenarioError

    if isinstance(value, dict):
        if names is None:
            raise ScenarioError(f"{what}: a per-joint mapping is not allowed here")
        unknown = [k for k in value if k not in names]
        if unknown:
            raise ScenarioError(f"{what}: unknown joints {unknown}; valid: {names}")
        missing = [k for k in names if k not in value]
        if missing:
            raise ScenarioError(f"{what}: joints {missing} have no value")
        return np.array([float(value[k]) for k in names])
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise ScenarioError(f"{what}: expected 1 or {n} numbers, got {arr.size}")
    return arr


def required_gain(
    gains: Any, key: str, n: int, robot_name: str, controller: str, names: list[str] | None = None
) -> np.ndarray:
    """``gains.<key>`` (a resolved gain block: the scenario's over the robot's defaults) as
    :func:`broadcast_gain` makes it; a gain with no value is an error naming the robot's YAML
    key that would give it its default (``models/<robot>.yaml defaults.<controller>.<key>``)."""
    from balancectl.errors import ScenarioError

    value = getattr(gains, key)
    if value is None:
        raise ScenarioError(
            f"controller.gains.{key}: no value, and robot {robot_name} has no default "
            f"(models/{robot_name}.yaml defaults.{controller}.{key})"
        )
    return broadcast_gain(value, n, names, what=f"controller.gains.{key}")
