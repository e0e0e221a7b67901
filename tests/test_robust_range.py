"""The robust range of the gain ratio from the full sampled loop (smctl/resolve/robust.py, issue 11).

What is checked, and against what:

* the loops' matrices and bounds against loops written here independently, in the sigma form of the
  paper (the shadow law's and docs/paper.md's appendix's form, not the firmware's FIR taps), scanned
  with numpy;
* the bounds against time-stepping: the float laws of smctl/shadow on an exactly integrated double
  integrator, and the real smctl simulation (firmware, CAN, plant) with the plant's gain set to r
  times the nominal just inside and just outside each bound: inside the error (or the force ripple)
  decays, outside it grows or stays in a limit cycle;
* the numbers issue 11 quotes (Fig. 1c zoh ~0.11; Fig. 4's force loop 0.12 at d_F = 30, 0.36 at
  d_F = 100);
* the warning of `smctl validate` and `smctl run` (exit code unchanged, recorded in the metadata),
  and no warning for the shipped specs.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import yaml

from smctl.resolve import robust

from sampled_loops import eq42_sigma_form

ROOT = pathlib.Path(__file__).resolve().parents[1]
T = 1e-3


# --------------------------------------------------------------------------- independent models (numpy)


def sigma_form_joint(C, d, G, r, derivative):
    """Law (42) with T^-1 in sigma form on a double integrator of gain r G (ZOH): state [x1, x2, u1,
    u2, e1, e2, s1] (tests/sampled_loops.py, as docs/paper.md's appendix builds it)."""
    return eq42_sigma_form(T, C, d, G, derivative, r)


def sigma_form_force(dF, H, F0, k, r):
    """Law (47) with T^-1 against (45) linearised at F0, H1 = k F0 (docs/paper.md's appendix)."""
    Ks, c = 1.5 * H * (F0 / H) ** (1 / 3), k * F0
    A = np.zeros((4, 4))
    for i in range(4):
        p, v, a1, s1 = np.eye(4)[i]
        s = -(Ks * p + c * v)
        a = a1 + r * ((1 + T * dF) * s - s1) / (T * c)
        A[:, i] = [p + T * v + T * T / 2 * a, v + T * a, a, s]
    return A


def numpy_bounds(make):
    """The interval of r containing 1 where max |eig| < 1: a scan and bisection with numpy."""
    def ok(r):
        return max(abs(np.linalg.eigvals(make(r)))) < 1.0

    assert ok(1.0)
    grid = np.geomspace(1e-3, 10.0, 400)
    lo_out = max([r for r in grid if r < 1 and not ok(r)], default=None)
    hi_out = min([r for r in grid if r > 1 and not ok(r)], default=None)

    def bisect(a, b):  # a stable, b unstable
        for _ in range(60):
            m = math.sqrt(a * b)
            a, b = (m, b) if ok(m) else (a, m)
        return a

    lo = None if lo_out is None else bisect(min(r for r in grid if r > lo_out), lo_out)
    hi = None if hi_out is None else bisect(max(r for r in grid if r < hi_out), hi_out)
    return lo, hi


@pytest.mark.parametrize("C, d, G, derivative", [(100.0, 800.0, 4.0, "zoh"), (15.0, 100.0, 5.119, "zoh"),
                                                  (15.0, 100.0, 1.917, "difference"),
                                                  (20.0, 100.0, 1.0, "difference")])
def test_joint_bounds_match_the_sigma_form_loop(C, d, G, derivative):
    for base in ("measured", "previous"):
        rr = robust.joint_range("eq42", T, C, d, G, derivative, base)
        lo, hi = numpy_bounds(lambda r: sigma_form_joint(C, d, G, r, derivative))
        assert rr.lower == pytest.approx(lo, rel=1e-6) and rr.upper == pytest.approx(hi, rel=1e-6)
        for r in (0.05, 0.3, 1.0, 1.7, 2.5):  # the same loop: the same spectral radius everywhere
            A = np.array(robust.joint_eq42(T, C, d, G, derivative, base, r))
            assert max(abs(np.linalg.eigvals(A))) == pytest.approx(
                max(abs(np.linalg.eigvals(sigma_form_joint(C, d, G, r, derivative)))), rel=1e-9)


def test_difference_at_fig1c_gains_does_not_contain_one():
    rr = robust.joint_range("eq42", T, 100.0, 800.0, 4.0, "difference", "measured")
    assert not rr.contains_one and rr.radius_at_one == pytest.approx(
        max(abs(np.linalg.eigvals(sigma_form_joint(100, 800, 4.0, 1.0, "difference")))), rel=1e-9)
    assert rr.radius_at_one > 1.1 and rr.lower is None and rr.upper is None
    (lo, hi), = rr.intervals  # stable only well below the nominal (docs/paper.md, section 8: 0.169 - 0.660)
    assert 0.15 < lo < hi < 0.7


@pytest.mark.parametrize("H, dF", [(10000.0, 100.0), (10000.0, 30.0), (5000.0, 100.0), (5000.0, 30.0)])
def test_force_bounds_match_the_appendix_loop(H, dF):
    ks, c = robust.contact_linear(H, 0.1, 10.0)
    rr = robust.robust_range(robust.force_loop(T, dF, c, ks, c, "gain", 1.0), "y force", "r", "m")
    lo, hi = numpy_bounds(lambda r: sigma_form_force(dF, H, 10.0, 0.1, r))
    assert rr.lower == pytest.approx(lo, rel=1e-6) and rr.upper == pytest.approx(hi, rel=1e-6)


def test_the_numbers_of_issue_11():
    """Fig. 1c with zoh: lower bound about 0.11; Fig. 4's y force loop (H = 10000, k = 0.1, 10 N):
    0.12 with d_F = 30 and 0.36 with d_F = 100, which the paper's mass change (r ~ 0.25-0.33) crosses."""
    fig1c = robust.joint_range("eq42", T, 100.0, 800.0, 4.0, "zoh", "measured")
    assert round(fig1c.lower, 2) == 0.11
    ks, c = robust.contact_linear(10000.0, 0.1, 10.0)
    for dF, expected in ((30.0, 0.12), (100.0, 0.36)):
        rr = robust.robust_range(robust.force_loop(T, dF, c, ks, c, "gain", 1.0), "y force", "r", "m")
        assert round(rr.lower, 2) == expected
    assert robust.force_loop(T, 100.0, c, ks, c, "gain", 1.0).radius(0.3) > 1.0  # the mass change at d_F = 100
    assert robust.force_loop(T, 30.0, c, ks, c, "gain", 1.0).radius(0.25) < 1.0  # ... and at d_F = 30


def test_the_tips_reaction_moves_the_force_bounds_little():
    """The force loop leaves out Jaco M^-1 Jaco^T dF in the tip's acceleration; with Lambda^-1 up to
    1 1/kg (Fig. 4's contact pose: 0.63 and 0.98) the lower bound moves by less than 0.01."""
    ks, c = robust.contact_linear(10000.0, 0.1, 10.0)
    for dF in (100.0, 30.0):
        bare = robust.robust_range(robust.force_loop(T, dF, c, ks, c, "gain", 1.0), "", "", "")
        for lam in (0.5, 1.0):
            loop = robust.Loop(lambda r: robust.ws_force(T, dF, c, ks, c, r=r, lam=lam))
            lo = robust.robust_range(loop, "", "", "").lower
            assert 0.0 < bare.lower - lo < 0.01, (dF, lam, lo, bare.lower)


def test_the_contacts_zoh_is_the_matrix_exponential():
    linalg = pytest.importorskip("scipy.linalg")
    ks, c = robust.contact_linear(10000.0, 0.1, 10.0)
    for lam in (0.5, 1.0, 5.0):
        Phi, Gam = robust._zoh_contact(T, ks, c, lam)
        E = linalg.expm(np.array([[0, 1, 0], [-lam * ks, -lam * c, 1], [0, 0, 0]]) * T)
        assert np.allclose(np.array(Phi), E[:2, :2], rtol=1e-12, atol=1e-15)
        assert np.allclose(np.array(Gam), E[:2, 2], rtol=1e-12, atol=1e-18)


# --------------------------------------------------------------------------- time-stepping: the shadow laws


def _step_plant(x1, x2, u, g):
    return x1 + T * x2 + 0.5 * T * T * g * u, x2 + T * g * u


def _envelope_growth(law_step, g, n=3000):
    """max |x1| over the last 500 steps over the max over steps 500..1000 (no saturation)."""
    x1, x2, u = 1e-3, 0.0, 0.0
    xs = []
    for _ in range(n):
        u = law_step(-x1, u)
        x1, x2 = _step_plant(x1, x2, u, g)
        xs.append(abs(x1))
    return max(xs[-500:]) / max(xs[500:1000])


@pytest.mark.parametrize("C, d, derivative", [(100.0, 800.0, "zoh"), (15.0, 100.0, "zoh"), (15.0, 100.0, "difference")])
def test_float_eq42_decays_inside_and_grows_outside(C, d, derivative):
    from smctl.shadow.joint import FloatEq42

    G = 4.0
    rr = robust.joint_range("eq42", T, C, d, G, derivative, "measured")
    for r, grows in ((rr.lower * 0.9, True), (rr.lower * 1.1, False), (rr.upper * 0.97, False), (rr.upper * 1.03, True)):
        law = FloatEq42(T, C, d, G, limit=1e30, base="measured", derivative=derivative)
        growth = _envelope_growth(law.step, r * G)
        assert (growth > 1.0) == grows, (r, growth)


def test_float_eq17_decays_inside_and_grows_outside():
    from smctl.shadow.joint import FloatEq17

    C, d, G = 100.0, 800.0, 4.0
    rr = robust.joint_range("eq17", T, C, d, G, "difference", "measured")
    for r, grows in ((rr.lower * 0.9, True), (rr.lower * 1.1, False), (rr.upper * 0.97, False), (rr.upper * 1.03, True)):
        law = FloatEq17(T, C, d, G, limit=1e30)
        g = r * G
        x1, x2, xs = 1e-3, 0.0, []
        for _ in range(3000):
            acc = g * law.u  # the true acceleration of the held current
            u = law.step_exact(-C * x1 - x2, -C * x2 - acc)
            x1, x2 = _step_plant(x1, x2, u, g)
            xs.append(abs(x1))
        assert (max(xs[-500:]) / max(xs[500:1000]) > 1.0) == grows, r


# --------------------------------------------------------------------------- the real simulation


def _simulate(base, edit, topic):
    """Run a shipped spec with ``edit`` applied (assertions off) through smctl's run function; the
    logged columns of ``topic`` and the resolved spec."""
    import tempfile

    from smctl.analysis.run import load_run, read_columns
    from smctl.experiment import prepare_data
    from smctl.sim.loop import run

    data = yaml.safe_load((ROOT / "experiments" / base).read_text())
    data.pop("assertions", None)
    if "workspace" in data:
        data["workspace"].pop("assertions", None)
    edit(data)
    spec, text, res = prepare_data(data, base)
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "run.mcap"
        result = run(res, path, text, progress=False, writer="inline")
        assert result.status == "ok", result.message
        cols = read_columns(load_run(path).log, {topic: None})[topic]
    return cols, res


def _windows(values, f):
    n = len(values)
    return [f(values[int(n * a / 10):int(n * (a + 1) / 10)]) for a in range(10)]


@pytest.mark.parametrize("spec, law", [("fig1c_eq42.yaml", "eq42"), ("fig1c_eq17.yaml", "eq17")])
def test_fig1c_run_at_ratios_just_inside_and_outside(spec, law):
    """plant.gain = r x 4 with the law designed for 4; a 1e-4 rad step, no load, 0.4 s: inside the
    range the error decays below 5 % of the step, outside it stays above 30 % (limit cycle at the
    current limit) or grows. Ratios 10-20 % inside/outside the lower bound, 5-7 % at the upper."""
    rr = robust.joint_range(law, T, 100.0, 800.0, 4.0, "zoh", "measured")
    cases = [(rr.lower * 0.82, False), (rr.lower * 1.18, True), (rr.upper * 0.94, True), (rr.upper * 1.06, False)]
    for r, decays in cases:
        def edit(d, r=r):
            d["duration"] = 0.4
            d["plant"]["gain"] = 4.0 * r
            d["plant"]["load"] = {"kind": "constant", "i0": 0.0}
            d["controller"]["nominal_gain"] = 4.0
            d["reference"] = {"kind": "step", "position": 1e-4, "time": 0.0}
            d["metrics"]["late_start"] = 0.2

        cols, res = _simulate(spec, edit, "/axis0/plant")
        err = _windows(np.abs(cols.col("reference") - cols.col("position")), np.max)
        assert (err[-1] < 0.05e-4) == decays and (err[-1] > 0.3e-4) == (not decays), (law, r, err)
        assert bool(res.warnings) == (not decays), (r, [w.message for w in res.warnings])


def _force_ratio_masses(ry):
    """The scale s of force.yaml's nominal masses (0.5, 1.0) kg whose work-space gain ratio in y at the
    initial pose is ``ry`` (affine in s; the off-diagonal terms stay below 0.02)."""
    from smctl.resolve.workspace import workspace_gain_ratios
    from smctl.spec.experiment import parse_spec

    def R(s):
        d = yaml.safe_load((ROOT / "experiments" / "force.yaml").read_text())
        d["workspace"]["controller"]["nominal_masses"] = [0.5 * s, 1.0 * s]
        return workspace_gain_ratios(parse_spec(d, "force.yaml"))[0][3]

    a, b = R(0.0)[1][1], R(1.0)[1][1] - R(0.0)[1][1]
    s = (ry - a) / b
    assert abs(R(s)[1][1] - ry) < 1e-9 and abs(R(s)[0][1]) < 0.02 and abs(R(s)[1][0]) < 0.02
    return float(s)


@pytest.mark.parametrize("d_force, duration", [(100.0, 0.8), (30.0, 1.2)])
def test_force_run_at_arm_gain_ratios_just_inside_and_outside_the_lower_bound(d_force, duration):
    """force.yaml (the tip pressed on the floor, 10 N) with the nominal masses scaled so that the arm's
    work-space gain in y is r times the nominal: the force ripple dies out just inside the lower bound
    and stays (a limit cycle) just outside: the bound that Fig. 4's mass change crosses at d_F = 100."""
    ks, c = robust.contact_linear(10000.0, 0.1, 10.0)
    rr = robust.robust_range(robust.force_loop(T, d_force, c, ks, c, "gain", 1.0), "y force", "r", "m")
    for r, decays in ((rr.lower * 0.87, False), (rr.lower * 1.13, True)):
        s = _force_ratio_masses(r)

        def edit(d, s=s):
            d["duration"] = duration
            d["workspace"]["controller"]["nominal_masses"] = [0.5 * s, 1.0 * s]
            d["workspace"]["controller"]["d_force"] = [d_force, d_force]

        cols, res = _simulate("force.yaml", edit, "/axis1/plant")
        ripple = _windows(cols.col("force"), np.ptp)
        if decays:  # (at d_F = 30 the decay is slow: the spectral radius is 0.998 there)
            assert ripple[-1] < 0.2 * ripple[1] and ripple[-1] < ripple[-2] < ripple[-3], (r, ripple)
        else:
            assert ripple[-1] > 0.8 * ripple[1] and ripple[-1] > 0.1, (r, ripple)
        assert any("y force loop" in w.message for w in res.warnings) == (not decays)


def test_force_run_at_contact_gain_ratios_just_inside_and_outside():
    """force.yaml with the wall's damping k set to rho x 0.1 s/m (the controller keeps 0.1: H1 = 1 N s/m):
    the contact-gain ratio rho = k F / H1 just inside and outside both ends of its range."""
    ks, c = robust.contact_linear(10000.0, 0.1, 10.0)
    rr = robust.robust_range(robust.force_loop(T, 100.0, c, ks, c, "contact", 1.0), "y force contact", "rho", "m")
    assert 0.8 < rr.lower < 0.9 and 1.85 < rr.upper < 1.95
    for rho, decays in ((rr.lower * 0.9, False), (rr.lower * 1.1, True), (rr.upper * 0.95, True), (rr.upper * 1.05, False)):
        def edit(d, rho=rho):
            d["duration"] = 0.8
            d["plant"]["walls"][0]["damping"] = 0.1 * rho

        cols, res = _simulate("force.yaml", edit, "/axis1/plant")
        ripple = _windows(cols.col("force"), np.ptp)
        assert (ripple[-1] < 0.05) == decays and (ripple[-1] > 0.1) == (not decays), (rho, ripple)
        assert any("contact gain" in w.message for w in res.warnings) == (not decays)


# --------------------------------------------------------------------------- resolve, validate, run


def _shipped_experiments():
    for path in sorted((ROOT / "experiments").glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        if not ("base" in data and "duration" not in data):
            yield path


@pytest.mark.parametrize("path", list(_shipped_experiments()), ids=lambda p: p.name)
def test_shipped_specs_have_no_warning_and_report_both_bounds(path):
    from smctl.experiment import prepare

    spec, _text, res = prepare(path)
    assert res.warnings == []
    resolved = json.loads(json.dumps(res.as_dict()))
    assert resolved["warnings"] == []
    if spec.workspace is not None:
        assert res.robust_workspace and all(r.contains_one and r.lower is not None and r.upper is not None
                                            for r in res.robust_workspace)
        assert {r["loop"] for r in resolved["robust_workspace"]} >= {"x tracking" if
                                                                     spec.workspace.directions[0].mode != "impedance"
                                                                     else "x impedance"}
    for ax in res.axes if spec.workspace is None else []:
        full = resolved["axes"][ax.index]["robust_gain_ratio_range_full"]
        if ax.law == "sign":
            assert full is None
        else:
            assert 0.0 < full["lower"] < 1.0 < full["upper"] and full["model"]


def test_sweep_points_have_no_warning():
    from smctl.sweep.load import load_sweep
    from smctl.experiment import prepare_data

    for name in ("robustness_mc.yaml", "fig2a_sweep.yaml", "fig2b_sweep.yaml"):
        sw = load_sweep(ROOT / "experiments" / name)
        assert sw.points
        for point in sw.points:
            _spec, _text, res = prepare_data(point.data, point.label)
            assert res.warnings == [], (name, [w.message for w in res.warnings])


def test_fig4_with_the_papers_d_force_warns_about_the_mass_change():
    from smctl.experiment import prepare_data

    data = yaml.safe_load((ROOT / "experiments" / "fig4_compliance.yaml").read_text())
    data["workspace"]["controller"]["d_force"] = [100.0, 100.0]
    _spec, _text, res = prepare_data(data, "fig4_compliance.yaml")
    (w,) = res.warnings
    assert w.field == "plant.mass_changes.0" and "y force loop" in w.message and "0.3084" in w.message


def test_an_arm_axis_with_a_far_too_small_nominal_gain_warns():
    from smctl.experiment import prepare_data

    data = yaml.safe_load((ROOT / "experiments" / "fig3_step.yaml").read_text())
    data["axes"][2]["controller"] = dict(data["axes"][2]["controller"], nominal_gain=3.0)  # true 8.662: r = 2.89
    _spec, _text, res = prepare_data(data, "fig3_step.yaml")
    (w,) = res.warnings
    assert w.field == "axes.2.controller.nominal_gain" and "r = 2.887" in w.message


def _gain8(tmp_path):
    data = yaml.safe_load((ROOT / "experiments" / "fig1c_eq42.yaml").read_text())
    data["plant"]["gain"] = 8.0
    data["controller"]["nominal_gain"] = 4.0
    data["duration"] = 0.1
    data["metrics"]["late_start"] = 0.05
    path = tmp_path / "gain8.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _cli(*args):
    env = dict(os.environ, COLUMNS="200", TERM="dumb", SMCTL_LOG_WRITER="inline")
    env.pop("FORCE_COLOR", None)
    return subprocess.run([sys.executable, "-m", "smctl.cli", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)


def test_validate_warns_for_gain_8_against_nominal_4_and_exits_0(tmp_path):
    proc = _cli("validate", str(_gain8(tmp_path)))
    assert proc.returncode == 0, proc.stderr
    assert "gain8: valid, 1 warning" in proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.startswith("warning: ")]
    assert len(lines) == 1, proc.stderr
    assert "plant.gain" in lines[0] and "r = 2" in lines[0] and "outside the robust range 0.1096 < r < 1.546" in lines[0]
    assert "full sampled loop" in proc.stdout and "sigma-only model (18)" in proc.stdout


def test_validate_of_a_shipped_spec_prints_no_warning():
    proc = _cli("validate", "experiments/fig1c_eq42.yaml")
    assert proc.returncode == 0 and "warning" not in proc.stderr, proc.stderr
    assert "0.1096 < r < 1.546" in proc.stdout


@pytest.mark.slow
def test_run_prints_the_warning_records_it_and_keeps_its_exit_code(tmp_path):
    from smctl.analysis.run import load_run
    from smctl.experiment import exit_code

    out = tmp_path / "run"
    proc = _cli("run", str(_gain8(tmp_path)), "--out", str(out))
    assert [line for line in proc.stderr.splitlines() if line.startswith("warning: ") and "plant.gain" in line], proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert proc.returncode == exit_code(summary)  # the run's outcome, not the warning, decides
    resolved = json.loads(load_run(out).meta["resolved"])
    (w,) = resolved["warnings"]
    assert w["field"] == "plant.gain" and "outside the robust range" in w["message"]
    assert resolved["robust_gain_ratio_range_full"]["lower"] == pytest.approx(0.1096, abs=1e-4)
    assert resolved["gain_ratio"] == 2.0
