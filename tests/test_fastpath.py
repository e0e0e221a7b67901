"""The single-axis fast path (smctl.sim.fastpath) writes exactly the log and metrics of the general loop.

Both loops run the same spec; every message of every topic (log time and payload bytes, read back
with mcap's own reader) and the run's metrics must be equal. Fig. 1a shortened (a 1 MHz law, most
ticks without an event), Fig. 1c with law (42) on the firmware and with the float law driving, and
law (17) (the firmware runs no law) cover the fast path's branches.
"""

import pathlib

import pytest
from mcap.reader import make_reader

from smctl.experiment import prepare_data
from smctl.sim import fastpath, loop

from conftest import EXPERIMENTS


def _messages(path):
    out = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def _run(data, path, controller, fast, monkeypatch):
    import yaml

    monkeypatch.setattr(fastpath, "ENABLED", fast)
    spec, text, res = prepare_data(data, "t.yaml", controller)
    chosen = []
    real_select = fastpath.select
    monkeypatch.setattr(fastpath, "select", lambda ctl: chosen.append(real_select(ctl)) or chosen[-1])
    result = loop.run(res, path, yaml.safe_dump(data), progress=False, writer="inline")
    return result, chosen[0]


@pytest.mark.parametrize("name,duration,controller", [
    ("fig1a_sign_1us", 0.07, None),  # 70 000 ticks: the record goes to the metrics once mid-run
    ("fig1c_eq42", None, None),
    ("fig1c_eq42", None, "float"),
    ("fig1c_eq17", None, None),
])
def test_fast_path_writes_the_general_loops_log(tmp_path, monkeypatch, name, duration, controller):
    import yaml

    data = yaml.safe_load((EXPERIMENTS / f"{name}.yaml").read_text())
    data["name"] = name
    if duration:
        data["duration"] = duration
        data.setdefault("metrics", {})["late_start"] = duration / 2
    fast, chose_fast = _run(data, tmp_path / "fast.mcap", controller, True, monkeypatch)
    slow, chose_slow = _run(data, tmp_path / "slow.mcap", controller, False, monkeypatch)
    assert chose_fast is fastpath.ticks and chose_slow is None
    assert fast.status == slow.status == "ok"
    assert fast.metrics == slow.metrics
    a, b = _messages(tmp_path / "fast.mcap"), _messages(tmp_path / "slow.mcap")
    assert a.keys() == b.keys()
    for topic in a:
        assert a[topic] == b[topic], topic
    assert sum(len(v) for v in a.values()) > 1000


def test_fast_path_is_chosen_only_for_one_joint():
    """Several joints, the work-space node, or a plant with scheduled events: the general loop."""
    import yaml

    from smctl.sim.controllers.joint import JointController

    class Stub:
        pass

    for name, expect in (("fig1c_eq42", True), ("fig3_step", False), ("fig4_compliance", False)):
        data = yaml.safe_load((EXPERIMENTS / f"{name}.yaml").read_text())
        spec, _text, res = prepare_data(data, f"{name}.yaml")
        ctl = Stub.__new__(JointController) if "workspace" not in data else Stub()
        if isinstance(ctl, JointController):
            from smctl.sim.firmware import backend
            from smctl.plants import make_plant

            ctl.axes = list(range(len(spec.axes)))
            ctl.firmware = backend("python")
            ctl.plant = make_plant(spec)
        assert (fastpath.select(ctl) is not None) is expect, name


ONE_LINK_ARM = {
    "name": "arm1", "duration": 0.5,
    "plant": {"kind": "arm", "links": [{"length": 0.4, "mass": 1.0}], "rotor_inertia": [0.01],
              "torque_constant": [1.0], "initial_position": [0.0]},
    "axes": [{"controller": {"law": "eq42", "T": 0.001, "C": 15, "d": 100, "base": "previous", "derivative": "zoh"},
              "reference": {"kind": "step", "position": 0.01, "time": 0.0},
              "assertions": {"late_error_max": 1.0e-9}}],
}


def test_a_plant_that_replaces_its_lists_runs_in_the_general_loop(tmp_path):
    """A one-link arm replaces q, qd, cur every tick: the fast path (which holds them) must not run it;
    and a one-axis arm's own assertions are evaluated (this one is too tight: the run fails it)."""
    import json

    from smctl.experiment import execute

    spec, text, res = prepare_data(ONE_LINK_ARM, "arm1.yaml")
    summary = execute(spec, text, res, tmp_path, writer="inline")
    pos = [m[1] for m in _messages(tmp_path / "run.mcap")["/axis0/plant"]]
    positions = {json.loads(p)["position"] for p in pos}
    assert len(positions) > 100  # the plant moved (the fast path on stale lists logged 0.0 throughout)
    assert summary["metrics"]["late_error_max"] < 1e-3
    names = {a["name"]: a["ok"] for a in summary["assertions"]}
    assert names == {"axis0.late_error_max": False}
