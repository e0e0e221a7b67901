"""The tables and lines the commands print (rich): run summary, validate reports, compare reports,
can list/stats, sweep report. Every function takes the data a library returned and a console."""

from __future__ import annotations

from rich import box
from rich.table import Table


# --------------------------------------------------------------------------- run and validate


def fmt(v, unit="", digits=4):
    """A summary value: ``-`` for None, yes/no, a float in ``digits`` significant digits, with its unit."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{digits}g}{(' ' + unit) if unit else ''}"
    return f"{v}{(' ' + unit) if unit else ''}"


def val(m, name, digits=4):
    """A metric's value from a metrics dict, with its unit from the registry (smctl.metrics)."""
    from smctl import metrics

    return fmt(m.get(name), metrics.unit(name), digits)


def summary_columns(summary, spec):
    """The value columns of the summary table: one per axis (joint or work-space direction), labelled."""
    if spec.workspace is not None:
        return ["x", "y"]
    n = len(summary["metrics"].get("axes") or [None])
    return ["value"] if n == 1 else [f"joint {i + 1}" for i in range(n)]


def summary_rows(summary, spec):
    """Rows (metric, value per axis..., note) of the summary table of `smctl run`."""
    m = summary["metrics"]
    if spec.workspace is not None:
        return ws_summary_rows(m, spec)
    axes = m.get("axes") or [m]

    def each(name, digits=4):
        return [val(a, name, digits) for a in axes]

    def run_row(label, value, note):
        return (label, value, *[""] * (len(axes) - 1), note)

    problems = "; ".join(f"{'' if len(axes) == 1 else f'joint {i + 1}: '}{a['settle_problem']}"
                         for i, a in enumerate(axes) if a.get("settle_problem"))
    rows = [
        ("late max error", *each("late_error_max"), f"|x1ref - x1| for t >= {spec.metrics.late_start} s"),
        ("steady-state error", *each("steady_state_error"), "|mean error| in the same window"),
        ("reached manifold", *each("reached"), f"|sigma| <= {spec.metrics.reach_band} rad/s"),
        ("reaching time", *each("reaching_time"), ""),
        ("sigma RMS after reaching", *each("sigma_rms_after_reaching"), ""),
        ("overshoot", *each("overshoot"), ""),
        ("control total variation", *each("control_tv_per_s"), "sum |du| per second"),
        ("control HF RMS", *each("control_hf_rms"), f"above {spec.metrics.hf_cutoff} Hz"),
        ("fixed vs float max |d iref|", *each("fixed_float_max_diff"), "at every tick"),
        ("  in iref LSB, at", *[f"{val(a, 'fixed_float_max_lsb')}, {val(a, 'fixed_float_max_at')}" for a in axes], ""),
        ("settled", *each("settled"), problems or _settled_note(axes, spec.metrics)),
        run_row("CAN frames", val(m, "frames"), f"{val(m, 'frames_during_run')} during the experiment"),
        run_row("bus load", val(m, "bus_load_percent", 3), f"at {spec.can.bitrate / 1000:g} kbit/s"),
    ]
    return rows


def ws_summary_rows(m, spec):
    """The summary rows of a work-space run: a column per direction (x, y); joint i's current under
    direction i."""
    dirs = m.get("directions") or [{}, {}]

    def both(key):
        return [val(d, key) for d in dirs]

    rows = [
        ("contacts", *both("contacts"), ""),
        ("force max", *both("force_max"), "contact force pushing out of the wall"),
        ("force overshoot", *both("force_overshoot"), f"within {spec.workspace.force_settle} s of each contact"),
        ("force error settled", *both("force_error_settled"), "|F - F_ref| on the settled force branch"),
        ("mass change force dev", *both("mass_change_force_dev"), "0.5 s after each mass change"),
        ("wall step force dev", *both("wall_step_force_dev"), "0.5 s after the other direction's wall steps"),
        ("position overshoot", *both("position_overshoot"), "tip ahead of its reference while tracking"),
        ("branch switches", *both("branch_switches"), "tracking <-> force"),
        ("branch transitions", *both("branch_episodes"), "switches < 50 ms apart counted once"),
        ("current TV, force settled", *both("control_tv_settled"), "chattering in force control"),
    ]
    if any("impedance_residual" in d for d in dirs):
        rows += [
            ("impedance force", *both("impedance_force"), "world force at rest"),
            ("impedance displacement", *both("impedance_displacement"), "x - x_ref at rest"),
            ("impedance residual", *both("impedance_residual"), "|F - D (x - x_ref)|"),
        ]
    rows += [
        ("joint current TV", *both("control_tv_per_s"), "joint 1 under x, joint 2 under y"),
        ("fixed vs float max |d iref|", *both("fixed_float_max_diff"), "at every tick"),
        ("  in iref LSB", *both("fixed_float_max_lsb"), ""),
        ("current at the limit (late)", *both("late_saturated_share"), m.get("settle_problem") or "settled"),
        ("CAN frames", val(m, "frames"), "", f"{val(m, 'frames_during_run')} during the experiment"),
        ("bus load", val(m, "bus_load_percent", 3), "", f"at {spec.can.bitrate / 1000:g} kbit/s"),
    ]
    return rows


