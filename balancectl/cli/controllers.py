"""``balancectl controllers list|show``: the registered controllers (the built-ins and the
installed plug-ins', balancectl/plugins.py), their settings keys, signals and figures
(balancectl/controllers/catalog.py builds what these print)."""

from __future__ import annotations

from typing import Annotated

import typer

from balancectl.cli.exits import console, failure
from balancectl.cli.output import json_text
from balancectl.errors import BalancectlError

controllers_app = typer.Typer(
    help="The registered controllers: the built-ins and the installed plug-ins'.",
    no_args_is_help=True,
)


@controllers_app.command("list")
def list_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
) -> None:
    """Every registered controller: type, the package (distribution) and version it comes from,
    its actuation and what it is; then the plug-ins that could not be loaded, with why."""
    from balancectl.controllers.catalog import controller_rows, format_rows

    data = controller_rows()
    typer.echo(json_text(data) if json_out else format_rows(data))


@controllers_app.command("show")
def show_cmd(
    type_name: Annotated[str, typer.Argument(metavar="TYPE", help="a controller's type")],
    json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
) -> None:
    """One controller: its settings keys (type, default, description), the signals it logs
    (units) and the figures it declares. Exit 2 for an unknown type."""
    try:
        from balancectl.controllers.catalog import controller_detail, format_detail

        detail = controller_detail(type_name)
    except BalancectlError as exc:
        raise typer.Exit(failure(console(), exc)) from None
    typer.echo(json_text(detail) if json_out else format_detail(detail))
