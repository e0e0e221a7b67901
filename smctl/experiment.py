"""`smctl run` and `smctl validate`: from a spec file to a run directory, summary and table."""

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


def evaluate_all(spec, metrics):
    """The spec's assertions (:func:`smctl.metrics.evaluate`): for joints, the top level on axis 0's
    metrics (and the bus), axes[i].assertions on axis i; for a work-space run, workspace.assertions on
    the work-space metrics."""
    from smctl.spec.experiment import controller_kind

    kind = controller_kind(spec)
    if kind == "workspace":
        return evaluate(spec.workspace.assertions, metrics, kind)
    results = evaluate(spec.assertions, metrics, kind)
    if "axes" in metrics:
        for i, ax in enumerate(spec.axes):
            for a in evaluate(ax.assertions, {**metrics["axes"][i], "bus_load_percent": metrics.get("bus_load_percent")},
                              kind):
                a["name"] = f"axis{i}.{a['name']}"
                results.append(a)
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


def fmt(v, unit="", digits=4):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def summary_rows(summary, spec):
    m = summary["metrics"]
    if spec.workspace is not None:
        return ws_summary_rows(m, spec)
    rows = [
        ("late max error", fmt(m.get("late_error_max"), "rad"), f"|x1ref - x1| for t >= {spec.metrics.late_start} s"),
        ("steady-state error", fmt(m.get("steady_state_error"), "rad"), "|mean error| in the same window"),
        ("reached manifold", fmt(m.get("reached")), f"|sigma| <= {spec.metrics.reach_band} rad/s"),
        ("reaching time", fmt(m.get("reaching_time"), "s"), ""),
        ("sigma RMS after reaching", fmt(m.get("sigma_rms_after_reaching"), "rad/s"), ""),
        ("overshoot", fmt(m.get("overshoot"), "%"), ""),
        ("control total variation", fmt(m.get("control_tv_per_s"), "A/s"), "sum |du| per second"),
        ("control HF RMS", fmt(m.get("control_hf_rms"), "A"), f"above {spec.metrics.hf_cutoff} Hz"),
        ("fixed vs float max |d iref|", fmt(m.get("fixed_float_max_diff"), "A"),
         f"{fmt(m.get('fixed_float_max_lsb'), 'LSB')} at t = {fmt(m.get('fixed_float_max_at'), 's')}"),
        ("CAN frames", fmt(m.get("frames")), f"{fmt(m.get('frames_during_run'))} during the experiment"),
        ("bus load", fmt(m.get("bus_load_percent"), "%", 3), f"at {spec.can.bitrate / 1000:g} kbit/s"),
    ]
    return rows


def ws_summary_rows(m, spec):
    rows = []
    dirs = m.get("directions") or [{}, {}]
    def both(key, unit="", digits=4):
        return " | ".join(fmt(d.get(key), unit, digits) for d in dirs)
    rows.append(("contacts (x | y)", both("contacts"), ""))
    rows.append(("force max", both("force_max", "N"), "contact force pushing out of the wall"))
    rows.append(("force overshoot", both("force_overshoot", "%"), f"within {spec.workspace.force_settle} s of each contact"))
    rows.append(("force error settled", both("force_error_settled", "N"), "|F - F_ref| on the settled force branch"))
    rows.append(("mass change force dev", both("mass_change_force_dev", "N"), "0.5 s after each mass change"))
    rows.append(("wall step force dev", both("wall_step_force_dev", "N"), "0.5 s after the other direction's wall steps"))
    rows.append(("position overshoot", both("position_overshoot", "m"), "tip ahead of its reference while tracking"))
    rows.append(("branch switches", both("branch_switches"), "tracking <-> force"))
    rows.append(("branch transitions", both("branch_episodes"), "switches < 50 ms apart counted once"))
    rows.append(("current TV, force settled", both("control_tv_settled", "A/s"), "chattering in force control"))
    if any("impedance_residual" in d for d in dirs):
        rows.append(("impedance force", both("impedance_force", "N"), "world force at rest"))
        rows.append(("impedance displacement", both("impedance_displacement", "m"), "x - x_ref at rest"))
        rows.append(("impedance residual", both("impedance_residual", "N"), "|F - D (x - x_ref)|"))
    rows.append(("joint current TV", both("control_tv_per_s", "A/s"), "joint 1 | joint 2"))
    rows.append(("fixed vs float max |d iref|", both("fixed_float_max_diff", "A"), both("fixed_float_max_lsb", "LSB")))
    rows.append(("CAN frames", fmt(m.get("frames")), f"{fmt(m.get('frames_during_run'))} during the experiment"))
    rows.append(("bus load", fmt(m.get("bus_load_percent"), "%", 3), f"at {spec.can.bitrate / 1000:g} kbit/s"))
    return rows


