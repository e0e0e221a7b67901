"""What `smctl` imports at start-up, and the one error handler of the commands.

`smctl --help` must not load any library (numpy, mcap, python-can, cantools, matplotlib, pydantic,
or smctl's own stages); `smctl validate SPEC` only what validation needs. Each command runs in a
fresh interpreter that writes ``sorted(sys.modules)`` to a file at exit (not timed: the CPU time is
measured by benchmarks/bench_startup.py).
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest
import typer

from smctl.cli import user_errors
from smctl.errors import UserError

ROOT = pathlib.Path(__file__).resolve().parents[1]

# the console script's code (pyproject: smctl = "smctl.cli:main"), with the module list written at exit
SMCTL = """
import atexit, json, sys
atexit.register(lambda: json.dump(sorted(sys.modules), open({out!r}, "w")))
sys.argv[0] = "smctl"
{before}
from smctl.cli import main
sys.exit(main())
"""

LIBRARIES = ("numpy", "mcap", "can", "cantools", "matplotlib", "pydantic", "yaml", "orjson")
# what typer's help would import for markdown help text and pretty tracebacks (smctl uses neither)
HELP_EXTRAS = ("rich.markdown", "rich.traceback", "markdown_it", "pygments")
# smctl modules `smctl --help` may load: the command line, and the names its help text shows
HELP_SMCTL = {"smctl", "smctl.errors", "smctl.analysis", "smctl.analysis.export_formats"}


def smctl(tmp_path, *args, before=""):
    """Run ``smctl ARGS`` in a fresh interpreter: (completed process, set of modules loaded at exit)."""
    out = tmp_path / "modules.json"
    env = dict(os.environ, COLUMNS="100", TERM="dumb")
    env.pop("FORCE_COLOR", None)
    proc = subprocess.run([sys.executable, "-c", SMCTL.format(out=str(out), before=before), *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=120)
    return proc, set(json.loads(out.read_text()))


def loaded(modules, top):
    return sorted(m for m in modules if m == top or m.startswith(top + "."))


def test_help_loads_no_library(tmp_path):
    proc, modules = smctl(tmp_path, "--help")
    assert proc.returncode == 0, proc.stderr
    for name in ("validate", "run", "compare", "plot", "sweep", "can"):
        assert f" {name} " in proc.stdout, proc.stdout
    assert "typer" in modules and "smctl.cli.run" in modules  # (the module list is this run's)
    for lib in LIBRARIES + HELP_EXTRAS:
        assert not loaded(modules, lib), (lib, loaded(modules, lib))
    ours = {m for m in modules if m.startswith(("smctl.", "firmware_model")) or m == "smctl"}
    assert {m for m in ours if not m.startswith("smctl.cli")} <= HELP_SMCTL, sorted(ours)
    assert "smctl.cli.render" not in ours  # the tables are imported by the commands that print them


@pytest.mark.parametrize("args", [["run", "--help"], ["can", "--help"], ["can", "export", "--help"],
                                  ["compare", "--help"], ["sweep", "--help"]])
def test_command_help_loads_no_library(tmp_path, args):
    proc, modules = smctl(tmp_path, *args)
    assert proc.returncode == 0 and "Usage: smctl" in proc.stdout, proc.stderr
    # (pydantic is typer's own here: it converts a command's parameters with it, typer._adapters)
    for lib in [lib for lib in LIBRARIES if lib != "pydantic"] + list(HELP_EXTRAS):
        assert not loaded(modules, lib), (args, lib, loaded(modules, lib))
    assert not [m for m in modules if m.startswith(("smctl.sim", "smctl.runlog", "smctl.spec", "smctl.sweep"))]


def test_validate_loads_only_what_validation_needs(tmp_path):
    proc, modules = smctl(tmp_path, "validate", "experiments/fig1c_eq42.yaml")
    assert proc.returncode == 0 and "fig1c_eq42: valid" in proc.stdout, proc.stderr
    for needed in ("smctl.spec.experiment", "smctl.resolve", "firmware_model.params", "smctl.cli.render"):
        assert needed in modules, needed
    # (numpy: the eigenvalues of the full sampled loop, smctl.resolve.robust; python-can: not for the
    # default virtual interface, whose import would bring asammdf, pandas and numpy's users along)
    for lib in ("can", "mcap", "matplotlib", "cantools", "orjson", "pandas", "asammdf") + HELP_EXTRAS:
        assert not loaded(modules, lib), (lib, loaded(modules, lib))
    for stage in ("smctl.sim", "smctl.runlog", "smctl.metrics", "smctl.shadow", "smctl.sweep", "smctl.experiment",
                  "smctl.bus.dbc", "smctl.bus.timed", "firmware_model.drive"):
        # (the log contract's constants, the LSBs of the firmware's formats, are what resolution checks with)
        assert not [m for m in loaded(modules, stage) if m not in ("smctl.runlog", "smctl.runlog.contract")], \
            (stage, loaded(modules, stage))
    assert {m for m in modules if m.startswith("smctl.analysis")} <= {"smctl.analysis",
                                                                      "smctl.analysis.export_formats"}


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["can", "--help"], ["plot", "--help"],
                                  ["validate"], ["bogus"]])
def test_help_and_usage_errors_are_typers_own(tmp_path, args):
    """smctl imports typer.rich_utils without rich.markdown / rich.traceback: the text is the same as
    with typer's own import of it."""
    fast, modules = smctl(tmp_path, *args)
    plain, plain_modules = smctl(tmp_path, *args, before="import typer.rich_utils")
    assert "rich.markdown" not in modules and "rich.markdown" in plain_modules  # the two paths differ
    assert (fast.returncode, fast.stdout, fast.stderr) == (plain.returncode, plain.stdout, plain.stderr)
    assert fast.stdout or fast.stderr


