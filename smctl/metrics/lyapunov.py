"""The Lyapunov metrics of a sweep point: v = sigma^2 / 2 of the plant's true sigma (Fig. 2).

Computed per point from the logged ``/axis0/plant.sigma`` in the window ``[lyapunov.start,
lyapunov.end)`` of the sweep file:

* ``v_start``: v at the first sample of the window.
* ``v_end_ratio``: the largest v over the last ``lyapunov.end_fraction`` of the window, divided by
  ``v_start`` ("v at the end", taken as its worst sample there, not one lucky sample).
* ``v_climb``: ``max over s <= t of (v(t) - v(s))``, divided by ``v_start``: the largest amount by
  which v ever rises above a value it had earlier in the window. Equivalently the largest gap
  between v and its suffix maximum ``max_{s >= t} v(s)`` (the tightest non-increasing envelope of v).
  It is 0 exactly when v is non-increasing over the window, so ``v_climb <= tol`` is "v is
  non-increasing within tol of its start value".
"""

from __future__ import annotations

import math


def lyapunov_metrics(t, sigma, start, end, end_fraction):
    """v_start, v_end_ratio, v_climb of v = sigma^2/2 over [start, end) (see the module docstring)."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    w = (t >= start) & (t < end)
    v = 0.5 * sigma[w] ** 2
    if len(v) == 0:
        return {"v_start": None, "v_end_ratio": None, "v_climb": None}
    v0 = float(v[0])
    n_end = max(1, int(math.ceil(end_fraction * len(v) - 1e-9)))
    v_end = float(np.max(v[-n_end:]))
    climb = float(np.max(v - np.minimum.accumulate(v)))
    if not v0 > 0:
        return {"v_start": v0, "v_end_ratio": None, "v_climb": None}
    return {"v_start": v0, "v_end_ratio": v_end / v0, "v_climb": climb / v0}
