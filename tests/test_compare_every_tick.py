"""`smctl compare RUN` judges the fixed-vs-float difference of every tick, not only of the logged ones.

The firmware and the float law both run every tick; the log may hold every Nth (log.decimation). The
summary's fixed_float_max_* come from every tick: compare reports those figures beside its table of the
logged samples, judges with them, and so never contradicts the summary (issue 11: Fig. 1a's 20 A
difference, which the every-100th-tick log shows as 0).
"""

import json

import yaml
from typer.testing import CliRunner

from smctl.cli import app

from conftest import EXPERIMENTS

runner = CliRunner()


def _run(tmp_path, name, change=lambda d: None):
    data = yaml.safe_load((EXPERIMENTS / f"{name}.yaml").read_text())
    change(data)
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    assert runner.invoke(app, ["run", str(spec), "--out", str(out)]).exit_code == 0
    return out, json.loads((out / "summary.json").read_text())["metrics"]


def _compare(*args):
    r = runner.invoke(app, ["compare", *map(str, args)], terminal_width=200)
    return r


def test_fig1a_difference_is_reported_as_the_summary_has_it(tmp_path):
    def short(d):  # 60 000 ticks of the 1 MHz law, logged every 100th: enough to straddle zero often
        d["duration"] = 0.06
        d["metrics"]["late_start"] = 0.03
        d.pop("assertions")

    run, m = _run(tmp_path, "fig1a_sign_1us", short)
    assert m["fixed_float_max_lsb"] > 1e5  # the sign laws differ by 2F where the sigmas straddle zero
    r = _compare(run, "--json")
    rep = json.loads(r.output)
    iref = [s for s in rep["signals"] if s["signal"] == "iref"][0]
    assert iref["max_lsb"] < m["fixed_float_max_lsb"]  # the logged samples (every 100th tick) miss it
    assert iref["tick_max_lsb"] == m["fixed_float_max_lsb"] and iref["tick_max_at"] == m["fixed_float_max_at"]
    assert rep["decimation"] == 100
    text = _compare(run).output
    assert "every tick" in text and f"{m['fixed_float_max_lsb']:.4g} LSB" in text


def test_a_decimated_log_is_judged_by_every_tick(tmp_path):
    run, m = _run(tmp_path, "fig1c_eq42", lambda d: d.setdefault("log", {}).update(decimation=7))
    rep = json.loads(_compare(run, "--json").output)
    iref = [s for s in rep["signals"] if s["signal"] == "iref"][0]
    assert iref["tick_max_lsb"] == m["fixed_float_max_lsb"] > iref["max_lsb"]
    between = (iref["max_lsb"] + iref["tick_max_lsb"]) / 2  # passes on the logged samples, not on every tick
    r = _compare(run, "--tolerance-lsb", between)
    assert r.exit_code == 1, r.output
    assert _compare(run, "--tolerance-lsb", 1.0).exit_code == 0
