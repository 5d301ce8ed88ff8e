"""The plant interface (DESIGN.md, sim/): the few operations the runner needs of a physics engine.

Everything is addressed by *names* from ``models/<robot>.yaml`` and the URDF (links, joints in the
YAML's order, feet ``left``/``right``), never by an engine's ids, and everything is in balancectl's
conventions (DESIGN.md): the base is the URDF root frame B with a mixed velocity, quaternions
``[x, y, z, w]``, a foot's contact wrench is the ground-on-robot force and moment at its sole frame
origin in world axes. Each engine converts in its own module, once.

An engine is one module with one :class:`Plant` subclass, registered in :data:`ENGINES` under the
name that ``plant.engine`` takes in a scenario; :func:`make_plant` builds one and turns an unknown
or uninstalled engine into a clear error. Only the engine's module imports the engine.

    plant = make_plant("pybullet", robot, PlantOptions(dt=1e-3))
    plant.reset(robot.standing_state())
    plant.refresh_contacts()
    for _ in range(1000):
        s = plant.read_state()
        plant.apply_torques(tau(s))
        plant.step()
    plant.close()
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from balancectl.errors import BalancectlError
from balancectl.model.robot import Robot
from balancectl.model.state import RobotState
from balancectl.sim.engines import (  # noqa: F401  (re-exported: the registry's names)
    ENGINES,
    INSTALL_HINTS,
    register_engine,
    unregister_engine,
)


class PlantError(BalancectlError):
    """A plant cannot be built or cannot do what was asked."""


class UnknownEngineError(PlantError):
    def __init__(self, name: str) -> None:
        self.name = name
        installed = [e for e in ENGINES if engine_installed(e)]
        missing = [
            f"{e} ({INSTALL_HINTS.get(e, 'not installed')})" for e in ENGINES if e not in installed
        ]
        from balancectl import plugins

        why = plugins.unavailable(plugins.ENGINES_GROUP, name)
        super().__init__(
            (f"{why}. " if why else f"unknown engine {name!r}. ")
            + f"Available engines: {installed}"
            + (f"; known but not installed: {missing}" if missing else "")
        )


class EngineNotInstalledError(PlantError):
    def __init__(self, name: str, exc: ImportError) -> None:
        self.name = name
        hint = INSTALL_HINTS.get(name, "")
        super().__init__(
            f"engine {name!r} is not installed ({exc})"
            + (f"; install it with: {hint}" if hint else "")
            + _plugin_note(name)
        )


@dataclass(frozen=True)
class ContactParameters:
    """Ground contact, engine-neutral: each engine maps these to its own model and documents how."""

    mu: float = 1.0  # [-] Coulomb (sliding) friction coefficient, ground and robot alike
    restitution: float = 0.0  # [-]
    rolling_friction: float = 0.0  # [m]
    spinning_friction: float = 0.0  # [m]
    stiffness: float | None = None  # [N/m] a compliant contact; None: the engine's rigid contact
    damping: float | None = None  # [N s/m] with ``stiffness``


@dataclass(frozen=True)
class PlantOptions:
    """What a plant is built with, apart from the robot."""

    dt: float = 1e-3  # [s] physics step
    gravity: float = -9.81  # [m/s^2] along world z
    ground: bool = True  # a ground plane at z = 0
    contact: ContactParameters = field(default_factory=ContactParameters)
    joint_limits: bool = True  # the engine enforces the URDF limits of the controlled joints
    # Viscous joint damping D [N m s/rad], one per controlled joint in the robot YAML's order: the
    # engine applies tau_j - D dq_j at every physics step (explicitly: the damping torque of the
    # step's start velocity, as Gazebo's ODE joints). () = none. (runner.joint_damping resolves a
    # scenario's plant.joint_damping, by default the URDF's <dynamics damping>, into this.)
    joint_damping: tuple[float, ...] = ()


def joint_damping_vector(robot: Robot, damping: tuple[float, ...]) -> np.ndarray:
    """``PlantOptions.joint_damping`` as an (n,) array [N m s/rad] (zeros for ``()``); a wrong
    length or a negative or non-finite value is a PlantError."""
    if not damping:
        return np.zeros(robot.n)
    d = np.array(damping, dtype=float)
    if d.shape != (robot.n,) or not np.all(np.isfinite(d)) or np.any(d < 0.0):
        raise PlantError(
            f"joint_damping: expected {robot.n} finite nonnegative numbers (N m s/rad, one per "
            f"joint of {robot.config.name}), got {list(damping)}"
        )
    return d


@dataclass(frozen=True)
class FootContact:
    """One foot's measured contact: ground-on-foot wrench at the sole origin in world axes, the
    centre of pressure, and the sole's pose (DESIGN.md)."""

    wrench: np.ndarray  # (6,) [N; N m]
    cop: np.ndarray  # (2,) [m] in the sole frame (nan when not in contact)
    in_contact: bool
    n_points: int  # contact points the engine reports (0 for a weld, which has none)
    p_sole: np.ndarray  # (3,) [m] world position of the sole frame origin
    R_sole: np.ndarray  # (3, 3) world <- sole

    @staticmethod
    def centre_of_pressure(f: np.ndarray, m: np.ndarray, R_sole: np.ndarray) -> np.ndarray:
        """CoP in the sole frame of a wrench (f, m) at the sole origin, world axes: the point of
        the sole plane about which the moment has no tangential part (nan without normal force)."""
        fz = (R_sole.T @ f)[2]
        if fz <= 1e-6:
            return np.full(2, np.nan)
        m_sole = R_sole.T @ m
        return np.array([-m_sole[1] / fz, m_sole[0] / fz])


