"""References of the spec as functions of experiment time: ``reference(t) -> (position, velocity)``.

The host samples them once per cycle for the setpoint frames (:mod:`smctl.sim.host`); the bounds
a reference can reach are checked before a run (``smctl.resolve.reference.reference_bounds``).
"""

from __future__ import annotations

import math


def make_reference(ref):
    """reference(t) -> (position, velocity) of a ReferenceSpec."""
    kind, t0, off = ref.kind, ref.time, ref.offset
    if kind == "step":
        pos = ref.position

        def f(t):
            return (off + pos if t >= t0 else off), 0.0
    elif kind == "cosine":
        a, w = ref.amplitude, 2.0 * math.pi * ref.frequency

        def f(t):
            if t < t0:
                return off + a, 0.0
            return off + a * math.cos(w * (t - t0)), -a * w * math.sin(w * (t - t0))
    elif kind == "sine":
        a, w = ref.amplitude, 2.0 * math.pi * ref.frequency

        def f(t):
            if t < t0:
                return off, 0.0
            return off + a * math.sin(w * (t - t0)), a * w * math.cos(w * (t - t0))
    elif kind == "ramp":
        rate = ref.rate if ref.position >= 0 else -ref.rate
        dur = abs(ref.position) / ref.rate

        def f(t):
            if t <= t0:
                return off, 0.0
            if t >= t0 + dur:
                return off + ref.position, 0.0
            return off + rate * (t - t0), rate
    else:

        def f(t):
            return off, 0.0

    return f
