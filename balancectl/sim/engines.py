"""The plant engines' registry: engine name -> ``"module:Class"`` of its
:class:`balancectl.sim.plant.Plant` subclass, imported only when a plant is built (an engine's
import costs ~0.1-1 s and an uninstalled one must not stop the others).

Light on purpose (no numpy): the scenario schema's ``plant.engine`` accepts exactly these names
(its ``PlantEngine`` is rebuilt from :data:`ENGINES` when it changes, tests/test_plant.py pins
the two equal). The built-ins are listed here; the installed plug-ins' engines
(``balancectl.engines`` entry points, balancectl/plugins.py) are added at this module's import.
"""

from __future__ import annotations

from collections.abc import Callable

from balancectl import plugins

ENGINES: dict[str, str] = {
    "pybullet": "balancectl.sim.pybullet_plant:PyBulletPlant",
    "mujoco": "balancectl.sim.mujoco_plant:MuJoCoPlant",
    "mock": "balancectl.sim.mock_plant:MockPlant",
}
INSTALL_HINTS: dict[str, str] = {
    "pybullet": "pip install pybullet",
    "mock": "pip install pin (the mock plant is Pinocchio's forward dynamics)",
    "mujoco": "pip install mujoco",
}
BUILTIN_ENGINES = frozenset(ENGINES)

# Called after the registry changes (the scenario schema rebuilds its PlantEngine).
ENGINE_LISTENERS: list[Callable[[], None]] = []


def register_engine(name: str, target: str, install_hint: str = "") -> None:
    """Add an engine: ``target`` is ``"module:Class"`` of a :class:`Plant` subclass whose
    ``engine`` is ``name``."""
    ENGINES[name] = target
    if install_hint:
        INSTALL_HINTS[name] = install_hint
    for listener in ENGINE_LISTENERS:
        listener()


def unregister_engine(name: str) -> None:
    """Remove an engine :func:`register_engine` added."""
    ENGINES.pop(name, None)
    INSTALL_HINTS.pop(name, None)
    for listener in ENGINE_LISTENERS:
        listener()


for _name, _target in plugins.discover_engines(set(BUILTIN_ENGINES)).items():
    register_engine(_name, _target)