def print_summary(console, summary, spec, run_dir):
    """The table, the assertions and the run directory printed by `smctl run`."""
    table = Table(title=f"{spec.name} ({summary['law']} on {summary['controller']}): {summary['status']}")
    table.add_column("metric")
    columns = summary_columns(summary, spec)
    for col in columns:
        table.add_column(col, justify="right")
    table.add_column("note")
    for row in summary_rows(summary, spec):
        table.add_row(*row)
    # a column per axis: not squeezed into 80 characters where the output is not a terminal
    if console.is_terminal or len(columns) == 1:
        console.print(table)
    else:
        from rich.console import Console

        Console(file=console.file, width=max(console.width, 60 + 20 * len(columns))).print(table)
    for a in summary["assertions"]:
        mark = "ok  " if a["ok"] else "FAIL"
        detail = f": {a['detail']}" if a.get("detail") else ""
        console.print(f"  {mark} {a['name']}: {fmt(a['value'])} (limit {fmt(a['limit'])}){detail}", markup=False,
                      highlight=False, soft_wrap=True)
    console.print(f"run directory: {run_dir}")


def _settled_note(axes, m) -> str:
    """What the settle check measured on the axes that passed it (the largest of each figure)."""
    def worst(key):
        vals = [a.get(key) for a in axes if isinstance(a.get(key), (int, float))]
        return max(vals) if vals else None

    share, ratio, env = worst("late_saturated_share"), worst("late_error_ratio"), worst("late_envelope_ratio")
    parts = []
    if share is not None:
        parts.append(f"at the current limit on {100 * share:.0f} % of the late ticks (limit {100 * m.settle_saturation:.0f} %)")
    if ratio is not None:
        parts.append(f"late error {100 * ratio:.2g} % of the reference (limit {100 * m.settle_oscillation:.2g} % "
                     f"unless it decays{f'; envelope {env:.2f}' if env is not None else ''})")
    return "; ".join(parts) or "no late window"


def validate_report(spec, res):
    """Rows of derived quantities for `smctl validate`."""
    from smctl.resolve.robust import sigma_only_range

    rows = []
    if spec.workspace is not None:
        c = spec.workspace.controller
        rows.append(("law", f"work-space controller (eq. 48) on {res.runs_on}: "
                            + ", ".join(f"{'xy'[i]} {d.mode}" for i, d in enumerate(spec.workspace.directions))))
        rows.append(("T", f"{c.T:g} s ({res.T_ns} ns), {res.n_ticks} ticks"))
        for i in range(2):
            rows.append((f"closed-loop poles {'xy'[i]}: tracking, force", f"{1 - c.T * c.d[i]:.6g}, {1 - c.T * c.d_force[i]:.6g}"))
            rows.append((f"stable gain ratio r in {'xy'[i]} (tracking, force), sigma-only model (18)",
                         f"0 < r < {sigma_only_range(c.T, c.d[i])[1]:.4g}, "
                         f"0 < r < {sigma_only_range(c.T, c.d_force[i])[1]:.4g}"))
        rows += robust_rows(res)
        rows += _register_rows(res.axes[0].compiled, "")
    else:
        for ax_res, ax in zip(res.axes, spec.axes):
            c = ax.controller
            p = f"axis {ax_res.index} " if len(res.axes) > 1 else ""
            rows.append((f"{p}law", f"{c.law} on {res.runs_on} (firmware runs {ax_res.firmware_law}, node {ax_res.node_id})"))
            rows.append((f"{p}T", f"{c.T:g} s ({res.T_ns} ns), {res.n_ticks} ticks"))
            rows.append((f"{p}nominal gain G*Bi", f"{ax_res.gain_nominal:.6g} (rad/s^2)/A"))
            if ax_res.gain_true is not None and ax_res.gain_nominal:
                rows.append((f"{p}plant gain at t = 0", f"{ax_res.gain_true:.6g} (rad/s^2)/A: ratio r = "
                                                      f"{ax_res.gain_true / ax_res.gain_nominal:.4g} of the nominal"))
            if ax_res.pole is not None:
                rows.append((f"{p}closed-loop pole 1 - T*d", f"{ax_res.pole:.6g} (|.| < 1: stable; 0 is dead-beat)"))
                lo, hi = ax_res.robust_range
                rows.append((f"{p}stable gain ratio r (true/nominal), sigma-only model (18)", f"{lo:g} < r < {hi:.4g}"))
            if ax_res.robust_full is not None:
                rows += _robust_rows(ax_res.robust_full, f"{p}stable gain ratio r, full sampled loop")
            elif c.law == "sign":
                rows.append((f"{p}stable gain ratio r, full sampled loop",
                             "none: law (5) u = F sign(sigma) is not linear (no eigenvalues to take)"))
            rows += _register_rows(ax_res.compiled, p)
    rows.append(("CAN frames per second", f"{res.frames_per_s:g}"))
    rows.append(("bus load (worst-case stuffing)",
                 f"{100 * res.bus_load_worst:.1f} % of {spec.can.bitrate / 1000:g} kbit/s ({res.bus_bits_per_s_worst / 1000:.1f} kbit/s)"))
    n = len(res.warnings)
    rows.append(("warnings", f"{n}, on stderr (a warning does not fail validation)" if n else "none"))
    return rows


