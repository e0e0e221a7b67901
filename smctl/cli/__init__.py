"""Command line: parses arguments and calls library functions (exit 0 ok, 1 failed, 2 bad input)."""

from __future__ import annotations

import contextlib
import enum
import os
import pathlib
import signal
import sys
from typing import Optional

import typer
from rich.console import Console

from smctl.errors import UserError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="A lab for chattering-free sliding-mode drive firmware (Sabanovic, Jezernik, Wada).")
out = Console()
err = Console(stderr=True)


class ControllerChoice(str, enum.Enum):
    fixed = "fixed"
    float = "float"


def _fail(exc: UserError):
    err.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
    raise typer.Exit(2)


def _is_sweep_file(path: pathlib.Path) -> bool:
    """A sweep spec (a mapping with ``base:`` and no ``duration:``); anything unreadable is left to
    the experiment path, which reports it."""
    import yaml

    try:
        data = yaml.safe_load(path.read_text())
    except Exception:
        return False
    return isinstance(data, dict) and "base" in data and "duration" not in data


def _validate_sweep(path: pathlib.Path, controller):
    from rich.table import Table

    from smctl.sweep.load import load_sweep

    try:
        sw = load_sweep(path, controller)
    except UserError as exc:
        _fail(exc)
    table = Table(title=f"{sw.name}: valid sweep (run it with `smctl sweep {path}`)")
    table.add_column("quantity")
    table.add_column("value")
    table.add_row("base experiment", str(sw.base_path))
    table.add_row("points", f"{len(sw.points)} ({sw.spec.mode}), every one validated as an experiment")
    table.add_row("swept", ", ".join(sw.columns) or "(nothing)")
    table.add_row("metrics", ", ".join(sw.metrics))
    table.add_row("seed", str(sw.seed))
    out.print(table)


@app.command()
def validate(spec: pathlib.Path = typer.Argument(..., help="experiment spec (YAML)"),
             controller: Optional[ControllerChoice] = typer.Option(None, help="override controller.runs_on")):
    """Validate a spec and print its derived quantities (poles, integer gains, Q formats, bus load).
    A sweep spec is validated point by point."""
    from rich.table import Table

    from smctl.experiment import prepare, validate_report

    if _is_sweep_file(spec):
        return _validate_sweep(spec, controller.value if controller else None)

    try:
        s, _text, res = prepare(spec, controller.value if controller else None)
    except UserError as exc:
        _fail(exc)
    table = Table(title=f"{s.name}: valid")
    table.add_column("quantity")
    table.add_column("value")
    for k, v in validate_report(s, res):
        table.add_row(k, v)
    out.print(table)


def _log_writer():
    """Where the run's log is encoded: $SMCTL_LOG_WRITER (process, inline or auto; default auto)."""
    from smctl.runlog.writer_process import WRITER_ENV, WRITERS

    raw = os.environ.get(WRITER_ENV, "")
    value = raw.strip().lower() or "auto"
    if value not in WRITERS:
        _fail(UserError(None, f"environment variable {WRITER_ENV}",
                        f"expected one of {', '.join(WRITERS)} (where the log is encoded), got {raw!r}"))
    return value


@app.command()
def run(spec: pathlib.Path = typer.Argument(..., help="experiment spec (YAML)"),
        out_dir: Optional[pathlib.Path] = typer.Option(None, "--out", help="run directory (default results/<spec>/<UTC time>/)"),
        controller: Optional[ControllerChoice] = typer.Option(None, help="which law drives the plant (overrides controller.runs_on)"),
        plot: bool = typer.Option(False, "--plot", help="also write plot.png beside run.mcap"),
        interface: Optional[str] = typer.Option(None, help="python-can interface (overrides can.interface; default virtual)"),
        channel: Optional[str] = typer.Option(None, help="python-can channel (overrides can.channel)")):
    """Run an experiment: CAN-connected simulated drive, fixed-point law with a float shadow, MCAP log.

    The log is encoded by a second process where two CPUs are there; SMCTL_LOG_WRITER=inline keeps
    it in this one (the file is the same).
    """
    from smctl.experiment import execute, exit_code, out_dir_for, prepare, print_summary

    if _is_sweep_file(spec):
        _fail(UserError(spec, "base", "expected an experiment spec; this is a sweep spec (it has base: and no "
                                      f"duration:): run it with `smctl sweep {spec}`"))
    writer = _log_writer()
    try:
        s, text, res = prepare(spec, controller.value if controller else None)
    except UserError as exc:
        _fail(exc)
    if interface is not None:
        from smctl.spec.experiment import check_interface

        try:
            s.can.interface = check_interface(interface)
        except ValueError as exc:
            _fail(UserError(None, "--interface", str(exc)))
    if channel is not None:
        s.can.channel = channel
    given_dir_existed = out_dir is not None and pathlib.Path(out_dir).exists()
    run_dir = out_dir_for(out_dir, s.name)
    old = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        summary = execute(s, text, res, run_dir, plot=plot, writer=writer)
    except UserError as exc:  # the bus could not be opened: no run, and no run directory left
        if not (given_dir_existed and pathlib.Path(out_dir).resolve() == pathlib.Path(run_dir).resolve()):
            with contextlib.suppress(OSError):
                pathlib.Path(run_dir).rmdir()  # (only if empty)
                if out_dir is None:  # and results/<name>/ and results/ if this made them (empty)
                    pathlib.Path(run_dir).parent.rmdir()
                    pathlib.Path(run_dir).parent.parent.rmdir()
        if interface is not None or channel is not None:  # the options chose the bus, not the spec
            exc = UserError(None, "/".join(o for o, v in (("--interface", interface), ("--channel", channel))
                                           if v is not None), exc.message)
        _fail(exc)
    finally:
        signal.signal(signal.SIGINT, old)
    print_summary(out, summary, s, run_dir)
    code = exit_code(summary)
    if code == 130:
        err.print(f"interrupted: {summary['message']}; the log is complete up to there")
    elif summary["status"] != "ok":
        err.print(f"run failed: {summary['message']}")
    if code:
        raise typer.Exit(code)


def _register_subcommands():
    from smctl.analysis.compare import register as register_compare
    from smctl.analysis.plot import register as register_plot

    from smctl.sweep.run import register as register_sweep

    register_compare(app)
    register_plot(app)
    register_sweep(app)
    try:
        from smctl.analysis.can_traffic import register as register_can
    except ImportError:  # pragma: no cover - during development only
        return
    register_can(app)


_register_subcommands()


def main():
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
