"""`smctl export RUN OUT`: the /axisN/* signals with their units in CSV, parquet, MF4 and MAT files.

The expected values come from an independent read of run.mcap with mcap's own reader (the messages as
JSON, their log times) and the units from docs/mcap-layout.md's table (the contract); each file is read
back with the reader its users have (csv/pandas, pyarrow, asammdf, scipy). A test that needs an optional
library skips, naming it, when it is not installed.
"""

from __future__ import annotations

import csv
import datetime as dt
import importlib.util
import json
import math
import os
import shutil

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from typer.testing import CliRunner

from conftest import EXPERIMENTS

runner = CliRunner()
AXIS = ("/axis0/plant", "/axis0/fixed", "/axis0/float")


def _has(module):
    return importlib.util.find_spec(module) is not None


needs = {m: pytest.mark.skipif(not _has(m), reason=f"{m} is not installed (pip install 'smctl[{extra}]')")
         for m, extra in (("pyarrow", "parquet"), ("asammdf", "mf4"), ("scipy", "mat"), ("pandas", "mf4"))}

# the units of docs/mcap-layout.md's table (a joint's topics)
JOINT_UNITS = {
    "/axis0/plant": {"position": "rad", "velocity": "rad/s", "current": "A", "load_current": "A", "reference": "rad",
                     "sigma": "rad/s"},
    "/axis0/fixed": {"error": "rad", "sigma": "rad/s", "iref": "A", "saturated": "-", "error_raw": "LSB",
                     "sigma_raw": "LSB", "iref_raw": "LSB", "encoder": "counts", "current_adc": "counts"},
    "/axis0/float": {"error": "rad", "sigma": "rad/s", "iref": "A", "saturated": "-"},
}


@pytest.fixture(scope="module")
def app():
    from smctl.cli import app  # the command line as installed (its commands registered once)

    return app


def invoke(app, *args):
    return runner.invoke(app, ["export", *map(str, args)])


def raw(path):
    """topic -> (log times ns, [messages]) of the /axisN/* topics, and the smctl.run metadata, by mcap's reader."""
    out = {}
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}["smctl.run"]
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages():
            if ch.topic.startswith("/axis"):
                lts, msgs = out.setdefault(ch.topic, ([], []))
                lts.append(m.log_time)
                msgs.append(json.loads(m.data))
    return out, meta


@pytest.fixture(scope="module")
def run(small_run):
    topics, meta = raw(small_run / "run.mcap")
    assert list(topics) == list(AXIS) or set(topics) == set(AXIS)
    lts = topics["/axis0/plant"][0]
    assert all(topics[t][0] == lts for t in AXIS)  # the three topics are logged at the same ticks
    return {"dir": small_run, "topics": topics, "lt": lts, "t0_ns": int(meta["t0_ns"]), "start": meta["start_time"],
            "names": [f"{t[1:]}.{k}" for t in AXIS for k in topics[t][1][0] if k != "t"]}


def expected_columns(run, names=None):
    """name -> the logged values in log-time order."""
    cols = {}
    for t in AXIS:
        for k in run["topics"][t][1][0]:
            name = f"{t[1:]}.{k}"
            if k != "t" and (names is None or name in names):
                cols[name] = [m[k] for m in run["topics"][t][1]]
    return cols


def unit(name):
    topic, _, fld = ("/" + name).rpartition(".")
    return JOINT_UNITS[topic][fld]


# ----------------------------------------------------------------------------- CSV


def test_csv_has_every_signal_with_units_and_exact_values(app, run, tmp_path):
    out = tmp_path / "signals.csv"
    res = invoke(app, run["dir"], out)
    assert res.exit_code == 0, res.output
    assert f"wrote {len(run['names'])} signals of 3 topics, {len(run['lt'])} samples" in res.stdout
    assert run["start"] in res.stdout and "log time" in res.stdout
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    assert head == ["time [s]", "t [s]"] + [f"{n} [{unit(n)}]" for n in run["names"]]
    assert len(body) == len(run["lt"])
    cols = list(zip(*body))
    assert [float(x) for x in cols[0]] == [lt / 1e9 for lt in run["lt"]]  # time: from the log time
    t_logged = [m["t"] for m in run["topics"]["/axis0/plant"][1]]
    np.testing.assert_allclose([float(x) for x in cols[1]], t_logged, rtol=0, atol=1e-12)  # t: the experiment's
    assert float(cols[1][0]) == 0.0 and (run["lt"][0] - run["t0_ns"]) == 0
    for j, (name, values) in enumerate(expected_columns(run).items(), start=2):
        if isinstance(values[0], bool):
            assert list(cols[j]) == [str(int(v)) for v in values], name
        elif isinstance(values[0], int):
            assert [int(x) for x in cols[j]] == values, name  # integers as integers
        else:
            assert [float(x) for x in cols[j]] == values, name  # floats exactly (repr round-trips)


