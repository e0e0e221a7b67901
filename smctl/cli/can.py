"""`smctl can list|dump|stats|export`: the CAN traffic of a run (:mod:`smctl.analysis.can_traffic`)."""

from __future__ import annotations

import json
import math
import os
import pathlib
import sys
from typing import List, Optional

import typer

from smctl.analysis.export_formats import EXPORT_FORMATS
from smctl.cli import console, flag, stderr, user_errors
from smctl.errors import UserError

can_app = typer.Typer(name="can", no_args_is_help=True, add_completion=False,
                      help="CAN traffic of a run: list IDs, dump frames (candump -L), "
                           "timing statistics, export to " + "/".join(EXPORT_FORMATS) + ".")
RUN_HELP = "run directory or its run.mcap (a file cut short by a crash is read up to the cut)"
NODE_HELP = ("the node whose point of view sets the direction: its frames are Tx, the others Rx "
             "(host; drive: every drive; drive5, drive6, drive7: the drive of that node id, axis 0-2)")


def _open(run):
    """The run opened for the CAN commands; its notes (cut short, no frames, no bit time) on stderr."""
    from smctl.analysis.can_traffic import open_can_run

    r = open_can_run(run)
    for note in r.notes:
        stderr(note)
    return r


def _table_console():
    """stdout for the tables, at least 150 columns wide when it is not a terminal."""
    c = console()
    if not c.is_terminal:
        c = console(width=max(c.width, 150))
    return c


def _same_file(a, b) -> bool:
    """Whether two streams write to the same file (a terminal, or ``2>&1``)."""
    try:
        sa, sb = os.fstat(a.fileno()), os.fstat(b.fileno())
    except (OSError, ValueError, AttributeError):  # no file descriptor (io.UnsupportedOperation is both)
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def _print_json(obj) -> None:
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


@can_app.command("list")
def list_cmd(
    run: pathlib.Path = typer.Argument(..., help=RUN_HELP, show_default=False, metavar="RUN"),
    as_json: bool = flag(False, "json", "print JSON instead of a table"),
):
    """One row per CAN ID: name, sender, count, rate, period jitter, bytes, share of bus time."""
    with user_errors():
        from smctl.analysis.can_traffic import can_list

        res = can_list(_open(run))
        if as_json:
            _print_json(res.to_dict())
        else:
            from smctl.cli.render import print_can_list

            print_can_list(_table_console(), res)


@can_app.command("dump")
def dump_cmd(
    run: pathlib.Path = typer.Argument(..., help=RUN_HELP, show_default=False, metavar="RUN"),
    ids: Optional[List[str]] = typer.Option(None, "--id", help="only this CAN ID, hex (0x29) or "
                                            "decimal (41); repeatable", show_default=False),
    start: Optional[float] = typer.Option(None, "--start", help="from this log time (s, inclusive)"),
    end: Optional[float] = typer.Option(None, "--end", help="up to this log time (s, exclusive)"),
    decode: bool = flag(False, "decode", "add each frame's DBC-decoded signals (with units) "
                   "on a '# :: ' line after it, on stderr (stdout stays a log python-can reads; "
                   "with 2>&1 or on a terminal they interleave)"),
    node: str = typer.Option("host", "--node", help=NODE_HELP),
):
    """Frames in candump -L log format at absolute time (the run's start + the simulated time), with
    their direction (readable by can-utils, python-can and cantools decode)."""
    with user_errors():
        from smctl.analysis.can_traffic import (dump_decoded, dump_lines, parse_can_id, parse_node, seconds_to_ns,
                                                write_lines, write_pairs)

        id_set = [parse_can_id(s) for s in ids] if ids else None
        t0 = seconds_to_ns(start, "--start")
        t1 = seconds_to_ns(end, "--end")
        if t0 is not None and t1 is not None and t1 <= t0:
            raise UserError(None, "--end", f"must be after --start ({end} <= {start})")
        node = parse_node(node)
        r = _open(run)
        if decode:
            err = None if _same_file(sys.stdout, sys.stderr) else sys.stderr
            write_pairs(dump_decoded(r, id_set, t0, t1, node), sys.stdout, err)
        else:
            write_lines(dump_lines(r, id_set, t0, t1, node))


@can_app.command("stats")
def stats_cmd(
    run: pathlib.Path = typer.Argument(..., help=RUN_HELP, show_default=False, metavar="RUN"),
    as_json: bool = flag(False, "json", "print JSON (with the per-window series)"),
    window_ms: float = typer.Option(10.0, "--window", help="bus-load window (ms)"),
):
    """Bus load per window, arbitration delays, worst-case latency per ID, errors, unknown IDs."""
    with user_errors():
        from smctl.analysis.can_traffic import can_stats

        if not (math.isfinite(window_ms) and window_ms > 0):
            raise UserError(None, "--window", f"must be a positive number of ms, got {window_ms}")
        res = can_stats(_open(run), round(window_ms * 1e6))
        if as_json:
            _print_json(res.to_dict())
        else:
            from smctl.cli.render import print_can_stats

            print_can_stats(_table_console(), res)


@can_app.command("export")
def export_cmd(
    run: pathlib.Path = typer.Argument(..., help=RUN_HELP, show_default=False, metavar="RUN"),
    out: pathlib.Path = typer.Argument(..., help="output file; its suffix picks the format: "
                                       + ", ".join(f"{k} {v}" for k, v in EXPORT_FORMATS.items())
                                       + " (.mf4 needs asammdf: pip install 'smctl\\[mf4]')",  # \[: no markup
                                       show_default=False, metavar="OUT"),
    node: str = typer.Option("host", "--node", help=NODE_HELP),
):
    with user_errors():
        from smctl.analysis.can_traffic import check_export_path, export, parse_node
        from smctl.cli.render import export_line

        check_export_path(out)  # before reading the run
        node = parse_node(node)
        res = export(_open(run), out, node)
        typer.echo(export_line(res))
        typer.echo(f"{res.time_base}; Tx: the frames {res.node} sent")


# (built, so not a docstring: the help of `can export` and of `can --help`)
export_cmd.__doc__ = ("Write the frames at absolute time (the run's start + the simulated time) with their direction, "
                      "in the format of OUT's suffix (" + " ".join(EXPORT_FORMATS) + ").")


def register(app: typer.Typer) -> None:
    """Add the ``can`` sub-app (list, dump, stats, export) to the Typer ``app``."""
    app.add_typer(can_app, name="can")
