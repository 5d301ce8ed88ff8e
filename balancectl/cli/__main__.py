"""``python -m balancectl.cli``: the same as the ``balancectl`` command."""

from balancectl.cli.main import main

main()