def robust_rows(res):
    """Rows of the work-space loops' robust ranges from the full sampled loop (smctl.resolve.robust)."""
    rows = []
    for rr in res.robust_workspace:
        what = "contact-gain ratio" if rr.symbol == "rho" else "gain ratio"
        rows += _robust_rows(rr, f"stable {what} {rr.symbol}, {rr.loop}, full sampled loop")
    return rows


def _robust_rows(rr, label):
    """The range of one loop (``smctl.resolve.robust.RobustRange``) and the model it comes from."""
    return [(label, f"{rr.text()} ({rr.symbol}: {rr.ratio}; spectral radius at {rr.symbol} = 1: {rr.radius_at_one:.4g})"),
            (f"{label}: model", rr.model)]


def print_warnings(console, res) -> None:
    """The resolved spec's warnings, one line each (``warning: FILE: FIELD: ...``), on ``console``
    (stderr): a run may go on, the exit code is not changed."""
    for w in res.warnings:
        console.print(w.text(res.file), markup=False, highlight=False, soft_wrap=True)


def _register_rows(comp, p):
    """Rows of one axis's compiled registers, Q formats, taps and LSBs."""
    rows = [(f"{p}register {name}", str(value)) for name, value in comp.named().items()]
    rows += [(f"{p}Q format {name}", value) for name, value in comp.formats.items()]
    if comp.taps_si:
        rows.append((f"{p}error taps a0..a3 (A/rad)", ", ".join(f"{comp.taps_si[k]:.6g}" for k in ("a0", "a1", "a2", "a3"))))
        rows.append((f"{p}current taps c0..c2", ", ".join(f"{comp.taps_si[k]:.6g}" for k in ("c0", "c1", "c2"))))
        rows.append((f"{p}accumulator headroom", f"{comp.headroom_bits:.1f} bits of 64 at the worst case"))
        rows.append((f"{p}tap quantisation bound", f"{comp.coef_error_lsb:.3g} iref LSB at |e| = err_max"))
    rows += [(f"{p}LSB {name}", f"{value:.6g}") for name, value in comp.lsb.items()]
    return rows


def print_valid(console, spec, res) -> None:
    """The table of `smctl validate` for an experiment spec."""
    n = len(res.warnings)
    table = Table(title=f"{spec.name}: valid" + (f", {n} warning{'s' if n > 1 else ''} (stderr)" if n else ""))
    table.add_column("quantity")
    table.add_column("value")
    for k, v in validate_report(spec, res):
        table.add_row(k, v)
    console.print(table)


def print_valid_sweep(console, sw, path) -> None:
    """The table of `smctl validate` for a sweep spec (``sw`` from :func:`smctl.sweep.load.load_sweep`)."""
    table = Table(title=f"{sw.name}: valid sweep (run it with `smctl sweep {path}`)")
    table.add_column("quantity")
    table.add_column("value")
    table.add_row("base experiment", str(sw.base_path))
    table.add_row("points", f"{len(sw.points)} ({sw.spec.mode}), every one validated as an experiment")
    table.add_row("swept", ", ".join(sw.columns) or "(nothing)")
    table.add_row("metrics", ", ".join(sw.metrics))
    table.add_row("seed", str(sw.seed))
    console.print(table)


