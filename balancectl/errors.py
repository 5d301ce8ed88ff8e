"""The one exception hierarchy of balancectl.

Library code raises these; only ``balancectl.cli`` turns them into messages and exit codes.
Each subclass holds its data and builds its own message.
"""

from __future__ import annotations

import errno
from collections.abc import Iterable


class BalancectlError(Exception):
    """Base class of every error balancectl raises on purpose."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised by the CLI's handler like Ctrl-C, so that every command ends as on
    Ctrl-C (``balancectl run`` flags both in its loop instead); exit code 143."""


class ModelError(BalancectlError):
    """A robot description (``models/<robot>.yaml`` or its URDF) is unusable."""


class UnknownNameError(BalancectlError):
    """A name (robot, joint, link, frame, solver, ...) is not one of the valid ones."""

    def __init__(
        self, kind: str, name: str, valid: Iterable[str], where: str = "", why: str = ""
    ) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        self.where = where
        self.why = why  # a plug-in of that name that could not be loaded: why (balancectl.plugins)
        prefix = f"{where}: " if where else ""
        head = f"{why}." if why else f"unknown {kind} {name!r}."
        super().__init__(f"{prefix}{head} Available {kind} names: {self.valid}")


class PluginError(BalancectlError):
    """An installed plug-in's controller, robot or engine cannot be used (balancectl.plugins);
    ``key``: the scenario key that names it (``controller.type``), if any."""

    def __init__(self, message: str, key: str = "") -> None:
        self.key = key
        super().__init__(message)


class ScenarioError(BalancectlError):
    """A scenario file is invalid. Holds every problem found, each with file, line and key."""


class SimulationError(BalancectlError):
    """The physics engine failed in a way that is not a result (fall, divergence)."""


class LogFormatError(BalancectlError):
    """An HDF5 file is not a balancectl log, or lacks a signal a reader needs."""


class OutputLocationError(BalancectlError):
    """An output folder or file cannot be written (read-only, missing permission, not a folder,
    the disk full)."""

    def __init__(self, where: object, exc: OSError | str) -> None:
        self.where = where
        detail = exc if isinstance(exc, str) else (exc.strerror or str(exc))
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            super().__init__(
                f"{where}: cannot write there, the disk is full ({detail}); free some space or"
                " choose another --out"
            )
            return
        super().__init__(
            f"{where}: cannot write there ({detail}); choose another --out or fix the permissions"
        )


class OutputBusyError(BalancectlError):
    """Another run holds the claim of this log path (``log/claim.py``)."""

    def __init__(self, log: object, lock: object, holder: str) -> None:
        self.log, self.lock, self.holder = log, lock, holder
        by = f" ({holder})" if holder else ""
        super().__init__(
            f"{log} is being written by another run{by}, which holds {lock};"
            " wait for it to end or choose another --out"
        )


class LogWriteError(BalancectlError):
    """Writing the log failed (disk full, I/O error); the rows flushed before stay readable."""


MAX_MESSAGE = 400  # [characters] the longest message an error quotes from elsewhere


def shorten(text: object, limit: int = MAX_MESSAGE) -> str:
    """``text`` on one line, cut to ``limit`` characters (``... (N more characters)``)."""
    one = " ".join(str(text).split())
    if len(one) <= limit:
        return one
    return f"{one[:limit]}... ({len(one) - limit} more characters)"
