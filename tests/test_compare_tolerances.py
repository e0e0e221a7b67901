"""`smctl compare RUN_A RUN_B --tolerances FILE`: per-signal tolerances from YAML, first matching pattern wins.

The two runs are Fig. 1c with the firmware and with the float law driving the plant (conftest). The
differences the verdicts hinge on are computed here from the raw messages, read with mcap's own reader
(B interpolated onto A's experiment times), never taken from smctl's report.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from mcap.reader import make_reader
from typer.testing import CliRunner

from smctl.analysis.compare import compare_runs
from smctl.analysis.tolerances import Tolerance, parse_tolerances, tolerance_for
from smctl.cli import compare as compare_cmd
from smctl.errors import UserError

runner = CliRunner()


def make_app():
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)

    @app.callback()
    def _root():
        pass

    compare_cmd.register(app)
    return app


APP = make_app()


def invoke(*args):
    return runner.invoke(APP, ["compare", *map(str, args)])


def series(run, topic, fld):
    with open(run / "run.mcap", "rb") as f:
        msgs = [json.loads(m.data) for _s, _c, m in make_reader(f).iter_messages(topics=[topic])]
    return np.array([m["t"] for m in msgs]), np.array([float(m[fld]) for m in msgs])


def max_diff(a_run, b_run, name):
    topic, fld = name.rsplit(".", 1)
    ta, a = series(a_run, topic, fld)
    tb, b = series(b_run, topic, fld)
    keep = (ta >= tb[0]) & (ta <= tb[-1])
    return float(np.max(np.abs(a[keep] - np.interp(ta[keep], tb, b))))


@pytest.fixture(scope="module")
def diffs(small_run, float_run):
    names = ("/axis0/plant.position", "/axis0/plant.current", "/axis0/float.iref", "/axis0/fixed.iref_raw")
    d = {n: max_diff(small_run, float_run, n) for n in names}
    assert all(v > 0 for v in d.values())  # the two controllers really do differ on each
    return d


def write(tmp_path, text, name="tol.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def by_signal(doc):
    return {s["signal"]: s for s in doc["signals"]}


def test_each_signal_gets_the_first_matching_pattern_else_the_default(small_run, float_run, diffs, tmp_path):
    pos, cur = diffs["/axis0/plant.position"], diffs["/axis0/plant.current"]
    tol = write(tmp_path, f"""
