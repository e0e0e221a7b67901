"""Sweep plots (matplotlib, Agg, no pyplot): Fig. 2-style overlays and metric histograms.

* ``phase.png``: the phase plane of every point overlaid, error ``e = x1ref - x1`` against its
  derivative ``de/dt = -x2`` (the reference is a step), with each point's manifold
  ``de/dt = -C e`` dashed (Fig. 2a/2b).
* ``time.png``: ``v = sigma^2/2`` (log scale), ``sigma`` and the error ``e`` against time
  (Fig. 2c/2d); the Lyapunov window's end is marked when it is not the end of the run.
* ``histogram.png``: one histogram per listed metric over the points (Monte-Carlo sweeps).
"""

from __future__ import annotations

import io
import math
import pathlib
import zlib


def _figure(w, h):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=100)
    FigureCanvasAgg(fig)
    return fig


LEGEND_MAX = 8  # more points than this: colour by the first varying value, with a colour bar


_BOOKKEEPING = ("metrics.", "assertions.", "log.")  # derived windows and limits: not worth a label


def _varying(sweep, rows):
    cols = [c for c in sweep.columns if len({repr(r.get(c)) for r in rows}) > 1]
    return [c for c in cols if not c.startswith(_BOOKKEEPING)] or cols or sweep.columns


