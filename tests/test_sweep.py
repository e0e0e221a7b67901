"""`smctl sweep`: spec validation, expansion, process pool vs dask, failures, Ctrl-C, Fig. 2a's claim."""

import csv
import json
import math
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import typer
import yaml
from typer.testing import CliRunner

from smctl.errors import UserError
from smctl.runlog.mcap.reader import open_run
from smctl.cli.sweep import register
from smctl.sweep.run import run_sweep
from smctl import metrics as M
from smctl.sweep.load import load_sweep

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
cli = CliRunner()


def _app():
    app = typer.Typer(add_completion=False)
    register(app)

    @app.callback()
    def _main():  # keep "sweep" a subcommand, as in smctl's CLI
        pass

    return app


def _write(tmp_path, data, name="sw.yaml"):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return p


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# A small sweep on the firmware law: 4 short points, one of which cannot open its CAN interface.
SMALL = {
    "base": str(EXP / "fig1c_eq42.yaml"),
    "mode": "zip",
    "overrides": {"duration": 0.1, "metrics.late_start": 0.05, "assertions": None},
    "parameters": {
        "controller.d": [400.0, 600.0, 800.0, 1000.0],
        # point 2 fails when it runs: socketcan is a python-can interface, but it has no such channel
        "can.interface": ["virtual", "virtual", "socketcan", "virtual"],
    },
    "metrics": ["late_error_max", "reaching_time", "fixed_float_max_lsb", "control_tv_per_s", "bus_load_percent"],
    "assertions": {"all_ok": False},
}


@pytest.fixture(scope="module")
def small_pool(tmp_path_factory):
    d = tmp_path_factory.mktemp("small")
    spec = _write(d, SMALL, "small.yaml")
    return spec, run_sweep(spec, workers=2, out=d / "pool", progress=False)


@pytest.fixture(scope="module")
def dask_cluster():
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    cluster = LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    yield cluster
    cluster.close()


# --------------------------------------------------------------------------- expansion


