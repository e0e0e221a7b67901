"""`smctl sweep`: fan the points of a sweep spec out over a ``concurrent.futures`` executor.

Flow: :func:`smctl.sweep.load.load_sweep` validates the sweep and every point (nothing is written
before that); the output directory ``results/<sweep>/<UTC time>/`` (or ``--out``) is created; each
point runs in ``point_NNN/`` exactly as ``smctl run`` would write it (run.mcap, summary.json),
through :func:`run_point` on the executor: a local :class:`~concurrent.futures.ProcessPoolExecutor`
by default, or ``dask.distributed.Client(address).get_executor()`` with ``--scheduler``. The
results come back to this process, which writes ``sweep.csv``, ``sweep.json`` and the plots, and
checks the sweep's own assertions. See docs/sweeps.md.

Determinism: a point's spec (including its seed, from the sweep seed and the point index) is fixed
by the sweep file alone, so the process pool and a dask cluster give the same rows.

Worker processes of the local pool are reused for all points and forked from this process after
the simulation modules are imported (no per-point start-up or import cost); when other threads are
alive here (fork would be unsafe) a forkserver preloaded with the same modules is used instead.

The Lyapunov metrics of a point (v = sigma^2 / 2 from its logged ``/axis0/plant.sigma``) are
:mod:`smctl.metrics.lyapunov`'s.
"""

from __future__ import annotations

import math
import os
import pathlib
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Optional

from smctl.errors import UserError
from smctl.metrics.lyapunov import lyapunov_metrics
from smctl.sweep.plots import OVERLAY_JOBS
from smctl.runlog.contract import axis_topic

TRACE_MAX = 4000  # samples per point returned for the overlay plots

_STOP = None  # multiprocessing.Event in pool workers: set when the sweep is interrupted
_IN_POOL = False


# --------------------------------------------------------------------------- worker side


_SIG_STOP = getattr(signal, "SIGUSR1", None)  # parent -> worker: interrupt the running point


def _on_stop(signum, frame):
    # interrupt the running point once (the runner finishes its MCAP); ignore any repeat
    signal.signal(signum, signal.SIG_IGN)
    raise KeyboardInterrupt


def _worker_init(stop_event):
    """Initializer of the local pool's workers: they ignore Ctrl-C, the sweep process decides.

    A terminal's Ctrl-C reaches the whole process group; the sweep then lets running points finish
    and, on a second Ctrl-C, sends the workers SIGUSR1, which interrupts a running point.
    """
    global _STOP, _IN_POOL
    _STOP = stop_event
    _IN_POOL = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _SIG_STOP is not None:
        signal.signal(_SIG_STOP, signal.SIG_IGN)


def _read_plant(run_dir):
    from smctl.runlog.mcap.reader import open_run

    t, pos, vel, ref, sig = [], [], [], [], []
    for _topic, _ns, m in open_run(run_dir).messages([axis_topic(0, "plant")]):
        t.append(m["t"])
        pos.append(m["position"])
        vel.append(m["velocity"])
        ref.append(m["reference"])
        sig.append(m["sigma"])
    return t, pos, vel, ref, sig


