"""The Fig. 4 figure of `smctl plot` (a work-space run): one column per direction with the tip,
the contact force, the joint current and sigma, the force branch shaded, events marked."""

from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np

from smctl.analysis.plot._common import (
    FIXED,
    FLOAT,
    corner_text,
    drives,
    law_diff_text,
    near_constant,
    peak,
    pyplot,
    read_axes,
    ref_text,
    style_axes,
)
from smctl.analysis.run import Run
from smctl.errors import UserError
from smctl.runlog.contract import axis_topic


_DIR = ("x", "y")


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


def figure(r: Run):
    topics = r.log.topics()
    spec = r.spec
    ws = spec.get("workspace") if isinstance(spec.get("workspace"), dict) else {}
    dirs = ws.get("directions") if isinstance(ws.get("directions"), list) else []
    plant = spec.get("plant") if isinstance(spec.get("plant"), dict) else {}
    idx = [i for i in (0, 1) if axis_topic(i, "plant") in topics]
    if not idx:
        raise UserError(r.path, axis_topic(0, "plant"), "not in the log: nothing to plot (use --signals /topic.field)")
    cols = read_axes(r, idx, ["t", "position", "reference", "force"], ["t", "iref", "sigma", "branch"])
    events = _ws_events(plant)
    t_end = max((float(np.nanmax(cols[axis_topic(i, "plant")].col("t"))) for i in idx
                 if len(cols[axis_topic(i, "plant")])), default=0.0)
    events = [(te, text) for te, text in events if te <= t_end]
    stagger = any(b[0] - a[0] < 0.15 * t_end for a, b in zip(events, events[1:]))  # see _mark_events
    ctrl = ws.get("controller") if isinstance(ws.get("controller"), dict) else {}
    act = spec.get("actuator") if isinstance(spec.get("actuator"), dict) else {}
    lim = act.get("current_limit")

    plt = pyplot()
    fig, axs = plt.subplots(4, len(idx), figsize=(8.6 * len(idx), 16.0), dpi=110, sharex=True, squeeze=False,
                            gridspec_kw=dict(hspace=0.26, wspace=0.24, left=0.06, right=0.95, top=0.915,
                                             bottom=0.045))
    for col, i in enumerate(idx):
        d = dirs[i] if i < len(dirs) and isinstance(dirs[i], dict) else {}
        mode = d.get("mode", "?")
        ax_x, ax_f, ax_u, ax_s = axs[:, col]
        cp = cols[axis_topic(i, "plant")]
        cf, cl = cols.get(axis_topic(i, "fixed")), cols.get(axis_topic(i, "float"))
        t = cp.col("t")
        # the branch of the law that drives the plant (the firmware unless --controller float)
        srcs = [(c, kind) for c, kind in ((cf, "fixed"), (cl, "float")) if c is not None and len(c)]
        if r.meta.get("controller") == "float":
            srcs.reverse()
        branch_src, branch_kind = srcs[0] if srcs else (None, "fixed")
        spans = _intervals(branch_src.col("t"), branch_src.col("branch")) if branch_src is not None else []
        name = _DIR[i]

        # 1. tip position, its reference, the wall
        rt = ref_text(d.get("reference"), "m") if mode != "force" else ""
        ax_x.set_title(f"direction {name} (/axis{i}): {mode}" + (f", reference {rt}" if rt else ""),
                       fontsize=11.5, fontweight="bold", pad=(26 if stagger else 16) if events else 6)
        pos, ref = cp.col("position"), cp.col("reference")
        wall = _wall_of(plant, i)
        wz = _wall_position(wall, t) if wall is not None and len(t) else None
        shown = [ref, pos] if mode != "force" else [pos]
        base, sc, unit = near_constant(shown + ([wz] if wz is not None else []), "m")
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
        law_cols = [(c, st, kind) for c, st, kind in ((cf, FIXED, "fixed"), (cl, FLOAT, "float"))
                    if c is not None and len(c)]
        both = len(law_cols) == 2
        for c, st, kind in law_cols:
            sty = {**st, "lw": st["lw"] * 0.7, "label": st["label"] + (drives(r, kind, both) if both else "")}
            if kind == "float":
                sty["alpha"] = 0.8
            ax_u.plot(c.col("t"), c.col("iref"), **sty)
        if not law_cols:
            ax_u.text(0.5, 0.5, "no law topics logged", ha="center", va="center", transform=ax_u.transAxes)
        if isinstance(lim, (int, float)) and law_cols and peak(law_cols[0][0].col("iref")) >= 0.98 * lim:
            for sgn in (-1, 1):
                ax_u.axhline(sgn * lim, color="tab:red", lw=0.7, ls="--",
                             label=f"current limit ±{lim:g} A" if sgn > 0 else None)
        _shade(ax_u, spans)
        corner_text(ax_u, law_diff_text(law_cols))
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
                        pk = peak(v)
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
        style_axes((ax_x, ax_f, ax_u, ax_s))
    return fig
