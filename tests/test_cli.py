"""The command line as a user meets it: bad input, the Fig. 1 experiments, determinism, Ctrl-C."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml
from typer.testing import CliRunner

from smctl.cli import app
from smctl.runlog.mcap.reader import open_run

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
runner = CliRunner()


def _spec(**changes):
    """fig1c_eq42 as a dict, with dotted-path changes applied (value None deletes)."""
    data = yaml.safe_load((EXP / "fig1c_eq42.yaml").read_text())
    for path, value in changes.items():
        node = data
        keys = path.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is None:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return data


BAD = {
    "yaml_syntax": ("controller: [law: eq42\n  T: 1e-3\n", "YAML syntax"),
    "unknown_top_key": (_spec(colour="blue"), "colour"),
    "unknown_nested_key": (_spec(**{"controller.gain_schedule": 3}), "controller.gain_schedule"),
    "wrong_type": (_spec(**{"controller.T": "fast"}), "controller.T"),
    "zero_T": (_spec(**{"controller.T": 0}), "controller.T"),
    "negative_T": (_spec(**{"controller.T": -1e-3}), "controller.T"),
    "unstable_d": (_spec(**{"controller.d": 2500.0}), "controller.d"),
    "negative_d": (_spec(**{"controller.d": -10.0}), "controller.d"),
    "gain_does_not_fit": (_spec(**{"controller.nominal_gain": 1e-5}), "controller.d"),
    "bus_overload": (_spec(**{"can.bitrate": 125000, "can.host_period": 1e-4, "controller.T": 1e-4, "controller.d": 800.0}), "can.bitrate"),
    "eq17_on_firmware": (_spec(**{"controller.law": "eq17", "controller.runs_on": "fixed"}), "controller.runs_on"),
    "not_a_mapping": ("- 1\n- 2\n", "mapping"),
    "missing_controller": (_spec(controller=None), "controller"),
    "nan_value": (_spec(**{"reference.offset": float("nan")}), "reference.offset"),
    "infinite_value": (_spec(**{"plant.gain": float("inf")}), "plant.gain"),
    # the Setpoint frame carries int32 counts of 2 pi / 2**24 rad: +-804 rad
    "reference_beyond_setpoint": (_spec(**{"reference.offset": 900.0}), "reference"),
    "reference_velocity_beyond_setpoint": (_spec(**{"reference.kind": "sine", "reference.amplitude": 1.0,
                                                     "reference.frequency": 200.0}), "reference"),
}


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("command", ["run", "validate"])
def test_bad_input_exits_2_and_writes_nothing(case, command, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    content, field = BAD[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(content if isinstance(content, str) else yaml.safe_dump(content))
    # an earlier result that must stay untouched
    earlier = tmp_path / "results" / "bad" / "20260101T000000Z"
    earlier.mkdir(parents=True)
    (earlier / "summary.json").write_text("{}")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    r = runner.invoke(app, [command, str(spec)])
    assert r.exit_code == 2, r.output
    assert "bad.yaml" in r.output and field in r.output, r.output
    assert "Traceback" not in r.output
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert (earlier / "summary.json").read_text() == "{}"


def test_missing_spec_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["run", "nope.yaml"])
    assert r.exit_code == 2 and "nope.yaml" in r.output and "no such file" in r.output
    assert not (tmp_path / "results").exists()


def test_controller_fixed_on_eq17_is_rejected(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq17.yaml"), "--controller", "fixed"])
    assert r.exit_code == 2 and "controller.runs_on" in r.output
    assert not (tmp_path / "results").exists()


def test_validate_prints_derived_quantities(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["validate", str(EXP / "fig1c_eq42.yaml")], terminal_width=200)
    assert r.exit_code == 0, r.output
    out = r.output
    assert "closed-loop pole" in out and "0.2" in out  # 1 - T d = 1 - 0.001 * 800
    for word in ("register A0", "Q format", "headroom", "bus load", "CAN frames per second"):
        assert word in out
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("name", [pytest.param("fig1a_sign_1us", marks=pytest.mark.slow), "fig1b_sign_1ms", "fig1c_eq17",
                                  "fig1c_eq42"])
def test_fig1_experiment_meets_its_assertions(name, tmp_path):
    out = tmp_path / "run"
    r = runner.invoke(app, ["run", str(EXP / f"{name}.yaml"), "--out", str(out)], terminal_width=200)
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["assertions"] and all(a["ok"] for a in summary["assertions"])
    log = open_run(out)
    assert not log.truncated
    topics = log.topics()
    for t in ("/can/frames", "/axis0/plant", "/axis0/float", "/events"):
        assert t in topics
    assert ("/axis0/fixed" in topics) == (name != "fig1c_eq17")
    assert any(t.startswith("/can/decoded/") for t in topics)
    meta = log.metadata()["smctl.run"]
    assert "lsb" in meta and "registers" in meta and "q_formats" in meta
    assert "smctl.dbc" in log.attachments()


def test_shadow_within_one_lsb_over_fig1c_eq42(tmp_path):
    """base: measured: fixed vs float differ by at most one LSB of the current reference, every tick."""
    out = tmp_path / "run"
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    log = open_run(out)
    lsb = json.loads(log.metadata()["smctl.run"]["lsb"])["iref_raw"]
    fixed = {t: m for _, t, m in log.messages(["/axis0/fixed"])}
    flt = {t: m for _, t, m in log.messages(["/axis0/float"])}
    assert len(fixed) == len(flt) == 500
    worst = max(abs(fixed[t]["iref_raw"] * lsb - flt[t]["iref"]) for t in fixed)
    assert worst <= lsb
    assert any(abs(flt[t]["iref"]) > 1.0 for t in flt)  # not a trivial run


def test_run_never_overwrites_and_is_deterministic(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = EXP / "fig1c_eq42.yaml"
    assert runner.invoke(app, ["run", str(spec)]).exit_code == 0
    assert runner.invoke(app, ["run", str(spec)]).exit_code == 0
    runs = sorted((tmp_path / "results" / "fig1c_eq42").iterdir())
    assert len(runs) == 2
    a, b = (list(open_run(d).raw_messages()) for d in runs)
    assert len(a) > 5000
    assert a == b
    # the metadata too, but for the wall-clock start of each run (the exports' absolute time)
    ma, mb = (open_run(d).metadata()["smctl.run"] for d in runs)
    assert ma["start_time"] <= mb["start_time"]
    assert {k: v for k, v in ma.items() if k != "start_time"} == {k: v for k, v in mb.items() if k != "start_time"}


@pytest.mark.slow
def test_ctrl_c_finishes_the_file_and_exits_130(tmp_path):
    data = yaml.safe_load((EXP / "fig1a_sign_1us.yaml").read_text())
    data["duration"] = 20.0  # long enough to be interrupted
    data.pop("assertions")
    spec = tmp_path / "long.yaml"
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "smctl.cli", "run", str(spec), "--out", str(out)], cwd=tmp_path,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.time() + 30
    while not (out / "run.mcap").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    output, _ = p.communicate(timeout=60)
    assert p.returncode == 130, output
    log = open_run(out)
    assert not log.truncated  # finished properly
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["stopped_at"] < 20.0
    assert any("interrupted" in m["message"] for _, _, m in log.messages(["/events"]))


def _start_long_run(tmp_path, new_session=False, writer="process"):
    data = yaml.safe_load((EXP / "fig1a_sign_1us.yaml").read_text())
    data["duration"] = 20.0
    data.pop("assertions")
    data["log"]["decimation"] = 1  # many messages: many chunks
    spec = tmp_path / "long.yaml"
    spec.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT), SMCTL_LOG_WRITER=writer)
    p = subprocess.Popen([sys.executable, "-m", "smctl.cli", "run", str(spec), "--out", str(out)], cwd=tmp_path,
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=new_session)
    mcap = out / "run.mcap"
    deadline = time.time() + 60
    while time.time() < deadline and not (mcap.exists() and mcap.stat().st_size > 6 * 65536):
        time.sleep(0.05)
    return p, out, mcap


def _assert_cut_after_whole_chunks(out, mcap):
    """The file of a killed writer: readable whole chunks, cut at most one chunk (plus its
    compressed framing) before its end."""
    size = mcap.stat().st_size
    log = open_run(out)
    assert log.truncated
    msgs = list(log.raw_messages())
    assert msgs, "whole chunks before the kill must be readable"
    assert log.truncated_at is not None and size - log.truncated_at <= 65536 + 4096
    assert {"/axis0/plant", "/axis0/fixed", "/can/frames"} <= {m[0] for m in msgs}


@pytest.mark.slow
def test_sigkill_of_an_inline_run_loses_at_most_the_open_chunk(tmp_path):
    """The log in the run's own process (SMCTL_LOG_WRITER=inline, as sweep points write it)."""
    p, out, mcap = _start_long_run(tmp_path, writer="inline")
    p.kill()
    p.wait(timeout=30)
    _assert_cut_after_whole_chunks(out, mcap)


