"""`smctl runs`, ``latest`` wherever a RUN is taken, and ``--out`` naming an existing run (issue 11).

The runs are real ones, made by `smctl run` in a temporary directory; expected values are read from
their summary.json files and directories here, not from the listing code."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import time

import pytest
import yaml
from typer.testing import CliRunner

from smctl.cli import app

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
runner = CliRunner()


def _tree(p: pathlib.Path):
    return sorted((str(q.relative_to(p)), q.stat().st_mtime_ns if q.is_file() else 0) for q in p.rglob("*"))


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A working directory with results/: fig1c_eq42, then fig1b_sign_1ms, then fig1c_eq42 again with a
    failing assertion, then a run whose process died (run.mcap, no summary.json); oldest first."""
    d = tmp_path_factory.mktemp("lab")
    old = os.getcwd()
    os.chdir(d)
    try:
        made = []
        for spec in (EXP / "fig1c_eq42.yaml", EXP / "fig1b_sign_1ms.yaml"):
            r = runner.invoke(app, ["run", str(spec)])
            assert r.exit_code == 0, r.output
            made.append(max((d / "results" / spec.stem).iterdir()))
            time.sleep(0.01)
        data = yaml.safe_load((EXP / "fig1c_eq42.yaml").read_text())
        data["assertions"]["late_error_max"] = 1e-9  # cannot hold
        strict = d / "fig1c_eq42.yaml"
        strict.write_text(yaml.safe_dump(data, sort_keys=False))
        r = runner.invoke(app, ["run", str(strict)])
        assert r.exit_code == 1, r.output
        made.append(max((d / "results" / "fig1c_eq42").iterdir()))
        dead = d / "results" / "fig1c_eq42" / "20991231T235959.000000Z"  # (named as a run started in 2099)
        dead.mkdir()
        shutil.copy(made[0] / "run.mcap", dead / "run.mcap")
        made.append(dead)
    finally:
        os.chdir(old)
    return d, made


def test_runs_lists_newest_first_with_status_and_headline_metrics(lab, monkeypatch):
    d, made = lab
    monkeypatch.chdir(d)
    r = runner.invoke(app, ["runs", "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert [pathlib.Path(x["dir"]).resolve() for x in rows] == [p.resolve() for p in reversed(made)]
    assert [x["spec"] for x in rows] == ["fig1c_eq42", "fig1c_eq42", "fig1b_sign_1ms", "fig1c_eq42"]
    assert rows[0]["status"] == "no summary" and rows[0]["time"].startswith("2099-12-31T23:59:59")
    assert rows[1]["status"] == "assertion failed" and rows[2]["status"] == rows[3]["status"] == "ok"
    for x, p in zip(rows[1:], reversed(made[:3])):
        summary = json.loads((p / "summary.json").read_text())
        stamp = p.name  # results/<spec>/<UTC time>
        assert x["time"] == (f"{stamp[0:4]}-{stamp[4:6]}-{stamp[6:8]}T{stamp[9:11]}:{stamp[11:13]}:{stamp[13:15]}"
                             f"{stamp[15:22]}Z")
        assert x["controller"] == summary["controller"] and x["law"] == summary["law"]
        assert x["metrics"] == {k: summary["metrics"][k] for k in ("late_error_max", "control_hf_rms",
                                                                   "fixed_float_max_lsb")}
        assert x["assertions"] == [sum(a["ok"] for a in summary["assertions"]), len(summary["assertions"])]


def test_runs_table(lab, monkeypatch):
    d, made = lab
    monkeypatch.chdir(d)
    r = runner.invoke(app, ["runs"])
    assert r.exit_code == 0, r.output
    lines = [l for l in r.output.splitlines() if "fig1" in l]
    assert len(lines) == 4 and "no summary" in lines[0] and "fig1b_sign_1ms" in lines[2], r.output
    failed = json.loads((made[2] / "summary.json").read_text())["assertions"]
    assert "assertion failed" in lines[1] and f"{sum(a['ok'] for a in failed)}/{len(failed)}" in lines[1], lines[1]
    late = json.loads((made[1] / "summary.json").read_text())["metrics"]["late_error_max"]
    assert f"{late:.4g}" in lines[2], lines[2]
    only = runner.invoke(app, ["runs", "--spec", "fig1b_sign_1ms"])
    assert only.exit_code == 0 and "fig1c_eq42" not in only.output and "fig1b_sign_1ms" in only.output


def test_runs_with_no_results_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["runs"])
    assert r.exit_code == 0 and "no runs under results" in r.output, r.output


def _same(a, b):
    assert a.exit_code == b.exit_code == 0, (a.output, b.output)
    assert a.stdout == b.stdout


def test_latest_is_the_newest_run_wherever_a_run_is_taken(lab, monkeypatch):
    d, made = lab
    monkeypatch.chdir(d)
    newest, fig1b = (str(p.relative_to(d)) for p in (made[3], made[1]))  # (the outputs name the file read)
    for args in (["can", "list"], ["can", "stats"], ["can", "dump", "--id", "0x0A9"]):
        _same(runner.invoke(app, [*args, "latest"]), runner.invoke(app, [*args, newest]))
        _same(runner.invoke(app, [*args, "results/fig1b_sign_1ms/latest"]), runner.invoke(app, [*args, fig1b]))
    for given, real in ((["results/fig1b_sign_1ms/latest"], [fig1b]), (["latest", "results/fig1b_sign_1ms/latest"],
                                                                       [newest, fig1b])):
        a = runner.invoke(app, ["compare", *given, "--json"])
        b = runner.invoke(app, ["compare", *real, "--json"])
        # (two different runs are out of tolerance: exit 1; the same verdict either way is the point)
        assert a.exit_code == b.exit_code and a.exit_code in (0, 1), (a.output, b.output)
        ja, jb = json.loads(a.stdout), json.loads(b.stdout)
        args = [k for k in ("run", "run_a", "run_b") if k in ja]
        assert [ja.pop(k) for k in args] == given and [jb.pop(k) for k in args] == real  # the runs as given ...
        assert ja == jb  # ... and the same comparison of the same files (their paths included)
    out = d / "exported.csv"
    assert runner.invoke(app, ["can", "export", "latest", str(out)]).exit_code == 0 and out.exists()
    r = runner.invoke(app, ["plot", "results/fig1c_eq42/latest"])
    assert r.exit_code == 0, r.output
    assert (made[3] / "plot.png").exists() and not (d / "results" / "fig1c_eq42" / "latest").exists()


def test_latest_without_any_run_is_bad_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for arg, where in (("latest", "results"), ("results/fig1c_eq42/latest", "results/fig1c_eq42")):
        r = runner.invoke(app, ["can", "list", arg])
        assert r.exit_code == 2, r.output
        assert r.output.startswith(f"error: {arg}: expected ") and where in r.output, r.output
        assert "Traceback" not in r.output
    assert list(tmp_path.iterdir()) == []


def test_a_directory_named_latest_is_taken_as_it_is(lab, tmp_path, monkeypatch):
    d, made = lab
    monkeypatch.chdir(tmp_path)
    shutil.copytree(made[1], tmp_path / "latest")
    (tmp_path / "results" / "x" / "20991231T235959.000000Z").mkdir(parents=True)  # a newer run, not taken
    shutil.copy(made[0] / "run.mcap", tmp_path / "results" / "x" / "20991231T235959.000000Z" / "run.mcap")
    a = runner.invoke(app, ["can", "list", "latest", "--json"])
    b = runner.invoke(app, ["can", "list", str(made[1]), "--json"])
    assert a.exit_code == b.exit_code == 0, (a.output, b.output)
    ja, jb = json.loads(a.stdout), json.loads(b.stdout)
    assert ja.pop("path", "latest") in ("latest", "latest/run.mcap")
    jb.pop("path", None)
    assert ja == jb


# --------------------------------------------------------------------------- --out


def test_out_naming_an_existing_run_is_bad_input_and_writes_nothing(lab, tmp_path, monkeypatch):
    d, made = lab
    monkeypatch.chdir(tmp_path)
    run_dir = tmp_path / "mine"
    shutil.copytree(made[0], run_dir)
    before = _tree(tmp_path)
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(run_dir)])
    assert r.exit_code == 2, r.output
    assert r.output.startswith("error: --out: expected "), r.output
    assert str(run_dir) in r.output and "run.mcap" in r.output
    assert _tree(tmp_path) == before
    sweep = runner.invoke(app, ["sweep", str(EXP / "fig2a_sweep.yaml"), "--out", str(run_dir)])
    assert sweep.exit_code == 2 and sweep.output.startswith("error: --out: expected "), sweep.output
    assert _tree(tmp_path) == before


