"""`smctl experiments`, `smctl init` and `smctl schema`: the shipped specs (:mod:`smctl.spec.shipped`)
and the spec's JSON Schema (:mod:`smctl.spec.schema`)."""

from __future__ import annotations

import sys

import typer

from smctl.cli import console, flag, user_errors


def _shipped_names(incomplete: str):
    """Shell completion of ``--from``: the shipped specs' names."""
    from smctl.spec.shipped import names

    return [n for n in names() if n.startswith(incomplete)]


def experiments():
    """List the experiments and sweeps that come with smctl, with their descriptions."""
    with user_errors():
        from smctl.cli.render import print_experiments
        from smctl.spec.shipped import folder, shipped

        c = console()
        print_experiments(c if c.is_terminal else console(width=max(c.width, 200)), shipped(), folder())


def init(name: str = typer.Argument(..., metavar="NAME", help="the new spec: NAME.yaml (or NAME if it ends in .yaml)"),
         source: str = typer.Option("fig1c_eq42", "--from", metavar="SPEC", autocompletion=_shipped_names,
                                    help="the shipped spec to copy (`smctl experiments` lists them)")):
    """Write a copy of a shipped spec to edit (never over an existing file); a sweep's base comes along."""
    with user_errors():
        from smctl.spec.shipped import init as copy

        done = copy(name, source)
        for p in done.written:
            typer.echo(f"wrote {p}")
        for p in done.kept:
            typer.echo(f"kept {p} (it exists; the sweep uses it as its base)")
        first = done.written[0]
        verb = "sweep" if done.source.kind == "sweep" else "run"
        typer.echo(f"from {done.source.name}; check it with `smctl validate {first}`, run it with `smctl {verb} {first}`")


def schema(sweep: bool = flag(False, "sweep", "the sweep file's schema instead of the experiment spec's")):
    """Print the JSON Schema of the experiment spec (or of the sweep file), generated from its models."""
    with user_errors():
        from smctl.spec.schema import schema_text

        sys.stdout.write(schema_text("sweep" if sweep else "experiment"))
        sys.stdout.flush()


def register(app: typer.Typer) -> None:
    """Add ``smctl experiments``, ``smctl init`` and ``smctl schema`` to the Typer ``app``."""
    app.command()(experiments)
    app.command()(init)
    app.command()(schema)
