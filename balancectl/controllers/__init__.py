"""Controllers: each a module with its class and, beside it, ``<name>_settings.py`` with the
pydantic model of its scenario settings. :data:`CONTROLLERS` is the one registry: a type name,
its settings model (imported here: light, what the scenario schema builds its union of) and the
module of its class (imported on first use by :func:`controller_class`: numpy, Pinocchio and the
QP solvers load only when a controller is built, not when a scenario is validated).

Adding a controller: ``<name>.py`` with a :class:`balancectl.controllers.base.Controller` subclass
(``type_name``, ``settings_model``), ``<name>_settings.py`` with its settings model (a ``type:
Literal["<name>"]`` field), and one entry below.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from balancectl.controllers.momentum_settings import MomentumSettings
from balancectl.controllers.posture_pd_settings import PosturePDSettings
from balancectl.controllers.ramv_settings import RamvSettings
from balancectl.errors import UnknownNameError
from balancectl.fields import SettingsModel

if TYPE_CHECKING:
    from balancectl.controllers.base import Controller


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


def controller_class(type_name: str) -> type[Controller]:
    """The controller class of scenario ``controller.type`` ``type_name`` (its module imported
    now); checks that the class is the one its entry names, with the same settings model."""
    try:
        entry = CONTROLLERS[type_name]
    except KeyError:
        raise UnknownNameError("controller type", type_name, CONTROLLERS) from None
    cls: type[Controller] = getattr(importlib.import_module(entry.module), entry.class_name)
    if cls.type_name != type_name or cls.settings_model is not entry.settings:
        raise TypeError(
            f"{entry.module}.{entry.class_name}: type_name {cls.type_name!r} and settings_model "
            f"{cls.settings_model.__name__} do not match the registry's {type_name!r} and "
            f"{entry.settings.__name__}"
        )
    return cls
