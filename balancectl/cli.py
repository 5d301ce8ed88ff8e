"""The ``balancectl`` command line: Typer commands only, no logic.

Heavy modules (pybullet, pinocchio, matplotlib) are imported inside the commands, so that
``balancectl --help`` starts fast. Only this module turns errors into messages and exit codes:
0 done, 1 a fall with --fail-on-fall, 2 bad input, 3 internal error, 130 interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from balancectl.errors import BalancectlError

EXIT_OK, EXIT_FELL, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

app = typer.Typer(
    name="balancectl",
    help="Experiment runner for humanoid balance control: PyBullet plant, Pinocchio model, HDF5 logs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
model_app = typer.Typer(help="Inspect robot models (models/<robot>.yaml).", no_args_is_help=True)
app.add_typer(model_app, name="model")


def _fail(exc: BaseException, code: int) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(code)


@model_app.command("info")
def model_info(
    robot: Annotated[str, typer.Argument(help="robot name: a file models/<robot>.yaml")] = "icub",
    states: Annotated[int, typer.Option(help="random states for the agreement figures")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the random states")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="print JSON instead of text")] = False,
) -> None:
    """Controlled joints, mass, CoM at home, sole frames, and Pinocchio-vs-PyBullet agreement."""
    try:
        from balancectl.model.report import model_report

        report = model_report(robot, n_states=states, seed=seed)
    except BalancectlError as exc:
        _fail(exc, EXIT_BAD_INPUT)
        return
    if json_out:
        import json

        typer.echo(json.dumps(report, indent=2))
    else:
        from balancectl.model.report import format_report

        typer.echo(format_report(report))


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="print the version and exit")] = False,
) -> None:
    if version:
        from balancectl import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)


__all__ = ["app", "main", "Path"]
