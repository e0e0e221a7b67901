"""Every axis of a run gets its summary rows, labelled; assertions can name the axis they apply to.

Issue 11: on fig3_step (the step is on joint 2) the summary showed joint 1 only, unlabelled.
"""

import json

import yaml
from typer.testing import CliRunner

from smctl.cli import app

from conftest import EXPERIMENTS

runner = CliRunner()


def _run(tmp_path, spec):
    out = tmp_path / "out"
    r = runner.invoke(app, ["run", str(spec), "--out", str(out)], terminal_width=220)
    return r, json.loads((out / "summary.json").read_text())


def _row(output, label):
    return [line for line in output.splitlines() if line.startswith("│ " + label)][0]


def test_every_joint_has_its_column(tmp_path):
    r, summary = _run(tmp_path, EXPERIMENTS / "fig3_step.yaml")
    assert r.exit_code == 0, r.output
    header = [line for line in r.output.splitlines() if "metric" in line][0]
    assert "joint 1" in header and "joint 2" in header and "joint 3" in header
    axes = summary["metrics"]["axes"]
    over = _row(r.output, "overshoot")
    assert f"{axes[1]['overshoot']:.4g} %" in over  # joint 2's step
    lsb = _row(r.output, "  in iref LSB")
    for a in axes:
        assert f"{a['fixed_float_max_lsb']:.4g} LSB" in lsb


def test_work_space_directions_have_their_columns_and_assertions(tmp_path):
    data = yaml.safe_load((EXPERIMENTS / "force.yaml").read_text())
    data["workspace"]["directions"][1]["assertions"] = {"force_error_settled_max": 1e-9}  # y: too tight
    data["workspace"]["directions"][0]["assertions"] = {"position_overshoot_max": 1.0}
    spec = tmp_path / "force.yaml"
    spec.write_text(yaml.safe_dump(data))
    r, summary = _run(tmp_path, spec)
    assert r.exit_code == 1
    results = {a["name"]: a for a in summary["assertions"]}
    y = summary["metrics"]["directions"][1]
    assert results["y.force_error_settled_max"]["value"] == y["force_error_settled"] and not results["y.force_error_settled_max"]["ok"]
    assert results["x.position_overshoot_max"]["ok"]
    header = [line for line in r.output.splitlines() if "metric" in line][0]
    assert " x " in header and " y " in header
    assert "FAIL y.force_error_settled_max" in r.output