@needs["pandas"]
def test_csv_reads_into_pandas(app, run, tmp_path):
    import pandas as pd

    out = tmp_path / "signals.csv"
    assert invoke(app, run["dir"], out).exit_code == 0
    df = pd.read_csv(out)
    assert list(df.columns)[:3] == ["time [s]", "t [s]", "axis0/plant.position [rad]"]
    assert df["axis0/fixed.iref_raw [LSB]"].dtype == np.int64
    np.testing.assert_array_equal(df["axis0/fixed.iref [A]"].to_numpy(),
                                  [m["iref"] for m in run["topics"]["/axis0/fixed"][1]])


def test_signals_patterns_select_by_name_and_topic(app, run, tmp_path):
    out = tmp_path / "some.csv"
    res = invoke(app, run["dir"], out, "--signals", "axis0/plant.*", "--signals", "*.iref,/axis0/float")
    assert res.exit_code == 0, res.output
    head = next(csv.reader(open(out, newline="")))
    want = ([f"axis0/plant.{k} [{u}]" for k, u in JOINT_UNITS["/axis0/plant"].items()] + ["axis0/fixed.iref [A]"]
            + [f"axis0/float.{k} [{u}]" for k, u in JOINT_UNITS["/axis0/float"].items()])
    assert head == ["time [s]", "t [s]"] + want


def test_json_output_lists_signals_and_units(app, run, tmp_path):
    res = invoke(app, run["dir"], tmp_path / "s.csv", "--signals", "*.sigma", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["signals"] == ["axis0/plant.sigma", "axis0/fixed.sigma", "axis0/float.sigma"]
    assert d["units"] == dict.fromkeys(d["signals"], "rad/s") and d["t0_ns"] == run["t0_ns"]
    assert d["start_time"] == run["start"] and d["samples"] == len(run["lt"])


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("args, field", [
    (["--signals", "axis9/*"], "--signals: expected patterns matching signals"),
    (["--signals", "*.iref,nothing"], "'nothing' match none"),
])
def test_bad_patterns_exit_2_and_write_nothing(app, run, tmp_path, args, field):
    out = tmp_path / "s.csv"
    out.write_text("keep me\n")  # an existing file is not touched by a failed export
    res = invoke(app, run["dir"], out, *args)
    assert res.exit_code == 2 and res.stderr.startswith("error: ") and field in res.stderr
    assert "axis0/plant.position" in res.stderr  # the signals that exist are named
    assert "Traceback" not in res.output
    assert out.read_text() == "keep me\n" and sorted(os.listdir(tmp_path)) == ["s.csv"]


def test_bad_paths_exit_2_and_write_nothing(app, run, tmp_path):
    res = invoke(app, run["dir"], tmp_path / "s.xlsx")
    assert res.exit_code == 2
    assert res.stderr.startswith(f"error: {tmp_path / 's.xlsx'}: expected one of the suffixes")
    assert all(s in res.stderr for s in (".csv", ".parquet", ".mf4", ".mat"))
    res = invoke(app, run["dir"], tmp_path / "no" / "dir" / "s.csv")
    assert res.exit_code == 2 and "expected an existing directory" in res.stderr
    res = invoke(app, tmp_path / "no-run", tmp_path / "s.csv")
    assert res.exit_code == 2 and res.stderr.startswith("error: ") and "no-run" in res.stderr
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("suffix, module, extra", [(".parquet", "pyarrow", "parquet"), (".mf4", "asammdf", "mf4"),
                                                    (".mat", "scipy", "mat")])
def test_missing_optional_package_names_suffix_and_pip_command(app, run, tmp_path, monkeypatch, suffix, module,
                                                               extra):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == module else real(name, *a))
    out = tmp_path / f"s{suffix}"
    res = invoke(app, run["dir"], out)
    assert res.exit_code == 2
    assert res.stderr == (f"error: {out}: expected the optional package {module} for {suffix} files: "
                          f"pip install 'smctl[{extra}]'\n")
    assert os.listdir(tmp_path) == []


def test_run_as_mcap_file_and_latest(app, run, tmp_path):
    res = invoke(app, run["dir"] / "run.mcap", tmp_path / "a.csv")
    assert res.exit_code == 0, res.output
    base = tmp_path / "results" / "fig1c_eq42"
    for stamp in ("20240101T000000.000000Z", "20250101T000000.000000Z"):
        (base / stamp).mkdir(parents=True)
        shutil.copy(run["dir"] / "run.mcap", base / stamp / "run.mcap")
    res = invoke(app, base / "latest", tmp_path / "b.csv")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


# ----------------------------------------------------------------------------- parquet, MF4, MAT


