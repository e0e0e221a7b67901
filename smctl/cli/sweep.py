"""`smctl sweep`: run the points of a sweep spec over a process pool or a dask cluster
(:mod:`smctl.sweep.run`)."""

from __future__ import annotations

import pathlib
import sys
from typing import Optional

import typer

from smctl.cli import console, ctrl_c_interrupts, user_errors


def sweep_command(
    sweep: pathlib.Path = typer.Argument(..., help="sweep spec (YAML)"),
    workers: Optional[int] = typer.Option(None, "--workers", help="local worker processes (default: os.cpu_count())"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="dask.distributed scheduler address, e.g. tcp://127.0.0.1:8786"),
    out_dir: Optional[pathlib.Path] = typer.Option(None, "--out", help="sweep directory (default results/<sweep>/<UTC time>/)"),
):
    """Run a sweep (grid, zip or Monte-Carlo) of an experiment over a process pool or a dask cluster."""
    with user_errors():
        from smctl.sweep.run import run_sweep

        with ctrl_c_interrupts():
            result = run_sweep(sweep, workers=workers, scheduler=scheduler, out=out_dir)
        from smctl.cli.render import print_sweep_report

        print_sweep_report(console() if sys.stdout.isatty() else console(width=200), result)
    if result.interrupted:
        console(err=True).print("interrupted: finished points are kept in sweep.csv; the others are marked "
                                "interrupted/cancelled")
    if result.exit_code:
        raise typer.Exit(result.exit_code)


def register(app: typer.Typer) -> None:
    """Add ``smctl sweep`` to the Typer ``app``."""
    app.command("sweep")(sweep_command)
