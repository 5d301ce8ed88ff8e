"""The command line: Typer commands only (``main``), the one place where errors become messages and
exit codes. ``run`` and ``analysis`` hold the reporting around the library calls."""

from balancectl.cli.main import app, main

__all__ = ["app", "main"]
