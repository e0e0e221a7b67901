"""`smctl plot`: PNG figures of a run log (matplotlib, non-interactive Agg backend).

Default figure, in the style of the paper's Fig. 1 (axis 0, experiment time ``t`` in s):

1. position x1 (``/axis0/plant.position``) and the reference;
2. sigma of the fixed-point law and of its float shadow;
3. the control current: fixed and float ``iref``;
4. the phase plane of the error e = reference - position against de/dt = -velocity
   (``/axis0/plant``), with the law-side errors (``/axis0/fixed.error``, ``/axis0/float.error``)
   overlaid where they exist, and the manifold sigma = C e + de/dt = 0.

The layout is chosen from the run's metadata (:func:`layout_of`):

* ``"fig1"``: a single-axis run (the panels above);
* ``"fig3"``: a joint-space run of an arm (``plant.kind: arm`` with an ``axes`` list, Fig. 3): one
  column per joint (the joint whose reference moves drawn wider) with position and reference (rad),
  the error reference - position (µrad, with a zoom on the late window and +-1 encoder count), the
  current reference iref of the firmware and of its float shadow (A) and sigma (rad/s); and a
  column with the phase plane (e, de/dt) of the joint whose reference steps (Fig. 3b: e = reference
  - position, de/dt = -velocity; for a moving reference de/dt = dref/dt - velocity), in full and
  zoomed on t >= ``metrics.late_start`` (the settled loop hunting over +-1 encoder count);
* ``"fig4"``: a work-space run (``law: workspace``, Fig. 4): one column per direction x (``/axis0``)
  and y (``/axis1``) with the tip position, its reference and the wall (m), the contact force
  pushing the tip out of the wall ``-wall * force`` against its reference (N; for an impedance
  direction against the target spring D (x - x_ref)), the current of joint N (fixed and float, A)
  and the firmware's sigma (m/s on the tracking branch, N on the force branch, on a second axis).
  Intervals where ``/axisN/fixed.branch`` == 1 (force branch active) are shaded; scheduled events
  (``plant.mass_changes``, wall steps) are vertical lines.

With ``signals`` (``/topic.field`` paths) the figure has one panel per signal against time (layout
``"signals"``). The PNG carries the layout name in its ``smctl.layout`` text chunk.
"""

from __future__ import annotations

import pathlib
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

from smctl.analysis.compare import (
    Run,
    _split_signals,
    available_signals,
    is_workspace,
    load_run,
    parse_signal,
    read_columns,
    unit_of,
)
from smctl.errors import UserError

__all__ = ["plot_run", "register", "default_output", "layout_of", "LAYOUTS"]

LAYOUTS = ("fig1", "fig3", "fig4", "signals")

_FIXED = dict(color="tab:blue", lw=1.6, label="fixed-point firmware")
_FLOAT = dict(color="tab:orange", lw=1.2, ls="--", label="float64 law")