# --------------------------------------------------------------------------- compare


def _with_unit(text: str, unit) -> str:
    """A number of a compare report (``num_text``) followed by its unit, if it has one."""
    return f"{text} {unit}" if unit and unit != "-" and text not in ("-", "nan") else text


def print_shadow_report(console, rep) -> None:
    """`smctl compare RUN`: the table of a :class:`~smctl.analysis.compare.ShadowReport` and its verdict."""
    from smctl.analysis.compare import num_text  # (the report's module: loaded already)

    table = Table(title=f"{rep.spec_name}: fixed-point ({rep.law}) vs float shadow", box=box.SIMPLE_HEAD,
                  collapse_padding=True, pad_edge=False)
    several = len({s.axis for s in rep.signals}) > 1
    for col in ("signal", "unit", "max |diff|", "RMS", "at t (s)", "max LSB", "RMS LSB", "bits"):
        table.add_column(col, justify="left" if col in ("signal", "unit") else "right", no_wrap=True)
    for s in rep.signals:
        name = f"axis{s.axis}.{s.signal}" if several else s.signal
        table.add_row(name, s.unit, num_text(s.max_abs), num_text(s.rms), num_text(s.max_at), num_text(s.max_lsb),
                      num_text(s.rms_lsb), num_text(s.bits, 3))
    console.print(table)
    lsbs = {}
    for s in rep.signals:
        if s.lsb:
            lsbs.setdefault(s.signal, f"{s.signal} {num_text(s.lsb)} {s.unit} ({s.lsb_field})")
    if lsbs:
        console.print("LSB: " + ", ".join(lsbs.values()), markup=False, highlight=False, soft_wrap=True)
    logged = "every logged tick" if rep.decimation == 1 else f"every {rep.decimation}th tick, as logged"
    for s in rep.signals:
        if s.tick_max_lsb is not None:
            name = f"axis{s.axis}.{s.signal}" if several else s.signal
            console.print(f"{name} at every tick (the run's own comparison; the table: {logged}): max |diff| "
                          f"{_with_unit(num_text(s.tick_max_abs), s.unit)} = {num_text(s.tick_max_lsb)} LSB at t = "
                          f"{num_text(s.tick_max_at)} s", markup=False, highlight=False, soft_wrap=True)
    if rep.enforced:
        mark = "[green]ok[/green]" if rep.within else "[red]FAIL[/red]"
    else:
        mark = "[yellow]drift[/yellow]"
    console.print(f"{mark}: ", end="")
    console.print(rep.note, markup=False, highlight=False, soft_wrap=True)


def print_runs_report(console, rep) -> None:
    """`smctl compare RUN_A RUN_B`: the table of a :class:`~smctl.analysis.compare.RunsReport`."""
    from smctl.analysis.compare import num_text

    tol = f"abs {num_text(rep.abs_tol)}, rel {num_text(rep.rel_tol)}, time {num_text(rep.time_tol)} s"
    table = Table(title="A vs B (B interpolated onto A's times)", box=box.SIMPLE_HEAD, pad_edge=False,
                  collapse_padding=True)
    for col in ("signal", "max |diff|", "at t", "tolerance", "out", "result"):
        table.add_column(col, justify="left" if col == "signal" else "right", no_wrap=col != "signal")
    for s in rep.signals:
        res = "[green]within[/green]" if s.within else "[red]out[/red]"
        table.add_row(s.signal, _with_unit(num_text(s.max_abs), s.unit), _with_unit(num_text(s.max_at), "s"),
                      _with_unit(num_text(s.tolerance_at), s.unit), str(s.out_points), res)
    console.print(f"A: {rep.run_a}\nB: {rep.run_b}", markup=False, highlight=False, soft_wrap=True)
    console.print(table)
    pts = sorted({s.points for s in rep.signals})
    console.print(f"tolerance |A - B| <= max(abs, rel*|A|), band widened by A's change within +-time: {tol}; "
                  f"'out' counts aligned points out of tolerance ({'/'.join(map(str, pts))} compared)",
                  markup=False, highlight=False, soft_wrap=True)
    for s in rep.signals:
        if s.note:
            console.print(f"note: {s.signal}: {s.note}", markup=False, highlight=False, soft_wrap=True)
    n_out = sum(not s.within for s in rep.signals)
    if n_out:
        console.print(f"[red]{n_out} of {len(rep.signals)} signals out of tolerance[/red]")
    else:
        console.print(f"[green]all {len(rep.signals)} signals within tolerance[/green]")


