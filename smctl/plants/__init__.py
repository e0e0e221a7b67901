"""The plants, one module per ``plant.kind`` of the spec: the simulated plant and its nominal model.

They are below the resolution stage because the host's design computations use them too (the
nominal gain the joint law is designed with); they import nothing of the simulation.

A plant is integrated between control ticks with the actuator command held (zero-order hold). What
the run loop and the controllers use of it (the plant interface):

* ``n``: the number of joints (actuator commands);
* ``q``, ``qd``, ``cur``: lists of the joint positions (rad), velocities (rad/s) and the held
  currents (A). A plant either changes these lists in place, and says so with ``stable_lists =
  True`` (a loop may then hold on to them: the single-axis fast path needs it), or replaces them
  with new lists in ``advance`` and never changes a list it handed out (``stable_lists = False``;
  the work-space shadow in the log writer relies on it);
* ``advance(t, dt, us)``: integrate from ``t`` to ``t + dt`` (s) with the commands ``us`` held;
* ``load_current(t)``: the load current of eq. (21) (0 for an arm);
* ``scheduled_events()``: ``[(time s, text), ...]`` of changes the plant makes by itself (an arm's
  mass changes), which the run logs on ``/events`` at the first tick at or after their time;
* kind-specific extras the controller kinds read: ``acceleration(t, u)`` (second order: the exact
  dsigma/dt of law (17)), ``tip``, ``tip_velocity``, ``force`` (a two-link arm's tip and contact force).

Adding a plant kind: a module here with ``build(spec)`` returning such an object and
``nominal_gains(spec)`` (the default G*Bi per joint the joint law is designed with), its spec section
(a model in :mod:`smctl.spec.experiment` with a ``kind`` literal, added to ``Spec.plant``'s union), and
its name in :data:`KINDS` (docs/architecture.md walks through it).
"""

from __future__ import annotations

import importlib

#: plant kind (``plant.kind`` in the spec) -> the module that builds it
KINDS = {"second_order": "smctl.plants.second_order", "arm": "smctl.plants.arm"}


def _module(spec):
    return importlib.import_module(KINDS[spec.plant.kind])


def make_plant(spec):
    """The plant of a spec."""
    return _module(spec).build(spec)


def nominal_gains(spec):
    """The nominal gain G*Bi per joint a joint law is designed with unless the spec gives one."""
    return _module(spec).nominal_gains(spec)

