"""Run metrics with stated definitions, and the spec's assertions on them.

Definitions (t is experiment time; e = x1ref - x1 from the plant truth; sigma from the true states;
u is the applied current):

* ``late_error_max``: max |e| for t >= metrics.late_start (rad).
* ``steady_state_error``: |mean of e| for t >= metrics.late_start (rad): the error left once the
  transient is over; the ripple around it is bounded by late_error_max.
* ``reaching_time``: first t at which |sigma| <= metrics.reach_band (s); None if never.
* ``sigma_rms_after_reaching``: RMS of sigma for t >= reaching_time (rad/s).
* ``overshoot``: step overshoot in %, ``100 * max(0, max((x1 - x1ref) * s)) / |step|`` after the
  step, with s the sign of the step (python-control ``step_info`` convention: peak beyond the final value).
* ``control_tv_per_s``: total variation of u per second in the sliding phase (t >= reaching_time,
  the whole run if never reached), ``sum |u(k) - u(k-1)| / time span`` (A/s).
* ``control_hf_rms``: RMS of the part of u above metrics.hf_cutoff (A) in the same window, from
  the one-sided spectrum of u sampled at 1/T (Parseval over the FFT bins above the cut-off).
  Chattering is a property of the sliding phase; the reaching transient is excluded.
* ``fixed_float_max_diff``: max |iref_fixed - iref_float| over the run (A, and in iref LSB).
"""

from __future__ import annotations

import numpy as np


def hf_rms(u, T, cutoff):
    u = np.asarray(u, dtype=float)
    n = len(u)
    if n < 4:
        return 0.0
    spec = np.fft.rfft(u - u.mean())
    freqs = np.fft.rfftfreq(n, T)
    power = np.abs(spec) ** 2 / n**2
    power[1:] *= 2.0
    if n % 2 == 0:
        power[-1] /= 2.0
    return float(np.sqrt(power[freqs > cutoff].sum()))


def compute(rec, spec, iref_lsb, axis=None):
    """Metrics of one axis of a run from its per-tick record (dict of lists); ``axis`` is its AxisSpec."""
    axis = axis or spec.axes[0]
    t = np.asarray(rec["t"])
    x1 = np.asarray(rec["x1"])
    xr = np.asarray(rec["xr"])
    sigma = np.asarray(rec["sigma"])
    u = np.asarray(rec["u"])
    m = spec.metrics
    T = axis.controller.T
    e = xr - x1
    late = t >= m.late_start
    out = {"ticks": int(len(t))}
    out["late_error_max"] = float(np.max(np.abs(e[late]))) if late.any() else None
    out["steady_state_error"] = float(abs(np.mean(e[late]))) if late.any() else None
    inside = np.nonzero(np.abs(sigma) <= m.reach_band)[0]
    if len(inside):
        k = int(inside[0])
        out["reached"] = True
        out["reaching_time"] = float(t[k])
        out["sigma_rms_after_reaching"] = float(np.sqrt(np.mean(sigma[k:] ** 2)))
    else:
        out["reached"] = False
        out["reaching_time"] = None
        out["sigma_rms_after_reaching"] = None
    ref = axis.reference
    step = ref.position if ref.kind == "step" else 0.0
    after = t >= ref.time
    if step != 0 and after.any():
        s = 1.0 if step > 0 else -1.0
        out["overshoot"] = float(100.0 * max(0.0, float(np.max((x1[after] - xr[after]) * s))) / abs(step))
    else:
        out["overshoot"] = None
    k0 = int(inside[0]) if len(inside) else 0
    uw = u[k0:]
    span = len(uw) * T
    out["control_tv_per_s"] = float(np.sum(np.abs(np.diff(uw))) / span) if len(uw) > 1 else 0.0
    out["control_hf_rms"] = hf_rms(uw, T, m.hf_cutoff)
    if rec.get("iref_fixed") and rec.get("iref_float"):
        d = np.abs(np.asarray(rec["iref_fixed"]) - np.asarray(rec["iref_float"]))
        k = int(np.argmax(d))
        out["fixed_float_max_diff"] = float(d[k])
        out["fixed_float_max_lsb"] = float(d[k] / iref_lsb)
        out["fixed_float_max_at"] = float(t[k])
    else:
        out["fixed_float_max_diff"] = None
        out["fixed_float_max_lsb"] = None
        out["fixed_float_max_at"] = None
    return out