# --------------------------------------------------------------------------- can


def _f(v, fmt, none="-"):
    """``v`` formatted for the can tables, ``none`` for None."""
    return none if v is None else format(v, fmt)


def print_can_list(console, res) -> None:
    """Print ``can list`` as a rich table (last row: total bus load and idle time)."""
    table = Table(title=f"CAN IDs in {res.path}", title_justify="left")
    for name, just in [("ID", "left"), ("message", "left"), ("sender", "left"), ("frames", "right"),
                       ("rate Hz", "right"), ("period min µs", "right"), ("max µs", "right"),
                       ("std µs", "right"), ("bytes", "right"), ("bus %", "right")]:
        table.add_column(name, justify=just)
    for i, r in enumerate(res.rows):
        table.add_row(
            r.label, r.name or ("(error frames)" if r.error else "(not in DBC)"), "/".join(r.senders),
            str(r.count), _f(r.rate_hz, ".1f"), _f(r.period_min_us, ".1f"), _f(r.period_max_us, ".1f"),
            _f(r.period_std_us, ".1f"), str(r.bytes), _f(r.share_pct, ".2f"),
            end_section=(i == len(res.rows) - 1),
        )
    idle = "idle -" if res.idle_ns is None else f"idle {res.idle_ns / 1e6:.3f} ms ({res.idle_pct:.2f} %)"
    table.add_row("total", idle, "", str(res.frames), "", "", "", "", str(res.bytes), _f(res.load_pct, ".2f"))
    bit = f"bit time {res.bit_ns} ns" if res.bit_ns else "bit time unknown"
    table.caption = f"span {res.span_ns / 1e6:.3f} ms of log time, {bit}, names from the {res.dbc}"
    console.print(table)


def print_can_stats(console, res) -> None:
    """Print ``can stats``: per-ID timing table, then bus load, error and unknown frames."""
    table = Table(title=f"CAN timing in {res.path}", title_justify="left")
    for name, just in [("ID", "left"), ("message", "left"), ("frames", "right"), ("wait mean µs", "right"),
                       ("wait max µs", "right"), ("worst latency µs", "right")]:
        table.add_column(name, justify=just)
    for i, r in enumerate(res.rows):
        table.add_row(r.label, r.name or ("(error frames)" if r.error else "(not in DBC)"), str(r.count),
                      f"{r.wait_mean_us:.1f}", f"{r.wait_max_us:.1f}", _f(r.latency_max_us, ".1f"),
                      end_section=(i == len(res.rows) - 1))
    table.add_row("all", "", str(res.frames), _f(res.wait_mean_us, ".1f"), _f(res.wait_max_us, ".1f"), "")
    console.print(table)
    w = f"{res.window_ms:g} ms"
    if res.frames == 0:
        console.print("bus load: no frames", markup=False)
    elif res.load_max_pct is None:
        console.print(f"bus load per {w} window: unknown (no bit time in the log)", markup=False)
    elif res.windows:
        console.print(f"bus load per {w} window ({res.windows} windows): max {res.load_max_pct:.2f} % "
                      f"(window at {res.load_max_at_s:.3f} s), mean {res.load_mean_pct:.2f} %", markup=False)
    else:
        console.print(f"bus load over the whole span (shorter than one {w} window): "
                      f"{res.load_mean_pct:.2f} %", markup=False)
    console.print(f"error frames: {res.error_frames}", markup=False)
    ids = ", ".join(res.unknown_ids) if res.unknown_ids else "none"
    console.print(f"frames unknown to the DBC: {res.unknown_frames} (IDs: {ids})", markup=False)


def export_line(res) -> str:
    """The line `smctl can export` prints."""
    text = f"wrote {res.frames - res.not_written} frames to {res.path} ({res.format})"
    if res.not_written:
        text += f"; {res.not_written} remote/error frames left out (the format has no place for them)"
    return text


# --------------------------------------------------------------------------- sweep


