"""The command line's own options (issue 11): ``--version``, boolean options as ``--x/--no-x`` flags
in every command, shell completion."""

from __future__ import annotations

import importlib.metadata
import os
import pathlib
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner

from smctl.cli import app

ROOT = pathlib.Path(__file__).resolve().parents[1]
runner = CliRunner()

# the console script (pyproject: smctl = "smctl.cli:main") as a shell runs it
SCRIPT = "import sys; sys.argv[0] = 'smctl'; from smctl.cli import main; sys.exit(main())"


def smctl(*args, env=None, cwd=ROOT):
    e = dict(os.environ, COLUMNS="120", TERM="dumb", **(env or {}))
    e.pop("FORCE_COLOR", None)
    return subprocess.run([sys.executable, "-c", SCRIPT, *args], cwd=cwd, env=e, capture_output=True, text=True,
                          timeout=120)


# --------------------------------------------------------------------------- --version


def test_version():
    expected = f"smctl {importlib.metadata.version('smctl')}\n"
    p = smctl("--version")
    assert (p.returncode, p.stdout, p.stderr) == (0, expected, "")
    m = subprocess.run([sys.executable, "-m", "smctl", "--version"], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert (m.returncode, m.stdout) == (0, expected), m.stderr
    assert "--version" in smctl("--help").stdout


# --------------------------------------------------------------------------- boolean options


def _commands(cmd, path=()):
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from _commands(sub, path + (name,))


def _bool_options():
    root = typer.main.get_command(app)
    out = []
    for path, cmd in _commands(root):
        for p in cmd.params:
            if getattr(p, "is_flag", False) and getattr(p, "is_bool_flag", False) and not p.is_eager:
                out.append((path, p))
    return out


def test_there_are_boolean_options_to_check():
    names = {(" ".join(path), p.name) for path, p in _bool_options()}
    assert {("run", "plot"), ("can list", "as_json"), ("can dump", "decode"), ("compare", "as_json"),
            ("runs", "as_json")} <= names, names


@pytest.mark.parametrize("path,opt", [(" ".join(p), o) for p, o in _bool_options()],
                         ids=lambda v: v if isinstance(v, str) else v.name)
def test_every_boolean_option_is_an_on_off_flag(path, opt):
    """``--x/--no-x``: never a value (help showed ``--plot <bool>`` and ``--plot true`` was an error)."""
    assert len(opt.opts) == 1 and opt.opts[0].startswith("--"), opt.opts
    flag = opt.opts[0]
    assert opt.secondary_opts == [f"--no-{flag[2:]}"], (path, opt.opts, opt.secondary_opts)
    r = runner.invoke(app, [*path.split(), "--help"], terminal_width=200, env={"COLUMNS": "200"})
    assert r.exit_code == 0, r.output
    line = next(l for l in r.output.splitlines() if f"{flag} " in l or l.rstrip().endswith(flag))
    assert f"--no-{flag[2:]}" in line and "<bool>" not in line and "BOOL" not in line.upper().split(), line


def test_plot_and_no_plot(tmp_path):
    spec = ROOT / "experiments" / "fig1c_eq42.yaml"
    r = runner.invoke(app, ["run", str(spec), "--no-plot", "--out", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    assert not (tmp_path / "a" / "plot.png").exists()
    r = runner.invoke(app, ["run", str(spec), "--plot", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "b" / "plot.png").stat().st_size > 1000


# --------------------------------------------------------------------------- shell completion


def test_completion_options_are_there():
    out = smctl("--help").stdout
    assert "--install-completion" in out and "--show-completion" in out


@pytest.mark.parametrize("shell,marker", [("bash", "complete -o default -F"), ("zsh", "compdef"),
                                          ("fish", "complete --command smctl")])
def test_show_completion_prints_the_script(shell, marker):
    p = smctl("--show-completion", shell)
    assert p.returncode == 0, p.stderr
    assert "_SMCTL_COMPLETE" in p.stdout and marker in p.stdout, p.stdout


def _complete(words, cword):
    return smctl(env={"_SMCTL_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": str(cword)})


def test_completion_of_commands_and_shipped_spec_names():
    p = _complete("smctl ru", 1)
    assert p.returncode == 0, p.stderr
    assert set(p.stdout.split()) == {"run", "runs"}, p.stdout
    p = _complete("smctl init mine --from fig1c_", 4)
    assert p.returncode == 0, p.stderr
    assert set(p.stdout.split()) == {"fig1c_eq17", "fig1c_eq42"}, p.stdout
    p = _complete("smctl run --pl", 2)
    assert set(p.stdout.split()) == {"--plot"}, p.stdout


def test_completion_is_documented_as_it_works(tmp_path):
    """docs/cli.md's shell-completion commands, run as written: --show-completion prints that shell's
    script, --install-completion writes it where the docs say (HOME is a temporary directory here)."""
    doc = (ROOT / "docs" / "cli.md").read_text()
    section = doc.split("## Shell completion", 1)[1].split("\n## ", 1)[0]
    commands = [line.split("#")[0].split() for line in section.splitlines() if line.startswith("smctl --")]
    assert {c[1] for c in commands} == {"--install-completion", "--show-completion"}, commands
    for _smctl, option, shell in commands:
        p = smctl(option, shell, env={"HOME": str(tmp_path)}, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        if option == "--show-completion":
            assert f"_SMCTL_COMPLETE=complete_{shell}" in p.stdout, p.stdout
    script = tmp_path / ".bash_completions" / "smctl.sh"
    assert "~/.bash_completions/smctl.sh" in section and "_SMCTL_COMPLETE=complete_bash" in script.read_text()
    assert f"source '{script}'" in (tmp_path / ".bashrc").read_text()
