"""`smctl plot` and docs/foxglove-layout.json."""

from __future__ import annotations

import json
import pathlib
import shutil
import struct

import pytest
import typer
from mcap.reader import make_reader
from typer.testing import CliRunner

from smctl.analysis import plot as plotting
from smctl.analysis.plot import fig3, fig4
from smctl.analysis.plot._common import pyplot
from smctl.analysis.run import load_run
from smctl.cli import plot as plot_cmd
from smctl.runlog import schemas
from smctl.errors import UserError

from test_compare import write_synthetic

ROOT = pathlib.Path(__file__).resolve().parents[1]
runner = CliRunner()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def make_app() -> typer.Typer:
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @app.callback()
    def _root():
        """smctl (test app)"""

    plot_cmd.register(app)
    return app


APP = make_app()


def invoke(*args):
    return runner.invoke(APP, ["plot", *map(str, args)])


def png_size(path):
    """(width, height) from a PNG's IHDR; asserts the file is a PNG of non-trivial size."""
    data = pathlib.Path(path).read_bytes()
    assert data[:8] == PNG_MAGIC, "not a PNG"
    assert data[12:16] == b"IHDR"
    w, h = struct.unpack(">II", data[16:24])
    assert len(data) > 20_000, f"suspiciously small PNG: {len(data)} bytes"
    assert data[-12:-8] == b"\x00\x00\x00\x00" and data[-8:-4] == b"IEND"
    return w, h


