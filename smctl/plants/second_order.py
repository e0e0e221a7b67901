"""The second-order plant of Fig. 1, eq. (21), with its load current; integrated between control ticks
with the command held.

:class:`SecondOrderPlant` is eq. (21): ``d2x1/dt2 = gain * (u - iL(t))``, ``x2 = dx1/dt``. The
actuator tracks the current reference ideally (reduced-order dynamics, docs/paper.md, section 2),
so the plant's current is the held command.

Integration: classic RK4 with ``n = ceil(dt / integration_step)`` equal sub-steps per tick. Since
the right-hand side depends on t only through ``iL(t)``, each sub-step needs iL at its start,
middle and end; the end value is reused as the next start.
"""

from __future__ import annotations

import math


class PaperLoad:
    """``iL(t) = i0`` for ``t < t_switch``, ``i0 + amplitude * sin(omega t)`` after (eq. 21)."""

    def __init__(self, i0=5.0, amplitude=5.0, omega=25.84, t_switch=0.2):
        self.i0 = i0
        self.amplitude = amplitude
        self.omega = omega
        self.t_switch = t_switch

    def __call__(self, t):
        if t < self.t_switch:
            return self.i0
        return self.i0 + self.amplitude * math.sin(self.omega * t)

    def breakpoints(self):
        return (self.t_switch,)


class ConstantLoad:
    def __init__(self, i0=0.0):
        self.i0 = i0

    def __call__(self, t):
        return self.i0

    def breakpoints(self):
        return ()


def make_load(spec):
    if spec.kind == "constant":
        return ConstantLoad(spec.i0)
    return PaperLoad(spec.i0, spec.amplitude, spec.omega, spec.t_switch)


class SecondOrderPlant:
    """One axis: state ``q = [x1]`` (rad), ``qd = [x2]`` (rad/s), held current ``cur = [u]`` (A)."""

    n = 1
    stable_lists = True  # q, qd, cur change in place: the same lists for the whole run

    def __init__(self, gain, load, x1=0.0, x2=0.0, integration_step=1e-4):
        self.gain = gain
        self.load = load
        self.q = [x1]
        self.qd = [x2]
        self.cur = [0.0]
        self.h_max = integration_step

    # single-axis names (eq. 21)
    x1 = property(lambda self: self.q[0])
    x2 = property(lambda self: self.qd[0])
    u = property(lambda self: self.cur[0])

    def acceleration(self, t, u):
        """True d2x1/dt2 at time t with command u."""
        return self.gain * (u - self.load(t))

    def load_current(self, t):
        return self.load(t)

    def scheduled_events(self):
        return []

    def advance(self, t, dt, us):
        """Integrate from ``t`` to ``t + dt`` (s) with the commands ``us = [u]`` (A) held."""
        u = us[0]
        self.cur[0] = u
        n = max(1, math.ceil(dt / self.h_max - 1e-9))
        h = dt / n
        g = self.gain
        load = self.load
        x1 = self.q[0]
        x2 = self.qd[0]
        a0 = g * (u - load(t))
        for i in range(n):
            tm = t + (i + 0.5) * h
            am = g * (u - load(tm))
            a1 = g * (u - load(t + (i + 1) * h))
            # RK4 for x1' = x2, x2' = a(t): k1 = a0, k2 = k3 = am, k4 = a1
            x1 += h * x2 + h * h * (a0 + 2.0 * am) / 6.0
            x2 += h * (a0 + 4.0 * am + a1) / 6.0
            a0 = a1
        self.q[0] = x1
        self.qd[0] = x2


def nominal_gains(spec):
    """The gain the law is designed with by default: the plant's own, G*Bi = gain."""
    return [spec.plant.gain]


def build(spec):
    """The plant of a spec with ``plant.kind: second_order``."""
    p = spec.plant
    return SecondOrderPlant(p.gain, make_load(p.load), p.initial_position, p.initial_velocity, p.integration_step)
