"""balancectl-tsid: TSID's inverse-dynamics balance controller as a balancectl plug-in.

balancectl finds it through the entry point ``balancectl.controllers`` ``tsid`` (pyproject.toml),
which names :data:`ENTRY`: the registry line of controller.type ``tsid``. Importing this package
imports only the settings model (light: the scenario schema builds its union from it); the
controller class (numpy, Pinocchio, quadprog) loads when a run builds it.
"""

from __future__ import annotations

from balancectl.controllers import ControllerType
from balancectl_tsid.settings import TsidSettings

__all__ = ["ENTRY", "TsidSettings"]

ENTRY = ControllerType(TsidSettings, "balancectl_tsid.controller", "TsidController")
