"""CPU time of `smctl --help` and `smctl validate`, beside a bare interpreter and ``import typer``.

    python benchmarks/bench_startup.py              # best of 10 runs each
    python benchmarks/bench_startup.py --runs 30

Each command runs ``--runs`` times in a fresh process; the CPU time of a run is its user + system
time (``os.wait4``), as ``/usr/bin/time -f "%U+%S"`` reports it. The best and the median are shown:
the best is the steady figure on a shared machine (another process on the same core only ever adds).
smctl is its console script beside this interpreter (``smctl`` in the same ``bin/``; a pyenv shim on
``PATH`` adds its own ~0.05 s), else ``python -m smctl.cli``. ``--tree DIR`` times the smctl of another
checkout instead (``python -m smctl.cli`` with ``PYTHONPATH=DIR``: e.g. ``git archive`` of an older
commit, for a before/after figure).

Rows:

* ``python -c pass``: the interpreter's own start-up (site, the editable-install finder);
* ``python -c "import typer"``: the least a typer command line costs;
* ``smctl --help``: the command line and typer's help screen, no library;
* ``smctl validate experiments/fig1c_eq42.yaml``: spec (pydantic), resolve and the register
  compiler, and the table; no run, no log, no numpy;
* ``smctl run --help``: a command's help (typer converts the parameters with pydantic).

Requirement: ``smctl --help`` under 0.3 s of CPU (best). Exit 1 if it does not hold.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT, table  # noqa: E402

LIMIT_HELP_S = 0.3


def smctl_command(tree=None):
    script = pathlib.Path(sys.executable).with_name("smctl")
    return [str(script)] if script.exists() and tree is None else [sys.executable, "-m", "smctl.cli"]


def cpu_seconds(argv, cwd=ROOT, env=None) -> float:
    """User + system CPU seconds of one run of ``argv`` (its output discarded); raises if it fails."""
    proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = proc.stderr.read()
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: {err.decode(errors='replace')}")
    return usage.ru_utime + usage.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs of each command (default 10)")
    ap.add_argument("--tree", type=pathlib.Path, help="time the smctl package of this directory instead")
    args = ap.parse_args()
    smctl = smctl_command(args.tree)
    tree = ROOT if args.tree is None else args.tree.resolve()  # (python -m puts the working directory first)
    env = dict(os.environ, PYTHONPATH=str(tree))
    cases = [
        ("python -c pass", [sys.executable, "-c", "pass"]),
        ('python -c "import typer"', [sys.executable, "-c", "import typer"]),
        ("smctl --help", smctl + ["--help"]),
        ("smctl validate experiments/fig1c_eq42.yaml", smctl + ["validate", str(ROOT / "experiments/fig1c_eq42.yaml")]),
        ("smctl run --help", smctl + ["run", "--help"]),
    ]
    where = "" if args.tree is None else f" (PYTHONPATH={args.tree})"
    print(f"python {sys.version.split()[0]} on {sys.platform}, {os.cpu_count()} CPUs; smctl = {' '.join(smctl)}{where}; "
          f"best and median of {args.runs} runs, CPU s (user + system)")
    results = {}
    for label, argv in cases:
        ours = label.startswith("smctl")
        cpu = [cpu_seconds(argv, tree if ours else ROOT, env if ours else None) for _ in range(args.runs)]
        results[label] = cpu
    base = min(results["python -c pass"])
    table(["command", "best CPU s", "median CPU s", "best - python -c pass"],
          [(label, f"{min(c):.3f}", f"{statistics.median(c):.3f}", f"{min(c) - base:+.3f}")
           for label, c in results.items()])
    best_help = min(results["smctl --help"])
    ok = best_help < LIMIT_HELP_S
    print(f"requirement: smctl --help under {LIMIT_HELP_S} s of CPU: {best_help:.3f} s, "
          f"{'holds' if ok else 'DOES NOT HOLD'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
