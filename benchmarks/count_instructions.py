"""Instructions one run of a spec executes (valgrind's cachegrind), set-up subtracted.

    python benchmarks/count_instructions.py experiments/fig4_compliance.yaml
    python benchmarks/count_instructions.py experiments/fig4_compliance.yaml --repeats 3

Wall time on this shared 2-vCPU machine moves by +-15 % from one minute to the next with the
host's load, so a change worth a few percent cannot be seen in it. The number of instructions
a run executes hardly moves (+-1 %: hash seeds change dict layouts and when the collector runs).
This script counts them twice under ``valgrind --tool=cachegrind --cache-sim=no``: the spec
prepared and run once, and prepared only; the difference is the run. Compare two versions of the
code by running it on each (``git stash``). About 30x slower than a plain run (fig4: ~25 s).
Exit status 2 if valgrind is not installed.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Both counts import every module of smctl and firmware_model first (a run imports some of them only
# when it needs them), so that the difference is the run's own work, not a first import.
_CHILD = """
import importlib, pathlib, pkgutil, sys, tempfile
sys.path.insert(0, {root!r})
import smctl, firmware_model
for pkg in (smctl, firmware_model):
    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if not m.name.endswith("__main__"):
            importlib.import_module(m.name)
from smctl.sim import loop as runner
from smctl.experiment import prepare
spec, text, res = prepare(pathlib.Path({spec!r}))
if {run!r}:
    with tempfile.TemporaryDirectory() as d:
        runner.run(res, pathlib.Path(d) / "run.mcap", text, progress=False, writer={writer!r})
"""


def count(spec: pathlib.Path, run: bool, writer: str = "inline") -> tuple:
    """(instructions of the run's process, of its log writer process or 0)."""
    with tempfile.TemporaryDirectory() as d:
        script = pathlib.Path(d) / "child.py"
        script.write_text(_CHILD.format(root=str(ROOT), spec=str(spec), run=run, writer=writer))
        out = subprocess.run(
            ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null",
             sys.executable, str(script)],  # the interpreter itself (a pyenv shim is a shell script)
            capture_output=True, text=True, check=True)
    # valgrind follows the fork: one count per process, each line prefixed with its pid
    first = re.search(r"==(\d+)==", out.stderr)
    counts = {pid: int(n.replace(",", "")) for pid, n in re.findall(r"==(\d+)==\s+I\s+refs:\s+([\d,]+)", out.stderr)}
    if not first or first.group(1) not in counts:
        raise RuntimeError(f"no instruction count in valgrind's output:\n{out.stderr[-2000:]}")
    main = counts.pop(first.group(1))
    return main, sum(counts.values())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("spec", type=pathlib.Path)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--writer", choices=("inline", "process"), default="inline",
                    help="where the log is encoded (process: the writer's count is given apart)")
    args = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (apt-get install valgrind)", file=sys.stderr)
        return 2
    runs, writers = [], []
    for _ in range(args.repeats):
        (m1, w1), (m0, w0) = count(args.spec.resolve(), True, args.writer), count(args.spec.resolve(), False)
        runs.append(m1 - m0)
        writers.append(w1 - m0 if w1 else 0)  # a forked writer's count starts from its parent's
    runs.sort()
    writers.sort()
    print(f"{args.spec}: {runs[0] / 1e9:.3f} G instructions per run (set-up subtracted; "
          f"{', '.join(f'{r / 1e9:.3f}' for r in runs)} over {len(runs)} repeat(s))")
    if args.writer == "process":
        print(f"  log writer process: {writers[0] / 1e9:.3f} G instructions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
