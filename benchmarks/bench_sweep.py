"""`smctl sweep` scaling: 16 Fig. 1c-sized points on 1 vs 2 local workers, and dask vs the local pool.

    python benchmarks/bench_sweep.py              # about a minute
    python benchmarks/bench_sweep.py --no-dask    # process pool only
    python benchmarks/bench_sweep.py --points 32 --repeats 9
    python benchmarks/bench_sweep.py --no-plots   # the fan-out alone (plots: {overlay: false})
    python benchmarks/bench_sweep.py --dask-no-profile   # dask workers without their sampling profiler

The sweep: ``experiments/fig1c_eq42.yaml`` (law (42) on the fixed-point firmware, T = 1 ms, 0.5 s =
500 ticks, full CAN traffic and full logging, as Fig. 1c) with ``controller.d`` on a 16-point grid
from 500 to 1000 1/s; metrics late_error_max, reaching_time, fixed_float_max_lsb; the default
overlay plots (phase.png, time.png) are drawn. Each measurement is a whole
``smctl.sweep.run.run_sweep`` call as ``smctl sweep`` makes it (validation of every point, output
directory, executor, all points, sweep.csv, sweep.json, plots), into a fresh temporary directory.

Measured in rounds (default 5, after one untimed warm-up round): each round runs every
configuration once, in turn, so that a load from other processes on a shared machine hits them
alike; best and median over the rounds are reported.

* ``--workers 1`` and ``--workers 2`` (local ``ProcessPoolExecutor``). Requirement: 2 workers take
  at most 0.6 x the time of 1 (best against best).
* ``--scheduler`` on a dask ``LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1,
  processes=True, dashboard_address=None)`` started before the timing (a cluster outlives its
  sweeps; it runs in a child process, so that this one forks its pools as ``smctl sweep`` does),
  against the pool with 2 workers. Requirement: dask adds at most 20 %. The first sweep
  on a fresh cluster (its workers import the simulation modules then) is shown separately as "cold".

Also shown, from the workers' own clocks (``SweepResult.timings``): the wall and CPU time of the
points (``run_point``: prepare, run, summary, reading back the trace for the plots), and the part
of the sweep that is not point work (wall - point wall / workers): validation, process start-up,
result transfer, CSV, JSON and plots. ``--no-plots`` measures the fan-out alone.

Where the time goes (measured while writing this, on a 2-vCPU VM shared with other jobs):

- The fixed cost is ~0.03-0.05 s without plots: validation, forking the pool, CSV, JSON.
- The plots add ~0.3 s of matplotlib work. phase.png and the three panels of time.png are drawn
  as four jobs on the workers, in parallel.
- The points now take ~55 ms each, because the runner got faster while this was written. With 16
  of them, that fixed cost is an Amdahl limit of its own.
- Two points that run at once each take 5-20 % more CPU time than one alone.
- dask adds its own costs: points run in a worker thread beside dask's event loop and its sampling
  profiler (see ``--dask-no-profile``), on the same two vCPUs as the scheduler and the nannies. The
  plots of a dask sweep are drawn by local processes forked before its client (they were drawn
  serially in this process before, which cost the dask path ~0.15 s).

Every line prints the load average. A best sweep whose points waited for a core (wall > 1.15 x CPU)
is flagged, because a miss measured on a loaded machine should be re-measured on an idle one
before it is believed.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT, best_median, table  # noqa: E402

import yaml  # noqa: E402

from smctl.sweep.run import run_sweep  # noqa: E402

BASE = ROOT / "experiments" / "fig1c_eq42.yaml"
RATIO_2_OVER_1 = 0.6
DASK_OVERHEAD = 1.2


def sweep_file(tmp: pathlib.Path, points: int, plots: bool = True) -> pathlib.Path:
    spec = {
        "name": "bench_sweep",
        "description": f"{points} Fig. 1c-sized points (law 42 on the firmware, 0.5 s)",
        "base": str(BASE),
        "parameters": {"controller.d": {"start": 500.0, "stop": 1000.0, "num": points}},
        "metrics": ["late_error_max", "reaching_time", "fixed_float_max_lsb"],
    }
    if not plots:
        spec["plots"] = {"overlay": False}
    path = tmp / "bench_sweep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


_CLUSTER = """
import os, sys
import dask
from distributed import LocalCluster
if sys.argv[1:] == ["no-profile"]:
    dask.config.set({"distributed.worker.profile.enabled": False})
c = LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
print(c.scheduler_address, flush=True)
sys.stdin.read()  # until the benchmark closes our stdin
c.close()
"""


class start_cluster:
    """The dask LocalCluster, in a process of its own: this process stays free of dask's threads
    between dask sweeps, so its process pools fork exactly as `smctl sweep` does."""

    def __init__(self, profile=True):
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        argv = [sys.executable, "-c", _CLUSTER] + ([] if profile else ["no-profile"])
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=env)
        self.address = self.proc.stdout.readline().strip()
        if not self.address.startswith("tcp://127.0.0.1:"):
            raise RuntimeError(f"LocalCluster did not start: {self.address!r}")

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def one(label, spec, tmp, k, **kw):
    """One timed sweep: (wall s, point wall s, point cpu s, result)."""
    t0 = time.perf_counter()
    res = run_sweep(spec, out=tmp / f"{label}-{k}", progress=False, **kw)
    wall = time.perf_counter() - t0
    bad = [r for r in res.rows if r["status"] != "ok"]
    assert not bad, bad
    pw = sum(t["wall_s"] for t in res.timings)
    pc = sum(t["cpu_s"] for t in res.timings)
    print(f"  {label:7s} #{k}: {wall:.3f} s (points: wall {pw:.2f} s, cpu {pc:.2f} s, "
          f"{len({t['pid'] for t in res.timings})} processes; load average {os.getloadavg()[0]:.2f})"
          + (f" on {res.executor}" if k == 0 else ""), flush=True)
    return wall, pw, pc, res


def _spin(n):
    t = time.process_time()
    x = 0
    for i in range(n):
        x += i * i
    return time.process_time() - t


def machine_parallel_slowdown(n=2_000_000, rounds=3):
    """CPU time of a pure-Python loop when two run at once over one alone (best of ``rounds``):
    1.0 on two free cores; more when the cores are shared (SMT siblings, other tenants)."""
    import multiprocessing as mp

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    one, two = [], []
    with ctx.Pool(2) as pool:
        for _ in range(rounds):
            one.append(pool.apply(_spin, (n,)))
            two.append(max(pool.map(_spin, [n, n], chunksize=1)))
    return min(two) / min(one), max(two) / min(one)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--no-plots", action="store_true", help="plots: {overlay: false} (the fan-out alone)")
    ap.add_argument("--dask-no-profile", action="store_true",
                    help="start the cluster with distributed.worker.profile.enabled: false (no sampling profiler)")
    args = ap.parse_args(argv)

    print(f"python {sys.version.split()[0]} on {sys.platform}, {os.cpu_count()} CPUs "
          f"(affinity {len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else '?'}), "
          f"{args.repeats} rounds after one warm-up round; each round runs every configuration once, "
          f"in turn (best and median shown)")
    lo, hi = machine_parallel_slowdown()
    print(f"this machine, now: two CPU-bound processes run {lo:.2f}-{hi:.2f}x slower than one (1.00 = two free "
          f"cores; it changes from minute to minute on a shared host); while it is well above 1, the 2-worker "
          f"sweep cannot beat about that / 2 plus its fixed costs")
    configs = [("pool-1", 1, {"workers": 1}), ("pool-2", 2, {"workers": 2})]
    cluster = None
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        spec = sweep_file(tmp, args.points, plots=not args.no_plots)
        cold = None
        if not args.no_dask:
            cluster = start_cluster(profile=not args.dask_no_profile)
            configs.append(("dask-2", 2, {"scheduler": cluster.address}))
        try:
            data = {name: [] for name, _, _ in configs}
            for k in range(args.repeats + 1):
                print(f"round {k}{' (warm-up, not counted)' if k == 0 else ''}:", flush=True)
                for name, _, kw in configs:
                    r = one(name, spec, tmp, k, **kw)
                    if k == 0 and name == "dask-2":
                        cold = r[0]
                    if k:
                        data[name].append(r)
        finally:
            if cluster is not None:
                cluster.close()
        same = None
        if "dask-2" in data:
            same = (data["pool-2"][-1][3].out_dir / "sweep.csv").read_text() == \
                (data["dask-2"][-1][3].out_dir / "sweep.csv").read_text()

    rows = []
    best = {}
    for name, workers, _ in configs:
        walls = [r[0] for r in data[name]]
        b, m = best_median(walls)
        kb = walls.index(b)
        pw, pc = data[name][kb][1], data[name][kb][2]
        best[name] = b
        rows.append([name, f"{b:.3f}", f"{m:.3f}", f"{pw:.2f}", f"{pc:.2f}", f"{b - pw / workers:.2f}"])
    if cold is not None:
        rows.append(["dask-2, first sweep on a fresh cluster", f"{cold:.3f}", "", "", "", ""])
    print()
    table(["executor", "best s", "median s", "point wall s", "point cpu s", "not point work s"], rows)
    print("(point wall/cpu: sums over the points of the best sweep, measured inside the workers; "
          "wall > cpu means they waited for a core)")
    if same is not None:
        print(f"sweep.csv identical on the pool and on dask: {same}")
    starved = [name for name, _, _ in configs if name in best
               and (lambda r: r[1] > 1.15 * r[2])(data[name][[x[0] for x in data[name]].index(best[name])])]
    if starved:
        print(f"note: in the best sweep of {', '.join(starved)} the points ran more than 15 % longer than their "
              f"CPU time: other processes held the CPUs; re-measure on an idle machine before believing a miss")
    print()
    ratio = best["pool-2"] / best["pool-1"]
    ok = ratio <= RATIO_2_OVER_1
    print(f"2 workers / 1 worker: {ratio:.3f} (requirement <= {RATIO_2_OVER_1}): {'ok' if ok else 'MISSED'}")
    if "dask-2" in best:
        dr = best["dask-2"] / best["pool-2"]
        ok2 = dr <= DASK_OVERHEAD
        ok = ok and ok2 and bool(same)
        print(f"dask / pool (2 workers): {dr:.3f} (requirement <= {DASK_OVERHEAD}): {'ok' if ok2 else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