def _labels(sweep, rows):
    """Per point, the swept values that differ between points."""
    varying = _varying(sweep, rows)

    def f(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    return {r["index"]: ", ".join(f"{c} = {f(r.get(c))}" for c in varying) for r in rows}


OVERLAY_JOBS = 4  # phase.png, and time.png's three panels


def overlay_jobs(sweep, rows, traces):
    """The overlay figures as (render function, args) jobs; :func:`combine` turns their results
    into {file name: PNG bytes}. Arguments and results are plain data, so the jobs can run in worker
    processes, in parallel, on any machine: phase.png is one job, time.png three (one per panel,
    stacked by :func:`combine`), which balances them across workers."""
    labels = _labels(sweep, rows)
    by_index = {p.index: p for p in sweep.points}
    indices = sorted(traces)
    colour_by = None
    if len(indices) > LEGEND_MAX:
        rows_by = {r["index"]: r for r in rows}
        col = _varying(sweep, rows)[0]
        vals = [rows_by[i].get(col) for i in indices]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            col, vals = "point", list(range(len(indices)))
        colour_by = {"label": col, "values": vals}
    c_of = {}
    for i in indices:
        c = by_index[i].data.get("controller", {}).get("C")
        if isinstance(c, (int, float)) and not isinstance(c, bool):
            c_of[i] = c
    lw = sweep.spec.lyapunov
    payload = {
        "title": f"{sweep.name}: {sweep.spec.description}" if sweep.spec.description else sweep.name,
        "indices": indices,
        "labels": [labels[i] for i in indices],
        "colour_by": colour_by,
        "traces": [traces[i] for i in indices],
        "C": [c_of.get(i) for i in indices],
        "window_end": lw.end if sweep.needs_v else None,
    }
    return [(render_phase, (payload,))] + [(render_time_panel, (payload, k)) for k in range(3)]


def _colours(payload):
    """(colour per point, colour bar (mappable, label) or None)."""
    n = len(payload["indices"])
    cb = payload["colour_by"]
    if cb is None:
        return [f"C{k % 10}" for k in range(n)], None
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    vals = cb["values"]
    lo, hi = min(vals), max(vals)
    norm = Normalize(lo, hi if hi > lo else lo + 1)
    cmap = colormaps["viridis"]
    return [cmap(norm(v)) for v in vals], (ScalarMappable(norm=norm, cmap=cmap), cb["label"])


def _finish(fig, axes, cbar, legend_ax=0, loc="best"):
    if cbar is None:
        axes[legend_ax].legend(fontsize=8, loc=loc)
    else:
        fig.colorbar(cbar[0], ax=axes, label=cbar[1], fraction=0.04, pad=0.02)


def _png(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", pil_kwargs={"compress_level": 1})  # fast zlib: ~10 % cheaper figure, ~13 % larger file
    return buf.getvalue()


def render_phase(payload):
    """phase.png: e against de/dt for every point, with the manifolds de/dt = -C e; (name, PNG bytes)."""
    colors, cbar = _colours(payload)
    traces = payload["traces"]
    fig = _figure(7.5, 6.0)
    ax = fig.add_subplot(1, 1, 1)
    for tr, col, lab in zip(traces, colors, payload["labels"]):
        ax.plot(tr["e"], tr["de"], lw=1.2, color=col, label=lab)
    emax = max(max(abs(x) for x in tr["e"]) for tr in traces) or 1.0
    drawn = set()
    for c, col in zip(payload["C"], colors):
        if c is not None and c not in drawn:
            drawn.add(c)
            ax.plot([0.0, emax], [0.0, -c * emax], ls="--", lw=0.8, color=col, alpha=0.6)
    ax.set_xlabel("error e = x1ref - x1 (rad)")
    ax.set_ylabel("de/dt = -x2 (rad/s)")
    ax.set_title(payload["title"] + "\nphase plane (dashed: manifold de/dt = -C e)", fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.13, right=0.97 if cbar is None else 0.88, bottom=0.1, top=0.9)
    _finish(fig, [ax], cbar)
    return "phase.png", _png(fig)


# time.png: three panels drawn as separate figures of the same width and left/right margins, then
# stacked. Heights in inches; the top one carries the title, the bottom one the time axis.
_PANEL_H = (3.1, 2.45, 2.85)
_PANEL_TOP = (0.55, 0.1, 0.1)
_PANEL_BOTTOM = (0.12, 0.12, 0.5)


def render_time_panel(payload, k):
    """Panel ``k`` of time.png (0: v = sigma^2/2 on a log scale, 1: sigma, 2: the error e) for
    every point; returns ("time.png", k, zlib-compressed RGBA bytes, shape)."""
    import numpy as np

    colors, cbar = _colours(payload)
    h = _PANEL_H[k]
    fig = _figure(7.5, h)
    ax = fig.add_subplot(1, 1, 1)
    traces = payload["traces"]
    for tr, col, lab in zip(traces, colors, payload["labels"]):
        if k == 0:
            ax.plot(tr["t"], [0.5 * x * x if x else float("nan") for x in tr["sigma"]], lw=1.1, color=col)
        elif k == 1:
            ax.plot(tr["t"], tr["sigma"], lw=1.1, color=col)
        else:
            ax.plot(tr["t"], tr["e"], lw=1.1, color=col, label=lab)
    ax.set_xlim(min(tr["t"][0] for tr in traces), max(tr["t"][-1] for tr in traces))  # the same in every panel
    if k == 0:
        from matplotlib.ticker import LogFormatter, LogLocator, NullLocator

        ax.set_yscale("log")
        # a few plain decade labels ("1e-05": no mathtext) and no minor ticks: a log axis over 10+
        # decades otherwise makes ~100 tick objects
        ax.yaxis.set_major_locator(LogLocator(base=10, numticks=7))
        ax.yaxis.set_major_formatter(LogFormatter(labelOnlyBase=True))
        ax.yaxis.set_minor_locator(NullLocator())
        ax.set_ylabel("v = sigma^2/2 (rad^2/s^2)")
        ax.set_title(payload["title"] + "\nLyapunov function, distance from the manifold, error", fontsize=9)
    elif k == 1:
        ax.set_ylabel("sigma (rad/s)")
    else:
        ax.set_ylabel("error e (rad)")
        ax.set_xlabel("t (s)")
    if k < 2:
        ax.tick_params(labelbottom=False)
    end = payload["window_end"]
    if end is not None:
        ax.axvline(end, ls=":", color="gray", lw=0.8)
        if k == 0:
            ax.text(end, ax.get_ylim()[1], " end of Lyapunov window", fontsize=7, va="top", color="gray")
    ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.13, right=0.97 if cbar is None else 0.88,
                        bottom=_PANEL_BOTTOM[k] / h, top=1 - _PANEL_TOP[k] / h)
    if cbar is None:
        if k == 2:
            ax.legend(fontsize=8, loc="upper right")  # the error panel has room at the top right
    else:
        fig.colorbar(cbar[0], ax=[ax], label=cbar[1], fraction=0.04, pad=0.02)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    # zlib level 1: ~10x smaller to send back (mostly white) for a few ms
    return "time.png", k, zlib.compress(rgba.tobytes(), 1), rgba.shape


def combine(results):
    """{file name: PNG bytes} from the results of :func:`overlay_jobs` (time.png's panels stacked)."""
    import numpy as np

    out = {}
    panels = {}
    for r in results:
        if len(r) == 2:
            out[r[0]] = r[1]
        else:
            name, k, data, shape = r
            panels.setdefault(name, {})[k] = np.frombuffer(zlib.decompress(data), dtype=np.uint8).reshape(shape)
    for name, parts in panels.items():
        img = np.vstack([parts[k] for k in sorted(parts)])
        from matplotlib.image import imsave

        buf = io.BytesIO()
        imsave(buf, img, format="png", pil_kwargs={"compress_level": 1}, dpi=100)
        out[name] = buf.getvalue()
    return {k: out[k] for k in sorted(out)}


def overlay(sweep, rows, traces, out_dir):
    """Draw phase.png and time.png here (see :func:`overlay_jobs` to draw them elsewhere)."""
    pngs = combine([fn(*args) for fn, args in overlay_jobs(sweep, rows, traces)])
    for name, png in pngs.items():
        (pathlib.Path(out_dir) / name).write_bytes(png)
    return list(pngs)


def histogram(sweep, rows, metrics, out_dir):
    cols = [m for m in metrics if any(isinstance(r.get(m), (int, float)) and not isinstance(r.get(m), bool)
                                      for r in rows)]
    if not cols:
        return None
    n = len(cols)
    ncol = min(2, n)
    nrow = math.ceil(n / ncol)
    fig = _figure(5.0 * ncol, 3.6 * nrow)
    for k, m in enumerate(cols):
        ax = fig.add_subplot(nrow, ncol, k + 1)
        vals = sorted(r[m] for r in rows if isinstance(r.get(m), (int, float)) and math.isfinite(r[m]))
        ax.hist(vals, bins=max(5, min(20, len(vals) // 2)), color="tab:blue", alpha=0.8)
        med = vals[len(vals) // 2] if len(vals) % 2 else 0.5 * (vals[len(vals) // 2 - 1] + vals[len(vals) // 2])
        for x, ls in ((vals[0], ":"), (med, "--"), (vals[-1], ":")):
            ax.axvline(x, ls=ls, color="k", lw=0.8)
        ax.set_title(f"{m}: min {vals[0]:.3g}, median {med:.3g}, max {vals[-1]:.3g} (n = {len(vals)})", fontsize=8)
        ax.set_xlabel(m)
        ax.set_ylabel("points")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{sweep.name}: {len(rows)} points", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "histogram.png")
    return "histogram.png"
