"""Command line: parses arguments, calls the library, prints its results (exit 0 ok, 1 failed,
2 bad input, 130 interrupted).

The commands live in :mod:`smctl.cli.specs` (experiments, init, schema), :mod:`smctl.cli.run` (run,
validate), :mod:`~smctl.cli.runs`, :mod:`~smctl.cli.compare`, :mod:`~smctl.cli.plot`,
:mod:`~smctl.cli.sweep` and :mod:`~smctl.cli.can`; the tables they print in :mod:`smctl.cli.render`,
the progress bars of long work in :mod:`smctl.cli.progress`. This package is the only one whose
modules import typer and rich for commands. Each command imports its library inside the command
function, so that `smctl --help` loads none of them (numpy, mcap, python-can, cantools, matplotlib,
pydantic ...).

Bad input is a :class:`~smctl.errors.UserError` raised by the library; :func:`user_errors` turns
it into ``error: <message>`` on stderr and exit 2, for every command. A boolean option is a
``--x/--no-x`` flag (:func:`flag`); ``--version``; shell completion (``--install-completion SHELL``,
``--show-completion SHELL``: typer's scripts, for the shell named; docs/cli.md).
"""

from __future__ import annotations

import contextlib
import enum
import os
import select
import signal
import sys
from typing import Optional

import typer

from smctl.errors import UserError

app = typer.Typer(no_args_is_help=True, pretty_exceptions_enable=False, add_completion=False,
                  help="A lab for chattering-free sliding-mode drive firmware (Sabanovic, Jezernik, Wada).")


def flag(default: bool, name: str, help: str):
    """A boolean option as the flag pair ``--name/--no-name`` (no value: ``--name true`` is not a thing),
    shown in the help as a flag, without a type."""
    return typer.Option(default, f"--{name}/--no-{name}", help=help, metavar="")


def _version(value: bool) -> None:
    if value:
        from smctl import __version__

        typer.echo(f"smctl {__version__}")
        raise typer.Exit()


class Shell(str, enum.Enum):
    """The shells typer writes completion scripts for."""

    bash = "bash"
    zsh = "zsh"
    fish = "fish"
    powershell = "powershell"
    pwsh = "pwsh"


def _show_completion(ctx: typer.Context, param, value: Optional[Shell]) -> None:
    if value is None or ctx.resilient_parsing:
        return
    from typer._completion_shared import get_completion_script

    prog = ctx.find_root().info_name or "smctl"
    typer.echo(get_completion_script(prog_name=prog, complete_var=_complete_var(prog), shell=value.value))
    raise typer.Exit()


def _install_completion(ctx: typer.Context, param, value: Optional[Shell]) -> None:
    if value is None or ctx.resilient_parsing:
        return
    from typer._completion_shared import install

    prog = ctx.find_root().info_name or "smctl"
    shell, path = install(shell=value.value, prog_name=prog, complete_var=_complete_var(prog))
    typer.echo(f"{shell} completion installed in {path}; it takes effect in a new shell")
    raise typer.Exit()


def _complete_var(prog: str) -> str:
    return "_{}_COMPLETE".format(prog.replace("-", "_").upper())


@app.callback()
def _options(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version, metavar="",
                                          help="Print smctl's version and exit."),
             install_completion: Optional[Shell] = typer.Option(
                 None, "--install-completion", metavar="SHELL", is_eager=True, expose_value=False,
                 callback=_install_completion, help="Install shell completion for SHELL: bash, zsh, fish, powershell."),
             show_completion: Optional[Shell] = typer.Option(
                 None, "--show-completion", metavar="SHELL", is_eager=True, expose_value=False,
                 callback=_show_completion, help="Print the completion script for SHELL, to install it by hand.")):
    pass


def stderr(text: str) -> None:
    """One line on stderr, as it is (no markup)."""
    typer.echo(text, err=True)


def console(err: bool = False, width: int | None = None):
    """A rich console on stdout (stderr with ``err``) for the tables of :mod:`smctl.cli.render`."""
    from rich.console import Console

    return Console(stderr=err) if width is None else Console(stderr=err, width=width)


def _stdout_closed() -> bool:
    """Whether the reader of stdout has gone (a pipe whose other end is closed reports POLLERR)."""
    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _fd, events in poll.poll(0))
    except (OSError, ValueError, AttributeError):  # no file descriptor (io.UnsupportedOperation is both)
        return False


def _quiet_stdout() -> None:
    """After EPIPE on stdout: point it at /dev/null so the exit-time flush stays silent."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation is both
        pass


@contextlib.contextmanager
def user_errors():
    """The commands' error handling. A :class:`UserError` prints ``error: <message>`` on stderr and
    exits 2 (no traceback). A closed stdout (``smctl ... | head``) ends the block quietly: the
    command goes on after it (to its exit code) with stdout on /dev/null. Any other broken pipe is
    not the user's doing and is raised."""
    try:
        yield
    except UserError as exc:
        stderr(f"error: {exc}")
        raise typer.Exit(2)
    except BrokenPipeError:
        if not _stdout_closed():
            raise
        _quiet_stdout()


@contextlib.contextmanager
def ctrl_c_interrupts():
    """Ctrl-C (SIGINT) raises KeyboardInterrupt inside the block, even where smctl was started with
    SIGINT ignored (a background job); the handler before is restored after it. `run` and `sweep`
    hold their work in it: the run loop and the sweep turn the interrupt into a finished log and
    exit 130."""
    old = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def main():
    """The ``smctl`` entry point; a Ctrl-C outside a command's own handling exits 130."""
    from smctl.cli._rich_help import import_rich_help

    import_rich_help()  # typer's help without the imports it does not use here (0.1 s of CPU)
    from typer.completion import completion_init

    completion_init()  # typer's completion classes (add_completion=False leaves them out; typer has loaded them)
    if sys.stderr.isatty():  # long work (runs, sweeps, long reads) draws its progress there; never into a pipe
        from smctl import _progress
        from smctl.cli.progress import terminal_bar

        _progress.set_sink(terminal_bar)
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


# the command modules use the helpers above; they register in the order `smctl --help` lists them
from smctl.cli import can, compare, export, plot, run, runs, specs, sweep  # noqa: E402

specs.register(app)
run.register(app)
runs.register(app)
compare.register(app)
plot.register(app)
sweep.register(app)
can.register(app)
export.register(app)
