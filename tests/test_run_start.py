"""The run's wall-clock start: metadata ``smctl.run`` -> ``start_time``, the spec's ``log.start_time``,
and the absolute frame times of the python-can plugin reader (``can.LogReader("run.mcap")``,
``python -m can.logconvert``).

Expected values: the metadata and the frames read with mcap's own reader and ``json.loads``, the
start computed here with :mod:`datetime` from the spec's text, python-can's own readers for what the
plugin and logconvert give.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import pathlib
import subprocess
import sys

import can
import pytest
import yaml
from mcap.reader import make_reader
from typer.testing import CliRunner

from smctl.cli import app

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXP = ROOT / "experiments"
FRAMES = "/can/frames"
UTC = dt.timezone.utc
START = "2024-05-01T12:34:56.789012Z"
runner = CliRunner()


def epoch_ns(text: str) -> int:
    """ISO 8601 with a time zone -> integer ns since 1970-01-01 UTC (exact: datetime arithmetic)."""
    d = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    return (d - dt.datetime(1970, 1, 1, tzinfo=UTC)) // dt.timedelta(microseconds=1) * 1000


def spec_file(tmp_path, name="spec.yaml", start=None, raw=None):
    data = yaml.safe_load((EXP / "fig1c_eq42.yaml").read_text())
    data["duration"] = 0.05
    data["metrics"]["late_start"] = 0.02
    data.pop("assertions")
    text = yaml.safe_dump(data, sort_keys=False)
    if start is not None:
        text += f"log:\n  start_time: {json.dumps(start)}\n"
    if raw is not None:
        text += raw
    p = tmp_path / name
    p.write_text(text)
    return p


def run_spec(spec, out):
    res = runner.invoke(app, ["run", str(spec), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out / "run.mcap"  # (a DIR that does not exist yet is the run directory itself)


def raw(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    with open(path, "rb") as f:
        msgs = [(ch.topic, m.log_time, m.data) for _s, ch, m in make_reader(f).iter_messages()]
    return meta, msgs


@pytest.fixture(scope="module")
def fixed_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("start")
    return run_spec(spec_file(tmp, start=START), tmp / "run")


def test_the_contract_has_the_key_and_a_run_records_its_wall_clock_start(small_run):
    from smctl.runlog.contract import RUN_KEYS

    assert "start_time" in RUN_KEYS
    meta, _msgs = raw(small_run / "run.mcap")
    text = meta["smctl.run"]["start_time"]
    start = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    assert text.endswith("Z") and start.utcoffset() == dt.timedelta(0)
    written = dt.datetime.fromtimestamp((small_run / "run.mcap").stat().st_mtime, UTC)
    assert dt.timedelta(0) <= written - start < dt.timedelta(minutes=10)  # the run started before its file closed


def test_the_spec_fixes_the_start_and_the_messages_do_not_change(tmp_path, fixed_run):
    other = run_spec(spec_file(tmp_path, start="2030-01-01T00:00:00+02:00"), tmp_path / "other")
    unset = run_spec(spec_file(tmp_path, "unset.yaml"), tmp_path / "unset")
    m_fixed, msgs_fixed = raw(fixed_run)
    m_other, msgs_other = raw(other)
    m_unset, msgs_unset = raw(unset)
    assert m_fixed["smctl.run"]["start_time"] == START
    assert m_other["smctl.run"]["start_time"] == "2029-12-31T22:00:00.000000Z"  # normalised to UTC
    assert m_unset["smctl.run"]["start_time"] not in (START, m_other["smctl.run"]["start_time"])
    # only the metadata knows the start: the same spec and seed give the same messages
    assert len(msgs_fixed) > 500 and msgs_fixed == msgs_other == msgs_unset


def test_an_unquoted_yaml_timestamp_is_taken(tmp_path):
    spec = spec_file(tmp_path, raw="log:\n  start_time: 2024-05-01T12:34:56.789012Z\n")
    res = runner.invoke(app, ["validate", str(spec)])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("value,why", [
    ('"yesterday"', "not a date"),
    ('"2024-05-01T12:00:00"', "no time zone"),
    ("2024-05-01", "a date without a time"),
    ("12", "a number"),
    ('"2024-13-01T00:00:00Z"', "month 13"),
])
def test_a_bad_start_time_is_bad_input(tmp_path, value, why):
    spec = spec_file(tmp_path, raw=f"log:\n  start_time: {value}\n")
    out = tmp_path / "out"
    for args in (["validate", str(spec)], ["run", str(spec), "--out", str(out)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, (why, res.output)
        assert res.stderr.startswith(f"error: {spec}: log.start_time: expected "), (why, res.stderr)
        assert "ISO 8601" in res.stderr and "Traceback" not in res.output
    assert not out.exists()


def test_the_plugin_reader_gives_absolute_time_and_the_direction(fixed_run):
    _meta, msgs = raw(fixed_run)
    frames = [(t, json.loads(d)) for topic, t, d in msgs if topic == FRAMES]
    start = epoch_ns(START)
    with can.LogReader(fixed_run) as reader:
        back = list(reader)
    assert len(back) == len(frames)
    for b, (t, m) in zip(back, frames):
        assert b.timestamp == pytest.approx((start + t) / 1e9, abs=1e-6)
        assert b.is_rx == (m["sender"] != "host")
        assert (b.arbitration_id, bytes(b.data)) == (m["id"], bytes(m["data"]))
    assert {m["sender"] for _t, m in frames} == {"host", "drive"}
    from smctl.runlog.can_plugin import McapReader

    drive = list(McapReader(fixed_run, node="drive"))
    assert [b.is_rx for b in drive] == [m["sender"] != "drive" for _t, m in frames]


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".trc"])
def test_logconvert_keeps_absolute_time(fixed_run, tmp_path, suffix):
    _meta, msgs = raw(fixed_run)
    frames = [(t, json.loads(d)) for topic, t, d in msgs if topic == FRAMES]
    out = tmp_path / f"out{suffix}"
    proc = subprocess.run([sys.executable, "-m", "can.logconvert", str(fixed_run), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    # (python-can's ASC reader counts from 0 unless asked for the file's absolute time)
    reader = can.ASCReader(out, relative_timestamp=False) if suffix == ".asc" else can.LogReader(out)
    with reader:
        back = list(reader)
    start = epoch_ns(START)
    assert len(back) == len(frames)
    # logconvert's own writers: BLF keeps its start to the ms, ASC and TRC count from the first frame
    assert back[0].timestamp == pytest.approx((start + frames[0][0]) / 1e9, abs=1e-3)
    assert back[0].timestamp > 1.7e9  # 2024, not 1970
    assert [b.is_rx for b in back] == [m["sender"] != "host" for _t, m in frames]


def old_log(path):
    """A log written before the start was recorded: smctl.run without start_time, two frames."""
    from smctl.runlog import schemas
    from smctl.runlog.logger import McapLogger

    with McapLogger(path) as log:
        log.metadata("smctl.run", {"t0_ns": "1000", "resolved": json.dumps({"bit_ns": 1000})})
        ch = log.channel(FRAMES, "smctl.CanFrame", schemas.CAN_FRAME)
        for t, cid, sender in ((1_500_000, 0x080, "host"), (2_250_000, 0x0A9, "drive")):
            log.log(ch, t, {"timestamp": {"sec": 0, "nsec": t}, "id": cid, "is_extended": False,
                            "is_remote": False, "is_error": False, "dlc": 2, "data": [1, 2], "sender": sender,
                            "bits": 60, "wait_ns": 0})
    return path


def test_an_old_log_without_the_start_counts_from_zero_with_a_note(tmp_path, caplog):
    path = old_log(tmp_path / "run.mcap")
    with caplog.at_level(logging.WARNING, logger="smctl.runlog.can_plugin"):
        with can.LogReader(path) as reader:
            back = list(reader)
    assert [b.timestamp for b in back] == [0.0015, 0.00225]
    assert [b.is_rx for b in back] == [False, True]
    assert "start_time" in caplog.text
    from smctl.cli.can import register
    import typer

    a = typer.Typer()
    a.callback()(lambda: None)
    register(a)
    res = runner.invoke(a, ["can", "dump", str(path)])
    assert res.exit_code == 0, res.output
    assert res.stdout.splitlines() == ["(0000000000.001500) can0 080#0102 T", "(0000000000.002250) can0 0A9#0102 R"]
    assert "start_time" in res.stderr and "1970" in res.stderr
