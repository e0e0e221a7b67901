"""The Fig. 3 figure of `smctl plot` (a joint-space arm run): one column per joint and the phase
plane of the joint whose reference steps."""

from __future__ import annotations

from typing import List, Optional

import numpy as np

from smctl.analysis.plot._common import (
    FIXED,
    FLOAT,
    corner_text,
    drives,
    finite,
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
from smctl.runlog.contract import AXIS_TOPIC, axis_topic


_URAD = 1e6  # rad -> µrad
_MRAD = 1e3


def _axis_indices(r: Run, kind: str = "plant") -> List[int]:
    """Sorted N of the ``/axisN/<kind>`` topics in the log."""
    out = []
    for t in r.log.topics():
        m = AXIS_TOPIC.match(t)
        if m and m.group(2) == kind:
            out.append(int(m.group(1)))
    return sorted(out)


def _ref_moves(ref: Optional[dict]) -> bool:
    return isinstance(ref, dict) and ref.get("kind") not in (None, "hold")


def _metrics_late_start(r: Run) -> Optional[float]:
    m = r.spec.get("metrics") if isinstance(r.spec.get("metrics"), dict) else {}
    v = m.get("late_start")
    return float(v) if isinstance(v, (int, float)) else None


def _late_inset(ax, series, t_late: float, scale: float, unit: str, bounds=(0.50, 0.50, 0.47, 0.40),
                count=None) -> bool:
    """Inset of ``series`` [(t, y, style)] for t >= t_late (in ``unit`` after ``scale``) when the main
    panel's peak dwarfs the late values (< 20 % of it); ``count``: +-1 encoder count lines (SI)."""
    main = peak(np.concatenate([y for _t, y, _st in series])) if series else 0.0
    late = [(t[t >= t_late], y[t >= t_late], st) for t, y, st in series]
    lp = peak(np.concatenate([y for _t, y, _st in late])) if late else 0.0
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


def figure(r: Run):
    joints = _axis_indices(r, "plant")
    if not joints:
        raise UserError(r.path, axis_topic(0, "plant"), "not in the log: nothing to plot (use --signals /topic.field)")
    cols = read_axes(r, joints, ["t", "position", "velocity", "reference"], ["t", "error", "sigma", "iref"])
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

    plt = pyplot()
    widths = [1.45 if k in moving else 1.0 for k in range(n)] + [1.55]
    fig = plt.figure(figsize=(5.0 * n + 8.0, 16.0), dpi=110)
    gs = fig.add_gridspec(4, n + 1, width_ratios=widths, hspace=0.30, wspace=0.30,
                          left=0.045, right=0.985, top=0.915, bottom=0.045)
    first = None
    for k, j in enumerate(joints):
        cp = cols[axis_topic(j, "plant")]
        cf, cl = cols.get(axis_topic(j, "fixed")), cols.get(axis_topic(j, "float"))
        law_cols = [(c, st, kind) for c, st, kind in ((cf, FIXED, "fixed"), (cl, FLOAT, "float"))
                    if c is not None and len(c)]
        both = len(law_cols) == 2
        ax_x = fig.add_subplot(gs[0, k], sharex=first)
        first = first or ax_x
        ax_e, ax_u, ax_s = (fig.add_subplot(gs[row, k], sharex=first) for row in (1, 2, 3))
        t = cp.col("t")
        ref, pos = cp.col("reference"), cp.col("position")
        emph = k in moving
        rt = ref_text(refs[k], "rad")
        ax_x.set_title(f"joint {j + 1} (/axis{j})" + (f": {rt}" if rt else ""),
                       fontsize=11.5 if emph else 10, fontweight="bold" if emph else "normal")

        # 1. position and reference (a held joint: its deviation from the hold value, in µrad)
        base, sc, unit = near_constant([ref, pos], "rad")
        ax_x.plot(t, (ref - base) * sc, color="k", lw=1.0, ls=":", label="reference", zorder=3)
        ax_x.plot(t, (pos - base) * sc, color="tab:green", lw=1.5, label="position (plant)")
        ax_x.set_ylabel(("position" + (f" - {base:.6g} rad" if base else "") + f" ({unit})") if sc != 1
                        else "position (rad)", fontsize=9)
        ax_x.legend(loc="best", fontsize=7.5)

        # 2. error in µrad (the step is 0.01 rad = 10^4 µrad; the steady state is a few encoder counts)
        e = ref - pos
        sc_e, unit_e = (_URAD, "µrad") if peak(e) < 0.05 else (_MRAD, "mrad")
        ax_e.plot(t, e * sc_e, color="tab:green", lw=1.2)
        ax_e.axhline(0.0, color="0.6", lw=0.7)
        ax_e.set_title("error e = reference - position (plant)", fontsize=9.5)
        ax_e.set_ylabel(f"error ({unit_e})", fontsize=9)
        if late is not None:
            _late_inset(ax_e, [(t, e, dict(color="tab:green"))], late, _URAD, "µrad", count=enc)

        # 3. current reference, 4. sigma: fixed and float
        for c, st, kind in law_cols:
            lab = st["label"] + (drives(r, kind, both) if both else "")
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
        if isinstance(lim, (int, float)) and law_cols and peak(law_cols[0][0].col("iref")) >= 0.98 * lim:
            for sgn in (-1, 1):
                ax_u.axhline(sgn * lim, color="tab:red", lw=0.7, ls="--",
                             label=f"current limit ±{lim:g} A" if sgn > 0 else None)
        corner_text(ax_u, law_diff_text(law_cols))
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
        style_axes((ax_x, ax_e, ax_u, ax_s))

    # phase plane of the focus joint (Fig. 3b)
    j = joints[focus]
    cp = cols[axis_topic(j, "plant")]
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
    law = [(cols.get(axis_topic(j, kind)), st) for kind, st in (("fixed", FIXED), ("float", FLOAT))]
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
    sc, unit = (_MRAD, "mrad") if peak(e) >= 1e-3 else (_URAD, "µrad")
    xe, yd = _break_at_jumps(e * sc, de * sc, jumps)
    # the plant truth wide and light underneath: the law-side errors (encoder samples) run on top of it
    ax_p.plot(xe, yd, color="tab:green", lw=3.0, alpha=0.45, label="plant truth (reference - position, de/dt)")
    for c, st in law:
        _common, ia, ib = np.intersect1d(c.lt, cp.lt, return_indices=True)
        if len(ia):
            xl, yl = _break_at_jumps(c.col("error")[ia] * sc, de[ib] * sc,
                                     np.searchsorted(ib, jumps) if len(jumps) else jumps)
            ax_p.plot(xl, yl, **{**st, "lw": 0.9 if st is FIXED else 0.8,
                                 "label": st["label"] + " error (its samples) vs plant de/dt"})
    for jk in jumps[:3]:
        x0, x1 = e[jk - 1] * sc, e[jk] * sc
        ax_p.annotate("", xy=(x1, de[jk] * sc), xytext=(x0, de[jk - 1] * sc),
                      arrowprops=dict(arrowstyle="->", color="0.45", lw=0.9, ls=":"))
        ax_p.annotate(f"reference step at t = {t[jk]:.3g} s", xy=(0.5 * (x0 + x1), 0.5 * (de[jk - 1] + de[jk]) * sc),
                      xytext=(0, 6), textcoords="offset points", ha="center", fontsize=8, color="0.35")
    fe, fd = finite(e * sc), finite(de * sc)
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
        fe = finite(e[m])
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
        fd = finite(de[m])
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
    style_axes((ax_p, ax_z))
    return fig
