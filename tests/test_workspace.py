"""The work-space controller (Fig. 4 and single tasks): arithmetic, theory, claims."""

import json
import math
import random

import numpy as np
import pytest
import yaml

from firmware_model.trig import cos_q30, sin_q30
from smctl.runlog.mcap.reader import open_run
from smctl.experiment import execute, prepare, prepare_data
from smctl.shadow.workspace import FloatWorkspace2

from conftest import EXPERIMENTS


def test_table_sine_error_bound():
    rng = random.Random(1)
    worst = 0.0
    for _ in range(50_000):
        a = rng.randrange(-(1 << 26), 1 << 26)
        th = a * 2 * math.pi / 2**24
        worst = max(worst, abs(sin_q30(a) / 2**30 - math.sin(th)), abs(cos_q30(a) / 2**30 - math.cos(th)))
    # documented: Taylor remainder (pi/4096)^3/6 = 7.5e-11 plus Q30 roundings of three products
    assert worst < 5e-9
    for a, s in ((0, 0.0), (1 << 22, 1.0), (1 << 23, 0.0), (3 << 22, -1.0)):
        assert sin_q30(a) / 2**30 == pytest.approx(s, abs=2e-9)


@pytest.mark.parametrize("wall", [1, -1])
def test_selection_tracks_until_the_force_reaches_its_reference(wall):
    """max of the increments in the coordinate out of the wall: free space -> tracking, pressed -> force."""
    m = [[2.0, 0.5], [0.5, 1.0]]
    law = FloatWorkspace2(1e-3, 1.0, 1.0, [20, 20], [100, 100], [100, 100], [1.0, 1.0], [10.0, 10.0],
                          [wall, wall], ["compliance", "compliance"], m, [5.0, 5.0], 20.0)
    q = [2.0, -1.2]
    x0 = (math.cos(q[0]) + math.cos(q[0] + q[1]), math.sin(q[0]) + math.sin(q[0] + q[1]))
    target = (x0[0] + wall * 0.05, x0[1] + wall * 0.05)  # a reference into the wall
    for _ in range(3):
        law.step(q, [0.0, 0.0], [0.0, 0.0], target)  # free space: no force
    assert law.branch == ["position", "position"]
    pressed = [-wall * 15.0, -wall * 15.0]  # the wall pushes back with 15 N > 10 N
    law.step(q, [0.0, 0.0], pressed, target)
    law.step(q, [0.0, 0.0], pressed, target)
    assert law.branch == ["force", "force"]


def _run(name, tmp_path, **changes):
    spec, text, res = prepare(EXPERIMENTS / f"{name}.yaml")
    for k, v in changes.items():
        setattr(spec, k, v)
    out = tmp_path / name
    out.mkdir()
    return execute(spec, text, res, out), out


@pytest.fixture(scope="module")
def fig4(tmp_path_factory):
    return _run("fig4_compliance", tmp_path_factory.mktemp("fig4"))


def test_fig4_meets_its_claims(fig4):
    summary, out = fig4
    assert summary["status"] == "ok"
    assert all(a["ok"] for a in summary["assertions"]), summary["assertions"]
    m = summary["metrics"]
    x, y = m["directions"]
    # the scenario happened: one contact with the receding x-wall, two with the floor (before and after its drop)
    assert x["contacts"] == 1 and y["contacts"] == 2
    log = open_run(out)
    br = {i: {round(msg["t"], 3): msg["branch"] for _, _, msg in log.messages([f"/axis{i}/fixed"])} for i in (0, 1)}
    assert br[0][0.5] == 0 and br[1][0.5] == 0  # free space: tracking in both
    assert br[0][1.5] == 1 and br[1][1.5] == 1  # force control in both before the floor drops
    assert br[1][2.1] == 0  # the floor dropped away: tracking again in y
    assert br[0][3.0] == 1 and br[1][3.0] == 1  # force control in both when the mass changes
    # the x force follows the receding wall at its reference to the end
    f = [(-1) * msg["force"] for _, _, msg in log.messages(["/axis0/plant"]) if msg["t"] > 5.0]
    assert abs(np.mean(f) - 10.0) < 0.05


