"""`smctl run` and `smctl validate`: from a spec file to a run directory and its summary
(the tables are drawn by :mod:`smctl.cli.render`)."""

from __future__ import annotations

import datetime as _dt
import json
import os
import pathlib

from smctl.resolve import resolve
from smctl.errors import UserError
from smctl.metrics import evaluate
from smctl.spec.experiment import load_spec


def prepare(spec_path, controller=None):
    """Load, validate and resolve a spec; raises UserError. Nothing is written."""
    spec, text = load_spec(spec_path)
    res = resolve(spec, spec_path, controller)
    return spec, text, res


def prepare_data(data: dict, label: str, controller=None):
    """Like :func:`prepare` for a spec given as a dict (sweeps); ``label`` names it in messages."""
    import yaml

    from smctl.spec.experiment import parse_spec

    spec = parse_spec(data, label)
    if spec.name is None:
        spec.name = pathlib.Path(str(label)).stem
    res = resolve(spec, label, controller)
    return spec, yaml.safe_dump(data, sort_keys=False), res


def execute(spec, text, res, run_dir, plot=False, progress=None, writer="auto"):
    """Run a prepared spec into ``run_dir`` (must exist): run.mcap, summary.json (and plot.png).

    ``writer``: where the log is encoded (:func:`smctl.runlog.writer_process.open_log`). Returns the summary dict
    (``status``, ``metrics``, ``assertions``, ...). Raises nothing for a failed or interrupted
    run: the summary says so; UserError if the spec's CAN interface cannot be opened (then
    nothing is written).
    """
    from smctl.sim import loop as runner

    try:
        result = runner.run(res, pathlib.Path(run_dir) / "run.mcap", text, progress=progress, writer=writer)
    except runner.BusUnavailable as exc:
        raise UserError(res.file, "can.interface", str(exc)) from None
    assertions = evaluate_all(spec, result.metrics) if result.status == "ok" else []
    summary = write_summary(run_dir, spec, res, result, assertions)
    if plot and result.status != "failed":
        from smctl.analysis.plot import plot_run

        plot_run(run_dir, pathlib.Path(run_dir) / "plot.png")
    return summary


def _must_settle(assertions, metrics, name):
    """The implicit assertion of a run whose spec says nothing of ``settled``: a loop that did not settle
    fails (:mod:`smctl.metrics.joint`'s definition)."""
    if assertions.settled is not None or metrics.get("settled") is not False:
        return []
    return [{"name": name, "metric": "settled", "limit": True, "value": False, "ok": False,
             "detail": metrics.get("settle_problem") or "the loop did not settle"}]


def evaluate_all(spec, metrics):
    """The spec's assertions (:func:`smctl.metrics.evaluate`): for joints, the top level on axis 0's
    metrics (and the bus), axes[i].assertions on axis i; for a work-space run, workspace.assertions on
    the work-space metrics. Unless the spec asserts ``settled`` itself, every axis must settle."""
    from smctl.spec.experiment import controller_kind

    kind = controller_kind(spec)
    if kind == "workspace":
        a = spec.workspace.assertions
        results = evaluate(a, metrics, kind) + _must_settle(a, metrics, "settled")
        for i, d in enumerate(spec.workspace.directions):  # each direction's own bounds, on its metrics
            per = (metrics.get("directions") or [{}, {}])[i]
            for r in evaluate(d.assertions, {**per, "bus_load_percent": metrics.get("bus_load_percent")}, kind):
                r["name"] = f"{'xy'[i]}.{r['name']}"
                results.append(r)
        return results
    results = evaluate(spec.assertions, metrics, kind)
    per_axis = metrics.get("axes") or [metrics]
    if spec.controller is None:  # axes given one by one (an arm): each its own assertions, on its metrics
        for i, ax in enumerate(spec.axes):
            for a in evaluate(ax.assertions, {**per_axis[i], "bus_load_percent": metrics.get("bus_load_percent")},
                              kind):
                a["name"] = f"axis{i}.{a['name']}"
                results.append(a)
            if spec.assertions.settled is None:
                results += _must_settle(ax.assertions, per_axis[i], f"axis{i}.settled")
    else:
        results += _must_settle(spec.assertions, metrics, "settled")
    return results


def exit_code(summary) -> int:
    """0 ok, 1 failed run or assertion, 130 interrupted."""
    if summary["status"] == "interrupted":
        return 130
    if summary["status"] != "ok" or not all(a["ok"] for a in summary["assertions"]):
        return 1
    return 0


def new_run_dir(base: pathlib.Path, name: str) -> pathlib.Path:
    """A fresh directory ``base/name/<UTC time>``; never reuses an existing one."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
    parent = base / name
    parent.mkdir(parents=True, exist_ok=True)
    for i in range(1000):
        d = parent / (stamp if i == 0 else f"{stamp}-{i}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    raise RuntimeError(f"cannot create a new run directory under {parent}")


def out_dir_for(out, name):
    if out is None:
        return new_run_dir(pathlib.Path("results"), name)
    out = pathlib.Path(out)
    if out.exists() and any(out.iterdir()):
        # never overwrite an earlier run: a non-empty --out gets a fresh timestamped subdirectory
        return new_run_dir(out.parent, out.name)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_summary(run_dir, spec, res, result, assertions):
    summary = {
        "spec": spec.name,
        "spec_file": res.file,
        "controller": res.runs_on,
        "law": "workspace" if spec.workspace is not None else spec.axes[0].controller.law,
        "status": result.status,
        "message": result.message,
        "stopped_at": result.stopped_at,
        "wall_time_s": result.wall_s,
        "metrics": result.metrics,
        "assertions": assertions,
        "derived": {
            "closed_loop_pole": res.pole,
            "bus_load_worst_case_percent": 100 * res.bus_load_worst,
            "registers": res.compiled.named(),
        },
    }
    path = pathlib.Path(run_dir) / "summary.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    os.replace(tmp, path)
    return summary


def check_user_error(exc: UserError) -> str:
    return str(exc)