def test_out_naming_a_file_is_bad_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "notes.txt"
    f.write_text("mine")
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(f)])
    assert r.exit_code == 2 and r.output.startswith("error: --out: expected a directory"), r.output
    assert f.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]



def test_out_named_latest_is_bad_input(tmp_path, monkeypatch):
    """A real directory called latest would shadow the alias (results/<spec>/latest) for every later run."""
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", "results/fig1c_eq42/latest"])
    assert r.exit_code == 2 and r.output.startswith("error: --out: expected a directory not named latest"), r.output
    assert list(tmp_path.iterdir()) == []

def test_out_naming_a_directory_of_runs_gets_a_fresh_run_inside(lab, tmp_path, monkeypatch):
    """(As before: a non-empty --out that is not a run itself gets a fresh subdirectory.)"""
    d, made = lab
    monkeypatch.chdir(tmp_path)
    runs = tmp_path / "runs"
    shutil.copytree(made[0], runs / "first")
    r = runner.invoke(app, ["run", str(EXP / "fig1c_eq42.yaml"), "--out", str(runs)])
    assert r.exit_code == 0, r.output
    fresh = [p for p in runs.iterdir() if p.name != "first"]
    assert len(fresh) == 1 and (fresh[0] / "run.mcap").exists()
    assert sorted(p.name for p in (runs / "first").iterdir()) == sorted(p.name for p in made[0].iterdir())


def test_runs_of_an_arm_show_the_worst_joint_and_name_it(tmp_path, monkeypatch):
    """fig3_step's step is on joint 2 and its largest fixed/float difference on joint 3: `smctl runs`
    shows each headline figure of the joint where it is largest, named, not joint 1's (issue 11 review)."""
    monkeypatch.chdir(tmp_path)
    data = yaml.safe_load((EXP / "fig3_step.yaml").read_text())
    data["duration"] = 0.9
    data["metrics"]["late_start"] = 0.8
    data.pop("assertions", None)
    spec = tmp_path / "fig3_short.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["run", str(spec), "--out", "results/fig3_short/run"])
    assert r.exit_code in (0, 1), r.output
    axes = json.loads((tmp_path / "results/fig3_short/run/summary.json").read_text())["metrics"]["axes"]
    r = runner.invoke(app, ["runs", "--json"])
    assert r.exit_code == 0, r.output
    (row,) = json.loads(r.stdout)
    for k in ("late_error_max", "control_hf_rms", "fixed_float_max_lsb"):
        worst = max(range(len(axes)), key=lambda i: axes[i][k])
        assert row["metrics"][k] == axes[worst][k] and row["metrics_axis"][k] == f"joint {worst + 1}"
    table = runner.invoke(app, ["runs"], terminal_width=250).output
    assert f"({row['metrics_axis']['fixed_float_max_lsb']})" in table, table
