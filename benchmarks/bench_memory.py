"""Peak memory of long runs: the run's process and its log writer, against the simulated duration.

    python benchmarks/bench_memory.py                      # the two soak runs of issue 10 (~5 min)
    python benchmarks/bench_memory.py --quick              # shorter durations only (~1 min)
    python benchmarks/bench_memory.py --writer inline      # the log in the run's own process

Each run is a fresh Python process that prepares a shipped experiment with its ``duration``
changed (nothing else: full CAN traffic and logging) and runs it with ``smctl.sim.loop.run`` into a
temporary directory, as ``smctl run`` does; it then reports ``getrusage``'s peak resident set of
itself (``RUSAGE_SELF``) and of its largest child (``RUSAGE_CHILDREN``: the log writer process).
The durations: a 1 kHz single-axis run (``fig1c_eq42``) of 60 s, 600 s and one hour, and the
two-axis work-space run (``fig4_compliance``) of 6 s, 60 s and 10 minutes. The requirement (issue
10): every peak under 200 MB, not growing with the duration. Exit status 1 if one is over.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import time

from _common import ROOT, table

LIMIT_MB = 200.0

_CHILD = """
import json, pathlib, resource, sys, tempfile, time, yaml
sys.path.insert(0, {root!r})
from smctl.experiment import prepare_data
from smctl.sim.loop import run
data = yaml.safe_load(pathlib.Path({spec!r}).read_text())
data["name"] = pathlib.Path({spec!r}).stem
data["duration"] = {duration!r}
spec, text, res = prepare_data(data, {spec!r})
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    r = run(res, pathlib.Path(d) / "run.mcap", text, progress=False, writer={writer!r})
    wall = time.perf_counter() - t0
    size = (pathlib.Path(d) / "run.mcap").stat().st_size
print(json.dumps({{"status": r.status, "wall_s": wall, "mcap_bytes": size, "ticks": r.metrics.get("ticks"),
                  "self_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "child_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}}))
"""

RUNS = (("fig1c_eq42", (60.0, 600.0, 3600.0)), ("fig4_compliance", (6.0, 60.0, 600.0)))
QUICK = (("fig1c_eq42", (10.0, 60.0)), ("fig4_compliance", (6.0, 30.0)))


def measure(name, duration, writer):
    spec = ROOT / "experiments" / f"{name}.yaml"
    code = _CHILD.format(root=str(ROOT), spec=str(spec), duration=duration, writer=writer)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter durations only")
    ap.add_argument("--writer", choices=("process", "inline"), default="process")
    args = ap.parse_args(argv)
    rows = []
    worst = 0.0
    for name, durations in (QUICK if args.quick else RUNS):
        for duration in durations:
            t0 = time.perf_counter()
            r = measure(name, duration, args.writer)
            run_mb, writer_mb = r["self_kb"] / 1024, r["child_kb"] / 1024
            worst = max(worst, run_mb, writer_mb)
            rows.append((name, f"{duration:g} s", r["ticks"], r["status"], f"{run_mb:.0f}",
                         f"{writer_mb:.0f}" if args.writer == "process" else "-", f"{r['mcap_bytes'] / 1e6:.0f}",
                         f"{r['wall_s']:.0f}"))
            print(f"  {name} {duration:g} s: run {run_mb:.0f} MB, writer {writer_mb:.0f} MB "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    print(f"peak resident set (getrusage ru_maxrss), log writer: {args.writer}")
    table(("spec", "duration", "ticks", "status", "run MB", "writer MB", "log MB", "wall s"), rows)
    ok = worst < LIMIT_MB
    print(f"largest peak {worst:.0f} MB: {'under' if ok else 'OVER'} {LIMIT_MB:.0f} MB")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