def _pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend, imported on first use (importing
    matplotlib takes about a second: `smctl` commands that don't plot should not pay for it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def default_output(run) -> pathlib.Path:
    """``<run dir>/plot.png`` for a run directory or its ``run.mcap``."""
    p = pathlib.Path(run)
    return (p if p.is_dir() else p.parent) / "plot.png"


def _title(r: Run, layout: str = "fig1") -> str:
    law = r.meta.get("law") or (r.spec.get("controller") or {}).get("law") or "?"
    ctrl = r.meta.get("controller") or (r.spec.get("controller") or {}).get("runs_on") or "?"
    base = (r.spec.get("controller") or {}).get("base")
    axes = r.spec.get("axes") if isinstance(r.spec.get("axes"), list) else []
    if layout == "fig3" and axes:
        laws = sorted({str((a.get("controller") or {}).get("law")) for a in axes if isinstance(a, dict)})
        bases = sorted({str((a.get("controller") or {}).get("base")) for a in axes if isinstance(a, dict)
                        if (a.get("controller") or {}).get("law") == "eq42"})
        title = (f"{r.name}: {len(axes)}-joint arm, law {'/'.join(laws)} per joint on {ctrl}"
                 + (f", base: {'/'.join(bases)}" if bases else ""))
    elif layout == "fig4":
        ws = r.spec.get("workspace") if isinstance(r.spec.get("workspace"), dict) else {}
        modes = [str(d.get("mode")) for d in ws.get("directions") or [] if isinstance(d, dict)]
        if not modes and r.meta.get("directions"):
            modes = str(r.meta["directions"]).split(",")
        title = (f"{r.name}: work-space law on {ctrl}"
                 + (f" (x: {modes[0]}, y: {modes[1]})" if len(modes) == 2 else ""))
        base = (ws.get("controller") or {}).get("base") if isinstance(ws.get("controller"), dict) else None
        title += f", base: {base}" if base else ""
    else:
        title = f"{r.name}: law {law} on {ctrl}" + (f", base: {base}" if base and law == "eq42" else "")
    if r.log.truncated:
        title += "  [log cut short: partial data]"
    return title


def _label(topic: str, fld: str, workspace: bool = False) -> str:
    u = unit_of(topic, fld, workspace)
    return f"{fld} ({u})" if u and u != "-" else fld


def _drives(r: Run, kind: str, both: bool) -> str:
    ctrl = r.meta.get("controller") or (r.spec.get("controller") or {}).get("runs_on")
    if ctrl == kind:
        return " (drives the plant)"
    return " (shadow)" if both else ""


def _sigma_zoom(ax, law_cols) -> None:
    """Inset of sigma after the reaching phase (|sigma| below 2 % of its peak), where the
    main panel shows only a flat line."""
    if not law_cols:
        return
    c0 = law_cols[0][0]
    t, s = c0.col("t"), c0.col("sigma")
    finite = np.isfinite(s)
    if finite.sum() < 20:
        return
    peak = float(np.max(np.abs(s[finite])))
    inside = np.nonzero(finite & (np.abs(s) <= 0.02 * peak))[0]
    if peak == 0 or len(inside) == 0 or len(s) - inside[0] < 10:
        return
    k = int(inside[0])
    ins = ax.inset_axes([0.38, 0.42, 0.58, 0.36])
    lo = hi = None
    for c, st in law_cols:
        m = c.col("t") >= t[k]
        ins.plot(c.col("t")[m], c.col("sigma")[m], color=st["color"], lw=0.9, ls=st.get("ls", "-"))
        vals = c.col("sigma")[m]
        vals = vals[np.isfinite(vals)]
        if len(vals):
            lo = float(vals.min()) if lo is None else min(lo, float(vals.min()))
            hi = float(vals.max()) if hi is None else max(hi, float(vals.max()))
    if lo is not None and hi > lo:
        pad = 0.1 * (hi - lo)
        ins.set_ylim(lo - pad, hi + pad)
    ins.axhline(0.0, color="0.6", lw=0.6)
    ins.set_title(f"zoom: t >= {t[k]:.3g} s (rad/s)", fontsize=8)
    ins.tick_params(labelsize=7)
    ins.grid(True, alpha=0.3)


def _default_figure(r: Run):
    topics = r.log.topics()
    plant, fixed, flt = "/axis0/plant", "/axis0/fixed", "/axis0/float"
    if plant not in topics:
        raise UserError(r.path, plant, "not in the log: nothing to plot (use --signals /topic.field)")
    wanted = {plant: ["t", "position", "velocity", "reference", "current"]}
    if fixed in topics:
        wanted[fixed] = ["t", "error", "sigma", "iref"]
    if flt in topics:
        wanted[flt] = ["t", "error", "sigma", "iref"]
    cols = read_columns(r.log, wanted)
    cp = cols[plant]
    if len(cp) == 0:
        raise UserError(r.path, plant, "has no messages: nothing to plot")
    cf = cols.get(fixed)
    cl = cols.get(flt)
    law_cols = [(c, st) for c, st in ((cf, _FIXED), (cl, _FLOAT)) if c is not None and len(c)]

    plt = _pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(13, 8.5), dpi=110)
    (ax_x, ax_s), (ax_u, ax_p) = axs
    t = cp.col("t")

    ax_x.plot(t, cp.col("reference"), color="k", lw=1.0, ls=":", label="reference")
    ax_x.plot(t, cp.col("position"), color="tab:green", lw=1.6, label="position x1 (plant)")
    ax_x.set_title("position")
    ax_x.set_ylabel("position (rad)")

    kinds = {id(cf): "fixed", id(cl): "float"}
    for c, st in law_cols:
        lab = st["label"] + _drives(r, kinds[id(c)], len(law_cols) == 2)
        ax_s.plot(c.col("t"), c.col("sigma"), **{**st, "label": lab})
        ax_u.plot(c.col("t"), c.col("iref"), **{**st, "label": lab})
    if not law_cols:
        ax_s.text(0.5, 0.5, "no law topics logged", ha="center", va="center", transform=ax_s.transAxes)
        ax_u.plot(t, cp.col("current"), color="tab:green", lw=1.2, label="plant current")
    ax_s.axhline(0.0, color="0.6", lw=0.8)
    _sigma_zoom(ax_s, law_cols)
    ax_s.set_title("sliding variable sigma = C e + de/dt")
    ax_s.set_ylabel("sigma (rad/s)")
    ax_u.set_title("control: current reference")
    ax_u.set_ylabel("current reference iref (A)")
    for ax in (ax_x, ax_s, ax_u):
        ax.set_xlabel("experiment time t (s)")

    # phase plane: e = reference - position, de/dt = -velocity (the reference is a step)
    e = cp.col("reference") - cp.col("position")
    de = -cp.col("velocity")
    ax_p.plot(e, de, color="tab:green", lw=1.6, label="plant truth (reference - x1, -x2)")
    for c, st in law_cols:
        # the law's (sampled) error at the same ticks, against the plant's de/dt
        common, ia, ib = np.intersect1d(c.lt, cp.lt, return_indices=True)
        if len(common):
            ax_p.plot(c.col("error")[ia], de[ib], **{**st, "label": st["label"] + " error"})
    C = (r.spec.get("controller") or {}).get("C")
    if isinstance(C, (int, float)) and C > 0 and len(e):
        lo, hi = float(np.nanmin(e)), float(np.nanmax(e))
        span = hi - lo or 1.0
        ee = np.array([lo - 0.05 * span, hi + 0.05 * span])
        ylim = None
        if len(de):
            dlo, dhi = float(np.nanmin(de)), float(np.nanmax(de))
            pad = 0.08 * ((dhi - dlo) or 1.0)
            ylim = (dlo - pad, dhi + pad)
        ax_p.plot(ee, -C * ee, color="0.4", lw=0.9, ls="-.", label=f"manifold sigma = 0 (de/dt = -{C:g} e)")
        if ylim:
            ax_p.set_ylim(*ylim)
    ax_p.set_title("phase plane")
    ax_p.set_xlabel("error e = reference - position (rad)")
    ax_p.set_ylabel("de/dt = -velocity (rad/s)")

    for ax in axs.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return fig


# --------------------------------------------------------------------------- layout choice


def _axis_indices(r: Run, kind: str = "plant") -> List[int]:
    """Sorted N of the ``/axisN/<kind>`` topics in the log."""
    out = []
    for t in r.log.topics():
        if t.startswith("/axis") and t.endswith("/" + kind):
            try:
                out.append(int(t[len("/axis"):-len(kind) - 1]))
            except ValueError:
                continue
    return sorted(out)


def layout_of(run) -> str:
    """The default figure's layout for ``run`` (a :class:`Run`, run directory or ``run.mcap``):
    ``"fig4"`` for a work-space run (metadata ``law`` / ``firmware_law`` ``workspace``, or a
    ``workspace`` section in ``spec_resolved``), ``"fig3"`` for a joint-space arm run
    (``plant.kind: arm``, or more than one axis), ``"fig1"`` otherwise."""
    r = run if isinstance(run, Run) else load_run(run)
    spec = r.spec if isinstance(r.spec, dict) else {}
    if "workspace" in (r.meta.get("law"), r.meta.get("firmware_law")) or spec.get("workspace"):
        return "fig4"
    plant = spec.get("plant") if isinstance(spec.get("plant"), dict) else {}
    try:
        n_axes = int(r.meta.get("axes", "1"))
    except ValueError:
        n_axes = 1
    axes = spec.get("axes")
    if plant.get("kind") == "arm" or n_axes > 1 or (isinstance(axes, list) and len(axes) > 1):
        return "fig3"
    return "fig1"


