"""`smctl run` and `smctl validate`."""

from __future__ import annotations

import contextlib
import enum
import os
import pathlib
from typing import Optional

import typer

from smctl.cli import console, ctrl_c_interrupts, flag, user_errors
from smctl.errors import UserError


class ControllerChoice(str, enum.Enum):
    fixed = "fixed"
    float = "float"


def _is_sweep_file(path: pathlib.Path) -> bool:
    """A sweep spec (a mapping with ``base:`` and no ``duration:``); anything unreadable is left to
    the experiment path, which reports it."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except Exception:
        return False
    return isinstance(data, dict) and "base" in data and "duration" not in data


def validate(spec: pathlib.Path = typer.Argument(..., help="experiment spec (YAML)"),
             controller: Optional[ControllerChoice] = typer.Option(None, help="override controller.runs_on")):
    """Validate a spec and print its derived quantities (poles, integer gains, Q formats, bus load); a sweep spec point by point."""  # noqa: E501  (one line: rich help keeps a docstring's line breaks)
    runs_on = controller.value if controller else None
    with user_errors():
        if _is_sweep_file(spec):
            from smctl.cli.render import print_valid_sweep
            from smctl.sweep.load import load_sweep

            print_valid_sweep(console(), load_sweep(spec, runs_on), spec)
            return
        # what smctl.experiment.prepare does, without importing the run (numpy, the simulation)
        from smctl.cli.render import print_valid, print_warnings
        from smctl.resolve import resolve
        from smctl.spec.experiment import load_spec

        s, _text = load_spec(spec)
        res = resolve(s, spec, runs_on)
        print_valid(console(), s, res)
        print_warnings(console(err=True), res)  # (stderr; valid all the same: exit 0)


def _log_writer() -> str:
    """Where the run's log is encoded: $SMCTL_LOG_WRITER (process, inline or auto; default auto)."""
    from smctl.runlog.writer_process import WRITER_ENV, WRITERS

    raw = os.environ.get(WRITER_ENV, "")
    value = raw.strip().lower() or "auto"
    if value not in WRITERS:
        raise UserError(None, f"environment variable {WRITER_ENV}",
                        f"expected one of {', '.join(WRITERS)} (where the log is encoded), got {raw!r}")
    return value


def _remove_empty_run_dir(run_dir, out_dir) -> None:
    """A run that never started leaves no empty run directory (nor results/<name>/ and results/
    when it made them); a --out that existed before is left."""
    with contextlib.suppress(OSError):
        pathlib.Path(run_dir).rmdir()  # (only if empty)
        if out_dir is None:  # and results/<name>/ and results/ if this made them (empty)
            pathlib.Path(run_dir).parent.rmdir()
            pathlib.Path(run_dir).parent.parent.rmdir()


def run(spec: pathlib.Path = typer.Argument(..., help="experiment spec (YAML)"),
        out_dir: Optional[pathlib.Path] = typer.Option(None, "--out", help="run directory (default results/<spec>/<UTC time>/)"),
        controller: Optional[ControllerChoice] = typer.Option(None, help="which law drives the plant (overrides controller.runs_on)"),
        plot: bool = flag(False, "plot", "also write plot.png beside run.mcap"),
        interface: Optional[str] = typer.Option(None, help="python-can interface (overrides can.interface; default virtual)"),
        channel: Optional[str] = typer.Option(None, help="python-can channel (overrides can.channel)")):
    """Run an experiment: CAN-connected simulated drive, fixed-point law with a float shadow, MCAP log.

    The log is encoded by a second process where two CPUs are there; SMCTL_LOG_WRITER=inline keeps it in this one (the file is the same).
    """  # noqa: E501  (one line a paragraph: rich help keeps a docstring's line breaks)
    with user_errors():
        from smctl.experiment import exit_code

        s, run_dir, summary = _execute(spec, out_dir, controller.value if controller else None, plot, interface,
                                       channel)
        from smctl.cli.render import print_summary

        print_summary(console(), summary, s, run_dir)
    code = exit_code(summary)
    err = console(err=True)
    if code == 130:
        err.print(f"interrupted: {summary['message']}; the log is complete up to there")
    elif summary["status"] != "ok":
        err.print(f"run failed: {summary['message']}")
    if code:
        raise typer.Exit(code)


def _execute(spec, out_dir, runs_on, plot, interface, channel):
    """Prepare the spec with the options' overrides and run it: (spec, run directory, summary).
    Raises UserError with nothing written (a bus that cannot be opened leaves no run directory)."""
    from smctl.experiment import execute, out_dir_for, prepare

    if _is_sweep_file(spec):
        raise UserError(spec, "base", "expected an experiment spec; this is a sweep spec (it has base: and no "
                                      f"duration:): run it with `smctl sweep {spec}`")
    from smctl.runlog.runs import check_out

    check_out(out_dir)  # (before anything is written)
    writer = _log_writer()
    s, text, res = prepare(spec, runs_on)
    from smctl.cli.render import print_warnings

    print_warnings(console(err=True), res)  # before the run (stderr; the run's outcome decides the exit code)
    if interface is not None:
        from smctl.spec.experiment import check_interface

        try:
            s.can.interface = check_interface(interface)
        except ValueError as exc:
            raise UserError(None, "--interface", str(exc)) from None
    if channel is not None:
        s.can.channel = channel
    given_dir_existed = out_dir is not None and pathlib.Path(out_dir).exists()
    run_dir = out_dir_for(out_dir, s.name)
    try:
        with ctrl_c_interrupts():
            summary = execute(s, text, res, run_dir, plot=plot, writer=writer)
    except UserError as exc:  # the bus could not be opened: no run, and no run directory left
        if not (given_dir_existed and pathlib.Path(out_dir).resolve() == pathlib.Path(run_dir).resolve()):
            _remove_empty_run_dir(run_dir, out_dir)
        if interface is not None or channel is not None:  # the options chose the bus, not the spec
            raise UserError(None, "/".join(o for o, v in (("--interface", interface), ("--channel", channel))
                                           if v is not None), exc.message) from None
        raise
    return s, run_dir, summary


def register(app: typer.Typer) -> None:
    """Add ``smctl validate`` and ``smctl run`` to the Typer ``app``."""
    app.command()(validate)
    app.command()(run)