def print_summary(console, summary, spec, run_dir):
    from rich.table import Table

    table = Table(title=f"{spec.name} ({summary['law']} on {summary['controller']}): {summary['status']}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("note")
    for row in summary_rows(summary, spec):
        table.add_row(*row)
    console.print(table)
    for a in summary["assertions"]:
        mark = "ok  " if a["ok"] else "FAIL"
        console.print(f"  {mark} {a['name']}: {fmt(a['value'])} (limit {fmt(a['limit'])})")
    console.print(f"run directory: {run_dir}")


def validate_report(spec, res):
    """Rows of derived quantities for `smctl validate`."""
    rows = []
    if spec.workspace is not None:
        c = spec.workspace.controller
        rows.append(("law", f"work-space controller (eq. 48) on {res.runs_on}: "
                            + ", ".join(f"{'xy'[i]} {d.mode}" for i, d in enumerate(spec.workspace.directions))))
        rows.append(("T", f"{c.T:g} s ({res.T_ns} ns), {res.n_ticks} ticks"))
        for i in range(2):
            rows.append((f"closed-loop poles {'xy'[i]}: tracking, force", f"{1 - c.T * c.d[i]:.6g}, {1 - c.T * c.d_force[i]:.6g}"))
            rows.append((f"stable gain ratio r in {'xy'[i]} (tracking, force)",
                         f"0 < r < {4 / (2 + c.T * c.d[i]):.4g}, 0 < r < {4 / (2 + c.T * c.d_force[i]):.4g}"))
        rows += _register_rows(res.axes[0].compiled, "")
    else:
        for ax_res, ax in zip(res.axes, spec.axes):
            c = ax.controller
            p = f"axis {ax_res.index} " if len(res.axes) > 1 else ""
            rows.append((f"{p}law", f"{c.law} on {res.runs_on} (firmware runs {ax_res.firmware_law}, node {ax_res.node_id})"))
            rows.append((f"{p}T", f"{c.T:g} s ({res.T_ns} ns), {res.n_ticks} ticks"))
            rows.append((f"{p}nominal gain G*Bi", f"{ax_res.gain_nominal:.6g} (rad/s^2)/A"))
            if ax_res.pole is not None:
                rows.append((f"{p}closed-loop pole 1 - T*d", f"{ax_res.pole:.6g} (|.| < 1: stable; 0 is dead-beat)"))
                lo, hi = ax_res.robust_range
                rows.append((f"{p}stable gain ratio r (true/nominal)", f"{lo:g} < r < {hi:.4g}"))
            rows += _register_rows(ax_res.compiled, p)
    rows.append(("CAN frames per second", f"{res.frames_per_s:g}"))
    rows.append(("bus load (worst-case stuffing)",
                 f"{100 * res.bus_load_worst:.1f} % of {spec.can.bitrate / 1000:g} kbit/s ({res.bus_bits_per_s_worst / 1000:.1f} kbit/s)"))
    return rows


def _register_rows(comp, p):
    rows = [(f"{p}register {name}", str(value)) for name, value in comp.named().items()]
    rows += [(f"{p}Q format {name}", value) for name, value in comp.formats.items()]
    if comp.taps_si:
        rows.append((f"{p}error taps a0..a3 (A/rad)", ", ".join(f"{comp.taps_si[k]:.6g}" for k in ("a0", "a1", "a2", "a3"))))
        rows.append((f"{p}current taps c0..c2", ", ".join(f"{comp.taps_si[k]:.6g}" for k in ("c0", "c1", "c2"))))
        rows.append((f"{p}accumulator headroom", f"{comp.headroom_bits:.1f} bits of 64 at the worst case"))
        rows.append((f"{p}tap quantisation bound", f"{comp.coef_error_lsb:.3g} iref LSB at |e| = err_max"))
    rows += [(f"{p}LSB {name}", f"{value:.6g}") for name, value in comp.lsb.items()]
    return rows


def check_user_error(exc: UserError) -> str:
    return str(exc)
