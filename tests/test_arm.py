"""The arm's dynamics against independent formulations: energy, the closed form, a pendulum."""

import math

import pytest

from smctl.plants.arm_model import Arm2, ArmModel
from smctl.plants.arm import ArmPlant, Wall


def _rk4_free(model, q, qd, h, n):
    plant = ArmPlant(model, [1.0] * model.n, q, qd, integration_step=h)
    for k in range(n):
        plant.advance(k * h, h, [0.0] * model.n)
    return plant


def test_unactuated_three_link_conserves_energy():
    model = ArmModel([0.4, 0.35, 0.25], [6.0, 2.0, 0.3], [0.6, 0.3, 0.1])
    q0, qd0 = [1.2, -0.8, 0.5], [0.3, -0.2, 1.0]
    e0 = model.energy(q0, qd0)
    p = _rk4_free(model, q0, qd0, 1e-3, 2000)  # 2 s of free swinging
    assert abs(p.qd[0]) + abs(p.qd[1]) + abs(p.qd[2]) > 0.1  # it did move
    assert model.energy(p.q, p.qd) == pytest.approx(e0, rel=1e-7, abs=1e-7)


def test_two_link_closed_form_equals_the_general_formulation():
    general = ArmModel([1.0, 0.7], [0.5, 4.0], [0.02, 0.03])
    closed = Arm2([1.0, 0.7], [0.5, 4.0], [0.02, 0.03])
    for q, qd, tau, f in [([0.3, 0.9], [1.0, -2.0], [3.0, -1.0], (0.0, 0.0)),
                          ([2.0, -1.3], [-0.4, 0.7], [-5.0, 2.0], (4.0, -7.0)),
                          ([-1.0, 2.5], [0.0, 0.0], [0.0, 0.0], (0.0, 10.0))]:
        a = general.accel(q, qd, tau, f)
        b = closed.accel(q, qd, tau, f)
        assert a == pytest.approx(b, rel=1e-10, abs=1e-10)
        assert closed.tip(q) == pytest.approx(general.tip(q), rel=1e-12, abs=1e-12)
        assert closed.tip_velocity(q, qd) == pytest.approx(general.tip_velocity(q, qd), rel=1e-12, abs=1e-12)


def test_one_link_small_oscillation_period():
    # a point mass on a massless rod with a rotor: T = 2 pi sqrt((m l^2 + Jr) / (m g l)) about q = -pi/2
    m, l, jr, g = 2.0, 0.5, 0.1, 9.81
    model = ArmModel([l], [m], [jr], g)
    h = 1e-3
    plant = ArmPlant(model, [1.0], [-math.pi / 2 + 1e-3], [0.0], integration_step=h)
    crossings = []
    prev = plant.q[0] + math.pi / 2
    for k in range(5000):
        plant.advance(k * h, h, [0.0])
        now = plant.q[0] + math.pi / 2
        if prev < 0 <= now:
            crossings.append((k + 1) * h - h * now / (now - prev))
        prev = now
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert period == pytest.approx(2 * math.pi * math.sqrt((m * l * l + jr) / (m * g * l)), rel=1e-4)


def test_contact_law_45():
    w = Wall(1, -1, 1.0, stiffness=10000.0, damping=0.1)  # a floor at y = 1
    assert w.force(0.0, 1.01, 0.0) == 0.0  # above it: no contact
    dz = 0.004
    assert w.force(0.0, 1.0 - dz, 0.0) == pytest.approx(10000.0 * dz**1.5)  # pushes up, H dz^1.5
    # moving further in at 1 m/s: (1 + k ddz/dt) with ddz/dt = 1
    assert w.force(0.0, 1.0 - dz, -1.0) == pytest.approx(10000.0 * 1.1 * dz**1.5)
    # leaving fast enough that 1 + k ddz/dt <= 0: no force
    assert w.force(0.0, 1.0 - dz, 20.0) == 0.0
    moving = Wall(0, 1, 0.4, rate=0.1)
    assert moving.position(2.0) == pytest.approx(0.6)
    steps = Wall(1, -1, 1.35, steps=[(2.0, 0.9)])
    assert steps.position(1.99) == 1.35 and steps.position(2.0) == 0.9


def test_mass_change_takes_effect_at_its_time():
    model = Arm2([1.0, 1.0], [0.5, 1.0], [0.02, 0.02])
    p = ArmPlant(model, [5.0, 5.0], [1.0, 0.5], integration_step=1e-3, mass_changes=[(0.01, 1, 4.0)])
    for k in range(10):
        p.advance(k * 1e-3, 1e-3, [0.0, 0.0])
    assert model.m[1] == 1.0
    p.advance(0.01, 1e-3, [0.0, 0.0])
    assert model.m[1] == 4.0


def test_two_link_fast_path_equals_the_generic_integration():
    walls = [Wall(0, 1, 0.4, rate=0.1, stiffness=5000.0), Wall(1, -1, 1.35, stiffness=10000.0)]
    fast = ArmPlant(Arm2([1.0, 1.0], [0.5, 1.0], [0.02, 0.02]), [5.0, 5.0], [2.0, -1.2], walls=walls,
                    integration_step=2.5e-4)
    generic = ArmPlant(ArmModel([1.0, 1.0], [0.5, 1.0], [0.02, 0.02]), [5.0, 5.0], [2.0, -1.2], walls=walls,
                       integration_step=2.5e-4)
    for k in range(400):  # into contact with both walls
        u = [2.0 + k * 0.01, -1.0 - k * 0.02]
        fast.advance(k * 1e-3, 1e-3, u)
        generic.advance(k * 1e-3, 1e-3, u)
    assert max(abs(f) for f in generic.force) > 0  # contact happened
    assert fast.q == pytest.approx(generic.q, rel=1e-9, abs=1e-9)
    assert fast.qd == pytest.approx(generic.qd, rel=1e-9, abs=1e-9)
    assert fast.force == pytest.approx(generic.force, rel=1e-6, abs=1e-9)
