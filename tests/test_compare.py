"""`smctl compare`: shadow comparison inside a run, and two runs against each other.

Expected values are computed here from the raw messages, read with mcap's own reader and
``json.loads`` (not smctl.runlog.mcap.reader), never copied from a run.
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest
import typer
from mcap.reader import make_reader
from typer.testing import CliRunner

from smctl.analysis import compare as cmp
from smctl.cli import compare as compare_cmd
from smctl.runlog import schemas
from smctl.errors import UserError
from smctl.runlog.logger import McapLogger

runner = CliRunner()


def make_app() -> typer.Typer:
    """A Typer app with the commands of this module (cli.py wiring is the lead's)."""
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @app.callback()
    def _root():
        """smctl (test app)"""

    compare_cmd.register(app)
    return app


APP = make_app()


def invoke(*args):
    return runner.invoke(APP, ["compare", *map(str, args)])


# --------------------------------------------------------------------------- independent reading


def mcap_file(run) -> pathlib.Path:
    p = pathlib.Path(run)
    return p / "run.mcap" if p.is_dir() else p


def read_topic(run, topic):
    """[(log_time, message dict)] of ``topic``, with mcap's reader."""
    with open(mcap_file(run), "rb") as f:
        return [(m.log_time, json.loads(m.data)) for _s, _c, m in make_reader(f).iter_messages(topics=[topic])]


def read_meta(run):
    with open(mcap_file(run), "rb") as f:
        for rec in make_reader(f).iter_metadata():
            if rec.name == "smctl.run":
                return dict(rec.metadata)
    raise AssertionError("no smctl.run metadata")


def shadow_expected(run, signal):
    """max |fixed.<raw>*lsb - float.<signal>| (and its LSB, time, RMS) matched by log time."""
    lsb = json.loads(read_meta(run)["lsb"])[f"{signal}_raw"]
    fixed = dict(read_topic(run, "/axis0/fixed"))
    flt = dict(read_topic(run, "/axis0/float"))
    common = sorted(set(fixed) & set(flt))
    d = np.array([abs(fixed[k][f"{signal}_raw"] * lsb - flt[k][signal]) for k in common])
    k = int(np.argmax(d))
    return {"max": float(d[k]), "lsb": lsb, "max_lsb": float(d[k]) / lsb, "at": fixed[common[k]]["t"],
            "rms": float(np.sqrt(np.mean(d**2))), "n": len(common)}


def series(run, topic, fld):
    msgs = read_topic(run, topic)
    return np.array([m["t"] for _lt, m in msgs]), np.array([float(m[fld]) for _lt, m in msgs])


# --------------------------------------------------------------------------- synthetic logs

LSB = {"iref_raw": 2.0**-16, "error_raw": 1e-6, "sigma_raw": 1e-9}


def write_synthetic(path, *, base="measured", law="eq42", t=None, iref_fixed_raw=None, iref_float=None,
                    with_fixed=True, plant=None, plant_field="position"):
    """A small smctl-layout log. ``plant``: values of /axis0/plant.<plant_field> at times ``t``."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.arange(50) * 1e-3 if t is None else np.asarray(t, float)
    n = len(t)
    if iref_fixed_raw is None:
        iref_fixed_raw = np.round(65536 * np.sin(10 * t)).astype(int)
    if iref_float is None:
        iref_float = np.asarray(iref_fixed_raw) * LSB["iref_raw"]
    spec = {"name": "synthetic", "description": "test log", "controller": {"law": law, "base": base, "C": 100.0}}
    with McapLogger(path) as log:
        log.metadata("smctl.run", {"spec_resolved": json.dumps(spec), "lsb": json.dumps(LSB), "t0_ns": "1000",
                                   "law": law, "firmware_law": law if with_fixed else "off",
                                   "controller": "fixed" if with_fixed else "float", "axes": "1"})
        chp = log.channel("/axis0/plant", "smctl.PlantState", schemas.PLANT)
        chx = log.channel("/axis0/fixed", "smctl.LawFixed", schemas.LAW_FIXED) if with_fixed else None
        chf = log.channel("/axis0/float", "smctl.LawFloat", schemas.LAW_FLOAT)
        for i in range(n):
            lt = 1000 + int(round(t[i] * 1e9))
            pv = {"t": float(t[i]), "position": 0.01 * (1 - math.exp(-t[i] / 0.01)), "velocity": math.exp(-t[i] / 0.01),
                  "current": 0.0, "load_current": 5.0, "reference": 0.01, "sigma": 0.0}
            if plant is not None:
                pv[plant_field] = float(plant[i])
            log.log(chp, lt, pv)
            if chx is not None:
                u = int(iref_fixed_raw[i])
                log.log(chx, lt, {"t": float(t[i]), "error": 0.0, "sigma": 0.0, "iref": u * LSB["iref_raw"],
                                  "saturated": False, "error_raw": 0, "sigma_raw": 0, "iref_raw": u, "encoder": 0,
                                  "current_adc": 2048})
            log.log(chf, lt, {"t": float(t[i]), "error": 0.0, "sigma": 0.0, "iref": float(iref_float[i]),
                              "saturated": False})
    return path


# --------------------------------------------------------------------------- shadow comparison


def test_shadow_small_run_within_default_tolerance(small_run):
    res = invoke(small_run, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["mode"] == "shadow" and doc["within"] is True and doc["enforced"] is True
    assert doc["base"] == "measured" and doc["tolerance_lsb"] == 1.0
    by = {s["signal"]: s for s in doc["signals"]}
    assert set(by) == {"error", "sigma", "iref"}
    for name in ("iref", "error", "sigma"):
        exp = shadow_expected(small_run, name)
        got = by[name]
        assert got["samples"] == exp["n"] == 500
        assert got["max_abs"] == pytest.approx(exp["max"], rel=1e-12, abs=1e-300)
        assert got["rms"] == pytest.approx(exp["rms"], rel=1e-9, abs=1e-300)
        assert got["lsb"] == exp["lsb"] and got["lsb_field"] == f"{name}_raw"
        assert got["max_lsb"] == pytest.approx(exp["max_lsb"], rel=1e-12, abs=1e-300)
        bits = math.log2(exp["max_lsb"]) if exp["max_lsb"] >= 1 else 0.0
        assert got["bits"] == pytest.approx(bits, abs=1e-12)
        if exp["max"] > 0:
            assert got["max_at"] == pytest.approx(exp["at"])
    iref = shadow_expected(small_run, "iref")
    assert 0 < iref["max_lsb"] <= 1.0  # the project's guarantee with base: measured


def test_shadow_table_output(small_run):
    res = invoke(small_run)
    assert res.exit_code == 0, res.output
    assert "iref" in res.stdout and "sigma" in res.stdout and "LSB" in res.stdout
    assert "within tolerance" in res.stdout
    assert res.stderr == ""


def test_shadow_accepts_the_mcap_file_itself(small_run):
    res = invoke(pathlib.Path(small_run) / "run.mcap", "--json")
    assert res.exit_code == 0, res.output


def test_shadow_exits_1_below_a_real_difference(small_run):
    exp = shadow_expected(small_run, "iref")
    just_below = exp["max_lsb"] * (1 - 1e-6)
    res = invoke(small_run, "--tolerance-lsb", repr(just_below), "--json")
    assert res.exit_code == 1, res.output
    doc = json.loads(res.stdout)
    assert doc["within"] is False and doc["exit_code"] == 1
    res = invoke(small_run, "--tolerance-lsb", repr(just_below))
    assert res.exit_code == 1 and "OUT of tolerance" in res.stdout
    # the tolerance is inclusive: exactly the max passes
    assert invoke(small_run, "--tolerance-lsb", repr(exp["max_lsb"] * (1 + 1e-9))).exit_code == 0


def test_shadow_library_function(small_run):
    rep = cmp.shadow_compare(small_run)
    exp = shadow_expected(small_run, "iref")
    iref = next(s for s in rep.signals if s.signal == "iref")
    assert iref.max_abs == pytest.approx(exp["max"], rel=1e-12)
    assert rep.exit_code == 0
    with pytest.raises(UserError):
        cmp.shadow_compare(small_run, tolerance_lsb=-1)


def test_shadow_base_previous_reports_drift_without_failing(tmp_path):
    t = np.arange(40) * 1e-3
    raw = np.round(65536 * np.sin(20 * t)).astype(int)
    drift = raw * LSB["iref_raw"] + np.linspace(0, 40, len(t)) * LSB["iref_raw"]  # up to 40 LSB
    log = write_synthetic(tmp_path / "prev" / "run.mcap", base="previous", t=t, iref_fixed_raw=raw, iref_float=drift)
    res = invoke(log.parent, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    iref = next(s for s in doc["signals"] if s["signal"] == "iref")
    exp = np.max(np.abs(raw * LSB["iref_raw"] - drift))
    assert iref["max_abs"] == pytest.approx(exp, rel=1e-12)
    assert iref["max_lsb"] == pytest.approx(40.0, rel=1e-9)
    assert iref["bits"] == pytest.approx(math.log2(40.0), rel=1e-9)
    assert doc["enforced"] is False and doc["within"] is True
    assert "not judged" in doc["note"]
    res = invoke(log.parent)
    assert res.exit_code == 0 and "drift" in res.stdout and "not judged" in res.stdout
    # the same drift with base: measured fails
    log2 = write_synthetic(tmp_path / "meas" / "run.mcap", base="measured", t=t, iref_fixed_raw=raw, iref_float=drift)
    assert invoke(log2.parent).exit_code == 1
    assert invoke(log2.parent, "--tolerance-lsb", "40.0001").exit_code == 0


def test_shadow_without_fixed_topic_is_bad_input(tmp_path):
    log = write_synthetic(tmp_path / "run.mcap", law="eq17", with_fixed=False)
    res = invoke(log)
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and "/axis0/fixed" in res.stderr


def test_shadow_truncated_run_reads_what_is_there(small_run, tmp_path):
    data = (pathlib.Path(small_run) / "run.mcap").read_bytes()
    cut = tmp_path / "cut" / "run.mcap"
    cut.parent.mkdir()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    res = invoke(cut.parent, "--json")
    assert res.exit_code in (0, 1), res.output
    assert "warning:" in res.stderr and "cut short" in res.stderr
    doc = json.loads(res.stdout)
    assert doc["truncated"] is True
    iref = next(s for s in doc["signals"] if s["signal"] == "iref")
    assert 0 < iref["samples"] < 500


# --------------------------------------------------------------------------- two runs


def default_signals(run):
    """Every numeric field (not t) of the /axisN/plant|fixed|float topics, from the messages."""
    out = set()
    for topic in ("/axis0/plant", "/axis0/fixed", "/axis0/float"):
        first = read_topic(run, topic)[0][1]
        out |= {f"{topic}.{k}" for k, v in first.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "t"}
    return out


def interp_max_diff(run_a, run_b, topic, fld):
    ta, a = series(run_a, topic, fld)
    tb, b = series(run_b, topic, fld)
    keep = (ta >= tb[0]) & (ta <= tb[-1])
    d = np.abs(a[keep] - np.interp(ta[keep], tb, b))
    k = int(np.argmax(d))
    return float(d[k]), float(ta[keep][k])


def test_runs_loose_tolerance_passes(small_run, float_run):
    res = invoke(small_run, float_run, "--abs-tol", "1e12", "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["mode"] == "runs" and doc["within"] is True
    assert {s["signal"] for s in doc["signals"]} == default_signals(small_run)
    by = {s["signal"]: s for s in doc["signals"]}
    for name in ("/axis0/plant.position", "/axis0/fixed.iref", "/axis0/float.sigma"):
        topic, fld = name.rsplit(".", 1)
        mx, _at = interp_max_diff(small_run, float_run, topic, fld)
        assert by[name]["max_abs"] == pytest.approx(mx, rel=1e-12, abs=1e-300)
        assert by[name]["points"] == 500


def test_runs_tight_tolerance_fails(small_run, float_run):
    mx, at = interp_max_diff(small_run, float_run, "/axis0/plant", "position")
    assert mx > 0  # the two controllers really do differ
    sig = "/axis0/plant.position"
    res = invoke(small_run, float_run, "--signals", sig, "--abs-tol", repr(mx * 0.99), "--json")
    assert res.exit_code == 1, res.output
    doc = json.loads(res.stdout)
    (s,) = doc["signals"]
    assert s["within"] is False and s["out_points"] >= 1
    assert s["max_abs"] == pytest.approx(mx, rel=1e-12)
    assert s["max_at"] == pytest.approx(at)
    assert invoke(small_run, float_run, "--signals", sig, "--abs-tol", repr(mx * 1.01)).exit_code == 0
    # table output names the signal and the verdict
    res = invoke(small_run, float_run, "--signals", sig, "--abs-tol", repr(mx * 0.99))
    assert res.exit_code == 1 and "/axis0/plant.position" in res.stdout and "out" in res.stdout


def test_runs_relative_tolerance(small_run, float_run):
    ta, a = series(small_run, "/axis0/plant", "position")
    tb, b = series(float_run, "/axis0/plant", "position")
    d = np.abs(a - np.interp(ta, tb, b))
    nz = np.abs(a) > 0
    need = float(np.max(d[nz] / np.abs(a[nz])))  # smallest rel_tol that passes (where a != 0)
    zero_ok = bool(np.all(d[~nz] == 0))
    sig = "/axis0/plant.position"
    if zero_ok:
        assert invoke(small_run, float_run, "--signals", sig, "--rel-tol", repr(need * 1.001)).exit_code == 0
    assert invoke(small_run, float_run, "--signals", sig, "--rel-tol", repr(need * 0.999)).exit_code == 1


def test_run_against_itself_has_zero_difference(small_run):
    res = invoke(small_run, small_run, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["signals"] and all(s["max_abs"] == 0 for s in doc["signals"])
    assert {s["signal"] for s in doc["signals"]} == default_signals(small_run)


def test_signals_repeated_and_comma_separated(small_run, float_run):
    res = invoke(small_run, float_run, "--signals", "/axis0/plant.position,/axis0/fixed.iref",
                 "--signals", "/axis0/float.sigma", "--abs-tol", "1e9", "--json")
    assert res.exit_code == 0, res.output
    names = [s["signal"] for s in json.loads(res.stdout)["signals"]]
    assert names == ["/axis0/plant.position", "/axis0/fixed.iref", "/axis0/float.sigma"]


def test_signals_from_a_topic_without_t_use_log_time(small_run):
    res = invoke(small_run, small_run, "--signals", "/can/decoded/Axis0_Feedback.Position", "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["time_base"] == {"/can/decoded/Axis0_Feedback": "log_time"}
    assert doc["signals"][0]["max_abs"] == 0 and doc["signals"][0]["points"] > 0


def test_time_tolerance_accepts_a_time_shift(tmp_path):
    t = np.arange(200) * 1e-3
    shift = 0.002
    # at rest, then a sine from t = 0.02 s (the band is not defined before A's first sample)
    a = np.where(t >= 0.02, np.sin(2 * np.pi * 5 * (t - 0.02)), 0.0)
    b = np.where(t - shift >= 0.02, np.sin(2 * np.pi * 5 * (t - shift - 0.02)), 0.0)
    ra = write_synthetic(tmp_path / "a" / "run.mcap", t=t, plant=a)
    rb = write_synthetic(tmp_path / "b" / "run.mcap", t=t, plant=b)
    sig = "/axis0/plant.position"
    # independent: the max of |a - b| over the aligned points is what a shift of 2 ms costs
    mx = float(np.max(np.abs(a - b)))
    assert mx > 0.05
    assert invoke(ra, rb, "--signals", sig, "--abs-tol", "1e-6").exit_code == 1
    assert invoke(ra, rb, "--signals", sig, "--abs-tol", "1e-6", "--time-tol", "0.001").exit_code == 1
    res = invoke(ra, rb, "--signals", sig, "--abs-tol", "1e-6", "--time-tol", "0.0025", "--json")
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)["signals"][0]
    assert s["max_abs"] == pytest.approx(mx, rel=1e-12) and s["within"] is True


def brute_band(t, a, tol, tt):
    """Envelope of a -+ tol over [t - tt, t + tt]: samples inside and interpolated window edges."""
    dn, up = np.empty(len(t)), np.empty(len(t))
    for i, ti in enumerate(t):
        m = np.abs(t - ti) <= tt
        ups = list(a[m] + tol[m]) + [np.interp(ti - tt, t, a + tol), np.interp(ti + tt, t, a + tol)]
        dns = list(a[m] - tol[m]) + [np.interp(ti - tt, t, a - tol), np.interp(ti + tt, t, a - tol)]
        up[i], dn[i] = max(ups), min(dns)
    return dn, up


@pytest.mark.parametrize("tt", [0.0004, 0.001, 0.0037, 0.05, 10.0])
def test_time_tolerance_band_matches_brute_force(tt):
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.2e-3, 1.8e-3, 300))
    a = np.cumsum(rng.normal(0, 1, 300))
    tol = np.abs(rng.normal(0, 0.1, 300))
    dn, up = cmp._band(t, a, tol, tt)
    bdn, bup = brute_band(t, a, tol, tt)
    np.testing.assert_allclose(dn, bdn, rtol=0, atol=1e-12)
    np.testing.assert_allclose(up, bup, rtol=0, atol=1e-12)


def test_runs_of_different_length_compare_the_overlap(tmp_path):
    t = np.arange(100) * 1e-3
    ra = write_synthetic(tmp_path / "a" / "run.mcap", t=t)
    rb = write_synthetic(tmp_path / "b" / "run.mcap", t=t[:60])
    res = invoke(ra, rb, "--signals", "/axis0/plant.position", "--json")
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)["signals"][0]
    assert s["points"] == 60 and s["samples_a"] == 100 and "outside" in s["note"]


# --------------------------------------------------------------------------- bad input


def test_missing_path_exits_2(tmp_path, small_run):
    missing = tmp_path / "nope"
    for args in ([missing], [small_run, missing], [missing, small_run]):
        res = invoke(*args)
        assert res.exit_code == 2, res.output
        assert res.stderr.startswith("error: ") and "nope" in res.stderr


def test_not_an_mcap_exits_2(tmp_path, small_run):
    bad = tmp_path / "run.mcap"
    bad.write_text("this is not an MCAP file\n")
    for args in ([bad], [small_run, bad], [tmp_path]):
        res = invoke(*args)
        assert res.exit_code == 2, res.output
        assert "not an MCAP" in res.stderr
    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    res = invoke(empty_dir)
    assert res.exit_code == 2 and "run.mcap" in res.stderr


def test_unknown_signal_lists_the_existing_ones(small_run, float_run):
    res = invoke(small_run, float_run, "--signals", "/axis0/plant.pos")
    assert res.exit_code == 2, res.output
    err = res.stderr
    assert err.startswith("error: ") and "/axis0/plant.pos" in err
    for name in default_signals(small_run):
        assert name in err
    for bad in ("/axis7/plant.position", "/axis0/plant.nope", "axis0.plant", "/axis0/plant"):
        res = invoke(small_run, float_run, "--signals", bad)
        assert res.exit_code == 2, (bad, res.output)
        assert res.stderr.startswith("error: ")


def test_option_misuse_exits_2(small_run, float_run):
    assert invoke(small_run, "--abs-tol", "1").exit_code == 2
    assert invoke(small_run, "--signals", "/axis0/plant.position").exit_code == 2
    assert invoke(small_run, float_run, "--tolerance-lsb", "1").exit_code == 2
    assert invoke(small_run, float_run, small_run).exit_code == 2
    assert invoke(small_run, float_run, "--abs-tol", "-1").exit_code == 2
    assert invoke(small_run, "--tolerance-lsb", "nan").exit_code == 2
