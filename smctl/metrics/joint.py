"""The metrics of a joint (one drive per joint), with stated definitions; computed online from the
per-tick record, chunk by chunk, so that a run of any length needs bounded memory.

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
  Chattering is a property of the sliding phase; the reaching transient is excluded. A window of
  more than 2**19 samples (8.7 min at 1 kHz) is taken in segments of at most that many, their
  powers averaged (:func:`hf_rms_segments`: Welch's estimate, rectangular segments).
* ``fixed_float_max_diff``: max |iref_fixed - iref_float| over the run (A, and in iref LSB).
* ``settled``: whether the loop settled: not so if the control sits at the current limit on more than
  metrics.settle_saturation (20 %) of the late ticks (``late_saturated_share``; laws 42 and 17 only:
  the sign law's output is ±F by design), or if the late error stays above metrics.settle_error
  (5 %) of the reference's size (the step, the amplitude; ``late_error_ratio``) while its envelope
  does not shrink: the largest |e| over the second half of the late window is more than half the
  first half's (``late_envelope_ratio``), or above metrics.settle_oscillation (0.5 %) while its
  envelope does not decay (ratio at least 0.8; laws 42 and 17): a sustained oscillation, as a limit cycle of a loop
  just outside its robust range (r = 0.1 on Fig. 1c: 1.1 % of the step, envelope 0.97; the shipped
  loops sit at 0.09 % and below, on the encoder's quantisation).
  ``settle_problem`` says which; a run that does not settle fails unless its spec asserts
  ``settled: false`` (Fig. 1b's chattering).

:class:`JointMetrics` takes the record in chunks (tick order) and keeps only running sums, extremes
and the first indices; the control ``u`` goes to an anonymous temporary file (8 bytes a tick) for
the one whole-window computation, the spectrum of ``control_hf_rms``. :func:`compute` is the same
on a whole record at once. The names are registered in :mod:`smctl.metrics`.
"""

from __future__ import annotations

import tempfile

import numpy as np


#: windows of ``control_hf_rms`` longer than this many samples are taken in segments (see hf_rms_segments)
HF_SEGMENT = 1 << 19


def hf_power(u, T, cutoff):
    """Mean power of ``u`` above ``cutoff`` Hz (Parseval over the one-sided spectrum's bins above it).

    The arithmetic of ``np.abs(rfft(u - mean)) ** 2 / n**2`` with the one-sided doubling, done in
    place where it can be (the same values, a third of the temporary memory)."""
    u = np.asarray(u, dtype=float)
    n = len(u)
    if n < 4:
        return 0.0
    x = u - u.mean()
    spec = np.fft.rfft(x)
    del x
    power = np.abs(spec)
    del spec
    power **= 2
    power /= n**2
    power[1:] *= 2.0
    if n % 2 == 0:
        power[-1] /= 2.0
    mask = np.fft.rfftfreq(n, T) > cutoff
    return power[mask].sum()


def hf_rms(u, T, cutoff):
    """RMS of ``u`` above ``cutoff`` Hz over the whole of ``u`` (:func:`hf_power`)."""
    return float(np.sqrt(hf_power(u, T, cutoff)))


def _smooth_floor(n):
    """The largest length <= n whose prime factors are 2, 3, 5 and 7 (an FFT of it is fast and lean)."""
    best = 1
    p2 = 1
    while p2 <= n:
        p3 = p2
        while p3 <= n:
            p5 = p3
            while p5 <= n:
                p7 = p5
                while p7 <= n:
                    best = max(best, p7)
                    p7 *= 7
                p5 *= 5
            p3 *= 3
        p2 *= 2
    return best


