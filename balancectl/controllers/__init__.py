"""Controllers: each a module with its class and, beside it, ``<name>_settings.py`` with the
pydantic model of its scenario settings. :data:`CONTROLLERS` is the one registry: a type name,
its settings model (imported here: light, what the scenario schema builds its union of) and the
module of its class (imported on first use by :func:`controller_class`: numpy, Pinocchio and the
QP solvers load only when a controller is built, not when a scenario is validated).

Adding a controller: ``<name>.py`` with a :class:`balancectl.controllers.base.Controller` subclass
(``type_name``, ``settings_model``), ``<name>_settings.py`` with its settings model (a
:class:`balancectl.signals.ControllerSettings` with a ``type: Literal["<name>"]`` field, and, as
its class variables, the signals it logs and the figures that draw them), and one entry below.
A controller defined elsewhere (a test) is added at run time by :func:`register_controller`: the
scenario schema, the log, ``plot`` and ``compare`` then know it. A controller of another
installed distribution registers through its ``balancectl.controllers`` entry point
(balancectl/plugins.py, docs/plugins.md), found when this registry is first imported.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from balancectl import plugins, signals
from balancectl.controllers.momentum_settings import MomentumSettings
from balancectl.controllers.posture_pd_settings import PosturePDSettings
from balancectl.controllers.ramv_settings import RamvSettings
from balancectl.errors import BalancectlError, PluginError, ScenarioError, UnknownNameError
from balancectl.fields import SettingsModel

if TYPE_CHECKING:
    from balancectl.controllers.base import Controller
    from balancectl.model.robot import Robot


@dataclass(frozen=True)
class ControllerType:
    """One entry of the registry: the settings model and where the class is."""

    settings: type[SettingsModel]
    module: str  # the module that defines the class
    class_name: str


# The order is the schema's (its union, its JSON schema's oneOf).
CONTROLLERS: dict[str, ControllerType] = {
    "posture_pd": ControllerType(
        PosturePDSettings, "balancectl.controllers.posture_pd", "PosturePD"
    ),
    "momentum": ControllerType(
        MomentumSettings, "balancectl.controllers.momentum", "MomentumController"
    ),
    "ramv": ControllerType(RamvSettings, "balancectl.controllers.ramv", "RamvController"),
}


for _type_name, _entry in CONTROLLERS.items():
    signals.declare(_type_name, _entry.settings)

# Called after the registry changes (the scenario schema rebuilds its union of settings models).
REGISTRY_LISTENERS: list[Callable[[], None]] = []


def register_controller(type_name: str, entry: ControllerType) -> None:
    """Add (or replace) controller ``type_name`` at run time: the registry line of a controller
    defined outside this package. Its settings model's ``type`` must be ``Literal[type_name]``."""
    CONTROLLERS[type_name] = entry
    signals.declare(type_name, entry.settings)
    for listener in REGISTRY_LISTENERS:
        listener()


def unregister_controller(type_name: str) -> None:
    """Remove a controller :func:`register_controller` added."""
    CONTROLLERS.pop(type_name, None)
    signals.forget(type_name)
    for listener in REGISTRY_LISTENERS:
        listener()


def unknown_controller(type_name: str) -> BalancectlError:
    """The error for a controller type not in the registry: why a plug-in's is unavailable, or
    the list of the registered ones."""
    why = plugins.unavailable(plugins.CONTROLLERS_GROUP, type_name)
    if why:
        return UnknownNameError("controller type", type_name, CONTROLLERS, why=why)
    return UnknownNameError("controller type", type_name, CONTROLLERS)