def print_sweep_report(console, result) -> None:
    """`smctl sweep`: the points, their spread, the sweep's assertions and where the files are."""
    from smctl.sweep.run import format_value as _fmt  # (the result's module: loaded already)

    sweep = result.sweep
    rows = result.rows
    counts = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    state = ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    title = f"sweep {sweep.name}: {len(rows)} points ({sweep.spec.mode}) on {result.executor}: {state}"
    varying = [c for c in sweep.columns if len({repr(r.get(c)) for r in rows}) > 1]
    fixed = [c for c in sweep.columns if c not in varying]
    if fixed and rows:
        console.print("same for every point: " + ", ".join(f"{c} = {_fmt(rows[0].get(c))}" for c in fixed),
                      markup=False, highlight=False)
    table = Table(title=title)
    cols = ["#"] + varying + sweep.metrics + ["status"]
    for c in cols:
        table.add_column(c, justify="left" if c == "status" else "right")
    shown = rows if len(rows) <= 60 else rows[:50]
    for r in shown:
        table.add_row(str(r["index"]), *[_fmt(r.get(c)) for c in varying + sweep.metrics], r["status"])
    console.print(table)
    if len(shown) < len(rows):
        console.print(f"  ... {len(rows) - len(shown)} more points in sweep.csv")
    for r in rows:
        if r["status"] != "ok":
            console.print(f"  {r['run_dir']} {r['status']}: {r['error']}", markup=False, highlight=False)
    if result.spread:
        st = Table(title="spread over the points")
        for c in ("metric", "min", "median", "max", "n"):
            st.add_column(c, justify="left" if c == "metric" else "right")
        for m, s in result.spread.items():
            st.add_row(m, _fmt(s["min"]), _fmt(s["median"]), _fmt(s["max"]), str(s["n"]))
        console.print(st)
    for a in result.assertions:
        mark = "ok  " if a["ok"] else "FAIL"
        console.print(f"  {mark} {a['name']}: {a['detail']}", markup=False, highlight=False)
    console.print(f"sweep directory: {result.out_dir} ({', '.join(result.files)}, "
                  f"{sweep.point_dir_name(0)}..{sweep.point_dir_name(len(rows) - 1)}/); {result.wall_s:.1f} s",
                  markup=False, highlight=False)


# --------------------------------------------------------------------------- shipped specs, runs


def print_experiments(console, specs, where) -> None:
    """`smctl experiments`: the shipped specs (:func:`smctl.spec.shipped.shipped`) and their folder."""
    table = Table(title="experiments that come with smctl", box=box.SIMPLE_HEAD)
    for c in ("name", "kind", "description"):
        table.add_column(c, overflow="fold")
    for s in specs:
        table.add_row(s.name, s.kind + (f" of {s.base}" if s.base else ""), s.description)
    console.print(table)
    console.print(f"in {where}; `smctl init NAME --from SPEC` writes a copy to edit", markup=False, highlight=False)


#: the headline metrics of `smctl runs`, short (smctl.runlog.runs.HEADLINE has their names)
_HEADLINE_LABELS = {"late_error_max": "late error", "control_hf_rms": "control HF", "fixed_float_max_lsb": "fixed-float",
                    "force_error_settled": "force error", "control_tv_per_s": "control TV"}


def print_run_list(console, runs, results, limit, spec=None) -> None:
    """`smctl runs`: one row per run (:func:`smctl.runlog.runs.list_runs`), newest first."""
    if not runs:
        what = f"no runs of {spec}" if spec else "no runs"
        console.print(f"{what} under {results}/ (smctl run writes results/<spec>/<UTC time>/)", markup=False,
                      highlight=False)
        return
    shown = runs if not limit else runs[:limit]
    table = Table(box=box.SIMPLE_HEAD)
    for c in ("started (UTC)", "spec", "law", "status", "assertions", "headline metrics", "directory"):
        table.add_column(c, overflow="fold")
    for r in shown:
        law = f"{r.law} on {r.controller}" if r.law and r.controller else (r.law or "")
        held = f"{r.assertions[0]}/{r.assertions[1]}" if r.assertions else ""
        heads = ", ".join(f"{_HEADLINE_LABELS.get(k, k)} {val(r.metrics, k)}"
                          + (f" ({r.metrics_axis[k]})" if k in r.metrics_axis else "") for k in r.metrics)
        table.add_row(r.started.strftime("%Y-%m-%d %H:%M:%S"), r.spec, law, r.status, held, heads, str(r.dir))
    console.print(table)
    if len(shown) < len(runs):
        console.print(f"  the newest {len(shown)} of {len(runs)} runs; --limit 0 lists them all", markup=False,
                      highlight=False)
    console.print("`latest` is the newest run wherever a RUN is taken; DIR/latest the newest under DIR",
                  markup=False, highlight=False)
