"""The Fig. 1 figure of `smctl plot` (a single-axis run): position, sigma, current, phase plane."""

from __future__ import annotations

import numpy as np

from smctl.analysis.plot._common import FIXED, FLOAT, drives, pyplot
from smctl.analysis.run import Run, read_columns
from smctl.errors import UserError
from smctl.runlog.contract import axis_topic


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


def figure(r: Run):
    topics = r.log.topics()
    plant, fixed, flt = axis_topic(0, "plant"), axis_topic(0, "fixed"), axis_topic(0, "float")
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
    law_cols = [(c, st) for c, st in ((cf, FIXED), (cl, FLOAT)) if c is not None and len(c)]

    plt = pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(13, 8.5), dpi=110)
    (ax_x, ax_s), (ax_u, ax_p) = axs
    t = cp.col("t")

    ax_x.plot(t, cp.col("reference"), color="k", lw=1.0, ls=":", label="reference")
    ax_x.plot(t, cp.col("position"), color="tab:green", lw=1.6, label="position x1 (plant)")
    ax_x.set_title("position")
    ax_x.set_ylabel("position (rad)")

    kinds = {id(cf): "fixed", id(cl): "float"}
    for c, st in law_cols:
        lab = st["label"] + drives(r, kinds[id(c)], len(law_cols) == 2)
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