def run_point(task: dict) -> dict:
    """Run one point into ``task['run_dir']``; never raises (an exception is a failed point)."""
    t_wall = time.perf_counter()
    t_cpu = time.process_time()
    out = {"index": task["index"], "status": "failed", "error": "", "metrics": {}, "trace": None,
           "pid": os.getpid(), "wall_s": 0.0, "cpu_s": 0.0}
    if _STOP is not None and _STOP.is_set():
        out.update(status="cancelled", error="not run: the sweep was interrupted")
        return out
    run_dir = pathlib.Path(task["run_dir"])
    main = _IN_POOL and threading.current_thread() is threading.main_thread()
    try:
        from smctl.experiment import execute, prepare_data

        spec, text, res = prepare_data(task["data"], task["label"], task["controller"])
        run_dir.mkdir(parents=True, exist_ok=True)
        if main and _SIG_STOP is not None:
            signal.signal(_SIG_STOP, _on_stop)
        try:
            # inline log: the sweep's points already keep the CPUs busy (and a dask worker runs
            # points in threads, where forking a log writer is not safe)
            summary = execute(spec, text, res, run_dir, progress=False, writer="inline")
        finally:
            if main and _SIG_STOP is not None:
                signal.signal(_SIG_STOP, signal.SIG_IGN)
        status = summary["status"]
        # an interrupted or failed run's metrics describe part of it only: they stay in its summary.json
        metrics = dict(summary["metrics"]) if status == "ok" else {}
        if status == "ok":
            bad = [a for a in summary["assertions"] if not a["ok"]]
            if bad:
                status = "failed"
                out["error"] = "assertion failed: " + "; ".join(
                    f"{a['name']} = {a['value']!r} (limit {a['limit']!r})" for a in bad)
        else:
            out["error"] = summary.get("message") or status
        if summary["status"] == "ok" and (task["lyapunov"] or task["trace"]):
            t, pos, vel, ref, sig = _read_plant(run_dir)
            if task["lyapunov"]:
                metrics.update(lyapunov_metrics(t, sig, *task["lyapunov"]))
            if task["trace"]:
                step = max(1, -(-len(t) // TRACE_MAX))
                out["trace"] = {
                    "t": t[::step],
                    "e": [r - p for r, p in zip(ref[::step], pos[::step])],
                    "de": [-v for v in vel[::step]],
                    "sigma": sig[::step],
                }
        out["metrics"] = metrics
        out["status"] = status
    except KeyboardInterrupt:
        out.update(status="interrupted", error="interrupted before the run finished")
    except Exception as exc:  # a failing point must not stop the others
        import traceback

        out["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        try:
            run_dir.mkdir(parents=True, exist_ok=True)
            (run_dir / "error.txt").write_text(traceback.format_exc())
        except OSError:
            pass
    out["wall_s"] = time.perf_counter() - t_wall
    out["cpu_s"] = time.process_time() - t_cpu
    return out


# --------------------------------------------------------------------------- executors


def _preload(plots=False):
    """Import what a point (and the plots) need, so that forked workers start with it."""
    import numpy  # noqa: F401

    from smctl.runlog import logger  # noqa: F401
    from smctl.runlog.mcap import reader  # noqa: F401
    from smctl.metrics import joint as metrics
    from smctl import experiment as runcmd
    from smctl.sim import loop as runner# noqa: F401

    if plots:
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401


_PRELOAD = ["smctl.sweep.run", "smctl.sim.loop", "smctl.experiment", "smctl.runlog.logger", "smctl.runlog.mcap.reader", "numpy"]
_PRELOAD_PLOTS = ["matplotlib.figure", "matplotlib.backends.backend_agg"]


def _process_pool(workers: int, plots=False):
    """A pool of ``workers`` processes, started now, that already hold the simulation modules.

    With fork (Linux, no other thread alive here) the workers are copies of this process after
    :func:`_preload`, with its objects frozen out of the garbage collector's reach (gc.freeze) so
    that collections in the workers neither walk nor copy-on-write the inherited heap. Otherwise a
    forkserver preloaded with the same modules forks them.
    """
    import gc
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    _preload(plots)
    methods = mp.get_all_start_methods()
    fork = "fork" in methods and sys.platform.startswith("linux") and threading.active_count() == 1
    if fork:
        ctx = mp.get_context("fork")
    elif "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(_PRELOAD + (_PRELOAD_PLOTS if plots else []))
    else:
        ctx = mp.get_context("spawn")
    stop = ctx.Event()
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init, initargs=(stop,))
    if fork:
        gc.freeze()
        try:
            ex.submit(int).result()  # forks every worker now (fork is not dynamic), then thaws here
        finally:
            gc.unfreeze()
    return ex, stop, ctx.get_start_method()


def _dask_client_class():
    """dask.distributed's Client; UserError if dask is missing."""
    try:
        from distributed import Client
    except ImportError:
        raise UserError(None, "--scheduler",
                        "dask.distributed is not installed: expected `pip install 'smctl[dask]'` "
                        "(or `pip install 'dask[distributed]'`), or no --scheduler for the local process pool") from None
    return Client


def dask_client(address: str):
    """A dask.distributed Client for ``address``; UserError if dask is missing or unreachable."""
    Client = _dask_client_class()
    try:
        return Client(address, timeout="10s", set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address, ...
        raise UserError(None, "--scheduler", f"expected a reachable dask scheduler address such as "
                                             f"tcp://127.0.0.1:8786; cannot connect to {address!r}: {exc}") from None


# --------------------------------------------------------------------------- the sweep


@dataclass
class SweepResult:
    sweep: object
    out_dir: pathlib.Path
    rows: list  # one dict per point, in index order
    assertions: list
    spread: dict
    interrupted: bool
    executor: str
    wall_s: float
    files: list = field(default_factory=list)
    timings: list = field(default_factory=list)  # per point: wall_s, cpu_s (inside the worker), pid

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 0 if all(a["ok"] for a in self.assertions) else 1


def _tasks(sweep, out_dir):
    lw = sweep.spec.lyapunov
    tasks = []
    for p in sweep.points:
        duration = float(p.data["duration"])
        lyap = (lw.start, lw.end if lw.end is not None else duration, lw.end_fraction) if sweep.needs_v else None
        tasks.append({"index": p.index, "data": p.data, "label": p.label, "controller": sweep.spec.controller,
                      "run_dir": str((out_dir / sweep.point_dir_name(p.index)).resolve()), "lyapunov": lyap,
                      "trace": sweep.needs_trace})
    return tasks


class _Bar:
    def __init__(self, total, enabled, title):
        self.bar = None
        self.failed = 0
        if enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task(title, total=total)
            self.title = title

    def done(self, r, dirname):
        if self.bar is None:
            return
        if r["status"] != "ok":
            self.failed += 1
            self.bar.console.print(f"{dirname}: {r['status']}: {r['error']}", markup=False, highlight=False)
        desc = self.title + (f" ({self.failed} not ok)" if self.failed else "")
        self.bar.update(self.task, advance=1, description=desc)

    def stop(self):
        if self.bar is not None:
            self.bar.stop()


def _collect(futures, results, bar, sweep, timeout=None):
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    broken = []
    for fut in as_completed(list(futures), timeout=timeout):
        idx = futures.pop(fut)
        if fut.cancelled():
            continue
        exc = fut.exception()
        if isinstance(exc, BrokenProcessPool):
            broken.append(idx)
            continue
        if exc is not None:
            r = {"index": idx, "status": "failed", "error": f"{type(exc).__name__}: {exc}".replace("\n", " "),
                 "metrics": {}, "trace": None}
        else:
            r = fut.result()
        results[idx] = r
        bar.done(r, sweep.point_dir_name(idx))
    return broken


def run_sweep(path, workers: Optional[int] = None, scheduler: Optional[str] = None, out=None,
              progress: Optional[bool] = None, plots: bool = True) -> SweepResult:
    """Validate, run and report a sweep. Raises UserError (nothing written) for bad input."""
    from smctl.experiment import out_dir_for
    from smctl.runlog.runs import SWEEP_FILE, check_out
    from smctl.sweep.load import load_sweep

    wall0 = time.perf_counter()
    check_out(out)  # (before anything is written)
    sweep = load_sweep(path)
    n = len(sweep.points)
    client = None
    draw_pool = None  # with dask: local processes that draw the plots here, in parallel
    try:  # until the points run (the try below takes over): close what was opened if anything fails
        if scheduler:
            _dask_client_class()  # dask missing: say so before forking anything
            if plots and sweep.needs_trace:
                # forked now, before the client starts its threads (a fork is cheap then; later only a
                # forkserver would be safe, and it would import matplotlib again); idle until the plots
                draw_pool, _, _ = _process_pool(max(1, min(OVERLAY_JOBS, os.cpu_count() or 1)), plots=True)
            client = dask_client(scheduler)
            executor = client.get_executor(pure=False)
            desc = f"dask scheduler {scheduler}"
            stop = None
        elif workers is not None and workers < 1:
            raise UserError(None, "--workers", f"expected a number of worker processes >= 1, got {workers}")
        out_dir = out_dir_for(out, sweep.name)
        (out_dir / SWEEP_FILE).write_text(sweep.text)
        tasks = _tasks(sweep, out_dir)
        if client is None:
            nw = max(1, min(workers or os.cpu_count() or 1, n))
            executor, stop, method = _process_pool(nw, plots and sweep.needs_trace)
            desc = f"{nw} local worker process{'es' if nw > 1 else ''} ({method})"
    except BaseException:
        if client is not None:
            client.close()
        if draw_pool is not None:
            draw_pool.shutdown(wait=True, cancel_futures=True)  # idle: its processes exit at once
        raise
    show = progress if progress is not None else sys.stderr.isatty()
    results = {}
    interrupted = False
    bar = None
    futures = {}
    try:
        try:
            futures = {executor.submit(run_point, t): t["index"] for t in tasks}
            bar = _Bar(n, show, f"{sweep.name}: {n} points on {desc}")
            broken = _collect(futures, results, bar, sweep)
            # A worker process that dies (segfault, OOM kill) breaks the whole pool: every point queued on
            # it fails with BrokenProcessPool. Run those again on a fresh pool, then one by one in a pool of
            # their own, so that only the point that kills its worker is recorded as failed.
            for attempt in (1, 2):
                if not broken or client is not None:
                    break
                executor.shutdown(wait=False)
                if attempt == 1:
                    executor, stop, _ = _process_pool(nw, plots and sweep.needs_trace)
                    futures = {executor.submit(run_point, tasks[i]): i for i in broken}
                    broken = _collect(futures, results, bar, sweep)
                else:
                    still = []
                    for i in broken:
                        executor, stop, _ = _process_pool(1)
                        futures = {executor.submit(run_point, tasks[i]): i}
                        still += _collect(futures, results, bar, sweep)
                        executor.shutdown(wait=True)
                    broken = still
            for i in broken:
                r = {"index": i, "status": "failed", "metrics": {}, "trace": None,
                     "error": "the worker process died while running this point (BrokenProcessPool)"}
                results[i] = r
                bar.done(r, sweep.point_dir_name(i))
        except KeyboardInterrupt:
            interrupted = True
            _interrupt(executor, stop, futures, results, bar, sweep, client is None)
        if bar is not None:
            bar.stop()
        for t in tasks:
            if t["index"] not in results:
                results[t["index"]] = {"index": t["index"], "status": "cancelled", "metrics": {}, "trace": None,
                                       "error": "not run: the sweep was interrupted"}
        # The local pool's workers also draw the plots, in parallel (plain data in, pixels out). With
        # dask they are drawn on this machine, where the traces are already, by the local processes
        # forked at the start (drawing them on the cluster was no faster: the round trips through the
        # scheduler and the workers' threads ate the gain).
        plot_pool = None if interrupted else (executor if client is None else draw_pool)
        return _report(sweep, out_dir, results, interrupted, desc, wall0, plots, plot_pool)
    finally:
        if bar is not None:
            bar.stop()
        if client is None:
            executor.shutdown(wait=not interrupted, cancel_futures=True)
        else:
            executor.shutdown(wait=False)
            client.close()
        if draw_pool is not None:
            draw_pool.shutdown(wait=not interrupted, cancel_futures=True)


def _interrupt(executor, stop, futures, results, bar, sweep, local):
    """Ctrl-C: cancel what has not started and keep what finished.

    Points already running finish (their results are kept); a second Ctrl-C interrupts them (the
    runner finishes each MCAP properly and the point is recorded as interrupted); a third one, or
    a point that does not stop within a minute, terminates the workers. With dask, running points
    cannot be interrupted from here: they are recorded as cancelled and finish on the cluster.
    """
    if stop is not None:
        stop.set()
    for f in futures:
        f.cancel()
    running = {f: i for f, i in futures.items() if not f.cancelled()}
    if not running:
        return
    procs = list(getattr(executor, "_processes", {}).values()) if local else []

    def say(msg):
        if bar is not None and bar.bar is not None:
            bar.bar.console.print(msg, markup=False, highlight=False)
        else:
            print(msg, file=sys.stderr, flush=True)

    say("interrupted: letting the running point(s) finish; Ctrl-C again to stop them")
    try:
        _collect(running, results, bar, sweep)
        return
    except KeyboardInterrupt:
        pass
    say("stopping the running points (their logs are finished properly); Ctrl-C again to kill them")
    for p in procs:
        try:
            os.kill(p.pid, _SIG_STOP if _SIG_STOP is not None else signal.SIGTERM)
        except (OSError, AttributeError, TypeError):
            pass
    try:
        _collect(running, results, bar, sweep, timeout=60)  # what the first wait left
    except (KeyboardInterrupt, TimeoutError):
        for p in procs:  # do not wait for the workers any longer
            try:
                p.terminate()
            except (OSError, AttributeError):
                pass


# --------------------------------------------------------------------------- report


def _row(sweep, point, r):
    row = {"index": point.index}
    row.update(point.values)
    m = r.get("metrics") or {}
    for name in sweep.metrics:
        row[name] = m.get(name)
    row["status"] = r["status"]
    row["error"] = r.get("error") or ""
    row["seed"] = point.seed
    row["run_dir"] = sweep.point_dir_name(point.index)
    return row


def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path, rows, columns):
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow([_csv_value(row.get(c)) for c in columns])


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def spread(rows, metrics):
    """min / median / max of every numeric metric over the points that produced it."""
    import statistics

    out = {}
    for m in metrics:
        vals = [r[m] for r in rows if _num(r.get(m))]
        if vals:
            out[m] = {"min": min(vals), "median": statistics.median(vals), "max": max(vals), "n": len(vals)}
    return out


def format_value(v):
    """A row value as the report writes it: ``-`` for None, 4 significant digits for a float."""
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _monotonic(sweep, rows, metric, path, direction):
    name = f"{metric}_{direction}_in: {path}"
    deps = {path} | set(sweep.depends.get(path, ()))
    others = [c for c in sweep.swept if c not in deps]
    groups = {}
    for r in rows:
        groups.setdefault(tuple(repr(r.get(c)) for c in others), []).append(r)
    ok = True
    details = []
    for key, members in groups.items():
        if len(members) < 2:
            continue
        members = sorted(members, key=lambda r: r.get(path))
        xs = [r.get(path) for r in members]
        ys = [r.get(metric) for r in members]
        good = all(_num(y) for y in ys) and all(b > a for a, b in zip(xs, xs[1:]))
        if good:
            pairs = list(zip(ys, ys[1:]))
            good = all(b < a for a, b in pairs) if direction == "decreasing" else all(b > a for a, b in pairs)
        ok &= good
        where = (" with " + ", ".join(f"{c} = {k}" for c, k in zip(others, key))) if others else ""
        details.append(f"{metric} at {path} = {', '.join(format_value(x) for x in xs)}: {', '.join(format_value(y) for y in ys)}{where}")
    if not details:
        return {"name": name, "ok": False, "detail": f"no two points differ only in {path}"}
    return {"name": name, "ok": ok, "detail": "; ".join(details)}


def _every(rows, metric, limit, kind):
    vals = [(r["run_dir"], r.get(metric)) for r in rows]
    bad = [(d, v) for d, v in vals if not _num(v) or (v > limit if kind == "max" else v < limit)]
    nums = [v for _, v in vals if _num(v)]
    worst = (max(nums) if kind == "max" else min(nums)) if nums else None
    detail = f"worst {format_value(worst)} (limit {format_value(limit)})"
    if bad:
        detail += "; not met by " + ", ".join(f"{d} ({format_value(v)})" for d, v in bad[:5]) + (" ..." if len(bad) > 5 else "")
    return {"name": f"{metric}_{kind}", "ok": not bad, "detail": detail}


def check(sweep, rows):
    """The sweep's own assertions on the rows: list of {name, ok, detail}."""
    a = sweep.spec.assertions
    out = []
    if a.all_ok:
        bad = [r for r in rows if r["status"] != "ok"]
        detail = f"{len(rows) - len(bad)}/{len(rows)} points ok"
        if bad:
            detail += "; " + "; ".join(f"{r['run_dir']} {r['status']}: {r['error']}" for r in bad[:3])
        out.append({"name": "all_ok", "ok": not bad, "detail": detail})
    if a.reaching_time_decreasing_in:
        out.append(_monotonic(sweep, rows, "reaching_time", a.reaching_time_decreasing_in, "decreasing"))
    for m, p in a.decreasing_in.items():
        out.append(_monotonic(sweep, rows, m, p, "decreasing"))
    for m, p in a.increasing_in.items():
        out.append(_monotonic(sweep, rows, m, p, "increasing"))
    if a.v_end_ratio_max is not None:
        out.append(_every(rows, "v_end_ratio", a.v_end_ratio_max, "max"))
    if a.v_climb_max is not None:
        out.append(_every(rows, "v_climb", a.v_climb_max, "max"))
    for m, lim in a.max.items():
        out.append(_every(rows, m, lim, "max"))
    for m, lim in a.min.items():
        out.append(_every(rows, m, lim, "min"))
    return out


def _report(sweep, out_dir, results, interrupted, desc, wall0, plots, plot_pool=None):
    import json

    rows = [_row(sweep, p, results[p.index]) for p in sweep.points]
    columns = ["index"] + sweep.columns + sweep.metrics + ["status", "error", "seed", "run_dir"]
    write_csv(out_dir / "sweep.csv", rows, columns)
    files = ["sweep.csv"]
    if interrupted:
        assertions = [{"name": "(sweep assertions)", "ok": False, "detail": "not evaluated: the sweep was interrupted"}]
    else:
        assertions = check(sweep, rows)
    spr = spread(rows, sweep.metrics)
    if plots:
        from smctl.sweep import plots as sweepplot

        traces = {i: r.get("trace") for i, r in results.items() if r.get("trace")}
        jobs = sweepplot.overlay_jobs(sweep, rows, traces) if sweep.needs_trace and traces else []
        drawn = []
        if plot_pool is not None:
            try:
                futs = [(plot_pool.submit(fn, *args), fn, args) for fn, args in jobs]
            except Exception:  # e.g. a broken pool: draw them here
                futs = [(None, fn, args) for fn, args in jobs]
            for fut, fn, args in futs:
                try:
                    drawn.append(fut.result())
                except Exception:
                    drawn.append(fn(*args))
        else:
            drawn = [fn(*args) for fn, args in jobs]
        for name, png in sweepplot.combine(drawn).items():
            (out_dir / name).write_bytes(png)
            files.append(name)
        if sweep.spec.plots.histogram:
            f = sweepplot.histogram(sweep, rows, sweep.spec.plots.histogram, out_dir)
            if f:
                files.append(f)
    result = SweepResult(sweep=sweep, out_dir=out_dir, rows=rows, assertions=assertions, spread=spr,
                         interrupted=interrupted, executor=desc, wall_s=time.perf_counter() - wall0, files=files,
                         timings=[{"index": i, "wall_s": results[i].get("wall_s"), "cpu_s": results[i].get("cpu_s"),
                                   "pid": results[i].get("pid")} for i in sorted(results)])
    doc = {
        "sweep": sweep.name, "sweep_file": sweep.file, "base": str(sweep.base_path), "mode": sweep.spec.mode,
        "seed": sweep.seed, "points": len(rows), "executor": desc, "interrupted": interrupted,
        "status_counts": {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})},
        "assertions": assertions, "spread": spr, "rows": rows, "files": files + ["sweep.json"],
        "wall_time_s": result.wall_s,
    }
    tmp = out_dir / "sweep.json.tmp"
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, out_dir / "sweep.json")
    result.files.append("sweep.json")
    return result