def test_grid_zip_range_and_derived_expand_as_documented(tmp_path):
    sw = {"base": str(EXP / "fig1c_eq17.yaml"), "overrides": {"controller.C": 15.0},
          "parameters": {"controller.T": [1e-3, 5e-4]}, "factors": {"k": {"start": 2, "stop": 8, "num": 4}},
          "derived": {"controller.d": "k * controller.C"}, "metrics": ["reaching_time"]}
    s = load_sweep(_write(tmp_path, sw))
    assert len(s.points) == 2 * 4
    ks = np.linspace(2, 8, 4)
    for i, p in enumerate(s.points):  # cartesian product, last name fastest
        T, k = [1e-3, 5e-4][i // 4], ks[i % 4]
        assert p.data["controller"]["T"] == T
        assert p.values["k"] == pytest.approx(k, rel=1e-15)
        assert p.data["controller"]["d"] == pytest.approx(15.0 * k, rel=1e-15)
        assert p.data["controller"]["C"] == 15.0 and p.data["name"] == f"sw.point_{i:03d}"
    assert s.columns == ["controller.T", "k", "controller.d"]
    sw["mode"] = "zip"
    sw["factors"] = {"k": [2, 4]}
    s = load_sweep(_write(tmp_path, sw))
    assert [(p.data["controller"]["T"], p.data["controller"]["d"]) for p in s.points] == [(1e-3, 30.0), (5e-4, 60.0)]


def test_a_point_changes_one_place_even_under_yaml_aliases():
    # YAML aliases load as one shared dict (fig3's axes share `controller: *hold`), and copy.deepcopy
    # keeps them shared: changing axes.1.controller.d must not change axes 0 and 2
    loaded = yaml.safe_load("a: &c {d: 800.0}\nb: *c\n")
    assert loaded["a"] is loaded["b"]
    from smctl.spec.sweep import plain_copy, set_path

    data = plain_copy(loaded)
    set_path(data, ["a", "d"], 123.0)
    assert data["a"]["d"] == 123.0 and data["b"]["d"] == 800.0


def test_point_seeds_come_from_the_sweep_seed_and_the_index(tmp_path):
    sw = {"base": str(EXP / "fig1c_eq42.yaml"), "seed": 7, "parameters": {"controller.d": [500, 600, 700]},
          "metrics": ["late_error_max"]}
    seeds = [p.seed for p in load_sweep(_write(tmp_path, sw)).points]
    expected = [int(np.random.SeedSequence([7, i]).generate_state(1)[0]) for i in range(3)]
    assert seeds == expected and len(set(seeds)) == 3
    assert [p.data["seed"] for p in load_sweep(_write(tmp_path, sw)).points] == expected


@pytest.mark.slow
def test_random_draws_are_seeded_and_follow_their_distribution(tmp_path):
    sw = {"base": str(EXP / "fig1c_eq42.yaml"), "mode": "random", "samples": 400, "seed": 3,
          "overrides": {"controller.nominal_gain": 4.0},
          "parameters": {"plant.gain": {"distribution": "normal", "mean": 4.0, "std": 0.4},
                         "plant.load.i0": {"distribution": "uniform", "low": 4.0, "high": 6.0}},
          "metrics": ["late_error_max"]}
    a = load_sweep(_write(tmp_path, sw))
    b = load_sweep(_write(tmp_path, sw))
    g = np.array([p.data["plant"]["gain"] for p in a.points])
    i0 = np.array([p.data["plant"]["load"]["i0"] for p in a.points])
    assert list(g) == [p.data["plant"]["gain"] for p in b.points]  # same seed, same draws
    # 400 draws: the sample mean is within 4 standard errors, the std within ~15 %
    assert abs(g.mean() - 4.0) < 4 * 0.4 / math.sqrt(400) and 0.34 < g.std() < 0.46
    assert i0.min() >= 4.0 and i0.max() < 6.0 and abs(i0.mean() - 5.0) < 4 * (2 / math.sqrt(12)) / 20
    sw["seed"] = 4
    assert [p.data["plant"]["gain"] for p in load_sweep(_write(tmp_path, sw)).points] != list(g)


def test_metric_names_match_what_a_run_reports(small_pool):
    _, res = small_pool
    summary = json.loads((res.out_dir / "point_000" / "summary.json").read_text())
    scalar = {k for k, v in summary["metrics"].items() if v is None or isinstance(v, (int, float, bool))}
    assert set(M.names("joint")) == scalar
    assert not set(M.lyapunov_names()) & scalar


# --------------------------------------------------------------------------- bad input


def _bad_cases():
    base = str(EXP / "fig1c_eq42.yaml")

    def sw(**kw):
        d = {"base": base, "parameters": {"controller.d": [500.0, 600.0]}, "metrics": ["late_error_max"]}
        d.update(kw)
        return d

    return {
        "unknown_key": (sw(colour="blue"), "colour"),
        "unknown_parameter_path": (sw(parameters={"controller.dd": [1, 2]}), "controller.dd"),
        "unknown_section_path": (sw(parameters={"plant.load.i0.x": [1, 2]}), "plant.load.i0.x"),
        "bad_metric": (sw(metrics=["late_error"]), "metrics[0]"),
        "bad_assertion_metric": (sw(assertions={"max": {"nope": 1.0}}), "assertions.max.nope"),
        "point_spec_invalid": (sw(parameters={"controller.d": [500.0, 2500.0]}), "point_001 (controller.d = 2500): controller.d"),
        "point_wrong_type": (sw(parameters={"controller.T": ["fast"]}), "point_000 (controller.T = 'fast'): controller.T"),
        "bad_expression": (sw(factors={"k": [1, 2]}, derived={"controller.C": "k * __import__('os')"}), "derived.controller.C"),
        "expression_unknown_path": (sw(factors={"k": [1, 2]}, derived={"controller.C": "k * controller.CC"}), "derived.controller.C"),
        "zip_lengths": (sw(mode="zip", parameters={"controller.d": [1, 2], "controller.C": [1, 2, 3]}), "parameters.controller.C"),
        "random_without_samples": (sw(mode="random", parameters={"plant.gain": {"distribution": "normal", "mean": 4, "std": 0.4}}), "samples"),
        "range_unknown_key": (sw(parameters={"controller.d": {"start": 1, "stop": 2, "n": 3}}), "parameters.controller.d"),
        "missing_base": (sw(base="nope.yaml"), "base"),
        "missing_metrics": ({"base": base, "parameters": {"controller.d": [500.0]}}, "metrics"),
        "monotonic_in_unswept": (sw(assertions={"reaching_time_decreasing_in": "controller.C"}), "reaching_time_decreasing_in"),
        "not_a_mapping": ("- 1\n", "mapping"),
    }


BAD = _bad_cases()


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_exits_2_and_writes_nothing(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    content, field = BAD[case]
    spec = _write(tmp_path, content, "bad.yaml")
    before = sorted(tmp_path.rglob("*"))
    r = cli.invoke(_app(), ["sweep", str(spec), "--workers", "2"])
    assert r.exit_code == 2, r.output
    assert "bad.yaml" in r.output and field in r.output, r.output
    assert "Traceback" not in r.output
    assert sorted(tmp_path.rglob("*")) == before


def test_validate_knows_a_sweep_spec_and_run_points_to_sweep(tmp_path, monkeypatch):
    from smctl.cli import app

    monkeypatch.chdir(tmp_path)
    r = cli.invoke(app, ["validate", str(EXP / "fig2b_sweep.yaml")])
    assert r.exit_code == 0 and "valid sweep" in r.output and "3 (grid)" in r.output, r.output
    r = cli.invoke(app, ["run", str(EXP / "fig2b_sweep.yaml")])
    assert r.exit_code == 2 and "smctl sweep" in r.output and "Traceback" not in r.output, r.output
    content, field = BAD["bad_metric"]  # a sweep spec with a metric no run computes
    r = cli.invoke(app, ["validate", str(_write(tmp_path, content, "bad.yaml"))])
    assert r.exit_code == 2 and "bad.yaml" in r.output and field in r.output, r.output
    assert not (tmp_path / "results").exists()


def test_missing_dask_is_a_user_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    spec = _write(tmp_path, SMALL)
    before = sorted(tmp_path.rglob("*"))
    r = cli.invoke(_app(), ["sweep", str(spec), "--scheduler", "tcp://127.0.0.1:8786"])
    assert r.exit_code == 2 and "--scheduler" in r.output and "pip install" in r.output, r.output
    assert sorted(tmp_path.rglob("*")) == before
    assert not multiprocessing.active_children()  # the plot processes forked before the client are gone


def test_scheduler_failure_leaves_no_process(tmp_path, monkeypatch):
    """A dask client that cannot be made (unreachable scheduler) after the local plot processes were
    forked: a user error, nothing written, and no process left behind."""
    import smctl.sweep.run as sweep_mod

    def unreachable(address):
        raise UserError(None, "--scheduler", f"cannot connect to {address!r}")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sweep_mod, "dask_client", unreachable)
    spec = _write(tmp_path, SMALL)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(UserError, match="--scheduler"):
        run_sweep(spec, scheduler="tcp://127.0.0.1:1", progress=False)
    assert sorted(tmp_path.rglob("*")) == before
    assert not multiprocessing.active_children()


# --------------------------------------------------------------------------- running


def test_failing_point_is_reported_and_the_others_complete(small_pool):
    spec, res = small_pool
    rows = _csv(res.out_dir / "sweep.csv")
    assert len(rows) == 4 and [r["index"] for r in rows] == ["0", "1", "2", "3"]
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "ok"]
    assert "could not open python-can interface 'socketcan'" in rows[2]["error"] and rows[2]["late_error_max"] == ""
    for r in (rows[0], rows[1], rows[3]):
        assert r["error"] == "" and float(r["late_error_max"]) > 0 and float(r["fixed_float_max_lsb"]) <= 1.0
        d = res.out_dir / r["run_dir"]
        assert (d / "run.mcap").exists() and not open_run(d).truncated
        assert json.loads((d / "summary.json").read_text())["status"] == "ok"
    assert (res.out_dir / "point_002" / "error.txt").exists()
    assert res.exit_code == 0  # all_ok: false; the default all_ok: true would make it 1
    doc = json.loads((res.out_dir / "sweep.json").read_text())
    assert doc["status_counts"] == {"failed": 1, "ok": 3}