# --------------------------------------------------------------------------- shared helpers


def _finite(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[np.isfinite(a)]


def _peak(a) -> float:
    f = _finite(a)
    return float(np.max(np.abs(f))) if len(f) else 0.0


def _intervals(t: np.ndarray, flag: np.ndarray) -> List[Tuple[float, float]]:
    """[(start, end)] of the runs where ``flag`` is true, each sample covering [t_k, t_k+1)."""
    if not len(t):
        return []
    on = np.asarray(flag, dtype=float)
    on = np.where(np.isfinite(on), on, 0.0) > 0.5
    if not on.any():
        return []
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    edges = np.diff(np.concatenate(([0], on.astype(np.int8), [0])))
    starts = np.nonzero(edges == 1)[0]
    ends = np.nonzero(edges == -1)[0]  # exclusive
    out = []
    for a, b in zip(starts, ends):
        tb = t[b] if b < len(t) else t[-1] + dt
        out.append((float(t[a]), float(tb)))
    return out


def _shade(ax, spans, label=None) -> None:
    for k, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color="tab:purple", alpha=0.10, lw=0, label=label if k == 0 else None, zorder=0)


def _mark_events(ax, events, labels: bool, span: float = 0.0) -> None:
    """Vertical lines at the scheduled events [(t, text)] (sorted); with ``labels`` the text just above
    the panel's frame at the event's time (clear of the data and the legend: the title is raised),
    raised by a line for an event within 15 % of ``span`` (s) of the previous one."""
    prev, level = None, 0
    for te, text in events:
        ax.axvline(te, color="tab:red", lw=0.9, ls="--", alpha=0.8, zorder=1)
        if labels:
            level = (level + 1) % 2 if prev is not None and span > 0 and te - prev < 0.15 * span else 0
            prev = te
            ax.annotate(text, xy=(te, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 2 + 10 * level),
                        textcoords="offset points", ha="center", va="bottom", fontsize=8, color="tab:red",
                        annotation_clip=False)


def _ref_text(ref: Optional[dict], unit: str) -> str:
    if not isinstance(ref, dict):
        return ""
    kind = ref.get("kind")
    g = lambda k: ref.get(k) if isinstance(ref.get(k), (int, float)) else 0.0  # noqa: E731
    if kind == "hold":
        return f"hold {g('offset'):.4g} {unit}"
    if kind == "step":
        return f"step {g('position'):+g} {unit} at {g('time'):g} s"
    if kind in ("cosine", "sine"):
        return f"{kind} {g('amplitude'):g} {unit}, {g('frequency'):g} Hz"
    if kind == "ramp":
        return f"ramp {g('position'):+g} {unit} at {g('rate'):g} {unit}/s"
    return str(kind or "")


def _ref_moves(ref: Optional[dict]) -> bool:
    return isinstance(ref, dict) and ref.get("kind") not in (None, "hold")


def _metrics_late_start(r: Run) -> Optional[float]:
    m = r.spec.get("metrics") if isinstance(r.spec.get("metrics"), dict) else {}
    v = m.get("late_start")
    return float(v) if isinstance(v, (int, float)) else None


def _style_axes(axs) -> None:
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)


_MICRO = {"rad": "µrad", "m": "µm"}


def _near_constant(series, unit: str):
    """(base, scale, label unit) to draw ``series`` (list of arrays, in ``unit``) readably: when they
    move by less than 2e-3 ``unit`` (a held joint), in micro-units, around ``base`` when they sit far from
    0 (a joint held at pi/2, a tip held at 0.5 m: the deviation from there); else as they are."""
    vals = np.concatenate([_finite(s) for s in series]) if series else np.empty(0)
    if not len(vals):
        return 0.0, 1.0, unit
    lo, hi = float(vals.min()), float(vals.max())
    ptp = hi - lo
    if ptp >= 2e-3:
        return 0.0, 1.0, unit
    base = 0.0
    if abs(0.5 * (lo + hi)) > 20 * max(ptp, 1e-12):
        base = float(_finite(series[0])[0]) if len(_finite(series[0])) else 0.5 * (lo + hi)
    return base, 1e6, _MICRO.get(unit, "µ" + unit)


def _law_diff_text(law_cols, fld="iref") -> Optional[str]:
    """'max |fixed - float| = ...' of ``fld`` over the samples both logged (matched by log time)."""
    by = {kind: c for c, _st, kind in law_cols}
    if "fixed" not in by or "float" not in by:
        return None
    cf, cl = by["fixed"], by["float"]
    _common, ia, ib = np.intersect1d(cf.lt, cl.lt, return_indices=True)
    if not len(ia):
        return None
    d = _finite(np.abs(cf.col(fld)[ia] - cl.col(fld)[ib]))
    if not len(d):
        return None
    return f"max |fixed - float| = {float(d.max()):.3g} A"


