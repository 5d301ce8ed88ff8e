"""Ctrl-C and SIGTERM at every moment of every command: exit 130 or 143, each with one line.

Three windows, each covered here:

1. Python imports typer, rich and the commands (about 0.3 s): ``install_early`` (run by
   ``balancectl/cli/__init__.py`` first, when the process is the ``balancectl`` command) makes
   either signal print its line and leave at once with its code (nothing is open yet).
2. A command runs: ``install`` (by ``main``) turns SIGTERM into ``Terminated``, a
   ``KeyboardInterrupt`` subclass, so that every command ends as on Ctrl-C, ``with`` blocks
   closed and part files removed (balancectl/outputs.py). ``balancectl run`` flags both in its
   start-up and loop instead (balancectl/runner.py). An interrupt Python dropped (raised in a
   weakref callback) still ends the command with its code once it has finished (``received``).
3. Typer turns a ``KeyboardInterrupt`` that reaches it into ``Exit(130)``, silently, before
   ``main`` sees it (typer/core.py, ``_main``): ``interrupt_of`` finds the interrupt behind that
   exit, so that ``main`` prints its line and exits 143 for SIGTERM, 130 for Ctrl-C.

Ctrl-C ends with exit status 130, or Python ends the process by SIGINT itself (which a shell
reports as 130 too) when the interrupt passed through an ``eval`` of a string (CPython then
flags it as unhandled, whoever handled it). Outside these windows Python handles the signal
itself: before the interpreter has imported ``balancectl.cli`` (its first ~0.1 s: a SIGINT there
can print Python's own traceback) and while it shuts down after the command's work is done, the
signal's default action ends the process, which a shell reports as 130 / 143 as well.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

# (nothing from balancectl imported here: ``install_early`` runs before anything else is)

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM
MESSAGES = {
    signal.SIGINT: ("interrupted (Ctrl-C)", EXIT_INTERRUPTED),
    signal.SIGTERM: ("terminated (SIGTERM)", EXIT_TERMINATED),
}


def is_command() -> bool:
    """True when this process is the ``balancectl`` command (the console script, or
    ``python -m balancectl.cli`` while it is being located), not a program importing it."""
    argv0 = sys.argv[0] if sys.argv else ""
    return argv0 == "-m" or Path(argv0).name == "balancectl"


def _leave_now(signum: int, frame: object) -> None:
    message, code = MESSAGES[signal.Signals(signum)]
    os.write(2, f"{message}\n".encode())
    os._exit(code)


def _set(signum: int, handler: object) -> None:
    """``handler`` for ``signum`` unless the signal was ignored when the process started
    (``nohup``, a shell's background job: Python's own rule for SIGINT)."""
    if signal.getsignal(signum) is not signal.SIG_IGN:
        signal.signal(signum, handler)  # type: ignore[arg-type]


def install_early() -> None:
    """While the command's modules are imported: either signal prints its line and exits."""
    if is_command():
        for signum in MESSAGES:
            _set(signum, _leave_now)


_received: list[int] = []  # the signals the handlers below took, in order


def install() -> None:
    """While a command runs: SIGTERM raises ``Terminated``, Ctrl-C ``KeyboardInterrupt``, and
    each is recorded (``received``)."""
    from balancectl.errors import Terminated

    def interrupt(signum: int, frame: object) -> None:
        _received.append(signum)
        raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt

    for signum in MESSAGES:
        _set(signum, interrupt)
    default_hook = sys.unraisablehook

    def quiet(unraisable: sys.UnraisableHookArgs) -> None:
        # an interrupt Python dropped (raised in a weakref callback): recorded, no traceback
        if not (isinstance(unraisable.exc_value, KeyboardInterrupt) and _received):
            default_hook(unraisable)

    sys.unraisablehook = quiet


def received() -> int | None:
    """The first signal the handlers took, if any: Python drops an exception raised inside a
    weakref callback or ``__del__`` ("Exception ignored in ..."), so a command can finish
    after an interrupt that never reached it; ``main`` then exits with the signal's code."""
    return _received[0] if _received else None


def report_signal(signum: int) -> int:
    """Print the line of ``signum`` (stderr) and return its exit code."""
    message, code = MESSAGES[signal.Signals(signum)]
    print(message, file=sys.stderr, flush=True)
    return code


def interrupt_of(exc: SystemExit) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM behind typer's exit: its ``sys.exit`` runs while handling the
    ``Exit(130)`` raised *from* the interrupt (``__cause__``; a command's own ``Exit`` raised
    inside an ``except`` has none). Else None."""
    cause = getattr(exc.__context__, "__cause__", None)
    return cause if isinstance(cause, KeyboardInterrupt) else None


def report(interrupt: KeyboardInterrupt) -> int:
    """Print the line of ``interrupt`` (stderr) and return its exit code."""
    from balancectl.errors import Terminated

    return report_signal(signal.SIGTERM if isinstance(interrupt, Terminated) else signal.SIGINT)
