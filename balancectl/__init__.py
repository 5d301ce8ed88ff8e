"""balancectl: a command-line experiment runner for humanoid balance control.

A YAML scenario names a robot, a stance, a controller with its gains, pushes and an initial
foot-roll state; balancectl simulates it in PyBullet or MuJoCo with the control computed by
Pinocchio, writes an HDF5 log and plots it. The Python API (:mod:`balancectl.api`)::

    from balancectl import load_scenario, run, compare, RunLog

The names are imported on first use, so that ``import balancectl`` (and ``balancectl --help``)
stays fast.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from balancectl.version import __version__

__all__ = ["RunLog", "__version__", "compare", "load_scenario", "run"]

if TYPE_CHECKING:
    from balancectl.api import RunLog, compare, load_scenario, run


def __getattr__(name: str) -> Any:
    if name in ("RunLog", "compare", "load_scenario", "run"):
        from balancectl import api

        return getattr(api, name)
    raise AttributeError(f"module 'balancectl' has no attribute {name!r}")