@pytest.mark.slow
def test_sigkill_of_the_run_leaves_the_log_finished_by_its_writer(tmp_path):
    """The log writer process (smctl.runlog.writer_process) outlives a SIGKILLed run: it applies what it was handed
    and finishes the file (summary, footer), so nothing is cut off."""
    p, out, mcap = _start_long_run(tmp_path)
    p.kill()
    p.wait(timeout=30)
    deadline = time.time() + 30
    while True:  # the writer finishes on its own, after the run is gone
        log = open_run(out)
        if not log.truncated or time.time() > deadline:
            break
        time.sleep(0.1)
    assert not log.truncated, log.truncation_reason
    msgs = list(log.raw_messages())
    assert len(msgs) > 10_000
    assert {"/axis0/plant", "/axis0/fixed", "/can/frames"} <= {m[0] for m in msgs}
    assert not (out / "summary.json").exists()  # the run itself did not finish


@pytest.mark.slow
def test_sigkill_of_run_and_writer_loses_at_most_the_open_chunk(tmp_path):
    """Both processes killed (the process group): the file holds whole chunks up to at most one
    chunk (plus its compressed framing) before its end, all readable."""
    p, out, mcap = _start_long_run(tmp_path, new_session=True)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)
    time.sleep(0.5)  # the writer (reaped by init) wrote what it wrote
    _assert_cut_after_whole_chunks(out, mcap)


