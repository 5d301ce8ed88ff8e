"""The one exception hierarchy of balancectl.

Library code raises these; only ``balancectl.cli`` turns them into messages and exit codes.
Each subclass holds its data and builds its own message.
"""

from __future__ import annotations

from collections.abc import Iterable


class BalancectlError(Exception):
    """Base class of every error balancectl raises on purpose."""


class ModelError(BalancectlError):
    """A robot description (``models/<robot>.yaml`` or its URDF) is unusable."""


class UnknownNameError(BalancectlError):
    """A name (robot, joint, link, frame, solver, ...) is not one of the valid ones."""

    def __init__(self, kind: str, name: str, valid: Iterable[str], where: str = "") -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}unknown {kind} {name!r}. Available {kind} names: {self.valid}")


class ScenarioError(BalancectlError):
    """A scenario file is invalid. Holds every problem found, each with file, line and key."""


class SimulationError(BalancectlError):
    """The physics engine failed in a way that is not a result (fall, divergence)."""


class LogFormatError(BalancectlError):
    """An HDF5 file is not a balancectl log, or lacks a signal a reader needs."""
