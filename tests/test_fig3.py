"""Fig. 3 on the 3-link direct-drive arm: one drive per joint, law (42) (Table 3, row 3)."""

import numpy as np
import pytest

from smctl.runlog.mcap.reader import open_run
from smctl.experiment import execute, prepare

from conftest import EXPERIMENTS


def _run(name, tmp_path_factory):
    spec, text, res = prepare(EXPERIMENTS / f"{name}.yaml")
    out = tmp_path_factory.mktemp(name)
    return execute(spec, text, res, out), out


@pytest.fixture(scope="module")
def step(tmp_path_factory):
    return _run("fig3_step", tmp_path_factory)


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    return _run("fig3_step_coupled", tmp_path_factory)


def _joint(out, j):
    msgs = [m for _, _, m in open_run(out).messages([f"/axis{j}/plant"])]
    return np.array([m["t"] for m in msgs]), np.array([m["position"] for m in msgs]), np.array([m["reference"] for m in msgs])


def test_step_meets_its_assertions(step):
    summary, out = step
    assert summary["status"] == "ok"
    names = {a["name"] for a in summary["assertions"]}
    assert {"axis1.steady_state_error_max", "axis1.overshoot_max", "axis1.late_error_max"} <= names
    assert all(a["ok"] for a in summary["assertions"]), summary["assertions"]
    t, q, r = _joint(out, 1)
    assert r[-1] - r[0] == pytest.approx(0.01, abs=1e-6)  # the 0.01 rad step really happened


def test_joint_law_theory_linear_zone_on_the_arm(step):
    """Law (42) on joint 2 of the coupled arm (Table 3, row 3): after the step, sigma(k) ~ (1 - T d)
    sigma(k-1). The step itself kicks the derivative estimate for two ticks; fit from there while
    sigma is above 5 % of its value (the encoder's counts make the rest noise)."""
    import math

    import yaml

    summary, out = step
    ms = [m for _, _, m in open_run(out).messages(["/axis1/fixed"])]
    t = np.array([m["t"] for m in ms])
    s = np.array([m["sigma"] for m in ms])
    seg = s[np.argmax(t >= 0.5) + 2:]
    assert seg[0] > 0.1  # rad/s: C * 0.01 plus the velocity the step started
    above = np.abs(seg) > 0.05 * seg[0]
    k = np.arange(np.argmin(above))  # the first passage down to 5 %
    assert len(k) > 15
    c = yaml.safe_load((EXPERIMENTS / "fig3_step.yaml").read_text())["axes"][1]["controller"]
    slope = np.polyfit(k, np.log(np.abs(seg[k])), 1)[0]
    assert math.exp(slope) == pytest.approx(1 - c["T"] * c["d"], abs=0.02)


def test_coupled_step_barely_changes(step, coupled):
    summary, out = coupled
    assert summary["status"] == "ok" and all(a["ok"] for a in summary["assertions"]), summary["assertions"]
    t, q_step, _ = _joint(step[1], 1)
    t2, q_cpl, _ = _joint(out, 1)
    _, q3, _ = _joint(out, 2)
    assert np.ptp(q3) > 0.5  # joint 3 really swings (0.6 rad peak to peak)
    after = t >= 0.5
    # the same step response to within 2 % of the step while joint 3's swing of 0.6 rad at up to
    # 12 rad/s^2 acts on joint 2 as a coupling disturbance
    assert np.max(np.abs(q_step[after] - q_cpl[after])) < 0.02 * 0.01


@pytest.mark.slow
def test_cosine_tracking(tmp_path_factory):
    summary, out = _run("fig3_cosine", tmp_path_factory)
    assert summary["status"] == "ok" and all(a["ok"] for a in summary["assertions"]), summary["assertions"]
    t, q, r = _joint(out, 1)
    assert np.ptp(r) == pytest.approx(0.2, rel=1e-3)  # a real 0.1 rad-amplitude cosine
    late = t >= 1.0
    assert np.max(np.abs(r[late] - q[late])) < 0.001 * np.ptp(r)  # tracking error below 0.1 % of the swing


def test_every_joint_shadow_is_reported_and_bounded(step):
    summary, out = step
    per_axis = summary["metrics"]["axes"]
    assert len(per_axis) == 3
    for m in per_axis:
        # base: previous integrates its own output, so the float shadow drifts; it stays within 64 LSB (1 mA)
        assert m["fixed_float_max_lsb"] is not None and m["fixed_float_max_lsb"] <= 64