def test_fig4_integration_step_is_converged(tmp_path):
    """The spec's RK4 step (one per 1 ms tick) against 1/8 of it, through the contacts in x and y and the
    floor's drop (first 2.5 s): the tip and the contact forces are the same within what the claims resolve."""
    data = yaml.safe_load((EXPERIMENTS / "fig4_compliance.yaml").read_text())
    assert data["plant"]["integration_step"] == 1e-3
    runs = {}
    for h in (1e-3, 1.25e-4):
        data["duration"] = 2.5
        data["plant"]["integration_step"] = h
        spec, text, res = prepare_data(data, f"fig4 h={h:g}")
        out = tmp_path / f"h{h:g}"
        out.mkdir()
        summary = execute(spec, text, res, out)
        assert summary["status"] == "ok"
        runs[h] = {i: np.array([(m["position"], m["force"]) for _, _, m in open_run(out).messages([f"/axis{i}/plant"])])
                   for i in (0, 1)}
    for i in (0, 1):
        a, b = runs[1e-3][i], runs[1.25e-4][i]
        assert a.shape == b.shape and np.max(np.abs(b[:, 1])) > 5.0  # contact in this direction happened
        assert np.max(np.abs(a[:, 0] - b[:, 0])) < 1e-4  # m
        assert np.max(np.abs(a[:, 1] - b[:, 1])) < 0.01  # N


def test_force_law_theory_linear_zone(tmp_path):
    """sigma_F = F_ref - F_s is measured directly, so (20) gives sigma(k) ~ (1 - T d) sigma(k-1) once the
    true force gain k F_s is near the nominal k F_ref: fit the decay between 3 N and 0.3 N."""
    summary, out = _run("force", tmp_path)
    assert summary["status"] == "ok" and all(a["ok"] for a in summary["assertions"])
    s = np.array([m["sigma"] for _, _, m in open_run(out).messages(["/axis1/fixed"])])
    k = np.nonzero((np.abs(s) < 3.0) & (np.abs(s) > 0.3))[0]
    k = k[: np.argmax(np.diff(k) > 5)] if np.any(np.diff(k) > 5) else k  # the first passage only
    slope = np.polyfit(k, np.log(np.abs(s[k])), 1)[0]
    assert math.exp(slope) == pytest.approx(1 - 1e-3 * 100.0, abs=0.03)


@pytest.fixture(scope="module")
def impedance(tmp_path_factory):
    return _run("impedance", tmp_path_factory.mktemp("impedance"))


def test_impedance_law_theory_linear_zone(impedance):
    """The impedance manifold sigma = (D/K) e + de/dt + F/K (the firmware's, as logged) goes to zero
    by (20), sigma(k) ~ (1 - T d) sigma(k-1): the tip starts 2 cm above its reference, pressed on
    the floor, and the law is not saturated. Fit the decay over the first passage from 80 % to 2 %
    of sigma(0)."""
    summary, out = impedance
    s = np.array([m["sigma"] for _, _, m in open_run(out).messages(["/axis1/fixed"])])
    s0 = s[0]
    assert abs(s0) > 0.1  # a real transient (m/s)
    k = np.nonzero((np.abs(s) < 0.8 * abs(s0)) & (np.abs(s) > 0.02 * abs(s0)))[0]
    k = k[: np.argmax(np.diff(k) > 5)] if np.any(np.diff(k) > 5) else k  # the first passage only
    assert len(k) > 20
    slope = np.polyfit(k, np.log(np.abs(s[k])), 1)[0]
    data = yaml.safe_load((EXPERIMENTS / "impedance.yaml").read_text())
    c = data["workspace"]["controller"]
    assert math.exp(slope) == pytest.approx(1 - c["T"] * c["d"][1], abs=0.02)


