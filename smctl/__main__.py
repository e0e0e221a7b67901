"""``python -m smctl``: the command line."""

from smctl.cli import main

main()
