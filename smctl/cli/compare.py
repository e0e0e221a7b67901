"""`smctl compare`: the firmware against its float shadow in one run, or two runs signal by signal
(:mod:`smctl.analysis.compare`)."""

from __future__ import annotations

import json
import pathlib
from typing import List, Optional

import typer

from smctl.cli import console, flag, stderr, user_errors
from smctl.errors import UserError


def compare(
    runs: List[pathlib.Path] = typer.Argument(..., metavar="RUN [RUN_B]", help="RUN (shadow comparison) or RUN_A RUN_B: run directories or run.mcap files"),
    tolerance_lsb: Optional[float] = typer.Option(None, "--tolerance-lsb", help="RUN: allowed max |fixed - float| of the current reference, in LSB (default 1)"),
    signals: Optional[List[str]] = typer.Option(None, "--signals", help="RUN_A RUN_B: /topic.field to compare (repeat, or comma-separated; default every numeric field of /axisN/plant|fixed|float)"),
    abs_tol: Optional[float] = typer.Option(None, "--abs-tol", help="RUN_A RUN_B: absolute tolerance, in the signal's unit (default 0)"),
    rel_tol: Optional[float] = typer.Option(None, "--rel-tol", help="RUN_A RUN_B: relative tolerance, fraction of |A| (default 0)"),
    time_tol: Optional[float] = typer.Option(None, "--time-tol", help="RUN_A RUN_B: time tolerance, s (default 0)"),
    tolerances: Optional[pathlib.Path] = typer.Option(None, "--tolerances", metavar="FILE", help="RUN_A RUN_B: YAML mapping of signal pattern -> {abs, rel, time} (e.g. '*.iref': {abs: 1.0e-3, time: 0.002}); the first pattern that matches a signal applies (a key left out is 0), --abs-tol/--rel-tol/--time-tol to the signals none matches"),
    as_json: bool = flag(False, "json", "print one JSON document instead of a table"),
):
    """Compare the fixed-point law with its float shadow (one RUN), or two runs signal by signal.

    Exit 0 within tolerance, 1 out of tolerance, 2 bad input.
    """
    with user_errors():
        from smctl.analysis.compare import ShadowReport, compare_runs, shadow_compare

        if len(runs) == 1:
            for opt, v in (("--signals", signals), ("--abs-tol", abs_tol), ("--rel-tol", rel_tol),
                           ("--time-tol", time_tol), ("--tolerances", tolerances)):
                if v:
                    raise UserError(None, opt, "applies to a comparison of two runs (RUN_A RUN_B)")
            rep = shadow_compare(runs[0], 1.0 if tolerance_lsb is None else tolerance_lsb)
        elif len(runs) == 2:
            if tolerance_lsb is not None:
                raise UserError(None, "--tolerance-lsb", "applies to the shadow comparison of one RUN")
            rep = compare_runs(runs[0], runs[1], signals, abs_tol, rel_tol, time_tol, tolerances)
        else:
            raise UserError(None, "RUN", f"expected RUN or RUN_A RUN_B, got {len(runs)} paths")
        for w in rep.warnings:
            stderr(f"warning: {w}")
        if as_json:
            print(json.dumps(rep.to_dict(), indent=2, allow_nan=False))
        else:
            from smctl.cli.render import print_runs_report, print_shadow_report

            (print_shadow_report if isinstance(rep, ShadowReport) else print_runs_report)(console(), rep)
            if not isinstance(rep, ShadowReport) and rep.tolerances is not None:
                _print_tolerances(console(), rep)
    if rep.exit_code:
        raise typer.Exit(rep.exit_code)


def _print_tolerances(console, rep) -> None:
    """The tolerances each signal was compared with (``--tolerances``): the rule, abs, rel, time."""
    from rich import box
    from rich.table import Table

    from smctl.analysis.compare import num_text

    table = Table(box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
    for col in ("signal", "rule", "abs", "rel", "time"):
        table.add_column(col, justify="left" if col in ("signal", "rule") else "right",
                         no_wrap=col not in ("signal", "rule"))
    for s in rep.signals:
        rule = s.tolerance_rule
        unit = f" {s.unit}" if s.unit and s.unit != "-" else ""
        table.add_row(s.signal, rule, num_text(s.abs_tol) + unit, num_text(s.rel_tol), num_text(s.time_tol) + " s")
    console.print(f"tolerances per signal: the first pattern of {rep.tolerances} that matches it, else the default "
                  "(--abs-tol, --rel-tol, --time-tol; 0 when not given)", markup=False, highlight=False, soft_wrap=True)
    console.print(table)


def register(app: typer.Typer) -> None:
    """Add ``smctl compare`` to the Typer ``app``."""
    app.command()(compare)