@needs["pyarrow"]
def test_parquet_round_trip_with_units_in_field_metadata(app, run, tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "s.parquet"
    assert invoke(app, run["dir"], out).exit_code == 0
    table = pq.read_table(out)
    assert table.column_names == ["time", "t"] + run["names"]
    assert table.column("time").to_pylist() == [lt / 1e9 for lt in run["lt"]]
    meta = table.schema.metadata
    assert meta[b"smctl.start_time"].decode() == run["start"] and int(meta[b"smctl.t0_ns"]) == run["t0_ns"]
    for name, values in expected_columns(run).items():
        f = table.schema.field(name)
        assert f.metadata[b"unit"].decode() == unit(name)
        assert f.metadata[b"topic"].decode() + "." + f.metadata[b"field"].decode() == "/" + name
        assert table.column(name).to_pylist() == values, name
        if isinstance(values[0], bool):
            assert str(f.type) == "bool"
        elif isinstance(values[0], int):
            assert str(f.type) == "int64"


@needs["asammdf"]
@needs["pandas"]
def test_mf4_channels_with_units_at_log_time_from_the_runs_start(app, run, tmp_path):
    from asammdf import MDF

    out = tmp_path / "s.mf4"
    assert invoke(app, run["dir"], out).exit_code == 0
    mdf = MDF(out)
    try:
        assert mdf.header.start_time == dt.datetime.fromisoformat(run["start"].replace("Z", "+00:00"))
        assert [g.channel_group.acq_name for g in mdf.groups] == list(AXIS)  # one channel group per topic
        for name, values in expected_columns(run).items():
            sig = mdf.get(name)
            assert sig.unit == unit(name), name
            np.testing.assert_allclose(sig.timestamps, np.array(run["lt"]) / 1e9, rtol=0, atol=1e-15)
            assert [type(values[0])(v) for v in sig.samples.tolist()] == values, name
        t = mdf.get("axis0/plant.t")
        np.testing.assert_allclose(t.samples, [m["t"] for m in run["topics"]["/axis0/plant"][1]], rtol=0, atol=1e-12)
        assert t.unit == "s"
    finally:
        mdf.close()


@needs["scipy"]
def test_mat_one_struct_per_topic_with_a_units_struct(app, run, tmp_path):
    from scipy.io import loadmat

    out = tmp_path / "s.mat"
    assert invoke(app, run["dir"], out, "--signals", "axis0/plant,*.iref_raw,*.saturated").exit_code == 0
    m = loadmat(out, simplify_cells=True)
    assert {"axis0_plant", "axis0_fixed", "axis0_float", "smctl"} <= set(m)
    plant = m["axis0_plant"]
    assert set(plant) == {"time", "t", "units", *JOINT_UNITS["/axis0/plant"]}
    assert plant["units"] == {"time": "s", "t": "s", **JOINT_UNITS["/axis0/plant"]}
    assert plant["time"].tolist() == [lt / 1e9 for lt in run["lt"]]
    for k in JOINT_UNITS["/axis0/plant"]:
        assert plant[k].tolist() == [x[k] for x in run["topics"]["/axis0/plant"][1]]
    fixed = m["axis0_fixed"]
    assert set(fixed) == {"time", "t", "units", "iref_raw", "saturated"}
    assert fixed["iref_raw"].dtype == np.int64
    assert fixed["iref_raw"].tolist() == [x["iref_raw"] for x in run["topics"]["/axis0/fixed"][1]]
    assert fixed["saturated"].tolist() == [int(x["saturated"]) for x in run["topics"]["/axis0/fixed"][1]]
    assert m["smctl"]["start_time"] == run["start"] and m["smctl"]["t0_ns"] == run["t0_ns"]


# ----------------------------------------------------------------------------- work space


@pytest.fixture(scope="module")
def ws_run(tmp_path_factory):
    """experiments/force.yaml cut to 50 ticks: a work-space run (axis0 = x, axis1 = y)."""
    from smctl.experiment import execute, prepare_data

    data = yaml.safe_load((EXPERIMENTS / "force.yaml").read_text())
    data["duration"] = 0.05
    spec, text, res = prepare_data(data, "force.yaml")
    out = tmp_path_factory.mktemp("ws")
    assert execute(spec, text, res, out)["status"] in ("ok", "assertion failed")
    return out


def test_workspace_signals_in_metres_and_newtons(app, ws_run, tmp_path):
    out = tmp_path / "ws.csv"
    res = invoke(app, ws_run, out, "--signals", "*/plant.position,*/plant.force,*/plant.joint_position")
    assert res.exit_code == 0, res.output
    head = next(csv.reader(open(out, newline="")))
    assert head == ["time [s]", "t [s]", "axis0/plant.position [m]", "axis0/plant.force [N]",
                    "axis0/plant.joint_position [rad]", "axis1/plant.position [m]", "axis1/plant.force [N]",
                    "axis1/plant.joint_position [rad]"]
    topics, _meta = raw(ws_run / "run.mcap")
    body = list(csv.reader(open(out, newline="")))[1:]
    assert [float(r[5]) for r in body] == [m["position"] for m in topics["/axis1/plant"][1]]
    assert not any(math.isnan(float(x)) for r in body for x in r)


def test_every_optional_package_has_its_extra_in_pyproject():
    import tomllib

    from conftest import ROOT
    from smctl.analysis.export_formats import NEEDS

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for suffix, (module, extra) in NEEDS.items():
        dist = {"asammdf": "asammdf", "pyarrow": "pyarrow", "scipy": "scipy"}[module]
        assert any(r.startswith(dist) for r in extras[extra]), suffix
        assert any(r.startswith(dist) for r in extras["export"]), suffix