def test_impedance_target_is_achieved(impedance):
    summary, out = impedance
    assert summary["status"] == "ok" and all(a["ok"] for a in summary["assertions"])
    data = yaml.safe_load((EXPERIMENTS / "impedance.yaml").read_text())
    D = data["workspace"]["directions"][1]["stiffness"]
    y_ref = data["workspace"]["directions"][1]["reference"]["offset"]
    wall = data["plant"]["walls"][0]
    H, y_w = wall["stiffness"], wall["position"]
    # independent equilibrium: H dz^1.5 = D (y_w - dz - y_ref), by bisection on the penetration dz
    lo, hi = 0.0, y_w - y_ref
    for _ in range(100):
        dz = 0.5 * (lo + hi)
        if H * dz**1.5 > D * (y_w - dz - y_ref):
            hi = dz
        else:
            lo = dz
    f_expected = H * dz**1.5
    y = summary["metrics"]["directions"][1]
    assert y["impedance_force"] == pytest.approx(f_expected, rel=0.01)


def test_fixed_and_float_agree_within_the_stated_bound(fig4):
    summary, out = fig4
    log = open_run(out)
    lsb = json.loads(log.metadata()["smctl.run"]["lsb"])["iref_raw"]
    for i in (0, 1):
        fx = [m["iref_raw"] for _, _, m in log.messages([f"/axis{i}/fixed"])]
        fl = [m["iref"] for _, _, m in log.messages([f"/axis{i}/float"])]
        worst = max(abs(a * lsb - b) for a, b in zip(fx, fl))
        assert worst <= 256 * lsb
        assert worst == pytest.approx(summary["metrics"]["directions"][i]["fixed_float_max_diff"], rel=1e-9)


def test_compare_reports_work_space_units(fig4):
    """smctl compare on a work-space run: the tip's errors are in m, not rad as on a joint axis."""
    from smctl.analysis.compare import compare_runs, shadow_compare

    summary, out = fig4
    units = {(s.axis, s.signal): s.unit for s in shadow_compare(out).signals}
    assert units[(0, "error")] == units[(1, "error")] == "m" and units[(0, "iref")] == "A"
    runs = {r.signal: r.unit for r in compare_runs(out, out, ["/axis1/plant.position", "/axis1/plant.joint_position"]).signals}
    assert runs == {"/axis1/plant.position": "m", "/axis1/plant.joint_position": "rad"}


class _WsHal:
    """A fake HAL on a real two-link plant: 24-bit encoders, 16-bit ADCs, no force sensor."""

    def __init__(self, plant):
        self.plant = plant
        self.out = [0, 0]

    def read_encoder_j(self, j):
        return math.floor(self.plant.q[j] / (2 * math.pi / 2**24))

    def read_current_adc_j(self, j):
        return math.floor(self.plant.cur[j] / (80.0 / 2**16) + 0.5) + (1 << 15)

    def read_force(self, i):
        return 0

    def write_current_ref_j(self, j, raw):
        self.out[j] = raw

    def can_send(self, can_id, data):
        pass