def _corner_text(ax, text) -> None:
    if text:
        ax.text(0.01, 0.02, text, transform=ax.transAxes, fontsize=7.5, color="0.25", ha="left", va="bottom",
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", alpha=0.85), zorder=5)


def _late_inset(ax, series, t_late: float, scale: float, unit: str, bounds=(0.50, 0.50, 0.47, 0.40),
                count=None) -> bool:
    """Inset of ``series`` [(t, y, style)] for t >= t_late (in ``unit`` after ``scale``) when the main
    panel's peak dwarfs the late values (< 20 % of it); ``count``: +-1 encoder count lines (SI)."""
    main = _peak(np.concatenate([y for _t, y, _st in series])) if series else 0.0
    late = [(t[t >= t_late], y[t >= t_late], st) for t, y, st in series]
    lp = _peak(np.concatenate([y for _t, y, _st in late])) if late else 0.0
    if main == 0 or not any(len(tt) > 10 for tt, _y, _st in late) or lp >= 0.2 * main:
        return False
    ins = ax.inset_axes(list(bounds))
    for tt, yy, st in late:
        ins.plot(tt, yy * scale, color=st["color"], lw=0.8, ls=st.get("ls", "-"))
    top = lp
    if count is not None:
        for sgn in (-1, 1):
            ins.axhline(sgn * count * scale, color="tab:red", lw=0.7, ls="--")
        top = max(lp, 1.5 * count)
        ins.text(0.99, 0.97, "±1 count", transform=ins.transAxes, fontsize=6.5, color="tab:red",
                 ha="right", va="top")
    if top > 0:
        ins.set_ylim(-1.15 * top * scale, 1.15 * top * scale)
    ins.axhline(0.0, color="0.6", lw=0.6)
    ins.set_title(f"zoom t ≥ {t_late:g} s ({unit})", fontsize=7.5)
    ins.tick_params(labelsize=6.5)
    ins.grid(True, alpha=0.3)
    return True


def _break_at_jumps(x: np.ndarray, y: np.ndarray, jumps: np.ndarray):
    """Copies of x, y with a NaN inserted before each index in ``jumps`` (a reference step)."""
    if not len(jumps):
        return x, y
    return np.insert(x.astype(float), jumps, np.nan), np.insert(y.astype(float), jumps, np.nan)


# --------------------------------------------------------------------------- Fig. 3: joint space

_URAD = 1e6  # rad -> µrad
_MRAD = 1e3


def _read_axes(r: Run, axes, plant_fields, law_fields):
    """Columns of /axisN/plant (``plant_fields``) and of /axisN/fixed and /float when logged
    (``law_fields``) for the axes N in ``axes``; UserError if no plant topic has a message."""
    topics = r.log.topics()
    wanted: Dict[str, list] = {}
    for j in axes:
        wanted[f"/axis{j}/plant"] = list(plant_fields)
        for kind in ("fixed", "float"):
            if f"/axis{j}/{kind}" in topics:
                wanted[f"/axis{j}/{kind}"] = list(law_fields)
    cols = read_columns(r.log, wanted)
    if all(len(cols[f"/axis{j}/plant"]) == 0 for j in axes):
        raise UserError(r.path, "/axis0/plant", "has no messages: nothing to plot")
    return cols


def _arm_figure(r: Run):
    joints = _axis_indices(r, "plant")
    if not joints:
        raise UserError(r.path, "/axis0/plant", "not in the log: nothing to plot (use --signals /topic.field)")
    cols = _read_axes(r, joints, ["t", "position", "velocity", "reference"], ["t", "error", "sigma", "iref"])
    axes_spec = r.spec.get("axes") if isinstance(r.spec.get("axes"), list) else []
    refs = [(axes_spec[j].get("reference") if j < len(axes_spec) and isinstance(axes_spec[j], dict) else None)
            for j in joints]
    ctrls = [(axes_spec[j].get("controller") if j < len(axes_spec) and isinstance(axes_spec[j], dict) else None)
             or {} for j in joints]
    # the joint of the phase plane: the first whose reference steps, else the first that moves
    steps = [k for k, ref in enumerate(refs) if isinstance(ref, dict) and ref.get("kind") == "step"]
    moving = [k for k, ref in enumerate(refs) if _ref_moves(ref)]
    focus = (steps or moving or [0])[0]
    late = _metrics_late_start(r)
    enc = r.lsb.get("encoder_count")
    enc = float(enc) if isinstance(enc, (int, float)) and enc > 0 else None
    n = len(joints)
    act = r.spec.get("actuator") if isinstance(r.spec.get("actuator"), dict) else {}
    lim = act.get("current_limit")

    plt = _pyplot()
    widths = [1.45 if k in moving else 1.0 for k in range(n)] + [1.55]
    fig = plt.figure(figsize=(5.0 * n + 8.0, 16.0), dpi=110)
    gs = fig.add_gridspec(4, n + 1, width_ratios=widths, hspace=0.30, wspace=0.30,
                          left=0.045, right=0.985, top=0.915, bottom=0.045)
    first = None
    for k, j in enumerate(joints):
        cp = cols[f"/axis{j}/plant"]
        cf, cl = cols.get(f"/axis{j}/fixed"), cols.get(f"/axis{j}/float")
        law_cols = [(c, st, kind) for c, st, kind in ((cf, _FIXED, "fixed"), (cl, _FLOAT, "float"))
                    if c is not None and len(c)]
        both = len(law_cols) == 2
        ax_x = fig.add_subplot(gs[0, k], sharex=first)
        first = first or ax_x
        ax_e, ax_u, ax_s = (fig.add_subplot(gs[row, k], sharex=first) for row in (1, 2, 3))
        t = cp.col("t")
        ref, pos = cp.col("reference"), cp.col("position")
        emph = k in moving
        rt = _ref_text(refs[k], "rad")
        ax_x.set_title(f"joint {j + 1} (/axis{j})" + (f": {rt}" if rt else ""),
                       fontsize=11.5 if emph else 10, fontweight="bold" if emph else "normal")

        # 1. position and reference (a held joint: its deviation from the hold value, in µrad)
        base, sc, unit = _near_constant([ref, pos], "rad")
        ax_x.plot(t, (ref - base) * sc, color="k", lw=1.0, ls=":", label="reference", zorder=3)
        ax_x.plot(t, (pos - base) * sc, color="tab:green", lw=1.5, label="position (plant)")
        ax_x.set_ylabel(("position" + (f" - {base:.6g} rad" if base else "") + f" ({unit})") if sc != 1
                        else "position (rad)", fontsize=9)
        ax_x.legend(loc="best", fontsize=7.5)

        # 2. error in µrad (the step is 0.01 rad = 10^4 µrad; the steady state is a few encoder counts)
        e = ref - pos
        sc_e, unit_e = (_URAD, "µrad") if _peak(e) < 0.05 else (_MRAD, "mrad")
        ax_e.plot(t, e * sc_e, color="tab:green", lw=1.2)
        ax_e.axhline(0.0, color="0.6", lw=0.7)
        ax_e.set_title("error e = reference - position (plant)", fontsize=9.5)
        ax_e.set_ylabel(f"error ({unit_e})", fontsize=9)
        if late is not None:
            _late_inset(ax_e, [(t, e, dict(color="tab:green"))], late, _URAD, "µrad", count=enc)

        # 3. current reference, 4. sigma: fixed and float
        for c, st, kind in law_cols:
            lab = st["label"] + (_drives(r, kind, both) if both else "")
            sty = {**st, "lw": st["lw"] * 0.8, "label": lab}
            if kind == "float":
                sty["alpha"] = 0.8
            ax_u.plot(c.col("t"), c.col("iref"), **sty)
            ax_s.plot(c.col("t"), c.col("sigma"), **sty)
        if not law_cols:
            for ax in (ax_u, ax_s):
                ax.text(0.5, 0.5, "no law topics logged", ha="center", va="center", transform=ax.transAxes)
        ax_u.set_title("current reference iref", fontsize=9.5)
        ax_u.set_ylabel("iref (A)", fontsize=9)
        if isinstance(lim, (int, float)) and law_cols and _peak(law_cols[0][0].col("iref")) >= 0.98 * lim:
            for sgn in (-1, 1):
                ax_u.axhline(sgn * lim, color="tab:red", lw=0.7, ls="--",
                             label=f"current limit ±{lim:g} A" if sgn > 0 else None)
        _corner_text(ax_u, _law_diff_text(law_cols))
        ax_s.axhline(0.0, color="0.6", lw=0.7)
        C = ctrls[k].get("C")
        ax_s.set_title("sigma = C e + de/dt" + (f", C = {C:g}/s" if isinstance(C, (int, float)) else ""),
                       fontsize=9.5)
        ax_s.set_ylabel("sigma (rad/s)", fontsize=9)
        ax_s.set_xlabel("experiment time t (s)", fontsize=9)
        if late is not None and law_cols:
            _late_inset(ax_s, [(c.col("t"), c.col("sigma"), st) for c, st, _k in law_cols], late, 1.0, "rad/s",
                        bounds=(0.50, 0.08, 0.47, 0.36) if emph else (0.50, 0.50, 0.47, 0.40))
        if law_cols:
            ax_u.legend(loc="upper right", fontsize=7.5)
            ax_s.legend(loc="upper left" if emph else "lower left", fontsize=7.5)
        for ax in (ax_x, ax_e, ax_u):
            plt.setp(ax.get_xticklabels(), visible=False)
        _style_axes((ax_x, ax_e, ax_u, ax_s))

    # phase plane of the focus joint (Fig. 3b)
    j = joints[focus]
    cp = cols[f"/axis{j}/plant"]
    t = cp.col("t")
    refc = cp.col("reference")
    e = refc - cp.col("position")
    ref = refs[focus]
    stepping = not _ref_moves(ref) or ref.get("kind") == "step"
    if stepping or len(t) < 3:
        de = -cp.col("velocity")
        de_label = "de/dt = -velocity"
    else:
        de = np.gradient(refc, t) - cp.col("velocity")
        de_label = "de/dt = dref/dt - velocity"
    jumps = np.nonzero(np.abs(np.diff(refc)) > 1e-9)[0] + 1 if stepping and len(refc) > 1 else np.empty(0, int)
    C = ctrls[focus].get("C")
    C = float(C) if isinstance(C, (int, float)) and C > 0 else None
    law = [(cols.get(f"/axis{j}/{kind}"), st) for kind, st in (("fixed", _FIXED), ("float", _FLOAT))]
    law = [(c, st) for c, st in law if c is not None and len(c)]

    def manifold(ax, fe):
        if C is None or not len(fe):
            return
        lo, hi = float(fe.min()), float(fe.max())
        span = (hi - lo) or (abs(hi) or 1.0)
        xx = np.array([lo - 0.05 * span, hi + 0.05 * span])
        ax.plot(xx, -C * xx, color="0.35", lw=0.9, ls="-.", label=f"manifold sigma = 0 (de/dt = -{C:g} e)")
        ax.set_xlim(xx[0], xx[1])

    ax_p = fig.add_subplot(gs[0:2, n])
    sc, unit = (_MRAD, "mrad") if _peak(e) >= 1e-3 else (_URAD, "µrad")
    xe, yd = _break_at_jumps(e * sc, de * sc, jumps)
    # the plant truth wide and light underneath: the law-side errors (encoder samples) run on top of it
    ax_p.plot(xe, yd, color="tab:green", lw=3.0, alpha=0.45, label="plant truth (reference - position, de/dt)")
    for c, st in law:
        _common, ia, ib = np.intersect1d(c.lt, cp.lt, return_indices=True)
        if len(ia):
            xl, yl = _break_at_jumps(c.col("error")[ia] * sc, de[ib] * sc,
                                     np.searchsorted(ib, jumps) if len(jumps) else jumps)
            ax_p.plot(xl, yl, **{**st, "lw": 0.9 if st is _FIXED else 0.8,
                                 "label": st["label"] + " error (its samples) vs plant de/dt"})
    for jk in jumps[:3]:
        x0, x1 = e[jk - 1] * sc, e[jk] * sc
        ax_p.annotate("", xy=(x1, de[jk] * sc), xytext=(x0, de[jk - 1] * sc),
                      arrowprops=dict(arrowstyle="->", color="0.45", lw=0.9, ls=":"))
        ax_p.annotate(f"reference step at t = {t[jk]:.3g} s", xy=(0.5 * (x0 + x1), 0.5 * (de[jk - 1] + de[jk]) * sc),
                      xytext=(0, 6), textcoords="offset points", ha="center", fontsize=8, color="0.35")
    fe, fd = _finite(e * sc), _finite(de * sc)
    manifold(ax_p, fe)
    if len(fd):
        dlo, dhi = float(fd.min()), float(fd.max())
        pad = 0.08 * ((dhi - dlo) or (abs(dhi) or 1.0))
        ax_p.set_ylim(dlo - pad, dhi + pad)
    ax_p.axhline(0.0, color="0.7", lw=0.6)
    ax_p.axvline(0.0, color="0.7", lw=0.6)
    ax_p.set_title(f"phase plane, joint {j + 1} (Fig. 3b)", fontsize=11.5, fontweight="bold")
    ax_p.set_xlabel(f"error e = reference - position ({unit})", fontsize=9)
    ax_p.set_ylabel(f"{de_label} ({unit}/s)", fontsize=9)
    ax_p.legend(loc="lower left" if len(jumps) else "best", fontsize=7.5)

    # the same after metrics.late_start: once settled, the loop hunts over a few encoder counts
    ax_z = fig.add_subplot(gs[2:4, n])
    if late is not None and len(t) and t[-1] > late and (t >= late).sum() > 10:
        m = t >= late
        ax_z.plot(e[m] * _URAD, de[m] * _URAD, ".", color="tab:green", ms=4, alpha=0.6,
                  label="plant truth (one dot per tick)")
        ax_z.plot(e[m] * _URAD, de[m] * _URAD, color="tab:green", lw=0.3, alpha=0.35)
        fe = _finite(e[m])
        lo, hi = (float(fe.min()), float(fe.max())) if len(fe) else (0.0, 0.0)
        if enc is not None:
            for sgn in (-1, 1):
                ax_z.axvline(sgn * enc * _URAD, color="tab:red", lw=0.8, ls="--",
                             label="±1 encoder count" if sgn > 0 else None)
            lo, hi = min(lo, -1.4 * enc), max(hi, 1.4 * enc)
        manifold(ax_z, np.array([lo, hi]) * _URAD)
        if hi > lo:
            pad = 0.06 * (hi - lo)
            ax_z.set_xlim((lo - pad) * _URAD, (hi + pad) * _URAD)
        fd = _finite(de[m])
        if len(fd):
            dlo, dhi = float(fd.min()), float(fd.max())
            pad = 0.08 * ((dhi - dlo) or (abs(dhi) or 1e-6))
            ax_z.set_ylim((dlo - pad) * _URAD, (dhi + pad) * _URAD)
        ax_z.axhline(0.0, color="0.7", lw=0.6)
        ax_z.axvline(0.0, color="0.7", lw=0.6)
        ax_z.set_title(f"phase plane zoomed on t ≥ {late:g} s (metrics.late_start), joint {j + 1}", fontsize=10.5)
        ax_z.set_xlabel("error e (µrad)", fontsize=9)
        ax_z.set_ylabel(f"{de_label} (µrad/s)", fontsize=9)
        ax_z.legend(loc="upper right", fontsize=7.5)
    else:
        ax_z.text(0.5, 0.5, "the run ends before metrics.late_start:\nno settled window to zoom on",
                  ha="center", va="center", transform=ax_z.transAxes, fontsize=9, color="0.4")
        ax_z.set_axis_off()
    _style_axes((ax_p, ax_z))
    return fig


# --------------------------------------------------------------------------- Fig. 4: work space

_DIR = ("x", "y")


def _wall_of(plant: dict, i: int) -> Optional[dict]:
    for w in plant.get("walls") or []:
        if isinstance(w, dict) and w.get("direction") == _DIR[i]:
            return w
    return None


def _wall_position(w: dict, t: np.ndarray) -> np.ndarray:
    rate = float(w.get("rate") or 0.0)
    z = float(w.get("position") or 0.0) + rate * t
    for ts, zs in sorted(w.get("steps") or []):
        z = np.where(t >= ts, zs + rate * t, z)
    return z


def _ws_events(plant: dict) -> List[Tuple[float, str]]:
    ev = []
    for mc in plant.get("mass_changes") or []:
        if isinstance(mc, dict) and isinstance(mc.get("time"), (int, float)):
            ev.append((float(mc["time"]), f"link {int(mc.get('link', 0)) + 1} mass → {mc.get('mass'):g} kg"))
    for w in plant.get("walls") or []:
        if not isinstance(w, dict):
            continue
        for ts, zs in w.get("steps") or []:
            ev.append((float(ts), f"{w.get('direction', '?')} wall → {zs:g} m"))
    return sorted(ev)


def _ws_figure(r: Run):
    topics = r.log.topics()
    spec = r.spec
    ws = spec.get("workspace") if isinstance(spec.get("workspace"), dict) else {}
    dirs = ws.get("directions") if isinstance(ws.get("directions"), list) else []
    plant = spec.get("plant") if isinstance(spec.get("plant"), dict) else {}
    idx = [i for i in (0, 1) if f"/axis{i}/plant" in topics]
    if not idx:
        raise UserError(r.path, "/axis0/plant", "not in the log: nothing to plot (use --signals /topic.field)")
    cols = _read_axes(r, idx, ["t", "position", "reference", "force"], ["t", "iref", "sigma", "branch"])
    events = _ws_events(plant)
    t_end = max((float(np.nanmax(cols[f"/axis{i}/plant"].col("t"))) for i in idx
                 if len(cols[f"/axis{i}/plant"])), default=0.0)
    events = [(te, text) for te, text in events if te <= t_end]
    stagger = any(b[0] - a[0] < 0.15 * t_end for a, b in zip(events, events[1:]))  # see _mark_events
    ctrl = ws.get("controller") if isinstance(ws.get("controller"), dict) else {}
    act = spec.get("actuator") if isinstance(spec.get("actuator"), dict) else {}
    lim = act.get("current_limit")

    plt = _pyplot()
    fig, axs = plt.subplots(4, len(idx), figsize=(8.6 * len(idx), 16.0), dpi=110, sharex=True, squeeze=False,
                            gridspec_kw=dict(hspace=0.26, wspace=0.24, left=0.06, right=0.95, top=0.915,
                                             bottom=0.045))
    for col, i in enumerate(idx):
        d = dirs[i] if i < len(dirs) and isinstance(dirs[i], dict) else {}
        mode = d.get("mode", "?")
        ax_x, ax_f, ax_u, ax_s = axs[:, col]
        cp = cols[f"/axis{i}/plant"]
        cf, cl = cols.get(f"/axis{i}/fixed"), cols.get(f"/axis{i}/float")
        t = cp.col("t")
        # the branch of the law that drives the plant (the firmware unless --controller float)
        srcs = [(c, kind) for c, kind in ((cf, "fixed"), (cl, "float")) if c is not None and len(c)]
        if r.meta.get("controller") == "float":
            srcs.reverse()
        branch_src, branch_kind = srcs[0] if srcs else (None, "fixed")
        spans = _intervals(branch_src.col("t"), branch_src.col("branch")) if branch_src is not None else []
        name = _DIR[i]

        # 1. tip position, its reference, the wall
        rt = _ref_text(d.get("reference"), "m") if mode != "force" else ""
        ax_x.set_title(f"direction {name} (/axis{i}): {mode}" + (f", reference {rt}" if rt else ""),
                       fontsize=11.5, fontweight="bold", pad=(26 if stagger else 16) if events else 6)
        pos, ref = cp.col("position"), cp.col("reference")
        wall = _wall_of(plant, i)
        wz = _wall_position(wall, t) if wall is not None and len(t) else None
        shown = [ref, pos] if mode != "force" else [pos]
        base, sc, unit = _near_constant(shown + ([wz] if wz is not None else []), "m")
        if mode != "force":
            ax_x.plot(t, (ref - base) * sc, color="k", lw=1.0, ls=":", label=f"reference {name}_ref", zorder=3)
        ax_x.plot(t, (pos - base) * sc, color="tab:green", lw=1.5, label=f"tip {name} (plant)")
        if wz is not None:
            side = wall.get("side")
            where = ("a ceiling: the tip stays below it" if side == 1 else "a floor: the tip stays above it") \
                if name == "y" else ("the tip stays left of it" if side == 1 else "the tip stays right of it")
            ax_x.plot(t, (wz - base) * sc, color="0.35", lw=2.2, alpha=0.6, label=f"wall ({where})")
        _shade(ax_x, spans, f"force branch active ({branch_kind}.branch = 1)")
        ax_x.set_ylabel((f"tip {name}" + (f" - {base:.6g} m" if base else "") + f" ({unit})") if sc != 1
                        else f"tip position {name} (m)", fontsize=9)

        # 2. contact force pushing the tip out of the wall, and its reference
        s = d.get("wall") or (wall.get("side") if wall is not None else 0) or 0
        fw = cp.col("force")
        if s:
            ax_f.plot(t, -s * fw, color="tab:green", lw=1.5,
                      label=f"contact force F = {'-' if s > 0 else ''}F{name} (world force on the tip, "
                            f"out of the wall)")
        else:
            ax_f.plot(t, fw, color="tab:green", lw=1.5, label=f"world force F{name} on the tip (no wall)")
        fref = d.get("force")
        if mode in ("force", "compliance") and isinstance(fref, (int, float)) and fref:
            ax_f.axhline(float(fref), color="k", lw=1.0, ls=":", label=f"force reference {fref:g} N")
        if mode == "impedance":
            D = d.get("stiffness")
            if isinstance(D, (int, float)) and D:
                target = (-s if s else 1.0) * D * (pos - ref)
                ax_f.plot(t, target, color="k", lw=1.0, ls=":",
                          label=f"target spring {'-' if s > 0 else ''}D ({name} - {name}_ref), D = {D:g} N/m")
        _shade(ax_f, spans)
        ax_f.set_title("contact force", fontsize=10)
        ax_f.set_ylabel("force (N)", fontsize=9)

        # 3. joint current: fixed and float
        law_cols = [(c, st, kind) for c, st, kind in ((cf, _FIXED, "fixed"), (cl, _FLOAT, "float"))
                    if c is not None and len(c)]
        both = len(law_cols) == 2
        for c, st, kind in law_cols:
            sty = {**st, "lw": st["lw"] * 0.7, "label": st["label"] + (_drives(r, kind, both) if both else "")}
            if kind == "float":
                sty["alpha"] = 0.8
            ax_u.plot(c.col("t"), c.col("iref"), **sty)
        if not law_cols:
            ax_u.text(0.5, 0.5, "no law topics logged", ha="center", va="center", transform=ax_u.transAxes)
        if isinstance(lim, (int, float)) and law_cols and _peak(law_cols[0][0].col("iref")) >= 0.98 * lim:
            for sgn in (-1, 1):
                ax_u.axhline(sgn * lim, color="tab:red", lw=0.7, ls="--",
                             label=f"current limit ±{lim:g} A" if sgn > 0 else None)
        _shade(ax_u, spans)
        _corner_text(ax_u, _law_diff_text(law_cols))
        ax_u.set_title(f"joint {i + 1} current reference iref (/axis{i})", fontsize=10)
        ax_u.set_ylabel(f"joint {i + 1} iref (A)", fontsize=9)

        # 4. sigma of the firmware: m/s on the tracking branch, N on the force branch
        ax_s.axhline(0.0, color="0.6", lw=0.7)
        handles = []
        if cf is not None and len(cf):
            tf, sg, br = cf.col("t"), cf.col("sigma"), cf.col("branch")
            on = np.where(np.isfinite(br), br, 0) > 0.5
            sp = np.where(~on, sg, np.nan)
            sf = np.where(on, sg, np.nan)
            Cd = ctrl.get("C")
            Ci = Cd[i] if isinstance(Cd, list) and i < len(Cd) else None
            lab_p = "tracking branch: sigma = C e + de/dt" + (f", C = {Ci:g}/s" if isinstance(Ci, (int, float)) else "")
            if mode == "impedance":
                lab_p = "impedance: sigma = C e + de/dt + F/K"
            lab_f = "force branch: sigma = F_ref - F"
            ax_pos, ax_frc = (ax_s, None) if not on.any() else (None, ax_s) if on.all() else (ax_s, ax_s.twinx())
            if ax_pos is not None:
                twin = ax_frc is not None
                handles += ax_pos.plot(tf, sp, color="tab:blue", lw=1.1, label=lab_p + (" (m/s, left)" if twin else ""))
                ax_pos.set_ylabel("sigma, tracking branch (m/s)" if twin else "sigma (m/s)", fontsize=9,
                                  color="tab:blue" if twin else "k")
                if twin:
                    ax_pos.tick_params(axis="y", labelcolor="tab:blue")
            if ax_frc is not None:
                twin = ax_pos is not None
                handles += ax_frc.plot(tf, sf, color="tab:brown", lw=1.1, label=lab_f + (" (N, right)" if twin else ""))
                ax_frc.set_ylabel("sigma, force branch (N)" if twin else "sigma (N)", fontsize=9,
                                  color="tab:brown" if twin else "k")
                if twin:
                    ax_frc.tick_params(axis="y", labelcolor="tab:brown", labelsize=8)
                    # both zero lines at mid-height: symmetric limits on each axis
                    for a, v in ((ax_pos, sp), (ax_frc, sf)):
                        pk = _peak(v)
                        if pk > 0:
                            a.set_ylim(-1.1 * pk, 1.1 * pk)
        else:
            ax_s.text(0.5, 0.5, f"no /axis{i}/fixed topic", ha="center", va="center", transform=ax_s.transAxes)
        _shade(ax_s, spans)
        ax_s.set_title(f"sigma of the firmware law (/axis{i}/fixed.sigma)", fontsize=10)
        ax_s.set_xlabel("experiment time t (s)", fontsize=9)
        if handles:
            ax_s.legend(handles=handles, loc="upper right" if len(handles) > 1 else "best", fontsize=7.5)

        for k, ax in enumerate((ax_x, ax_f, ax_u, ax_s)):
            _mark_events(ax, events, labels=(k == 0), span=t_end)
        for ax in (ax_x, ax_f, ax_u):
            ax.legend(loc="best", fontsize=7.5)
        _style_axes((ax_x, ax_f, ax_u, ax_s))
    return fig


def _signals_figure(r: Run, names: List[str]):
    parsed = [parse_signal(s) for s in names]
    topics = r.log.topics()
    missing = []
    for topic, fld in parsed:
        first = r.first(topic) if topic in topics else None
        if first is None or not isinstance(first.get(fld), (int, float)):
            missing.append(f"{topic}.{fld}")
    if missing:
        existing = available_signals(r)
        raise UserError(r.path, "--signals", f"no such signal in the log: {', '.join(missing)}; "
                        f"signals that exist: {', '.join(existing) or '(none)'} (and the fields of the "
                        f"other topics, as /topic.field)")
    wanted = {}
    for topic, fld in parsed:
        flds = wanted.setdefault(topic, ["t"] if isinstance((r.first(topic) or {}).get("t"), (int, float)) else [])
        if fld not in flds:
            flds.append(fld)
    cols = read_columns(r.log, wanted)
    n = len(parsed)
    plt = _pyplot()
    fig, axs = plt.subplots(n, 1, figsize=(12, max(3.0, 2.4 * n + 1.0)), dpi=110, sharex=True, squeeze=False)
    for ax, (topic, fld) in zip(axs[:, 0], parsed):
        c = cols[topic]
        t = c.time_s(r.t0_ns)
        flag = isinstance((c.first or {}).get(fld), bool)  # a flag: 0/1 steps
        ax.plot(t, c.col(fld), lw=1.3, label=f"{topic}.{fld}", drawstyle="steps-post" if flag else "default")
        if flag:
            ax.set_yticks([0, 1], ["false", "true"])
        ax.set_ylabel(_label(topic, fld, is_workspace(r.meta)))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axs[-1, 0].set_xlabel("experiment time t (s)")
    return fig


def plot_run(run, out_png, signals: Optional[Iterable[str]] = None) -> pathlib.Path:
    """Write a PNG of ``run`` (run directory or ``run.mcap``) to ``out_png``; returns its path.

    ``signals``: ``/topic.field`` paths (one panel each); default: the panels of the run's kind
    (:func:`layout_of`: Fig. 1 single axis, Fig. 3 joint-space arm, Fig. 4 work space), named in
    the PNG's ``smctl.layout`` text chunk. Raises :class:`UserError` for an unreadable run or an
    unknown signal.
    """
    r = run if isinstance(run, Run) else load_run(run)
    names = _split_signals(signals)
    layout = "signals" if names else layout_of(r)
    figure = {"signals": lambda: _signals_figure(r, names), "fig1": lambda: _default_figure(r),
              "fig3": lambda: _arm_figure(r), "fig4": lambda: _ws_figure(r)}[layout]
    fig = figure()
    try:
        desc = r.spec.get("description")
        if layout not in ("fig3", "fig4"):
            fig.suptitle(_title(r, layout), fontsize=12)
        if layout in ("fig3", "fig4"):  # margins set by their grids (twin axes and insets defeat tight_layout)
            fig.suptitle(_title(r, layout), fontsize=14, y=0.985)
            if desc:
                fig.text(0.5, 0.955, str(desc), ha="center", fontsize=10, color="0.35")
        elif desc and not names:
            fig.text(0.5, 0.945, str(desc), ha="center", fontsize=9, color="0.35")
            fig.tight_layout(rect=(0, 0, 1, 0.95))
        else:
            fig.tight_layout(rect=(0, 0, 1, 0.96))
        out = pathlib.Path(out_png)
        if out.parent and not out.parent.exists():
            raise UserError(out, None, "the output directory does not exist")
        try:
            fig.savefig(out, format="png", metadata={"Software": "smctl plot", "smctl.layout": layout})
        except OSError as exc:
            raise UserError(out, None, f"cannot write the PNG: {exc}") from None
    finally:
        _pyplot().close(fig)
    return out


def register(app) -> None:
    """Add ``smctl plot`` to the Typer ``app``."""
    import typer
    from rich.console import Console

    @app.command()
    def plot(
        run: pathlib.Path = typer.Argument(..., metavar="RUN", help="run directory or its run.mcap"),
        signals: Optional[List[str]] = typer.Option(None, "--signals", help="/topic.field to plot against time, one panel each (repeat, or comma-separated); default: the Fig. 1, Fig. 3 (arm joints) or Fig. 4 (work space) panels, by the run's metadata"),
        output: Optional[pathlib.Path] = typer.Option(None, "-o", "--output", help="PNG file (default <run dir>/plot.png)"),
    ):
        """Plot a run: position, sigma, control current and phase plane (Fig. 1 style; per joint for an arm,
        Fig. 3; per work-space direction with force and branch for a work-space run, Fig. 4), or chosen signals."""
        err = Console(stderr=True)
        try:
            r = load_run(run)
            for w in r.warnings():
                err.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)
            out = plot_run(r, output if output is not None else default_output(run), signals)
        except UserError as exc:
            err.print(f"error: {exc}", markup=False, highlight=False, soft_wrap=True)
            raise typer.Exit(2)
        Console().print(f"wrote {out}", markup=False, highlight=False, soft_wrap=True)
