"""``python -m smctl.cli``: the command line."""

from smctl.cli import main

main()
