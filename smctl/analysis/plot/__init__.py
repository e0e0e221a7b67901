"""What `smctl plot` draws: PNG figures of a run log (matplotlib, non-interactive Agg backend).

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
from typing import Iterable, Optional

from smctl.analysis.plot import fig1, fig3, fig4
from smctl.analysis.plot._common import pyplot
from smctl.analysis.plot.layout import layout_of, title
from smctl.analysis.plot.signals import figure as signals_figure
from smctl.analysis.run import Run, load_run, split_signals
from smctl.errors import UserError
from smctl.runlog.runs import resolve_run

__all__ = ["plot_run", "default_output", "layout_of", "LAYOUTS"]

LAYOUTS = ("fig1", "fig3", "fig4", "signals")

_FIGURES = {"fig1": fig1.figure, "fig3": fig3.figure, "fig4": fig4.figure}  # the default layouts


def default_output(run) -> pathlib.Path:
    """``<run dir>/plot.png`` for a run directory or its ``run.mcap`` (or ``latest``: the newest run's)."""
    p = resolve_run(run)
    return (p if p.is_dir() else p.parent) / "plot.png"


def plot_run(run, out_png, signals: Optional[Iterable[str]] = None) -> pathlib.Path:
    """Write a PNG of ``run`` (run directory or ``run.mcap``) to ``out_png``; returns its path.

    ``signals``: ``/topic.field`` paths (one panel each); default: the panels of the run's kind
    (:func:`layout_of`: Fig. 1 single axis, Fig. 3 joint-space arm, Fig. 4 work space), named in
    the PNG's ``smctl.layout`` text chunk. Raises :class:`UserError` for an unreadable run or an
    unknown signal.
    """
    if pathlib.Path(out_png).suffix.lower() != ".png":
        raise UserError(out_png, None, "expected a file name ending in .png (the plot is a PNG, its layout in "
                                       f"a text chunk); got the suffix {pathlib.Path(out_png).suffix or '(none)'!r}")
    r = run if isinstance(run, Run) else load_run(run)
    names = split_signals(signals)
    layout = "signals" if names else layout_of(r)
    fig = signals_figure(r, names) if names else _FIGURES[layout](r)
    try:
        desc = r.spec.get("description")
        if layout not in ("fig3", "fig4"):
            fig.suptitle(title(r, layout), fontsize=12)
        if layout in ("fig3", "fig4"):  # margins set by their grids (twin axes and insets defeat tight_layout)
            fig.suptitle(title(r, layout), fontsize=14, y=0.985)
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
        pyplot().close(fig)
    return out
