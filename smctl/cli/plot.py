"""`smctl plot`: a PNG of a run (:mod:`smctl.analysis.plot`)."""

from __future__ import annotations

import pathlib
from typing import List, Optional

import typer

from smctl.cli import console, stderr, user_errors


def plot(
    run: pathlib.Path = typer.Argument(..., metavar="RUN", help="run directory or its run.mcap"),
    signals: Optional[List[str]] = typer.Option(None, "--signals", help="/topic.field to plot against time, one panel each (repeat, or comma-separated); default: the Fig. 1, Fig. 3 (arm joints) or Fig. 4 (work space) panels, by the run's metadata"),
    output: Optional[pathlib.Path] = typer.Option(None, "-o", "--output", help="PNG file (default <run dir>/plot.png)"),
):
    """Plot a run: position, sigma, control current and phase plane (Fig. 1 style; per joint for an arm, Fig. 3; per work-space direction with force and branch for a work-space run, Fig. 4), or chosen signals."""  # noqa: E501  (one line: rich help keeps a docstring's line breaks)
    with user_errors():
        from smctl.analysis.plot import default_output, plot_run
        from smctl.analysis.run import load_run

        r = load_run(run)
        for w in r.warnings():
            stderr(f"warning: {w}")
        out = plot_run(r, output if output is not None else default_output(r.path), signals)  # (the run read)
        console().print(f"wrote {out}", markup=False, highlight=False, soft_wrap=True)


def register(app: typer.Typer) -> None:
    """Add ``smctl plot`` to the Typer ``app``."""
    app.command()(plot)