def copy_run(run, tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    shutil.copy(pathlib.Path(run) / "run.mcap", d / "run.mcap")
    return d


def test_plot_run_library_signature(small_run, tmp_path):
    run_dir = copy_run(small_run, tmp_path)
    out = plotting.plot_run(run_dir, run_dir / "plot.png")  # what `smctl run --plot` calls
    assert out == run_dir / "plot.png"
    w, h = png_size(out)
    assert w >= 1000 and h >= 700
    import matplotlib

    assert matplotlib.get_backend().lower() == "agg"


def test_plot_default_output_is_beside_run_mcap(small_run, tmp_path):
    run_dir = copy_run(small_run, tmp_path)
    res = invoke(run_dir)
    assert res.exit_code == 0, res.output
    png_size(run_dir / "plot.png")
    assert str(run_dir / "plot.png") in res.stdout
    (run_dir / "plot.png").unlink()
    res = invoke(run_dir / "run.mcap")  # the file itself: same default
    assert res.exit_code == 0, res.output
    png_size(run_dir / "plot.png")



def test_plot_to_a_name_that_is_not_png_is_bad_input(small_run, tmp_path):
    """The picture is a PNG: a .jpg name would hold PNG bytes (issue 11 review)."""
    for name in ("x.jpg", "x.pdf", "x"):
        res = invoke(small_run, "-o", tmp_path / name)
        assert res.exit_code == 2 and "expected a file name ending in .png" in res.output, res.output
        assert not (tmp_path / name).exists()

def test_plot_signals(small_run, tmp_path):
    out = tmp_path / "sig.png"
    res = invoke(small_run, "--signals", "/axis0/plant.position", "--signals", "/axis0/fixed.iref,/axis0/float.iref",
                 "-o", out)
    assert res.exit_code == 0, res.output
    w, h = png_size(out)
    one = tmp_path / "one.png"
    assert invoke(small_run, "--signals", "/axis0/plant.velocity", "-o", one).exit_code == 0
    assert png_size(one)[1] < h  # one panel per signal: three panels are taller than one


def test_plot_float_run_and_float_only_log(float_run, tmp_path):
    assert invoke(float_run, "-o", tmp_path / "float.png").exit_code == 0
    png_size(tmp_path / "float.png")
    log = write_synthetic(tmp_path / "eq17" / "run.mcap", law="eq17", with_fixed=False)
    res = invoke(log, "-o", tmp_path / "eq17.png")
    assert res.exit_code == 0, res.output
    png_size(tmp_path / "eq17.png")


def test_plot_truncated_run_warns(small_run, tmp_path):
    data = (pathlib.Path(small_run) / "run.mcap").read_bytes()
    d = tmp_path / "cut"
    d.mkdir()
    (d / "run.mcap").write_bytes(data[: len(data) // 2])
    res = invoke(d)
    assert res.exit_code == 0, res.output
    assert "warning:" in res.stderr and "cut short" in res.stderr
    png_size(d / "plot.png")


def test_plot_bad_input_exits_2(small_run, tmp_path):
    res = invoke(tmp_path / "missing")
    assert res.exit_code == 2 and res.stderr.startswith("error: ")
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not mcap at all")
    res = invoke(bad)
    assert res.exit_code == 2 and "not an MCAP" in res.stderr
    res = invoke(small_run, "--signals", "/axis0/plant.posn", "-o", tmp_path / "p.png")
    assert res.exit_code == 2
    assert "/axis0/plant.posn" in res.stderr and "/axis0/plant.position" in res.stderr
    assert not (tmp_path / "p.png").exists()
    res = invoke(small_run, "-o", tmp_path / "no" / "such" / "dir.png")
    assert res.exit_code == 2
    with pytest.raises(UserError):
        plotting.plot_run(small_run, tmp_path / "q.png", signals=["nope"])


# --------------------------------------------------------------------------- Foxglove layout

CONTRACT = {"/axis0/plant": schemas.PLANT, "/axis0/fixed": schemas.LAW_FIXED, "/axis0/float": schemas.LAW_FLOAT}
REQUIRED = {"/axis0/fixed.sigma", "/axis0/float.sigma", "/axis0/fixed.iref", "/axis0/float.iref",
            "/axis0/plant.current", "/axis0/plant.position", "/axis0/plant.reference"}


def _leaves(node):
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict) and {"first", "second", "direction"} <= set(node), node
    assert node["direction"] in ("row", "column")
    return _leaves(node["first"]) + _leaves(node["second"])


def test_foxglove_layout_is_valid_and_uses_the_contract(small_run):
    layout = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(panels), "every panel in the tree has a config and vice versa"
    with open(pathlib.Path(small_run) / "run.mcap", "rb") as f:
        first = {}
        for _s, ch, m in make_reader(f).iter_messages(topics=list(CONTRACT)):
            first.setdefault(ch.topic, json.loads(m.data))
    seen = set()
    for pid, cfg in panels.items():
        assert pid.startswith("Plot!"), pid
        assert cfg.get("xAxisVal", "timestamp") in ("timestamp", "custom")
        if cfg.get("xAxisVal") == "custom":
            topic, fld = cfg["xAxisPath"]["value"].rsplit(".", 1)
            assert fld == "t" and topic in CONTRACT
        assert cfg["paths"]
        for p in cfg["paths"]:
            topic, fld = p["value"].rsplit(".", 1)
            assert topic in CONTRACT, p["value"]
            assert fld in CONTRACT[topic]["properties"], p["value"]  # in the schema of the contract
            assert fld in first[topic], p["value"]  # and really logged
            assert p["timestampMethod"] in ("receiveTime", "headerStamp")
            seen.add(p["value"])
    assert REQUIRED <= seen


# --------------------------------------------------------------------------- Fig. 3 / Fig. 4 layouts


def png_text(path) -> dict:
    """The tEXt chunks of a PNG (keyword -> text)."""
    data = pathlib.Path(path).read_bytes()
    out, pos = {}, 8
    while pos + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"tEXt":
            key, _, val = data[pos + 8:pos + 8 + n].partition(b"\0")
            out[key.decode("latin-1")] = val.decode("latin-1")
        pos += 12 + n
    return out


def _short_run(tmp_path_factory, name, edit):
    """A real run of experiments/<name>.yaml, its spec dict edited by ``edit`` (shorter): its directory."""
    import yaml

    from smctl.experiment import execute, prepare_data

    data = yaml.safe_load((ROOT / "experiments" / f"{name}.yaml").read_text())
    edit(data)
    spec, text, res = prepare_data(data, f"{name}_short.yaml")
    run_dir = tmp_path_factory.mktemp(f"{name}_short")
    summary = execute(spec, text, res, run_dir)
    assert summary["status"] == "ok", summary["message"]
    return run_dir


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    """fig3_step.yaml cut to 0.3 s, the joint-2 step moved to 0.1 s and the late window to 0.2 s."""
    def edit(d):
        d["duration"] = 0.3
        d["axes"][1]["reference"]["time"] = 0.1
        d["axes"][1].pop("assertions", None)
        d["metrics"]["late_start"] = 0.2
    return _short_run(tmp_path_factory, "fig3_step", edit)


@pytest.fixture(scope="module")
def ws_run(tmp_path_factory):
    """fig4_compliance.yaml cut to 0.6 s, the walls nearer to the tip (contact in y at ~0.33 s, in x at
    ~0.5 s) and the mass change and the floor drop moved inside the run."""
    def edit(d):
        d["duration"] = 0.6
        d["plant"]["mass_changes"][0]["time"] = 0.5
        d["plant"]["walls"][0]["position"] = 0.3
        d["plant"]["walls"][1]["position"] = 1.5
        d["plant"]["walls"][1]["steps"] = [[0.45, 0.9]]
        d["workspace"].pop("assertions", None)
    return _short_run(tmp_path_factory, "fig4_compliance", edit)


def test_layout_is_chosen_from_the_metadata(small_run, arm_run, ws_run):
    assert plotting.layout_of(small_run) == "fig1"
    assert plotting.layout_of(arm_run) == "fig3"
    assert plotting.layout_of(ws_run) == "fig4"
    assert plotting.layout_of(pathlib.Path(ws_run) / "run.mcap") == "fig4"


def test_plot_fig1_png_says_its_layout(small_run, tmp_path):
    out = plotting.plot_run(small_run, tmp_path / "fig1.png")
    assert png_text(out)["smctl.layout"] == "fig1"


@pytest.mark.slow
def test_plot_arm_run_fig3_layout(arm_run, tmp_path):
    out = plotting.plot_run(arm_run, tmp_path / "arm.png")
    w, h = png_size(out)
    assert w >= 2000 and h >= 1500  # 3 joint columns and the phase-plane column
    assert png_text(out)["smctl.layout"] == "fig3"
    assert len(out.read_bytes()) > 200_000  # many panels, not an empty canvas


def test_plot_arm_figure_panels(arm_run):
    r = load_run(arm_run)
    fig = fig3.figure(r)
    try:
        titles = [ax.get_title() for ax in fig.axes]
        ylabels = [ax.get_ylabel() for ax in fig.axes]
        assert any(t.startswith("joint 2 (/axis1): step +0.01 rad at 0.1 s") for t in titles)
        assert sum(t.startswith("joint ") for t in titles) == 3
        assert "phase plane, joint 2 (Fig. 3b)" in titles
        assert "phase plane zoomed on t ≥ 0.2 s (metrics.late_start), joint 2" in titles
        assert ylabels.count("error (µrad)") == 3
        assert ylabels.count("iref (A)") == 3 and ylabels.count("sigma (rad/s)") == 3
        # fixed and float current on every joint
        for ax in fig.axes:
            if ax.get_ylabel() == "iref (A)":
                labels = [ln.get_label() for ln in ax.get_lines()]
                assert any(lab.startswith("fixed-point") for lab in labels)
                assert any(lab.startswith("float64") for lab in labels)
    finally:
        pyplot().close(fig)


def test_plot_workspace_run_fig4_layout(ws_run, tmp_path):
    res = invoke(ws_run, "-o", tmp_path / "ws.png")
    assert res.exit_code == 0, res.output
    w, h = png_size(tmp_path / "ws.png")
    assert w >= 1500 and h >= 1500
    assert png_text(tmp_path / "ws.png")["smctl.layout"] == "fig4"


def test_plot_workspace_figure_panels(ws_run):
    import matplotlib.patches as mpatches

    r = load_run(ws_run)
    fig = fig4.figure(r)
    try:
        titles = [ax.get_title() for ax in fig.axes]
        assert any(t.startswith("direction x (/axis0): compliance") for t in titles)
        assert any(t.startswith("direction y (/axis1): compliance") for t in titles)
        assert "joint 1 current reference iref (/axis0)" in titles
        assert "joint 2 current reference iref (/axis1)" in titles
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        assert "link 2 mass → 4 kg" in texts and "y wall → 0.9 m" in texts
        force_axes = [ax for ax in fig.axes if ax.get_title() == "contact force"]
        assert len(force_axes) == 2
        for ax in force_axes:
            labels = [ln.get_label() for ln in ax.get_lines()]
            assert "force reference 10 N" in labels
        # the tip reaches the floor (y) and the x wall: the force branch is shaded there
        for name in ("x", "y"):
            top = [ax for ax in fig.axes if ax.get_title().startswith(f"direction {name}")][0]
            shaded = [p for p in top.patches if isinstance(p, (mpatches.Polygon, mpatches.Rectangle))]
            assert shaded, f"no force-branch interval shaded in {name}"
            assert "force branch active (fixed.branch = 1)" in [p.get_label() for p in shaded]
    finally:
        pyplot().close(fig)


def test_intervals():
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    import numpy as np

    assert fig4._intervals(np.array(t), np.array([0, 1, 1, 0, 1])) == [(1.0, 3.0), (4.0, 5.0)]
    assert fig4._intervals(np.array(t), np.zeros(5)) == []
    assert fig4._intervals(np.array([]), np.array([])) == []


def test_plot_workspace_signals_and_truncated(ws_run, tmp_path):
    out = tmp_path / "sig.png"
    res = invoke(ws_run, "--signals", "/axis1/fixed.branch,/axis1/plant.force", "-o", out)
    assert res.exit_code == 0, res.output
    assert png_text(out)["smctl.layout"] == "signals"
    data = (pathlib.Path(ws_run) / "run.mcap").read_bytes()
    d = tmp_path / "cut"
    d.mkdir()
    (d / "run.mcap").write_bytes(data[: len(data) // 2])
    res = invoke(d)
    assert res.exit_code == 0, res.output
    assert "cut short" in res.stderr
    png_size(d / "plot.png")
    assert png_text(d / "plot.png")["smctl.layout"] == "fig4"
