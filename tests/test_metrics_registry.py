"""The metric registry (smctl.metrics) names what runs report, and the spec's assertions use it."""

import json

import pytest
import yaml

from smctl import metrics as M
from smctl.errors import UserError
from smctl.spec.experiment import Assertions, WsAssertions
from smctl.sweep.load import load_sweep

from conftest import EXPERIMENTS, _run


def test_the_assertion_tables_cover_exactly_the_spec_fields():
    assert set(M.ASSERTIONS["joint"]) == set(Assertions.model_fields)
    assert set(M.ASSERTIONS["workspace"]) == set(WsAssertions.model_fields)
    for kind, table in M.ASSERTIONS.items():
        for field, (metric, check) in table.items():
            assert metric in M.names(kind), (kind, field)
            assert check in ("max", "min", "equals")


@pytest.fixture(scope="module")
def force_run(tmp_path_factory):
    return _run(EXPERIMENTS / "force.yaml", tmp_path_factory.mktemp("force"))


def test_a_work_space_run_reports_the_registered_metrics(force_run):
    from smctl.runlog.mcap.reader import open_run

    m = json.loads(open_run(force_run).metadata()["smctl.result"]["metrics"])
    scalar = {k for k, v in m.items() if v is None or isinstance(v, (int, float, bool))}
    assert scalar == set(M.names("workspace"))
    per_direction = set().union(*(d.keys() for d in m["directions"]))
    assert per_direction <= {x.name for x in M.WORKSPACE_DIRECTION}
    assert {"contacts", "force_max", "force_overshoot", "fixed_float_max_at"} <= per_direction


def test_evaluate_checks_max_min_and_equals():
    metrics = {"late_error_max": 1e-5, "reached": True, "control_hf_rms": 2.0, "overshoot": None}
    got = {a["name"]: a["ok"] for a in M.evaluate(
        {"late_error_max": 2e-5, "reached": True, "control_hf_rms_min": 3.0, "overshoot_max": 1.0,
         "reaching_time_max": None}, metrics, "joint")}
    assert got == {"late_error_max": True, "reached": True, "control_hf_rms_min": False, "overshoot_max": False}


def _sweep(tmp_path, base, metrics):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({"base": str(EXPERIMENTS / base), "parameters": {"duration": [0.5]},
                                 "metrics": metrics}))
    return p


def test_a_sweep_can_collect_work_space_metrics(tmp_path):
    sw = load_sweep(_sweep(tmp_path, "force.yaml", ["force_overshoot", "force_error_settled", "bus_load_percent"]))
    assert sw.metrics[:2] == ["force_overshoot", "force_error_settled"]
    with pytest.raises(UserError, match="unknown metric 'v_climb'"):  # sigma of a joint only
        load_sweep(_sweep(tmp_path, "force.yaml", ["v_climb"]))
    with pytest.raises(UserError, match="unknown metric 'force_overshoot'"):
        load_sweep(_sweep(tmp_path, "fig1c_eq42.yaml", ["force_overshoot"]))