def hf_rms_segments(read, n, T, cutoff, segment=HF_SEGMENT):
    """RMS above ``cutoff`` of a window of ``n`` samples that ``read(start, count)`` returns: the whole
    window's spectrum when ``n <= segment``; otherwise ``m = ceil(n / segment)`` consecutive segments of
    one length, the largest with prime factors 2, 3, 5, 7 only that fits (the few samples left at the
    window's end are not used), each with its own mean and spectrum, their powers averaged (Welch's
    estimate with rectangular, non-overlapping segments). Memory stays at one segment's FFT: a
    whole hour at 1 kHz took 500 MB when its length had a large prime factor."""
    if n <= segment:
        return hf_rms(read(0, n), T, cutoff)
    m = -(-n // segment)
    length = _smooth_floor(n // m)
    total = 0.0
    for i in range(m):
        total += float(hf_power(read(i * length, length), T, cutoff))
    return float(np.sqrt(total / m))


def nanmax(a, b):
    """max(a, b), NaN if either is NaN (as numpy's max of both would be); None counts as absent."""
    if a is None:
        return b
    if a != a or b != b:
        return float("nan")
    return b if b > a else a


class JointMetrics:
    """The metrics of one joint, fed the per-tick record chunk by chunk (see the module docstring).

    ``feed(t, x1, xr, sigma, u, iref_fixed=None, iref_float=None)`` takes float64 arrays of equal
    length (the next ticks); :meth:`result` gives the metrics of everything fed so far."""

    def __init__(self, spec, axis, iref_lsb):
        m = spec.metrics
        self.late_start = m.late_start
        self.late_mid = 0.5 * (m.late_start + spec.duration)  # halves of the late window (envelope)
        c = axis.controller
        self.limit = spec.actuator.current_limit if c.law in ("eq42", "eq17") else None
        self.scale = _reference_scale(axis.reference)
        self.late_sat = 0
        self.settle_saturation = m.settle_saturation
        self.settle_error = m.settle_error
        self.settle_oscillation = m.settle_oscillation
        self.late_max_1 = 0.0  # max |e| in the first and second half of the late window
        self.late_max_2 = 0.0
        self.band = m.reach_band
        self.cutoff = m.hf_cutoff
        self.T = axis.controller.T
        ref = axis.reference
        self.step = ref.position if ref.kind == "step" else 0.0
        self.step_time = ref.time
        self.iref_lsb = iref_lsb
        self.n = 0
        self.late_n = 0
        self.late_sum = 0.0
        self.late_max = None
        self.k_reach = None
        self.t_reach = None
        self.sq_after = 0.0
        self.over = None  # running max of (x1 - xr) * sign(step) after the step
        self.u_prev = None
        self.tv_all = 0.0  # sum |du| from the first tick
        self.tv_reach = 0.0  # from the reaching tick
        self.ff_max = None
        self.ff_at = None
        self._u = tempfile.TemporaryFile()  # the control, for the spectrum (no name on disk)

    def feed(self, t, x1, xr, sigma, u, iref_fixed=None, iref_float=None):
        k0 = self.n
        n = len(t)
        if not n:
            return
        e = xr - x1
        late = t >= self.late_start
        if late.any():
            el = e[late]
            self.late_max = nanmax(self.late_max, float(np.max(np.abs(el))))
            self.late_sum += float(np.sum(el))
            self.late_n += int(np.count_nonzero(late))
            second = t[late] >= self.late_mid
            ae = np.abs(el)
            if (~second).any():
                self.late_max_1 = nanmax(self.late_max_1, float(np.max(ae[~second])))
            if second.any():
                self.late_max_2 = nanmax(self.late_max_2, float(np.max(ae[second])))
            if self.limit is not None:
                self.late_sat += int(np.count_nonzero(np.abs(u[late]) >= self.limit * (1.0 - 1e-12)))
        reached_before = self.k_reach is not None
        if reached_before:
            self.sq_after += float(np.sum(sigma ** 2))
        else:
            inside = np.nonzero(np.abs(sigma) <= self.band)[0]
            if len(inside):
                k = int(inside[0])
                self.k_reach = k0 + k
                self.t_reach = float(t[k])
                self.sq_after += float(np.sum(sigma[k:] ** 2))
                self.tv_reach = float(np.sum(np.abs(np.diff(u[k:]))))  # the pairs from the reaching tick on
        if self.step != 0:
            after = t >= self.step_time
            if after.any():
                s = 1.0 if self.step > 0 else -1.0
                v = float(np.max((x1[after] - xr[after]) * s))
                self.over = nanmax(self.over, v)
        # total variation: the pairs inside the chunk, and the one across its start
        d_int = float(np.sum(np.abs(np.diff(u))))
        jump = abs(float(u[0]) - self.u_prev) if self.u_prev is not None else 0.0
        self.tv_all += jump + d_int
        if reached_before:
            self.tv_reach += jump + d_int
        self.u_prev = float(u[-1])
        np.ascontiguousarray(u, dtype=np.float64).tofile(self._u)
        if iref_fixed is not None and iref_float is not None and len(iref_fixed):
            d = np.abs(iref_fixed - iref_float)
            k = int(np.argmax(d))
            if self.ff_max is None or d[k] > self.ff_max or (d[k] != d[k] and self.ff_max == self.ff_max):
                self.ff_max = float(d[k])  # (the first largest, or the first NaN, as np.argmax finds it)
                self.ff_at = float(t[k])
        self.n = k0 + n

    def result(self):
        T = self.T
        out = {"ticks": int(self.n)}
        out["late_error_max"] = self.late_max if self.late_n else None
        out["steady_state_error"] = abs(self.late_sum / self.late_n) if self.late_n else None
        reached = self.k_reach is not None
        out["reached"] = reached
        out["reaching_time"] = self.t_reach if reached else None
        out["sigma_rms_after_reaching"] = (float(np.sqrt(self.sq_after / (self.n - self.k_reach)))
                                           if reached else None)
        out["overshoot"] = (float(100.0 * max(0.0, self.over) / abs(self.step))
                            if self.step != 0 and self.over is not None else None)
        k0 = self.k_reach if reached else 0
        nw = self.n - k0
        tv = self.tv_reach if reached else self.tv_all
        out["control_tv_per_s"] = float(tv / (nw * T)) if nw > 1 else 0.0
        self._u.flush()

        def read(start, count):
            self._u.seek(8 * (k0 + start))
            return np.fromfile(self._u, dtype=np.float64, count=count)

        out["control_hf_rms"] = hf_rms_segments(read, nw, T, self.cutoff)
        out.update(self._settled(out["late_error_max"]))
        if self.ff_max is not None:
            out["fixed_float_max_diff"] = self.ff_max
            out["fixed_float_max_lsb"] = float(self.ff_max / self.iref_lsb)
            out["fixed_float_max_at"] = self.ff_at
        else:
            out["fixed_float_max_diff"] = None
            out["fixed_float_max_lsb"] = None
            out["fixed_float_max_at"] = None
        return out

    def _settled(self, late_error_max):
        share = self.late_sat / self.late_n if (self.late_n and self.limit is not None) else None
        ratio = late_error_max / self.scale if (late_error_max is not None and self.scale) else None
        env = (self.late_max_2 / self.late_max_1 if self.late_max_1 > 0 else None) if self.late_n else None
        problem = None
        if share is not None and share > self.settle_saturation:
            problem = f"the control is at the current limit on {100 * share:.0f} % of the late ticks"
        elif ratio is not None and ratio > self.settle_error and env is not None and env > 0.5:
            problem = (f"the late error stays at {100 * ratio:.1f} % of the reference's size and does not shrink "
                       f"(second half / first half of the late window: {env:.2f})")
        elif (self.limit is not None and ratio is not None and ratio > self.settle_oscillation and env is not None
              and env >= 0.8):  # (laws 42 and 17: the sign law's chattering is its own, Fig. 1b)
            problem = (f"a sustained oscillation: the late error stays at {100 * ratio:.2f} % of the reference's size "
                       f"and its envelope does not decay (second half / first half of the late window: {env:.2f})")
        return {"settled": problem is None if self.late_n else None, "settle_problem": problem,
                "late_saturated_share": share, "late_error_ratio": ratio, "late_envelope_ratio": env}

    def close(self):
        self._u.close()


def _reference_scale(ref):
    """The size of a reference's motion (rad): the step, the amplitude, the ramp's travel; 0 for a hold."""
    if ref.kind in ("step", "ramp"):
        return abs(ref.position)
    if ref.kind in ("sine", "cosine"):
        return abs(ref.amplitude)
    return 0.0


def _column(rec, key):
    v = rec.get(key)
    return None if v is None or not len(v) else np.asarray(v, dtype=np.float64)


def compute(rec, spec, iref_lsb, axis=None):
    """Metrics of one axis of a run from its whole per-tick record (dict of lists or arrays with the
    keys t, x1, xr, sigma, u, and iref_fixed, iref_float where the firmware runs a law); ``axis`` is its
    AxisSpec."""
    acc = JointMetrics(spec, axis or spec.axes[0], iref_lsb)
    try:
        acc.feed(*(np.asarray(rec[k], dtype=np.float64) for k in ("t", "x1", "xr", "sigma", "u")),
                 _column(rec, "iref_fixed"), _column(rec, "iref_float"))
        return acc.result()
    finally:
        acc.close()
