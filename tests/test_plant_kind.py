"""A plant kind is one module behind the plant interface: a plant that has only the documented members
(smctl/plants/__init__.py) drives a whole run, and the run's log is the one of the shipped plant.

The plant here wraps the shipped second-order plant and exposes nothing else: if the loop, a
controller kind, the HAL or the fast path used anything beyond the interface, the run would fail.
"""

import pytest
from mcap.reader import make_reader

from smctl import plants
from smctl.experiment import prepare
from smctl.plants import second_order
from smctl.sim import fastpath, loop

from conftest import EXPERIMENTS


class InterfaceOnly:
    """The plant interface and nothing more, over a shipped plant."""

    __slots__ = ("_p", "n")

    def __init__(self, inner):
        self._p = inner
        self.n = inner.n

    stable_lists = property(lambda self: self._p.stable_lists)
    q = property(lambda self: self._p.q)
    qd = property(lambda self: self._p.qd)
    cur = property(lambda self: self._p.cur)

    def advance(self, t, dt, us):
        self._p.advance(t, dt, us)

    def load_current(self, t):
        return self._p.load_current(t)

    def scheduled_events(self):
        return self._p.scheduled_events()


def build(spec):
    return InterfaceOnly(second_order.build(spec))


def nominal_gains(spec):
    return second_order.nominal_gains(spec)


def _payloads(path):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _s, c, m in make_reader(f).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("fast", [True, False])
def test_a_plant_with_only_the_interface_runs_the_experiment(tmp_path, monkeypatch, fast):
    monkeypatch.setattr(fastpath, "ENABLED", fast)
    spec, text, res = prepare(EXPERIMENTS / "fig1c_eq42.yaml")
    ref = loop.run(res, tmp_path / "ref.mcap", text, progress=False, writer="inline")
    monkeypatch.setitem(plants.KINDS, "second_order", __name__)
    spec, text, res = prepare(EXPERIMENTS / "fig1c_eq42.yaml")
    assert isinstance(plants.make_plant(spec), InterfaceOnly)
    got = loop.run(res, tmp_path / "got.mcap", text, progress=False, writer="inline")
    assert got.status == ref.status == "ok"
    assert got.metrics == ref.metrics
    assert _payloads(tmp_path / "got.mcap") == _payloads(tmp_path / "ref.mcap")
