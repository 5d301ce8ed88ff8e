"""``balancectl run``: progress display and summary around :func:`balancectl.runner.run`.

Kept apart from cli.py so that ``balancectl --help`` imports nothing heavy.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from balancectl.cli.exits import (
    EXIT_FELL,
    EXIT_INTERNAL,
    EXIT_OK,
    MESSAGES,
    failure,
)
from balancectl.cli.exits import console as exits_console


def run_and_report(
    scenario: Path, out: Path | None, sets: list[str], force: bool, fail_on_fall: bool
) -> int:
    console = exits_console()
    try:
        from balancectl.runner import run
        from balancectl.scenario import load_scenario

        loaded = load_scenario(scenario, sets)
    except BaseException as exc:  # Ctrl-C and SIGTERM too (one line, 130 / 143)
        return failure(console, exc)
    try:
        if sys.stderr.isatty():
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            with Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.fields[t]:.2f} s"),
                TimeRemainingColumn(),
                console=console,
            ) as bar:
                task = bar.add_task(
                    loaded.scenario.name, total=float(loaded.scenario.duration), t=0.0
                )
                result = run(loaded, out, force, lambda t, d: bar.update(task, completed=t, t=t))
        else:
            last = [-1]

            def quiet(t: float, duration: float) -> None:
                decile = int(10 * t / duration)
                if decile > last[0]:
                    last[0] = decile
                    print(
                        f"{loaded.scenario.name}: t = {t:.2f} / {duration:.2f} s",
                        file=sys.stderr,
                        flush=True,
                    )

            result = run(loaded, out, force, quiet)
    except BaseException as exc:  # Ctrl-C and SIGTERM end the run itself, with its log (or,
        return failure(console, exc)  # during its start-up, before any log: one line, 130 / 143)
    m = result.metrics
    print(f"status      {result.status}" + (f" ({result.reason})" if result.reason else ""))
    print(
        f"t_end       {result.t_end:.3f} s   real-time factor {m.get('real_time_factor', float('nan')):.2f}"
    )
    for key in (
        "joint_error_norm_end",
        "joint_error_norm_max",
        "com_error_rms",
        "momentum_error_rms",
        "cop_margin_min",
    ):
        print(f"{key:<22}{m.get(key, float('nan')):.4g}")
    print(f"log         {result.path}")
    if result.status == "interrupted":
        signum = signal.SIGTERM if result.signal == signal.SIGTERM else signal.SIGINT
        message, code = MESSAGES[signum]
        console.print(f"{message} at t = {result.t_end:.3f} s; {result.path}: status interrupted")
        return code
    if result.status == "error":
        return EXIT_INTERNAL
    if fail_on_fall and result.status in ("fell", "diverged"):
        return EXIT_FELL
    return EXIT_OK
