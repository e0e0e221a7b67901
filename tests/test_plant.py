"""Plant (21): integration accuracy against a closed form, and the step-halving criterion."""

import math

import pytest

from smctl.shadow.joint import FloatEq17
from smctl.plants.second_order import PaperLoad, SecondOrderPlant


def _closed_form(t, u, x1_0, x2_0, gain, i0, amp, w, ts, t_start):
    """x1, x2 at t for a held u from t_start (>= ts), iL = i0 + amp sin(w t), by exact integration."""
    # x2(t) = x2_0 + g [ (u - i0)(t - t0) + amp/w (cos w t - cos w t0) ]
    # x1(t) = x1_0 + x2_0 dt + g [ (u - i0) dt^2/2 + amp/w ( (sin w t - sin w t0)/w - cos(w t0) dt ) ]
    dt = t - t_start
    g = gain
    x2 = x2_0 + g * ((u - i0) * dt + amp / w * (math.cos(w * t) - math.cos(w * t_start)))
    x1 = x1_0 + x2_0 * dt + g * ((u - i0) * dt * dt / 2
                                 + amp / w * ((math.sin(w * t) - math.sin(w * t_start)) / w - math.cos(w * t_start) * dt))
    return x1, x2


def test_rk4_matches_closed_form():
    load = PaperLoad(5.0, 5.0, 25.84, 0.2)
    p = SecondOrderPlant(4.0, load, x1=0.01, x2=-0.3, integration_step=1e-4)
    t = 0.25
    u = 3.0
    x1_0, x2_0 = p.x1, p.x2
    for k in range(100):  # 100 ticks of 1 ms with u held
        p.advance(t + k * 1e-3, 1e-3, [u])
    x1, x2 = _closed_form(t + 0.1, u, x1_0, x2_0, 4.0, 5.0, 5.0, 25.84, 0.2, t)
    assert p.x1 == pytest.approx(x1, abs=1e-12)
    assert p.x2 == pytest.approx(x2, abs=1e-10)


def _fig1c_trajectory(h):
    """Fig. 1c (law 17, exact derivative) closed loop with RK4 sub-step h; x1 at every tick."""
    T, C, d, g = 1e-3, 100.0, 800.0, 4.0
    p = SecondOrderPlant(g, PaperLoad(), integration_step=h)
    law = FloatEq17(T, C, d, g, 20.0)
    xs = []
    for k in range(500):
        t = k * T
        s = C * (0.01 - p.x1) - p.x2
        u = law.step_exact(s, -C * p.x2 - p.acceleration(t, p.u))
        xs.append(p.x1)
        p.advance(t, T, [u])
    return xs


def test_halving_the_step_changes_fig1c_by_less_than_1_percent_of_the_step():
    a = _fig1c_trajectory(1e-4)
    b = _fig1c_trajectory(0.5e-4)
    worst = max(abs(x - y) for x, y in zip(a, b))
    assert worst < 0.01 * 0.01
    # and the default is far inside that bound (measured: ~1e-7 rad, 0.001 % of the step)
    assert worst < 1e-6