def test_the_deferred_rich_names_work_when_used():
    code = """
import sys
from smctl.cli._rich_help import import_rich_help
import_rich_help()
import typer.rich_utils as ru
assert "rich.markdown" not in sys.modules and "rich.traceback" not in sys.modules
md = ru.Markdown("*x*")
import rich.markdown, rich.traceback
assert type(md) is rich.markdown.Markdown, type(md)
try:
    1 / 0
except ZeroDivisionError as exc:
    tb = ru.Traceback.from_exception(type(exc), exc, exc.__traceback__)
assert type(tb) is rich.traceback.Traceback
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout == "ok\n", proc.stderr


def test_the_libraries_import_no_typer_and_no_rich():
    """Only smctl.cli draws: the analysis modules and the sweep runner return data."""
    code = """
import pkgutil, sys
import smctl.analysis, smctl.analysis.plot
names = [m.name for m in pkgutil.walk_packages(smctl.analysis.__path__, "smctl.analysis.")] + ["smctl.sweep.run"]
for name in names:
    __import__(name)
print(len(names), sorted(m for m in sys.modules if m.split(".")[0] in ("typer", "rich", "click")))
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    count, drawn = proc.stdout.split(" ", 1)
    assert int(count) >= 10 and drawn.strip() == "[]", proc.stdout


# ----------------------------------------------------------------------------- user_errors


def test_user_error_is_one_line_on_stderr_and_exit_2(capsys):
    with pytest.raises(typer.Exit) as info:
        with user_errors():
            raise UserError("spec.yaml", "controller.T", "expected a positive number, got -1")
    assert info.value.exit_code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == "error: spec.yaml: controller.T: expected a positive number, got -1\n"


def test_a_broken_pipe_that_is_not_stdout_is_raised():
    with pytest.raises(BrokenPipeError):
        with user_errors():
            raise BrokenPipeError(32, "Broken pipe")  # e.g. a dead writer process: not the reader of stdout


def test_closed_stdout_ends_the_block_quietly_and_the_command_goes_on():
    code = ("import sys\nfrom smctl.cli import user_errors\nwith user_errors():\n"
            "    for _ in range(100000):\n        print('x' * 100)\n"
            "print('after the block', file=sys.stderr)\nsys.exit(3)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # like `| head -1`
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 3, err
    assert err == "after the block\n"
