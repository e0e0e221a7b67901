"""A Ctrl-C while the record of the last 65 536 ticks goes to the metrics (mid-run) is held until the
hand-over is complete: the interrupted run's metrics cover exactly the ticks it ran, once each."""

import os
import signal

import pytest
import yaml

from smctl.experiment import prepare_data
from smctl.sim import loop

from conftest import EXPERIMENTS


def _spec(name, duration):
    data = yaml.safe_load((EXPERIMENTS / f"{name}.yaml").read_text())
    data["name"], data["duration"] = name, duration
    data.setdefault("metrics", {})["late_start"] = duration / 2
    data.pop("assertions", None)
    return prepare_data(data, f"{name}.yaml")


def _interrupt_inside(monkeypatch, cls, name):
    real = getattr(cls, name)
    calls = {"n": 0}

    def wrapped(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 1:
            os.kill(os.getpid(), signal.SIGINT)  # arrives in the middle of the hand-over
        return real(self, *a, **k)

    monkeypatch.setattr(cls, name, wrapped)
    return calls


def test_ctrl_c_inside_a_joint_flush(tmp_path, monkeypatch):
    from smctl.metrics.joint import JointMetrics

    spec, text, res = _spec("fig1a_sign_1us", 0.07)  # 70 000 ticks: one hand-over at tick 65 536
    calls = _interrupt_inside(monkeypatch, JointMetrics, "feed")
    r = loop.run(res, tmp_path / "run.mcap", text, progress=False, writer="inline")
    assert calls["n"] >= 1
    assert r.status == "interrupted"
    assert r.metrics["ticks"] == round(r.stopped_at / 1e-6) == 65537


@pytest.mark.slow
@pytest.mark.parametrize("writer", ["process", "inline"])
def test_ctrl_c_inside_a_work_space_flush(tmp_path, monkeypatch, writer):
    from smctl.sim.controllers.workspace import WorkspaceController

    spec, text, res = _spec("force", 66.0)  # 66 000 ticks at 1 ms
    calls = _interrupt_inside(monkeypatch, WorkspaceController, "flush")
    r = loop.run(res, tmp_path / "run.mcap", text, progress=False, writer=writer)
    assert calls["n"] >= 1
    assert r.status == "interrupted"
    assert r.metrics["ticks"] == round(r.stopped_at / 1e-3) == 65537
    assert r.metrics["force_error_settled"] is not None
