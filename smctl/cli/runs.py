"""`smctl runs`: the runs under results/, newest first (:mod:`smctl.runlog.runs`)."""

from __future__ import annotations

import json
import pathlib
import sys
from typing import Optional

import typer

from smctl.cli import console, flag, user_errors


def runs(spec: Optional[str] = typer.Option(None, "--spec", metavar="NAME", help="only the runs of this spec"),
         limit: int = typer.Option(20, "--limit", min=0, help="show the newest N (0: all)"),
         results: pathlib.Path = typer.Option(pathlib.Path("results"), "--results", metavar="DIR",
                                              help="where to look (smctl run writes results/<spec>/<UTC time>/)"),
         as_json: bool = flag(False, "json", "print JSON (every run) instead of a table")):
    """List the runs, newest first: time, spec, law, status, assertions, headline metrics, directory.

    `latest` stands for the newest of them wherever a RUN is taken (`smctl can list latest`), and `DIR/latest` for the newest under DIR (`smctl plot results/fig1c_eq42/latest`)."""  # noqa: E501  (one line a paragraph: rich help keeps a docstring's line breaks)
    with user_errors():
        from smctl.runlog.runs import list_runs

        found = list_runs(results, spec)
        if as_json:
            sys.stdout.write(json.dumps([r.to_dict() for r in found], indent=2, allow_nan=False) + "\n")
            return
        from smctl.cli.render import print_run_list

        c = console()
        print_run_list(c if c.is_terminal else console(width=max(c.width, 240)), found, results, limit, spec)


def register(app: typer.Typer) -> None:
    """Add ``smctl runs`` to the Typer ``app``."""
    app.command()(runs)