@pytest.mark.parametrize("name,stop_at", [
    ("fig1c_eq42", 6 * 400 + 6),  # 6 columns per tick (x1, x2, xr, sigma, fixed, float): before the float one
    ("fig1c_eq42", 6 * 400 + 3),  # before xr
    ("fig3_step_coupled", 24 * 400 + 8),  # 3 axes of 8 columns (t ... iref_float): before the first float one
])
def test_ctrl_c_between_two_columns_of_a_tick_still_gives_metrics(tmp_path, monkeypatch, name, stop_at):
    """A signal's exception can come after any call, also between two appends of one tick's record:
    the interrupted run's metrics use the complete ticks (found by the process-group Ctrl-C test)."""
    import array as _array

    from smctl.sim import loop as _runner
    from smctl.sim.controllers.joint import Axis
    from smctl.experiment import prepare

    calls = {"n": 0}

    class Column(_array.array):
        def append(self, v):
            calls["n"] += 1
            if calls["n"] == stop_at:
                raise KeyboardInterrupt
            super().append(v)

    monkeypatch.setattr(Axis, "_array", Column)
    spec, text, res = prepare(EXP / f"{name}.yaml")
    result = _runner.run(res, tmp_path / "run.mcap", text, progress=False)
    assert result.status == "interrupted"
    assert 0 < result.metrics["ticks"] < 1000
    assert not open_run(tmp_path / "run.mcap").truncated


def test_a_can_interface_that_is_not_there_is_a_clear_error(tmp_path, monkeypatch):
    """Unknown to python-can (in the spec or as --interface), or one that cannot be opened: exit 2,
    the file and field named, no run directory left."""
    monkeypatch.chdir(tmp_path)
    data = yaml.safe_load((EXP / "fig1c_eq42.yaml").read_text())
    data.setdefault("can", {})["interface"] = "nosuchiface"
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "o1")])
    assert r.exit_code == 2
    assert "can.interface" in r.output and "'nosuchiface'" in r.output and "socketcan" in r.output
    assert not (tmp_path / "o1").exists()
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(tmp_path / "o2"), "--interface", "nosuch"])
    assert r.exit_code == 2 and "--interface" in r.output
    assert not (tmp_path / "o2").exists()
    data["can"].update(interface="socketcan", channel="smctl-no-such-can0")  # known, but not there
    bad.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "o3")])
    assert r.exit_code == 2, r.output
    assert "could not open python-can interface 'socketcan'" in r.output
    assert not (tmp_path / "o3").exists()
    for iface in ("socketcan", "kvaser"):  # chosen on the command line: the option is named
        r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(tmp_path / "o4"),
                                "--interface", iface])
        assert r.exit_code == 2, r.output
        assert f"--interface: could not open python-can interface '{iface}'" in r.output
        assert not (tmp_path / "o4").exists()
    r = runner.invoke(app, ["run", str(bad)])  # the default results/<name>/<time>/: none of it is left
    assert r.exit_code == 2, r.output
    assert not (tmp_path / "results").exists()
