"""Helpers shared by the figures of `smctl plot`: pyplot on Agg, the fixed/float line styles,
the law-side columns of a run, and small drawing helpers."""

from __future__ import annotations

from typing import Dict, Optional

import numpy as np

from smctl.analysis.run import Run, read_columns
from smctl.errors import UserError
from smctl.runlog.contract import axis_topic


FIXED = dict(color="tab:blue", lw=1.6, label="fixed-point firmware")
FLOAT = dict(color="tab:orange", lw=1.2, ls="--", label="float64 law")


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend, imported on first use (importing
    matplotlib takes about a second: `smctl` commands that don't plot should not pay for it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def drives(r: Run, kind: str, both: bool) -> str:
    """Legend suffix of the ``kind`` (fixed / float) law's lines: which one drives the plant."""
    ctrl = r.meta.get("controller") or (r.spec.get("controller") or {}).get("runs_on")
    if ctrl == kind:
        return " (drives the plant)"
    return " (shadow)" if both else ""


def read_axes(r: Run, axes, plant_fields, law_fields):
    """Columns of /axisN/plant (``plant_fields``) and of /axisN/fixed and /float when logged
    (``law_fields``) for the axes N in ``axes``; UserError if no plant topic has a message."""
    topics = r.log.topics()
    wanted: Dict[str, list] = {}
    for j in axes:
        wanted[axis_topic(j, "plant")] = list(plant_fields)
        for kind in ("fixed", "float"):
            if axis_topic(j, kind) in topics:
                wanted[axis_topic(j, kind)] = list(law_fields)
    cols = read_columns(r.log, wanted)
    if all(len(cols[axis_topic(j, "plant")]) == 0 for j in axes):
        raise UserError(r.path, axis_topic(0, "plant"), "has no messages: nothing to plot")
    return cols


def finite(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[np.isfinite(a)]


def peak(a) -> float:
    f = finite(a)
    return float(np.max(np.abs(f))) if len(f) else 0.0


def ref_text(ref: Optional[dict], unit: str) -> str:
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


def style_axes(axs) -> None:
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)


_MICRO = {"rad": "µrad", "m": "µm"}


def near_constant(series, unit: str):
    """(base, scale, label unit) to draw ``series`` (list of arrays, in ``unit``) readably: when they
    move by less than 2e-3 ``unit`` (a held joint), in micro-units, around ``base`` when they sit far from
    0 (a joint held at pi/2, a tip held at 0.5 m: the deviation from there); else as they are."""
    vals = np.concatenate([finite(s) for s in series]) if series else np.empty(0)
    if not len(vals):
        return 0.0, 1.0, unit
    lo, hi = float(vals.min()), float(vals.max())
    ptp = hi - lo
    if ptp >= 2e-3:
        return 0.0, 1.0, unit
    base = 0.0
    if abs(0.5 * (lo + hi)) > 20 * max(ptp, 1e-12):
        base = float(finite(series[0])[0]) if len(finite(series[0])) else 0.5 * (lo + hi)
    return base, 1e6, _MICRO.get(unit, "µ" + unit)


def law_diff_text(law_cols, fld="iref") -> Optional[str]:
    """'max |fixed - float| = ...' of ``fld`` over the samples both logged (matched by log time)."""
    by = {kind: c for c, _st, kind in law_cols}
    if "fixed" not in by or "float" not in by:
        return None
    cf, cl = by["fixed"], by["float"]
    _common, ia, ib = np.intersect1d(cf.lt, cl.lt, return_indices=True)
    if not len(ia):
        return None
    d = finite(np.abs(cf.col(fld)[ia] - cl.col(fld)[ib]))
    if not len(d):
        return None
    return f"max |fixed - float| = {float(d.max()):.3g} A"


def corner_text(ax, text) -> None:
    if text:
        ax.text(0.01, 0.02, text, transform=ax.transAxes, fontsize=7.5, color="0.25", ha="left", va="bottom",
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="0.8", alpha=0.85), zorder=5)