@pytest.mark.slow
def test_process_pool_and_dask_give_identical_results(small_pool, dask_cluster, tmp_path):
    spec, pool = small_pool
    dsk = run_sweep(spec, scheduler=dask_cluster.scheduler_address, out=tmp_path / "dask", progress=False)
    assert dsk.executor.startswith("dask")
    a = (pool.out_dir / "sweep.csv").read_text()
    b = (dsk.out_dir / "sweep.csv").read_text()
    assert a == b  # same parameters, seeds, metrics (to the last bit), statuses and errors
    assert len(_csv(dsk.out_dir / "sweep.csv")) == 4
    assert dsk.files == pool.files and "time.png" in dsk.files  # the plots too (drawn by local processes)


def test_fig2a_reaching_stage_shortens_as_d11_grows(tmp_path):
    """experiments/fig2a_sweep.yaml: C = 15, d11 = 2C, 4C, 8C on law (17) as in Fig. 1c."""
    out = tmp_path / "fig2a"
    r = cli.invoke(_app(), ["sweep", str(EXP / "fig2a_sweep.yaml"), "--workers", "2", "--out", str(out)])
    assert r.exit_code == 0, r.output
    rows = _csv(out / "sweep.csv")
    assert len(rows) == 3 and all(x["status"] == "ok" for x in rows)
    d = [float(x["controller.d"]) for x in rows]
    assert d == [30.0, 60.0, 120.0]
    tr = [float(x["reaching_time"]) for x in rows]
    assert tr[0] > tr[1] > tr[2]
    # Unsaturated law (17) makes sigma decay at rate d: between sigma(k) = (1 - T d)^k sigma(0) and
    # sigma(0) exp(-d t). The band is 1 % of sigma(0), so t_r lies between T*ceil(ln 100 / -ln(1 - T d))
    # (less one tick of sampling of the band crossing) and ln(100)/d plus two ticks.
    T = 1e-3
    for dd, t in zip(d, tr):
        lo = T * math.ceil(math.log(100) / -math.log(1 - T * dd)) - T
        hi = math.log(100) / dd + 2 * T
        assert lo - 1e-12 <= t <= hi, (dd, t, lo, hi)
    # Lyapunov function from the log, independently of the sweep's metrics: v(0) = (C e(0))^2 / 2, with
    # the step of 0.01 rad as the drive sees it (whole encoder counts of 2 pi / 2^23 rad: |de| < 7.5e-7,
    # relative 7.5e-5, 1.5e-4 in v), and v does not increase while the load is constant (t < 0.2 s)
    for x in rows:
        msgs = [m for _, _, m in open_run(out / x["run_dir"]).messages(["/axis0/plant"])]
        v = np.array([m["sigma"] ** 2 / 2 for m in msgs if m["t"] < 0.2])
        assert v[0] == pytest.approx((15 * 0.01) ** 2 / 2, rel=1.6e-4)
        assert np.all(np.diff(v) <= 1e-12 * v[0]) and v[-1] < 1e-3 * v[0]
        assert float(x["v_climb"]) == 0.0 and float(x["v_end_ratio"]) < 1e-3
    for f in ("phase.png", "time.png", "sweep.json", "sweep.yaml"):
        assert (out / f).stat().st_size > 0
    assert "reaching_time_decreasing_in" in r.output and "FAIL" not in r.output


