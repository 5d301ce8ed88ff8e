"""The command line: Typer commands only (``main``), the one place where errors become messages and
exit codes. ``run`` and ``analysis`` hold the reporting around the library calls."""

from balancectl.cli.signals import install_early

install_early()  # Ctrl-C and SIGTERM while the commands are imported (balancectl/cli/signals.py)

from balancectl.cli.main import app, main  # noqa: E402

__all__ = ["app", "main"]