def controller_class(type_name: str) -> type[Controller]:
    """The controller class of scenario ``controller.type`` ``type_name`` (its module imported
    now); checks that the class is the one its entry names, with the same settings model."""
    try:
        entry = CONTROLLERS[type_name]
    except KeyError:
        raise unknown_controller(type_name) from None
    origin = plugins.ORIGINS.get((plugins.CONTROLLERS_GROUP, type_name))
    try:
        cls: type[Controller] = getattr(importlib.import_module(entry.module), entry.class_name)
    except Exception as exc:
        if origin is None:  # a built-in's: a bug, not the user's
            raise
        raise PluginError(
            f"controller type {type_name!r} of {origin.describe()}: cannot import its class"
            f" {entry.module}.{entry.class_name}: {plugins.describe_error(exc)}",
            key="controller.type",
        ) from exc
    if (
        getattr(cls, "type_name", None) != type_name
        or getattr(cls, "settings_model", None) is not entry.settings
    ):
        message = (
            f"{entry.module}.{entry.class_name}: type_name {getattr(cls, 'type_name', None)!r}"
            f" and settings_model {getattr(cls, 'settings_model', None)!r} do not match the"
            f" registry's {type_name!r} and {entry.settings.__name__}"
        )
        if origin is None:
            raise TypeError(message)
        raise PluginError(
            f"controller type {type_name!r} of {origin.describe()}: {message}",
            key="controller.type",
        )
    return cls


def controller_settings(robot: Robot, block: SettingsModel | Mapping[str, Any]) -> SettingsModel:
    """The settings a controller is built with: ``block`` (a validated settings model, or a
    mapping with its ``type``, validated here) with its null gains replaced by the robot's
    defaults (``models/<robot>.yaml`` ``defaults.<type>``), the merged gain block validated by the
    same gains model. A settings model without ``gains`` is returned as it is."""
    if not isinstance(block, SettingsModel):
        type_name = str(block.get("type"))
        if type_name not in CONTROLLERS:
            raise unknown_controller(type_name)
        try:
            block = CONTROLLERS[type_name].settings.model_validate(dict(block))
        except ValidationError as exc:
            raise ScenarioError(_messages("controller", exc)) from exc
    gains = getattr(block, "gains", None)
    if gains is None:
        return block
    type_name = str(block.type)  # type: ignore[attr-defined]
    given = {k: v for k, v in gains.model_dump().items() if v is not None}
    merged = {**robot.config.gains(type_name), **given}
    try:
        resolved = type(gains).model_validate(merged)
    except ValidationError as exc:
        where = f"controller.gains (with models/{robot.config.name}.yaml defaults.{type_name})"
        raise ScenarioError(_messages(where, exc)) from exc
    return block.model_copy(update={"gains": resolved})


def _messages(where: str, exc: ValidationError) -> str:
    """One line per validation error: ``<where>.<dotted key>: <message>``."""
    return "\n".join(
        f"{'.'.join([where, *map(str, err['loc'])])}: {err['msg']}" for err in exc.errors()
    )


# The plug-ins' controllers (entry points of group balancectl.controllers), once per process.
BUILTIN_CONTROLLERS = tuple(CONTROLLERS)  # the built-ins' type names, in the registry's order


def _discover_plugins(builtin: set[str]) -> None:
    """Register every ``balancectl.controllers`` entry point (called once, at this registry's
    import; ``builtin``: the registry's own type names, which plug-ins cannot replace)."""
    for found in plugins.entry_points(plugins.CONTROLLERS_GROUP):
        o = found.origin
        if plugins.taken(o, CONTROLLERS, builtin, "a registered controller type"):
            continue
        try:
            obj = found.entry_point.load()
        except Exception as exc:  # a plug-in's import may fail in any way
            plugins.refuse(o, f"failed to import: {plugins.describe_error(exc)}")
            continue
        if not isinstance(obj, ControllerType):
            plugins.refuse(
                o,
                f"is a {type(obj).__name__}, expected a balancectl.controllers.ControllerType"
                " (settings model, module of the class, class name)",
            )
            continue
        settings = obj.settings
        if not (isinstance(settings, type) and issubclass(settings, SettingsModel)):
            plugins.refuse(
                o,
                f"has settings {settings!r}, not a balancectl.fields.SettingsModel subclass",
            )
            continue
        literal = plugins.type_literal(settings)
        if literal != (o.name,):
            got = f"Literal{list(literal)}" if literal else "no Literal 'type' field"
            plugins.refuse(
                o,
                f"has the settings model {settings.__name__} with {got}; the entry point's name"
                f" must be its type: type: Literal[{o.name!r}]",
            )
            continue
        plugins.ORIGINS[(plugins.CONTROLLERS_GROUP, o.name)] = o
        register_controller(o.name, obj)


_discover_plugins(set(BUILTIN_CONTROLLERS))
