"""`smctl export RUN OUT`: a run's signals with their units in a CSV, parquet, MF4 or MAT file
(:mod:`smctl.analysis.signal_export`)."""

from __future__ import annotations

import json
import pathlib
import sys
from typing import List, Optional

import typer

from smctl.analysis.export_formats import NEEDS, SIGNAL_FORMATS
from smctl.cli import flag, stderr, user_errors

# (\\[: a bracket the help's rich markup leaves as it is)
_NEEDS = "; ".join(f"{s} needs {m}: pip install 'smctl\\[{e}]'" for s, (m, e) in NEEDS.items() if s in SIGNAL_FORMATS)


def export(
    run: pathlib.Path = typer.Argument(..., metavar="RUN", show_default=False,
                                       help="run directory, its run.mcap, or latest"),
    out: pathlib.Path = typer.Argument(..., metavar="OUT", show_default=False,
                                       help="output file; its suffix picks the format: "
                                       + ", ".join(f"{k} {v}" for k, v in SIGNAL_FORMATS.items())
                                       + f" ({_NEEDS}; CSV needs nothing)"),
    signals: Optional[List[str]] = typer.Option(
        None, "--signals", show_default=False, metavar="PATTERN",
        help="only the signals whose name (axis0/plant.position) or topic (axis0/plant) matches this "
             "shell-style pattern, e.g. 'axis0/plant.*', '*.iref' (repeat, or comma-separated; default every "
             "signal of /axisN/plant|fixed|float)"),
    as_json: bool = flag(False, "json", "print what was written as JSON (signals, units, times)"),
):
    with user_errors():
        from smctl.analysis.run import load_run
        from smctl.analysis.signal_export import check_signal_path, export_signals

        check_signal_path(out)  # before the run is read
        r = load_run(run)
        for w in r.warnings():
            stderr(f"warning: {w}")
        res = export_signals(r, out, signals)
        if as_json:
            sys.stdout.write(json.dumps(res.to_dict(), indent=2) + "\n")
        else:
            typer.echo(f"wrote {len(res.signals)} signals of {len(res.topics)} topics, {res.samples} samples, "
                       f"to {res.path} ({res.format})")
            start = f"run start {res.start_time} (UTC)" if res.start_time else "run start unknown"
            typer.echo(f"time = MCAP log time in s (simulated, since the run start; {start}); "
                       f"t = time - {res.t0_ns / 1e9:g} s (experiment time)")


export.__doc__ = ("Write a run's /axisN/* signals with their units to OUT, in the format of its suffix ("
                  + " ".join(SIGNAL_FORMATS) + "): time in s from the MCAP log time, and t, the experiment time.")


def register(app: typer.Typer) -> None:
    """Add ``smctl export`` to the Typer ``app``."""
    app.command()(export)
