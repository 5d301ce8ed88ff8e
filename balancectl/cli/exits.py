"""The exit codes of every balancectl command, and the one place where an exception becomes an exit
code and a message (the library raises; only the CLI turns errors into codes).

    0    the command did its work (a run that fell or diverged too: the log's /status says so)
    1    a run fell or diverged and ``--fail-on-fall`` was given
    2    bad input, or an unusable output location (one line naming the file and what to do)
    3    an internal error (``BALANCECTL_DEBUG=1`` prints the traceback)
    130  interrupted (Ctrl-C)
    143  terminated (SIGTERM, what a batch scheduler or ``timeout`` sends)
"""

from __future__ import annotations

import os
import signal
import traceback
from typing import TYPE_CHECKING

from balancectl.cli.signals import (  # noqa: F401  (re-exported: 130, 143)
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    MESSAGES,
)
from balancectl.errors import BalancectlError, OutputLocationError, Terminated
from balancectl.outputs import LOCATION_ERRNOS

if TYPE_CHECKING:  # rich is imported when a message is printed, not by `balancectl --help`
    from rich.console import Console


def escape(text: str) -> str:
    """``text`` with rich markup escaped (rich.markup.escape, imported on first use)."""
    from rich.markup import escape as _escape

    return _escape(text)


EXIT_OK, EXIT_FELL, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def console() -> Console:
    """Where the commands write their errors and progress: stderr, no markup in messages."""
    from rich.console import Console

    return Console(stderr=True, highlight=False, soft_wrap=True)


def internal(out: Console, exc: BaseException) -> int:
    out.print(f"[red]internal error:[/red] {type(exc).__name__}: {escape(str(exc))}")
    if os.environ.get("BALANCECTL_DEBUG"):
        out.print(traceback.format_exc())
    return EXIT_INTERNAL


def failure(out: Console, exc: BaseException, interrupted: str = "") -> int:
    """The exit code (and message) of a command that raised ``exc``: bad input or an unusable
    output location, terminated, interrupted, or an internal error. Anything else (SystemExit,
    ...) propagates. ``interrupted``: what an interrupt leaves, appended to its line."""
    if isinstance(exc, BalancectlError):
        out.print(f"[red]error:[/red] {escape(str(exc))}")
        return EXIT_BAD_INPUT
    if isinstance(exc, OSError) and exc.errno in LOCATION_ERRNOS:
        where = exc.filename if exc.filename is not None else "the output folder"
        out.print(f"[red]error:[/red] {escape(str(OutputLocationError(where, exc)))}")
        return EXIT_BAD_INPUT
    if isinstance(exc, KeyboardInterrupt):  # Terminated (SIGTERM) too: signals.MESSAGES
        signum = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        message, code = MESSAGES[signum]
        out.print(f"{message}; {escape(interrupted)}" if interrupted else message)
        return code
    if isinstance(exc, Exception):
        return internal(out, exc)
    raise exc