"/axis0/plant.position": {{abs: {pos * 1.01!r}}}   # just above the largest difference: within
"axis0/plant.*": {{abs: {cur * 0.99!r}}}           # just below the current's: out
"*": {{abs: 1.0e12}}                              # shadowed for plant signals by the line above
""")
    sigs = "/axis0/plant.position,/axis0/plant.current,/axis0/float.iref"
    res = invoke(small_run, float_run, "--tolerances", tol, "--signals", sigs, "--json")
    assert res.exit_code == 1, res.output
    doc = json.loads(res.stdout)
    s = by_signal(doc)
    assert s["/axis0/plant.position"]["tolerance_rule"] == "/axis0/plant.position"
    assert s["/axis0/plant.position"]["abs_tol"] == pos * 1.01 and s["/axis0/plant.position"]["within"] is True
    assert s["/axis0/plant.current"]["tolerance_rule"] == "axis0/plant.*"  # a leading / is optional
    assert s["/axis0/plant.current"]["within"] is False
    assert s["/axis0/plant.current"]["tolerance_at"] == cur * 0.99
    assert s["/axis0/float.iref"]["tolerance_rule"] == "*" and s["/axis0/float.iref"]["within"] is True
    assert s["/axis0/plant.current"]["max_abs"] == pytest.approx(cur, rel=1e-12)
    assert doc["tolerances"] == str(tol)
    assert [(r["pattern"], r["signals"]) for r in doc["rules"]] == [
        ("/axis0/plant.position", ["/axis0/plant.position"]), ("axis0/plant.*", ["/axis0/plant.current"]),
        ("*", ["/axis0/float.iref"])]


def test_unmatched_signals_take_the_command_line_tolerances(small_run, float_run, diffs, tmp_path):
    iref = diffs["/axis0/float.iref"]
    tol = write(tmp_path, '"*.position": {abs: 1.0}\n')
    sigs = "/axis0/plant.position,/axis0/float.iref"
    for factor, code in ((1.01, 0), (0.99, 1)):
        res = invoke(small_run, float_run, "--tolerances", tol, "--signals", sigs, "--abs-tol", repr(iref * factor),
                     "--time-tol", "0", "--json")
        assert res.exit_code == code, res.output
        s = by_signal(json.loads(res.stdout))["/axis0/float.iref"]
        assert s["tolerance_rule"] == "default" and s["abs_tol"] == iref * factor and s["rel_tol"] == 0


def test_a_key_left_out_is_zero_not_the_default(small_run, float_run, tmp_path):
    tol = write(tmp_path, '"*.position": {rel: 0.5}\n')
    res = invoke(small_run, float_run, "--tolerances", tol, "--signals", "/axis0/plant.position", "--abs-tol", "1e9",
                 "--time-tol", "0.01", "--json")
    s = by_signal(json.loads(res.stdout))["/axis0/plant.position"]
    assert (s["abs_tol"], s["rel_tol"], s["time_tol"]) == (0.0, 0.5, 0.0)


def test_rule_gives_what_the_same_tolerances_on_the_command_line_give(small_run, float_run, tmp_path):
    """A rule's abs/rel/time act exactly as --abs-tol/--rel-tol/--time-tol do (the band of docs: SDI's)."""
    tol = write(tmp_path, '"*.iref": {abs: 0.05, rel: 0.01, time: 0.002}\n')
    a = compare_runs(small_run, float_run, ["/axis0/float.iref"], tolerances=tol).signals[0]
    b = compare_runs(small_run, float_run, ["/axis0/float.iref"], 0.05, 0.01, 0.002).signals[0]
    assert a.tolerance_rule == "*.iref" and b.tolerance_rule == "default"
    for k in ("out_points", "first_out_at", "worst_excess", "tolerance_at", "within", "max_abs"):
        assert getattr(a, k) == getattr(b, k), k


def test_rel_tolerance_from_theory(small_run, float_run, tmp_path):
    """|A - B| <= max(abs, rel |A|) at every aligned point: the smallest rel that passes, from the raw data."""
    ta, a = series(small_run, "/axis0/plant", "position")
    tb, b = series(float_run, "/axis0/plant", "position")
    d = np.abs(a - np.interp(ta, tb, b))
    nz = np.abs(a) > 0
    assert np.all(d[~nz] == 0)
    need = float(np.max(d[nz] / np.abs(a[nz])))
    for factor, code in ((1.001, 0), (0.999, 1)):
        tol = write(tmp_path, f'"/axis0/plant.position": {{rel: {need * factor!r}}}\n')
        res = invoke(small_run, float_run, "--tolerances", tol, "--signals", "/axis0/plant.position")
        assert res.exit_code == code, res.output


def test_table_names_the_rule_of_each_signal(small_run, float_run, tmp_path):
    tol = write(tmp_path, '"*.iref": {abs: 1.0e9, time: 0.002}\n"*": {abs: 1.0e9}\n')
    res = invoke(small_run, float_run, "--tolerances", tol, "--signals", "/axis0/float.iref,/axis0/plant.sigma")
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert "tolerances per signal" in res.stdout and str(tol) in res.stdout  # (the title may wrap)
    row = next(x for x in lines if x.split()[:2] == ["/axis0/float.iref", "*.iref"])
    assert "1e+09 A" in row and "0.002 s" in row
    assert any(x.split()[:2] == ["/axis0/plant.sigma", "*"] for x in lines)


def test_numbers_as_text_and_integers(small_run, float_run, tmp_path):
    # YAML 1.1 reads 1e-6 (no dot) as text: taken as the number it spells
    rules = parse_tolerances({"a": {"abs": "1e-6", "rel": 0, "time": 2}}, "f.yaml")
    assert (rules[0].abs, rules[0].rel, rules[0].time) == (1e-6, 0.0, 2.0)
    assert tolerance_for("/x.y", rules, Tolerance(1, 2, 3)) == Tolerance(1, 2, 3)
    assert tolerance_for("a", rules, Tolerance()).rule == "a"


def test_a_pattern_that_applies_to_nothing_is_warned_about(small_run, float_run, tmp_path):
    tol = write(tmp_path, '"*": {abs: 1.0e9}\n"*.iref": {abs: 1}\n"/axis0/plant.postion": {abs: 1}\n'
                          '"/axis0/fixed.*": {abs: 1}\n')
    res = invoke(small_run, float_run, "--tolerances", tol, "--signals", "/axis0/float.iref")
    assert res.exit_code == 0, res.output
    err = res.stderr
    assert f"warning: {tol}: *.iref: applied to no signal (the compared signals it matches are matched first by '*')" in err
    assert f"warning: {tol}: /axis0/plant.postion: applied to no signal (it matches no signal of both runs" in err
    assert "/axis0/fixed.*" not in err  # it matches signals that --signals left out: nothing to warn about


BAD = [
    ('"*.iref": {abs: -1}\n', "*.iref.abs: expected a number >= 0"),
    ('"*.iref": {abs: .nan}\n', "*.iref.abs: expected a number >= 0"),
    ('"*.iref": {abs: true}\n', "*.iref.abs: expected a number >= 0"),
    ('"*.iref": {abs: one}\n', "*.iref.abs: expected a number >= 0"),
    ('"*.iref": {time: -0.001}\n', "*.iref.time: expected a number >= 0 (time tolerance, s)"),
    ('"*.iref": {absolute: 1}\n', "*.iref.absolute: expected one of abs, rel, time"),
    ('"*.iref": 0.1\n', "*.iref: expected a mapping with any of abs, rel, time"),
    ('"*.iref": {abs: 1}\n"*.iref": {abs: 2}\n', "*.iref: expected each pattern once"),
    ("- {abs: 1}\n", "expected a mapping of signal pattern -> {abs, rel, time}, got list"),
    ("", "expected a mapping of signal pattern -> {abs, rel, time}; the file is empty"),
    ('"*": {abs: [1\n', "line 2: expected YAML"),
    ("12: {abs: 1}\n", "12: expected a signal pattern"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_tolerance_files_exit_2_naming_file_and_field(small_run, float_run, tmp_path, text, message):
    tol = write(tmp_path, text)
    res = invoke(small_run, float_run, "--tolerances", tol)
    assert res.exit_code == 2, res.output
    assert res.stderr == f"error: {tol}: {message}" + res.stderr[len(f"error: {tol}: {message}"):]
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.output and res.stdout == ""


def test_missing_file_and_shadow_mode(small_run, float_run, tmp_path):
    res = invoke(small_run, float_run, "--tolerances", tmp_path / "nope.yaml")
    assert res.exit_code == 2 and res.stderr.startswith(f"error: {tmp_path / 'nope.yaml'}: expected a YAML file")
    tol = write(tmp_path, '"*": {abs: 1}\n')
    res = invoke(small_run, "--tolerances", tol)
    assert res.exit_code == 2 and res.stderr.startswith("error: --tolerances: applies to a comparison of two runs")


def test_file_is_checked_before_the_runs_are_read(tmp_path):
    tol = write(tmp_path, '"*": {rel: -1}\n')
    with pytest.raises(UserError, match=r"\*\.rel: expected a number >= 0"):
        compare_runs(tmp_path / "no-run-a", tmp_path / "no-run-b", tolerances=tol)
