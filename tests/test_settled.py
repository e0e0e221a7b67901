"""A run whose loop does not settle is reported as such and fails, unless its spec expects it.

The case from issue 11: Fig. 1c's law designed for a plant gain of 4 on a plant of gain 8 (ratio 2,
outside the incremental law's stable range): the current limit-cycles between the limits; before,
`run` said ok. Fig. 1b's sign law chatters by design and says so (`settled: false`).
"""

import json

import yaml
from typer.testing import CliRunner

from smctl.cli import app

from conftest import EXPERIMENTS

runner = CliRunner()


def _spec(tmp_path, name, change):
    data = yaml.safe_load((EXPERIMENTS / f"{name}.yaml").read_text())
    change(data)
    path = tmp_path / f"{name}_x.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _run(tmp_path, spec):
    out = tmp_path / "out"
    r = runner.invoke(app, ["run", str(spec), "--out", str(out)], terminal_width=200)
    return r, json.loads((out / "summary.json").read_text())


def test_an_unstable_gain_ratio_fails_as_not_settled(tmp_path):
    def gain8(d):
        d["plant"]["gain"] = 8.0
        d["controller"]["nominal_gain"] = 4.0

    r, summary = _run(tmp_path, _spec(tmp_path, "fig1c_eq42", gain8))
    assert r.exit_code == 1, r.output
    m = summary["metrics"]
    assert m["settled"] is False and m["late_saturated_share"] > 0.2
    settled = [a for a in summary["assertions"] if a["name"] == "settled"]
    assert len(settled) == 1 and not settled[0]["ok"]
    assert "current limit" in settled[0]["detail"] and "FAIL settled" in r.output and "current limit" in r.output


def test_not_settling_alone_fails_a_run(tmp_path):
    """The same design with the spec's own bounds removed: the settle check alone sets exit 1."""
    def gain8(d):
        d["plant"]["gain"] = 8.0
        d["controller"]["nominal_gain"] = 4.0
        d.pop("assertions")

    r, summary = _run(tmp_path, _spec(tmp_path, "fig1c_eq42", gain8))
    assert r.exit_code == 1
    assert [a["name"] for a in summary["assertions"] if not a["ok"]] == ["settled"]


def test_the_shipped_design_settles(tmp_path):
    r, summary = _run(tmp_path, EXPERIMENTS / "fig1c_eq42.yaml")
    assert r.exit_code == 0 and summary["metrics"]["settled"] is True


def test_chattering_is_expected_only_where_the_spec_says_so(tmp_path):
    r, summary = _run(tmp_path, EXPERIMENTS / "fig1b_sign_1ms.yaml")
    assert r.exit_code == 0, r.output
    assert summary["metrics"]["settled"] is False  # the error keeps its ripple: reported, and expected
    assert {a["name"]: a["ok"] for a in summary["assertions"]}["settled"] is True

    r2, summary2 = _run(tmp_path / "b", _spec(tmp_path, "fig1b_sign_1ms", lambda d: d["assertions"].pop("settled")))
    assert r2.exit_code == 1
    assert "does not shrink" in [a for a in summary2["assertions"] if a["name"] == "settled"][0]["detail"]


def _late_current(out, late_start):
    """The plant's current over the late window, read from the log with mcap's own reader."""
    from mcap.reader import make_reader

    with open(out / "run.mcap", "rb") as f:
        return [json.loads(m.data)["current"] for _, c, m in make_reader(f).iter_messages(topics=["/axis0/plant"])
                if json.loads(m.data)["t"] >= late_start]


def test_a_limit_cycle_below_the_lower_bound_fails_as_a_sustained_oscillation(tmp_path):
    """r = 0.1, just below the full loop's lower bound 0.1096 (tests/test_robust_range.py): the loop
    neither saturates on most ticks nor keeps a large error, it oscillates; reported and failed."""
    import statistics

    def ratio(g):
        def change(d):
            d["plant"]["gain"] = g
            d["controller"]["nominal_gain"] = 4.0
            d["duration"] = 2.0
            d.pop("assertions")
        return change

    r, summary = _run(tmp_path, _spec(tmp_path, "fig1c_eq42", ratio(0.4)))
    m = summary["metrics"]
    assert r.exit_code == 1 and m["settled"] is False, r.output
    assert "sustained oscillation" in m["settle_problem"] and m["late_saturated_share"] < 0.2
    u = _late_current(tmp_path / "out", 0.3)
    half = len(u) // 2
    # (independently: the current swings by several amperes in both halves of the late window)
    assert statistics.pstdev(u[:half]) > 5.0 and statistics.pstdev(u[half:]) > 0.8 * statistics.pstdev(u[:half])

    inside = tmp_path / "inside"
    inside.mkdir()
    r, summary = _run(inside, _spec(inside, "fig1c_eq42", ratio(0.6)))  # r = 0.15, inside the range
    assert r.exit_code == 0 and summary["metrics"]["settled"] is True, r.output
    u = _late_current(inside / "out", 0.3)
    assert statistics.pstdev(u[len(u) // 2:]) < 5.0