class Plant(ABC):
    """One robot in one engine. Subclasses set :attr:`engine` and implement the abstract methods;
    the rest have engine-neutral defaults or raise :class:`PlantError` when an engine lacks them."""

    engine: ClassVar[str] = ""

    def __init__(self, robot: Robot, options: PlantOptions) -> None:
        self.robot = robot
        self.options = options
        self.dt = float(options.dt)
        self.joint_damping = joint_damping_vector(robot, options.joint_damping)

    # -- state -------------------------------------------------------------------------------
    @abstractmethod
    def reset(self, s: RobotState) -> None:
        """Put the robot in state ``s`` (balancectl conventions)."""

    @abstractmethod
    def read_state(self) -> RobotState:
        """The robot's state now. Its arrays are the caller's (fresh each call)."""

    # -- inputs ------------------------------------------------------------------------------
    @abstractmethod
    def apply_torques(self, tau: np.ndarray) -> None:
        """Joint torques [N m] in the robot YAML's joint order, held until changed."""

    def apply_position_servo(
        self, q_ref: np.ndarray, dq_ref: np.ndarray, kp: float, kd: float, tau_max: np.ndarray
    ) -> None:
        """The engine's own position servo (a rigid velocity constraint in PyBullet), if it has one."""
        raise PlantError(f"engine {self.engine!r} has no built-in position servo")

    def applied_torques(self) -> np.ndarray:
        """The joint torques the engine applied in the last step [N m] (after its own servo)."""
        raise PlantError(f"engine {self.engine!r} does not report applied joint torques")

    @abstractmethod
    def apply_wrench(self, link: str, force: np.ndarray, point_in_link: np.ndarray) -> None:
        """A force [N] in world axes at a point given in the link's URDF frame [m]; lasts one step."""

    @abstractmethod
    def weld_foot(self, side: str) -> None:
        """Fix a foot to the world where it is (Assumption 1 of Nava et al. 2016)."""

    @abstractmethod
    def step(self) -> None:
        """Advance the physics by ``dt``."""

    # -- contacts ----------------------------------------------------------------------------
    def refresh_contacts(self) -> None:  # noqa: B027 - optional: an engine may need nothing
        """Compute contacts for the current state without stepping (so that t = 0 has them). An
        engine without a ground of its own decides here which feet rest on it (the mock welds
        them, and refuses a robot that would have no support)."""

    @abstractmethod
    def foot_contact(self, side: str) -> FootContact:
        """The measured contact of one foot now."""

    @abstractmethod
    def ground_contact_links(self) -> set[str]:
        """Names of the robot's links touching the ground now."""

    @property
    @abstractmethod
    def link_names(self) -> tuple[str, ...]:
        """The links that :meth:`apply_wrench` and :meth:`link_pose` take."""

    @abstractmethod
    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation (world <- link) of a link's URDF frame."""

    # -- the engine's own view of the robot, for sim/agreement.py (optional) ------------------
    def mass_and_com(self) -> tuple[float, np.ndarray]:
        """Total mass [kg] and world CoM [m] as the engine sees them now."""
        raise PlantError(f"engine {self.engine!r} does not report its mass and CoM")

    def joint_mass_matrix(self) -> np.ndarray:
        """The engine's joint-space mass matrix block (n, n) now, in the YAML's joint order."""
        raise PlantError(f"engine {self.engine!r} does not report its mass matrix")

    def kinetic_energy(self) -> float:
        """The engine's kinetic energy of the robot now [J]."""
        raise PlantError(f"engine {self.engine!r} does not report its kinetic energy")

    def joint_gravity_torques(self, s: RobotState, tau_probe: np.ndarray) -> np.ndarray:
        """The engine's joint gravity torques [N m] at the posture of ``s`` (``tau_probe``: torques
        an engine may apply to read them from its forward dynamics). May leave the plant in
        another state: reset it afterwards."""
        raise PlantError(f"engine {self.engine!r} does not report its gravity torques")

    # -- bookkeeping -------------------------------------------------------------------------
    def versions(self) -> dict[str, str]:
        """Versions for the log's root attributes (``<engine>_version``)."""
        return {}

    def close(self) -> None:  # noqa: B027 - optional: an engine may hold nothing
        """Release the engine's resources (idempotent)."""

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# -- the registry (balancectl/sim/engines.py: light, the scenario schema reads it) ---------------
def engine_installed(name: str) -> bool:
    try:
        plant_class(name)
    except PlantError:
        return False
    return True


def plant_class(name: str) -> type[Plant]:
    """The :class:`Plant` subclass registered as ``name``."""
    try:
        target = ENGINES[name]
    except KeyError:
        raise UnknownEngineError(name) from None
    module, _, attr = target.partition(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise EngineNotInstalledError(name, exc) from exc
    cls = getattr(mod, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Plant)) or cls.engine != name:
        if isinstance(cls, type) and issubclass(cls, Plant):
            got = f"engine {cls.engine!r}"
        else:
            got = cls.__name__ if isinstance(cls, type) else f"a {type(cls).__name__}"
        raise PlantError(
            f"engine {name!r}: {target} is not a balancectl.sim.plant.Plant subclass with"
            f" engine = {name!r} (got {got})" + _plugin_note(name)
        )
    return cls


def _plugin_note(name: str) -> str:
    """ "; from <entry point ...>" for a plug-in's engine ("" for a built-in)."""
    from balancectl import plugins

    origin = plugins.ORIGINS.get((plugins.ENGINES_GROUP, name))
    return f"; from {origin.describe()}" if origin else ""


def make_plant(engine: str, robot: Robot, options: PlantOptions) -> Plant:
    """A plant of engine ``engine`` for ``robot``."""
    return plant_class(engine)(robot, options)
