"""``balancectl run``: progress display and summary around :func:`balancectl.runner.run`.

Kept apart from cli.py so that ``balancectl --help`` imports nothing heavy.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from balancectl.cli.exits import (
    EXIT_FELL,
    EXIT_INTERNAL,
    EXIT_OK,
    MESSAGES,
    failure,
)
from balancectl.cli.exits import console as exits_console
from balancectl.cli.output import json_text

if TYPE_CHECKING:
    from balancectl.runner import RunResult


def run_and_report(
    scenario: Path,
    out: Path | None,
    sets: list[str],
    force: bool,
    fail_on_fall: bool,
    json_out: bool = False,
) -> int:
    """Run, show progress on stderr, print the summary (or ``--json``) on stdout; the exit code."""
    console = exits_console()
    try:
        from balancectl.scenario import load_scenario

        loaded = load_scenario(scenario, sets)  # a bad file fails before Pinocchio is imported
        from balancectl.runner import run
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
    if json_out:
        print(json_text(_result_data(result)))
    else:
        print(summary_text(result))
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


# The metrics the run's text summary shows, in this order (every metric is in --json and the log).
SUMMARY_METRICS = (
    "joint_error_norm_end",
    "joint_error_norm_max",
    "com_error_rms",
    "momentum_error_rms",
    "cop_margin_min",
)


def _result_data(r: RunResult) -> dict[str, Any]:
    return {
        "status": r.status,
        "reason": r.reason,
        "t_end": r.t_end,
        "wall_time": r.wall_time,
        "log": str(r.path),
        "metrics": r.metrics,
    }


def summary_text(result: RunResult) -> str:
    """The text summary of a run: status, end time, a few metrics with their units, the log."""
    from balancectl.log.metric_units import format_metric

    r = _result_data(result)
    m = r["metrics"]
    lines = [
        f"status      {r['status']}" + (f" ({r['reason']})" if r["reason"] else ""),
        f"t_end       {format_metric('t_end', r['t_end'])}   real-time factor "
        f"{format_metric('real_time_factor', m.get('real_time_factor'), 3)}",
    ]
    lines += [f"{key:<22}{format_metric(key, m.get(key))}" for key in SUMMARY_METRICS]
    lines.append(f"log         {r['log']}")
    return "\n".join(lines)