def test_sweep_assertion_failure_exits_1(tmp_path):
    sw = {"base": str(EXP / "fig1c_eq17.yaml"), "overrides": {"duration": 0.1, "metrics.late_start": 0.05,
                                                              "assertions": None},
          "parameters": {"controller.d": [400.0, 800.0]}, "metrics": ["reaching_time"],
          "assertions": {"increasing_in": {"reaching_time": "controller.d"}}}  # wrong on purpose
    r = cli.invoke(_app(), ["sweep", str(_write(tmp_path, sw)), "--workers", "2", "--out", str(tmp_path / "o")])
    assert r.exit_code == 1, r.output
    assert "FAIL reaching_time_increasing_in: controller.d" in r.output


@pytest.mark.slow
def test_ctrl_c_cancels_pending_points_keeps_finished_ones_and_exits_130(tmp_path):
    sw = {"base": str(EXP / "fig1c_eq17.yaml"), "overrides": {"duration": 3.0, "assertions": None},
          "parameters": {"controller.d": {"start": 400, "stop": 900, "num": 8}}, "metrics": ["reaching_time"]}
    spec = _write(tmp_path, sw)
    out = tmp_path / "o"
    code = ("import sys, typer; from smctl.cli.sweep import register; app = typer.Typer(); register(app)\n"
            "@app.callback()\ndef m(): pass\n"
            "try:\n    app()\nexcept KeyboardInterrupt:\n    sys.exit(130)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-c", code, "sweep", str(spec), "--workers", "2", "--out", str(out)],
                         cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + 60
    while not list(out.glob("point_*/summary.json")) and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    output, _ = p.communicate(timeout=60)
    assert p.returncode == 130, output.decode()
    rows = _csv(out / "sweep.csv")
    assert len(rows) == 8
    status = [r["status"] for r in rows]
    # the points running at the Ctrl-C finish, the others are cancelled and never start
    assert status.count("ok") >= 2 and "cancelled" in status and set(status) == {"ok", "cancelled"}
    for r in rows:
        d = out / r["run_dir"]
        if r["status"] == "ok":
            assert not open_run(d).truncated and r["reaching_time"] != ""
        else:
            assert not d.exists() and r["reaching_time"] == ""
    assert b"letting" in output and b"running point(s) finish" in output
    assert b"Traceback" not in output
