"""``balancectl scorecard``: messages, progress and exit codes around
:mod:`balancectl.experiments.scorecard`. Exit codes as in cli.py: 0 done (a fall is a result),
2 bad input (the suite file, a controller, an option), 3 a run that left no log, 130 interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from balancectl.cli.exits import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_OK
from balancectl.cli.exits import console as _console
from balancectl.cli.exits import failure as _failure

ENGINE_CHOICES = ("pybullet", "mujoco", "both")


def scorecard_and_report(
    suite_path: Path,
    controllers: list[str],
    engine: str,
    workers: int | None,
    out: Path | None,
    json_out: bool,
    fresh: bool,
    check: bool,
) -> int:
    from rich.markup import escape

    console = _console()
    if engine not in ENGINE_CHOICES:
        console.print(
            f"[red]error:[/red] --engine: expected one of {list(ENGINE_CHOICES)}, got {engine!r}"
        )
        return EXIT_BAD_INPUT
    engines = ["pybullet", "mujoco"] if engine == "both" else [engine]
    try:
        from balancectl.experiments.suite import SuiteError, load_suite

        try:
            suite = load_suite(suite_path)
            chosen = suite.controllers_named(controllers)
            if check:
                from balancectl.experiments.scorecard import check_scorecard

                report = check_scorecard(suite, chosen, engines, workers)
            else:
                from balancectl.experiments.scorecard import run_scorecard

                card = run_scorecard(
                    suite,
                    chosen,
                    engines,
                    out,
                    workers,
                    fresh,
                    lambda text: console.print(escape(text)),
                )
        except SuiteError as exc:
            for issue in exc.issues:
                console.print(f"[red]error:[/red] {escape(str(issue))}")
            return EXIT_BAD_INPUT
    except BaseException as exc:  # mapped to an exit code, or re-raised
        return _failure(console, exc, "interrupted: re-run the same command to resume")
    if check:
        _print_check(suite, chosen, engines, report, json_out)
        return EXIT_OK
    return _write_and_print(card, json_out, console)


def _print_check(suite: Any, chosen: Any, engines: list[str], report: Any, json_out: bool) -> None:
    """``--check``: the runs and the estimate, as a line or (``--json``) as JSON."""
    data = {
        "suite": str(suite.path),
        "controllers": [c.name for c in chosen],
        "engines": engines,
        "trials": len(suite.spec.trials),
        "plain_runs": report.plain_runs,
        "push_trials_expected": report.push_trials,
        "runs_expected": report.total,
        "workers": report.workers,
        "estimate_s": report.estimate_s,
    }
    if json_out:
        import json

        print(json.dumps(data, indent=2))
    else:
        print(
            f"{suite.file}: valid; {len(suite.spec.trials)} trial(s) x {len(chosen)}"
            f" controller(s) x {len(engines)} engine(s): {report.plain_runs} run(s) and"
            f" ~{report.push_trials} max-push trial(s) = ~{report.total} runs, estimated"
            f" {report.estimate_s / 60:.1f} min on {report.workers} worker(s)"
            " (the plan's cost per physics step; slower controllers take longer)"
        )


def _write_and_print(card: Any, json_out: bool, console: Any) -> int:
    """Write the scorecard, print its summary (or ``--json`` its JSON), the files, the runs and
    every row that failed; the exit code."""
    from rich.console import Console
    from rich.markup import escape

    from balancectl.report.scorecard_page import write_scorecard_page

    card.write()
    card.written.append(write_scorecard_page(card, Path(card.out_dir) / "scorecard.html"))
    if json_out:
        print(card.written[0].read_text(encoding="utf-8"), end="")
    else:
        Console(width=None if sys.stdout.isatty() else 160).print(card.summary_rich())
    for path in card.written:
        console.print(f"wrote {path}")
    console.print(f"{card.runs} run(s) ({card.cached} from the cache) in {card.wall_time:.1f} s")
    for r in card.failed:
        console.print(
            f"[red]error:[/red] {r.trial} / {r.controller} / {r.engine}: {escape(str(r.error))}"
        )
    return EXIT_INTERNAL if card.failed else EXIT_OK