def test_workspace_tracking_law_theory_linear_zone():
    """Table 3 row 4: after a small step in free space, sigma of the work-space tracking manifold decays as
    (1 - T d) per tick once the difference estimator's fast pair (|z| = 0.75 here) has died out: the
    linear closed loop (tests/test_theory.py's matrix, C = 20, d = 100) has its sigma pole at 0.898."""
    from firmware_model.params import WsDesign, compile_workspace
    from firmware_model.protocol import STATE_RUN, WS_TRACKING
    from firmware_model.registers import WS_POS_Q
    from firmware_model.workspace import WorkspaceNode
    from smctl.plants.arm_model import Arm2
    from smctl.plants.arm import ArmPlant

    q0 = [2.0794931686378844, -1.2661036727794988]
    model = Arm2([1.0, 1.0], [0.5, 1.0], [0.02, 0.02], g0=0.0)  # no gravity: the loop alone
    plant = ArmPlant(model, [5.0, 5.0], q0, integration_step=2.5e-4)
    m_nom = Arm2([1.0, 1.0], [0.5, 1.0], [0.02, 0.02]).mass_matrix(q0)
    T, C, d = 1e-3, 20.0, 100.0
    comp = compile_workspace(WsDesign(T=T, lengths=(1.0, 1.0), C=(C, C), d=(d, d), d_force=(d, d), h1=(0.0, 0.0),
                                      walls=(0, 0), modes=(WS_TRACKING, WS_TRACKING), m_nominal=m_nom,
                                      kt=(5.0, 5.0), encoder_bits=24, adc_bits=16))
    hal = _WsHal(plant)
    node = WorkspaceNode(5, hal)
    node._apply(dict(comp.values))
    node.state = STATE_RUN
    x0 = model.tip(q0)
    node.ref = [round((x0[0] + 0.005) * 2**24), round(x0[1] * 2**24)]  # a 5 mm step in x (Q24 m)
    float_law = FloatWorkspace2(T, 1.0, 1.0, [C, C], [d, d], [d, d], [1.0, 1.0], [0.0, 0.0], [0, 0],
                                ["tracking", "tracking"], m_nom, [5.0, 5.0], 20.0)
    sig_fixed, sig_float = [], []
    for k in range(40):
        node.tick()
        qs = [node.enc2[j] * 2 * math.pi / 2**24 for j in (0, 1)]
        ims = [(node.adc2[j] - (1 << 15)) * 80.0 / 2**16 for j in (0, 1)]
        float_law.step(qs, ims, [0.0, 0.0], (node.ref[0] * 2.0**-24, node.ref[1] * 2.0**-24))
        sig_fixed.append(node.sp[0] * 2.0**-WS_POS_Q)
        sig_float.append(float_law.sigma[0])
        assert not any(node.clipped2)
        plant.advance(k * T, T, [hal.out[j] * 2.0**-16 for j in (0, 1)])
    for sig in (sig_fixed, sig_float):
        k = np.arange(12, 28)
        slope = np.polyfit(k, np.log(np.abs(np.asarray(sig)[k])), 1)[0]  # encoder noise: fit, not tick ratios
        assert math.exp(slope) == pytest.approx(1 - T * d, abs=0.015)


def test_mode_change_arrives_over_can(tmp_path):
    """A scheduled mode change travels in WsCommand frames; the node switches when it latches it."""
    from smctl.experiment import prepare_data

    data = yaml.safe_load((EXPERIMENTS / "force.yaml").read_text())
    y = data["workspace"]["directions"][1]
    y["mode"] = "tracking"  # hold where it rests first ...
    y["reference"] = {"kind": "hold", "offset": 1.34785}
    y["schedule"] = [{"time": 0.3, "mode": "force"}]  # ... then push with 10 N
    data["duration"] = 1.0
    data["workspace"]["assertions"] = {}
    spec, text, res = prepare_data(data, "mode_change.yaml")
    out = tmp_path / "run"
    out.mkdir()
    summary = execute(spec, text, res, out)
    assert summary["status"] == "ok"
    log = open_run(out)
    cmds = [(t, m["ModeY"]) for _, t, m in log.messages(["/can/decoded/Axis0_WsCommand"])]
    t0 = int(log.metadata()["smctl.run"]["t0_ns"])
    # the command is event-driven: sent at configuration (tracking), then once when it changes (force)
    assert [mode for _, mode in cmds] == [0, 1]
    assert 0.29 < (cmds[1][0] - t0) / 1e9 < 0.30  # sent in the cycle before the tick at 0.3 s
    br = [(m["t"], m["branch"], m["force"]) for _, _, m in log.messages(["/axis1/fixed"])]
    assert all(b == 0 for t, b, _ in br if t < 0.29)
    assert all(b == 1 for t, b, _ in br if t > 0.31)
    late = [f for t, _, f in br if t > 0.8]
    assert abs(np.mean(late) - 10.0) < 0.1  # the force reference is reached after the switch
