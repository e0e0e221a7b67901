"""``smctl can list/dump/stats/export`` and the python-can ``.mcap`` plugin (smctl.runlog.can_plugin).

Expected values come from the raw ``/can/frames`` messages read with mcap's own reader and
``json.loads`` (not smctl.runlog.mcap.reader), from cantools' and python-can's own parsers, or from the
definitions (can-utils' log format, the bus-time model of docs/mcap-layout.md).
"""

from __future__ import annotations

import collections
import csv
import datetime as dt
import importlib.metadata
import importlib.util
import io
import json
import math
import pathlib
import re
import shutil
import struct
import subprocess
import sys

import can
import cantools
import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from typer.testing import CliRunner


runner = CliRunner()
FRAMES = "/can/frames"
# can-utils' candump -L line for a classic frame: (%010lu.%06lu) dev %03X#hex / %08X#hex / ...#R[dlc], then the
# direction as candump -x writes it (" T" sent by the node, " R" received)
CANDUMP_L = re.compile(r"^\((\d{10})\.(\d{6})\) can0 ([0-9A-F]{3}|[0-9A-F]{8})#(R[1-8]?|(?:[0-9A-F]{2})*) ([RT])$")
HAS_ASAMMDF = importlib.util.find_spec("asammdf") is not None
APP_CODE = ("import typer; from smctl.cli.can import register; app = typer.Typer(); "
            "app.callback()(lambda: None); register(app); app()")


@pytest.fixture(scope="module")
def app():
    from smctl.cli import app  # the command line as installed (its commands registered once)

    return app


def invoke(app, *args):
    return runner.invoke(app, ["can", *map(str, args)])


# ----------------------------------------------------------------------------- raw truth


def raw_frames(path):
    """[(log_time_ns, record)] of /can/frames with mcap's reader, in log-time order."""
    with open(path, "rb") as f:
        return [(m.log_time, json.loads(m.data))
                for _s, _c, m in make_reader(f).iter_messages(topics=[FRAMES])]


def raw_decoded(path):
    """{(log_time, id): (message name, signals)} from the /can/decoded/<Message> topics."""
    out = {}
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages():
            if ch.topic.startswith("/can/decoded/"):
                d = json.loads(m.data)
                d.pop("timestamp")
                out[(m.log_time, d.pop("id"))] = (ch.topic.rsplit("/", 1)[1], d)
    return out


def raw_meta(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        dbc = {a.name: a.data for a in r.iter_attachments()}["smctl.dbc"]
    return json.loads(meta["smctl.run"]["resolved"]), dbc, meta["smctl.run"]["start_time"]


def epoch_ns(text):
    """ISO 8601 UTC text -> ns since 1970 (datetime arithmetic, exact to the µs)."""
    d = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    return (d - dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)) // dt.timedelta(microseconds=1) * 1000


@pytest.fixture(scope="module")
def run(small_run):
    path = small_run / "run.mcap"
    resolved, dbc, start = raw_meta(path)
    db = cantools.database.load_string(dbc.decode(), "dbc")
    frames = raw_frames(path)
    assert frames and all(not m["is_error"] for _t, m in frames)
    assert {m["sender"] for _t, m in frames} == {"host", "drive"}
    return {"dir": small_run, "path": path, "frames": frames, "bit_ns": resolved["bit_ns"],
            "resolved": resolved, "db": db, "dbc": dbc, "ids": {m.name: m.frame_id for m in db.messages},
            "start": start, "start_ns": epoch_ns(start)}


def direction(m, node="host"):
    """'T' for a frame ``node`` sent, 'R' for one it received."""
    return "T" if m["sender"] == node else "R"


# ----------------------------------------------------------------------------- list


def test_list_counts_rates_and_bus_shares(app, run):
    res = invoke(app, "list", run["dir"], "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    rows = {r["id"]: r for r in out["rows"]}
    frames, bit_ns = run["frames"], run["bit_ns"]

    counts = collections.Counter(m["id"] for _t, m in frames)
    assert {i: r["count"] for i, r in rows.items()} == dict(counts)
    assert out["frames"] == len(frames)
    for i, r in rows.items():
        mine = [(t, m) for t, m in frames if m["id"] == i]
        assert r["bytes"] == sum(len(m["data"]) for _t, m in mine)
        assert r["senders"] == sorted({m["sender"] for _t, m in mine})
        assert r["name"] == run["db"].get_message_by_frame_id(i).name
        if len(mine) > 1:  # period jitter: intervals between successive frames of the ID, µs
            dt = np.diff([t for t, _m in mine]) / 1e3
            assert r["period_min_us"] == pytest.approx(dt.min())
            assert r["period_max_us"] == pytest.approx(dt.max())
            assert r["period_std_us"] == pytest.approx(dt.std(), abs=1e-9)
            assert r["rate_hz"] == pytest.approx(1e6 / dt.mean())

    # SYNC goes out once per host cycle (1 ms)
    host_hz = 1e9 / run["resolved"]["host_period_ns"]
    assert host_hz == 1000
    sync = rows[run["ids"]["Sync"]]
    assert sync["name"] == "Sync"
    assert sync["rate_hz"] == pytest.approx(host_hz, rel=1e-3)

    # bus time: each frame occupies bits * bit_ns; span = start of the first frame .. end of the last
    span = frames[-1][0] - (frames[0][0] - frames[0][1]["bits"] * bit_ns)
    busy = sum(m["bits"] for _t, m in frames) * bit_ns
    assert out["span_ns"] == span and out["busy_ns"] == busy
    assert out["load_pct"] == pytest.approx(100 * busy / span)
    assert sum(r["share_pct"] for r in out["rows"]) == pytest.approx(out["load_pct"], rel=1e-12)
    assert out["idle_ns"] == span - busy
    assert out["load_pct"] + out["idle_pct"] == pytest.approx(100)

    table = invoke(app, "list", run["path"])
    assert table.exit_code == 0, table.output
    assert "Axis0_Feedback" in table.stdout and "total" in table.stdout
    assert f"{out['load_pct']:.2f}" in table.stdout and "idle" in table.stdout
    assert table.stderr == ""


# ----------------------------------------------------------------------------- dump


def _check_against_raw(parsed, frames, db, decoded, start_ns):
    """cantools-parsed frames == raw frames, and DBC-decoded == /can/decoded/<Message>."""
    assert len(parsed) == len(frames)
    for f, (t, m) in zip(parsed, frames):
        assert (f.frame_id, f.is_extended_frame, f.data) == (m["id"], m["is_extended"], bytes(m["data"]))
        ts = f.timestamp.timestamp()  # absolute datetime for -L logs
        t_abs = (start_ns + t) / 1e9
        # microseconds, truncated like a timeval (float seconds since 1970 carry 0.24 µs)
        assert t_abs - 1e-6 - 5e-7 < ts <= t_abs + 5e-7
        name, signals = decoded[(t, m["id"])]
        assert db.get_message_by_frame_id(f.frame_id).name == name
        values = db.decode_message(f.frame_id, f.data, decode_choices=False)
        assert values.keys() == signals.keys()
        for k, v in signals.items():
            assert values[k] == pytest.approx(v, rel=1e-12, abs=0)


@pytest.mark.parametrize("node", ["host", "drive"])
def test_dump_is_candump_L_at_absolute_time_with_direction(app, run, node):
    res = invoke(app, "dump", run["dir"], *(["--node", node] if node != "host" else []))
    assert res.exit_code == 0, res.output
    assert res.stderr == ""
    lines = res.stdout.splitlines()
    assert len(lines) == len(run["frames"])
    for line, (t, m) in zip(lines, run["frames"]):
        mo = CANDUMP_L.match(line)
        assert mo, line
        sec, usec, cid, data, dirn = mo.groups()
        t_abs = run["start_ns"] + t  # a logger's time: the run's wall-clock start + the simulated time
        assert int(sec) * 10**9 + int(usec) * 1000 == t_abs - t_abs % 1000
        assert len(cid) == 3 and int(cid, 16) == m["id"]
        assert data == bytes(m["data"]).hex().upper()
        assert dirn == direction(m, node)
    parsed = list(cantools.logreader.Parser(io.StringIO(res.stdout)))
    _check_against_raw(parsed, run["frames"], run["db"], raw_decoded(run["path"]), run["start_ns"])
    # python-can's candump reader takes it too, with the direction
    back = list(can.io.CanutilsLogReader(io.StringIO(res.stdout)))
    assert [(b.arbitration_id, bytes(b.data)) for b in back] == [(m["id"], bytes(m["data"])) for _t, m in run["frames"]]
    assert [b.is_rx for b in back] == [m["sender"] != node for _t, m in run["frames"]]
    for b, (t, _m) in zip(back, run["frames"]):
        assert b.timestamp == pytest.approx((run["start_ns"] + t) / 1e9, abs=1.1e-6)


@pytest.mark.skipif(shutil.which("log2asc") is None, reason="can-utils' log2asc is not installed")
def test_log2asc_reads_the_dump_as_a_loggers_file(app, run, tmp_path):
    log = tmp_path / "frames.log"
    log.write_text(invoke(app, "dump", run["dir"]).stdout)
    out = tmp_path / "frames.asc"
    proc = subprocess.run(["log2asc", "-I", str(log), "-O", str(out), "can0"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = out.read_text().splitlines()
    start = dt.datetime.fromtimestamp((run["start_ns"] + run["frames"][0][0]) // 10**9)  # log2asc: local time
    assert [x for x in lines if x.startswith("date ")] == [f"date {start:%a %b %e %H:%M:%S %Y}"]  # one header
    rows = [x.split() for x in lines if x[:1] == " "]
    assert len(rows) == len(run["frames"])
    t_first = (run["start_ns"] + run["frames"][0][0]) // 1000
    for row, (t, m) in zip(rows, run["frames"]):
        assert float(row[0]) == pytest.approx(((run["start_ns"] + t) // 1000 - t_first) / 1e6, abs=1e-9)
        assert int(row[2], 16) == m["id"] and row[3] == ("Tx" if m["sender"] == "host" else "Rx")


def test_dump_decode_stdout_is_a_log_python_can_reads(app, run):
    """python-can's CanutilsLogReader takes frame lines only (no comment lines): the decoded signals go
    to stderr, the frames to stdout, so ``smctl can dump --decode RUN > run.log`` is a log."""
    res = invoke(app, "dump", run["dir"], "--decode")
    assert res.exit_code == 0, res.output
    plain = invoke(app, "dump", run["dir"]).stdout
    assert res.stdout == plain
    back = list(can.io.CanutilsLogReader(io.StringIO(res.stdout)))
    assert [(b.arbitration_id, bytes(b.data), b.is_rx) for b in back] == [
        (m["id"], bytes(m["data"]), m["sender"] != "host") for _t, m in run["frames"]]
    decoded_lines = res.stderr.splitlines()
    assert len(decoded_lines) == len(run["frames"])
    # can-utils (canplayer, log2asc) treat every line not starting with '(' as a comment
    assert all(not d.startswith("(") for d in decoded_lines)
    decoded = raw_decoded(run["path"])
    # the decoded text: "# :: Name(Sig: value unit, ...)" with the DBC's units
    pat = re.compile(r"^# :: (\w+)\((.*)\)$")
    for d, (t, m) in zip(decoded_lines, run["frames"]):
        mo = pat.match(d)
        assert mo, d
        name, signals = decoded[(t, m["id"])]
        assert mo.group(1) == name
        msg = run["db"].get_message_by_name(name)
        items = [x.split(": ") for x in mo.group(2).split(", ")] if mo.group(2) else []
        assert [k for k, _v in items] == [s.name for s in msg.signals]
        for (k, v), s in zip(items, msg.signals):
            num, *unit = v.split(" ")
            assert float(num) == signals[k]  # values printed exactly (repr)
            assert unit == ([s.unit] if s.unit else [])


def test_decoded_part_cannot_share_the_frame_line():
    """Why --decode puts the signals on their own line: cantools' -L regex rejects any suffix but the
    direction, and python-can's candump reader takes frame lines only, so they leave stdout."""
    line = "(0000000000.100117) can0 029#4A680000D412A613"
    assert cantools.logreader.Parser().parse(line) is not None
    for dirn in (" R", " T"):  # candump -x's direction: both readers take it
        assert cantools.logreader.Parser().parse(line + dirn) is not None
        (msg,) = can.io.CanutilsLogReader(io.StringIO(line + dirn + "\n"))
        assert msg.is_rx == (dirn == " R")
    with pytest.raises(ValueError):
        list(can.io.CanutilsLogReader(io.StringIO(line + "\n# :: Axis0_Feedback(Position: 0.01 rad)\n")))
    for suffix in (" ::  Axis0_Feedback(Position: 0.01 rad)", " ; Axis0_Feedback(Position: 0.01 rad)",
                   " # Axis0_Feedback", "\tAxis0_Feedback"):
        assert cantools.logreader.Parser().parse(line + suffix) is None


def dump_merged(run, *args):
    """``smctl can dump RUN ARGS 2>&1``: stdout and stderr one pipe."""
    proc = subprocess.run([sys.executable, "-c", APP_CODE, "can", "dump", str(run["dir"]), *args],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout
    return proc.stdout


@pytest.mark.slow  # python-can (with asammdf: pandas, numpy) in a subprocess: 2-5 s
def test_dump_decode_merged_with_stderr_puts_each_frames_signals_after_it(run):
    text = dump_merged(run, "--decode")
    lines = text.splitlines()
    assert len(lines) == 2 * len(run["frames"])
    assert all(CANDUMP_L.match(x) for x in lines[0::2]) and all(x.startswith("# :: ") for x in lines[1::2])
    # cantools' parser takes every frame and skips the decoded lines
    parser = cantools.logreader.Parser(io.StringIO(text))
    got = list(parser.iterlines(keep_unknowns=True))
    assert [frame is not None for _l, frame in got] == [True, False] * len(run["frames"])
    _check_against_raw([f for _l, f in got if f is not None], run["frames"], run["db"], raw_decoded(run["path"]),
                       run["start_ns"])


@pytest.mark.slow  # python-can (with asammdf: pandas, numpy) in a subprocess: 2-5 s
def test_cantools_decode_reads_dump_with_decode(app, run, tmp_path):
    fb = run["ids"]["Axis0_Feedback"]
    text = dump_merged(run, "--decode", "--id", hex(fb))
    dbc = tmp_path / "smctl.dbc"
    dbc.write_bytes(run["dbc"])
    proc = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(dbc)],
                          input=text, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    n = sum(1 for _t, m in run["frames"] if m["id"] == fb)
    assert n > 100
    assert len(out) == 2 * n
    assert all(" :: Axis0_Feedback(Position: " in x for x in out[0::2])
    assert all(x.split(" :: ")[0].endswith(" R") for x in out[0::2])  # the drive sent them: the host received
    assert out[1::2] == text.splitlines()[1::2]  # comment lines passed through unchanged


def test_dump_filters(app, run):
    frames = run["frames"]

    def dumped(*args):
        res = invoke(app, "dump", run["dir"], *args)
        assert res.exit_code == 0, res.output
        return [(f.frame_id, f.data) for f in cantools.logreader.Parser(io.StringIO(res.stdout))]

    fb, sync, cs = (run["ids"][n] for n in ("Axis0_Feedback", "Sync", "Axis0_CtrlState"))
    want = [(m["id"], bytes(m["data"])) for _t, m in frames if m["id"] in (fb, sync)]
    assert {i for i, _d in want} == {fb, sync}
    assert dumped("--id", hex(fb), "--id", str(sync)) == want
    assert dumped("--id", str(fb), "--id", hex(sync)) == want
    assert dumped("--id", f"0X{fb:04X}") == [x for x in want if x[0] == fb]
    window = [(m["id"], bytes(m["data"])) for t, m in frames if 100_000_000 <= t < 200_000_000]
    assert dumped("--start", "0.1", "--end", "0.2") == window and len(window) > 100
    assert dumped("--start", "0.1", "--end", "0.2", "--id", hex(cs)) == [x for x in window if x[0] == cs]
    assert dumped("--start", "0.5") == [(m["id"], bytes(m["data"])) for t, m in frames if t >= 500_000_000]
    assert 0x7FF not in run["ids"].values() and dumped("--id", "0x7FF") == []
    for bad in (["--id", "zz"], ["--id", "0x20000000"], ["--start", "0.2", "--end", "0.1"], ["--start", "-1"],
                ["--node", "plc"]):
        res = invoke(app, "dump", run["dir"], *bad)
        assert res.exit_code == 2 and res.stderr.startswith("error: "), (bad, res.output)


@pytest.mark.parametrize("args", [[], pytest.param(["--decode"], marks=pytest.mark.slow)])
def test_dump_into_closed_pipe_is_quiet(run, args):
    proc = subprocess.Popen([sys.executable, "-c", APP_CODE, "can", "dump", str(run["dir"]), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    first = proc.stdout.readline()
    proc.stdout.close()  # like `| head -1`
    assert proc.wait(timeout=60) == 0
    assert CANDUMP_L.match(first.decode().rstrip("\n"))


# ----------------------------------------------------------------------------- stats


def test_stats(app, run):
    res = invoke(app, "stats", run["dir"], "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    frames, bit_ns, db = run["frames"], run["bit_ns"], run["db"]
    known = {m.frame_id for m in db.messages}
    assert out["error_frames"] == sum(1 for _t, m in frames if m["is_error"]) == 0
    unknown = sorted({m["id"] for _t, m in frames if m["id"] not in known})
    assert out["unknown_frames"] == sum(1 for _t, m in frames if m["id"] not in known)
    assert out["unknown_ids"] == [f"0x{i:03X}" for i in unknown]
    rows = {r["id"]: r for r in out["rows"]}
    for i in {m["id"] for _t, m in frames}:
        waits = [m["wait_ns"] for _t, m in frames if m["id"] == i]
        lat = [m["wait_ns"] + m["bits"] * bit_ns for _t, m in frames if m["id"] == i]
        assert rows[i]["wait_mean_us"] == pytest.approx(np.mean(waits) / 1e3)
        assert rows[i]["wait_max_us"] == max(waits) / 1e3
        assert rows[i]["latency_max_us"] == max(lat) / 1e3
    waits = [m["wait_ns"] for _t, m in frames]
    assert out["wait_mean_us"] == pytest.approx(np.mean(waits) / 1e3)
    assert out["wait_max_us"] == max(waits) / 1e3

    # bus load per 10 ms window, from the definition: the complete windows [kW, (k+1)W) inside the
    # span, each frame busy during [t - bits*bit_ns, t]
    W = 10_000_000
    spans = [(t - m["bits"] * bit_ns, t) for t, m in frames]
    lo, hi = spans[0][0], spans[-1][1]
    loads = []
    for k in range(math.ceil(lo / W), hi // W):
        a, b = k * W, (k + 1) * W
        loads.append(100 * sum(max(0, min(e, b) - max(s, a)) for s, e in spans) / W)
    assert out["window_ms"] == 10 and out["windows"] == len(loads) >= 50  # 0.5 s run
    assert out["load_max_pct"] == pytest.approx(max(loads))
    assert out["load_mean_pct"] == pytest.approx(np.mean(loads))
    assert [p[1] for p in out["series"]] == pytest.approx(loads)
    assert out["load_max_pct"] <= 100

    table = invoke(app, "stats", run["path"])
    assert table.exit_code == 0, table.output
    assert "worst latency" in table.stdout and "error frames: 0" in table.stdout
    assert f"max {max(loads):.2f} %" in table.stdout


# ----------------------------------------------------------------------------- export


# suffix -> resolution of the absolute time read back by python-can's reader, s (float seconds since 1970 carry
# about 0.24 µs on top)
FORMATS = {
    ".log": 1e-6,  # candump: microseconds, truncated
    ".blf": 1e-9,  # ns offsets from a start time stored to the ms
    ".asc": 1e-6,  # µs relative to the trigger block's start, stored to the ms
    ".trc": 2e-6,  # ms with 3 decimals relative to $STARTTIME (days since 1899 as a float: ~0.6 µs)
    ".mf4": 1e-9,  # float64 s relative to the header's start time (ns)
}


def _compare_read_back(back, frames, start_ns, res, node="host"):
    assert len(back) == len(frames)
    for b, (t, m) in zip(back, frames):
        assert b.arbitration_id == m["id"] and b.is_extended_id == m["is_extended"]
        assert b.is_remote_frame == m["is_remote"] and b.is_error_frame == m["is_error"]
        assert b.dlc == m["dlc"] and bytes(b.data) == bytes(m["data"])
    t_in = np.array([start_ns + t for t, _m in frames], dtype=np.int64)
    t_out = np.array([b.timestamp for b in back])
    assert np.abs(t_out - t_in / 1e9).max() <= res + 5e-7
    assert [b.is_rx for b in back] == [m["sender"] != node for _t, m in frames]


@pytest.mark.parametrize("suffix", sorted(FORMATS))
def test_export_round_trip_at_absolute_time_with_direction(app, run, tmp_path, suffix):
    if suffix == ".mf4" and not HAS_ASAMMDF:
        pytest.skip("asammdf is not installed (pip install 'smctl[mf4]')")
    for node in ("host", "drive"):
        out = tmp_path / f"frames_{node}{suffix}"
        res = invoke(app, "export", run["dir"], out, "--node", node)
        assert res.exit_code == 0, res.output
        assert f"wrote {len(run['frames'])} frames" in res.stdout
        assert run["start"] in res.stdout and "simulated" in res.stdout  # the export states both times
        # (python-can's ASC reader counts from 0 unless asked for the file's absolute time)
        reader = can.ASCReader(out, relative_timestamp=False) if suffix == ".asc" else can.LogReader(out)
        with reader:
            back = list(reader)
        _compare_read_back(back, run["frames"], run["start_ns"], FORMATS[suffix], node)


@pytest.mark.parametrize("node", ["host", "drive"])
def test_export_log_is_the_dump(app, run, tmp_path, node):
    out = tmp_path / "frames.log"
    assert invoke(app, "export", run["dir"], out, "--node", node).exit_code == 0
    assert out.read_text() == invoke(app, "dump", run["dir"], "--node", node).stdout


def test_export_asc_trc_blf_start_at_the_runs_start(app, run, tmp_path):
    """The files' own start is the run's wall-clock start, as a logger's is: ASC's date and trigger block, TRC's
    $STARTTIME, BLF's start time (python-can's readers give the same absolute times, tested above)."""
    start = dt.datetime.fromtimestamp(run["start_ns"] // 10**9)  # ASC: local time, to the second here
    asc = tmp_path / "f.asc"
    assert invoke(app, "export", run["dir"], asc).exit_code == 0
    head = asc.read_text().splitlines()[:8]
    assert head[0] == f"date {start:%a %b %d %H:%M:%S}.0 {start:%Y}"
    assert f"Begin Triggerblock {start:%a %b %d %H:%M:%S}.0 {start:%Y}" in head
    assert any(run["start"] in x and "simulated" in x for x in head)
    trc = tmp_path / "f.trc"
    assert invoke(app, "export", run["dir"], trc).exit_code == 0
    text = trc.read_text()
    (days,) = re.findall(r"^;\$STARTTIME=(\S+)$", text, re.M)
    t1899 = dt.datetime(1899, 12, 30, tzinfo=dt.timezone.utc)
    assert float(days) == pytest.approx((run["start_ns"] / 1e9 - t1899.timestamp()) / 86400, abs=2e-11)
    assert run["start"] in text
    blf = tmp_path / "f.blf"
    assert invoke(app, "export", run["dir"], blf).exit_code == 0
    with can.BLFReader(blf) as r:
        assert r.start_timestamp == (run["start_ns"] // 10**6) / 1e3  # the BLF header holds milliseconds


def test_export_csv_has_hex_data_and_both_times(app, run, tmp_path):
    out = tmp_path / "frames.csv"
    res = invoke(app, "export", run["dir"], out, "--node", "drive")
    assert res.exit_code == 0, res.output
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(run["frames"])
    assert list(rows[0]) == ["timestamp", "log_time_ns", "id", "extended", "remote", "error", "dlc", "data",
                             "direction", "sender"]
    for r, (t, m) in zip(rows, run["frames"]):
        sec, frac = r["timestamp"].split(".")
        assert int(sec) * 10**9 + int(frac.ljust(9, "0")) == run["start_ns"] + t  # exact, to the ns
        assert int(r["log_time_ns"]) == t
        assert int(r["id"], 16) == m["id"] and r["id"].startswith("0x")
        assert bytes.fromhex(r["data"]) == bytes(m["data"])  # hex, not base64
        assert (r["extended"], r["remote"], r["error"]) == ("0", "0", "0") and int(r["dlc"]) == m["dlc"]
        assert r["direction"] == ("Tx" if m["sender"] == "drive" else "Rx") and r["sender"] == m["sender"]


@pytest.mark.skipif(not HAS_ASAMMDF, reason="asammdf is not installed (pip install 'smctl[mf4]')")
def test_export_mf4_starts_at_the_run_and_carries_the_dbc(app, run, tmp_path):
    from asammdf import MDF

    out = tmp_path / "frames.mf4"
    res = invoke(app, "export", run["dir"], out)
    assert res.exit_code == 0, res.output
    mdf = MDF(out)
    try:
        start = mdf.header.start_time
        assert start.tzinfo is not None and start == dt.datetime.fromisoformat(run["start"].replace("Z", "+00:00"))
        dbcs = [mdf.extract_attachment(i) for i in range(len(mdf.attachments))]
        assert [(bytes(data), pathlib.Path(name).name) for data, name, _md5 in dbcs] == [(run["dbc"], "smctl.dbc")]
        sig = mdf.get("CAN_DataFrame.ID")
        t = np.asarray(sig.timestamps)
        assert len(t) == len(run["frames"])
        # the channel's times are the simulated seconds since the run's start: the MCAP log_time
        np.testing.assert_allclose(t, [t_ns / 1e9 for t_ns, _m in run["frames"]], rtol=0, atol=1e-9)
        assert list(np.asarray(sig.samples, dtype=np.int64)) == [m["id"] for _t, m in run["frames"]]
    finally:
        mdf.close()


def test_export_unknown_suffix(app, run, tmp_path):
    res = invoke(app, "export", run["dir"], tmp_path / "frames.xyz")
    assert res.exit_code == 2
    assert "'.xyz'" in res.stderr and all(s in res.stderr for s in [*FORMATS, ".csv"])
    assert not (tmp_path / "frames.xyz").exists()
    res = invoke(app, "export", run["dir"], tmp_path / "frames.asc", "--node", "plc")
    assert res.exit_code == 2 and res.stderr.startswith("error: --node: expected ")
    assert not (tmp_path / "frames.asc").exists()
    res = invoke(app, "export", run["dir"], tmp_path / "no" / "such" / "dir.asc")
    assert res.exit_code == 2 and "dir.asc" in res.stderr


# ----------------------------------------------------------------------------- python-can plugin


@pytest.mark.slow  # python-can (with asammdf: pandas, numpy) in a subprocess: 2-5 s
def test_entry_points_and_logconvert(run, tmp_path):
    for group in ("can.io.message_reader", "can.io.message_writer"):
        eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group=group)}
        assert eps.get(".mcap", "").startswith("smctl.runlog.can_plugin:")
    with can.LogReader(run["path"]) as reader:
        assert type(reader).__name__ == "McapReader"
        _compare_read_back(list(reader), run["frames"], run["start_ns"], 0.0)

    out = tmp_path / "out.blf"
    proc = subprocess.run([sys.executable, "-m", "can.logconvert", str(run["path"]), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    with can.LogReader(out) as reader:
        _compare_read_back(list(reader), run["frames"], run["start_ns"], 1e-9)

    proc = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "--ignore-timestamps",
                           str(run["path"])], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_mcap_writer_round_trip_and_special_frames(app, tmp_path):
    from smctl.bus.bits import frame_bit_length
    from smctl.bus.dbc import load_dbc

    db = load_dbc()  # a log written by McapWriter has no DBC attachment: the packaged one names it
    known = {m.frame_id for m in db.messages}
    fb, sync = db.get_message_by_name("Axis0_Feedback"), db.get_message_by_name("Sync")
    unk = next(i for i in range(0x123, 0x800) if i not in known)
    std = {"is_extended_id": False}  # python-can's default is an extended ID
    msgs = [
        can.Message(timestamp=1.5, arbitration_id=fb.frame_id, data=bytes(range(8)), **std),
        can.Message(timestamp=1.500250, arbitration_id=0x18FF0001, is_extended_id=True, data=b"\x01\x02"),
        can.Message(timestamp=1.5005, arbitration_id=unk, is_remote_frame=True, dlc=8, **std),
        can.Message(timestamp=1.5006, arbitration_id=sync.frame_id, is_remote_frame=True, dlc=0, **std),
        can.Message(timestamp=1.6, is_error_frame=True, data=bytes(8), **std),
        can.Message(timestamp=1.7, arbitration_id=unk, data=b"\xab", **std),
        can.Message(timestamp=1.8, arbitration_id=sync.frame_id, data=b"", is_rx=False, **std),  # sent
    ]
    path = tmp_path / "capture.mcap"
    with can.Logger(path, bitrate=500_000) as w:
        assert type(w).__name__ == "McapWriter"
        for m in msgs:
            w(m)
    with can.LogReader(path) as reader:
        back = list(reader)
    assert [(b.timestamp, b.arbitration_id, b.is_extended_id, b.is_remote_frame, b.is_error_frame, b.dlc,
             bytes(b.data), b.is_rx) for b in back] == [
        (m.timestamp, m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.dlc,
         bytes(m.data), m.is_rx) for m in msgs]
    recs = raw_frames(path)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == {FRAMES: "smctl.CanFrame"}
    for (t, r), m in zip(recs, msgs):
        assert t == round(m.timestamp * 1e9) and r["wait_ns"] == 0
        assert r["sender"] == ("unknown" if m.is_rx else "host")
        want = 0 if m.is_error_frame else frame_bit_length(
            m.arbitration_id, bytes(m.dlc) if m.is_remote_frame else bytes(m.data), m.is_extended_id,
            m.is_remote_frame)
        assert r["bits"] == want

    dump = invoke(app, "dump", path)
    assert dump.exit_code == 0, dump.output
    assert dump.stderr == ""  # a McapWriter log's times are its messages' own: nothing to say
    assert dump.stdout.splitlines() == [  # as can-utils' candump -L -x prints these frames
        f"(0000000001.500000) can0 {fb.frame_id:03X}#0001020304050607 R",
        "(0000000001.500250) can0 18FF0001#0102 R",
        f"(0000000001.500500) can0 {unk:03X}#R8 R",
        f"(0000000001.500600) can0 {sync.frame_id:03X}#R R",
        "(0000000001.600000) can0 20000080#0000000000000000 R",
        f"(0000000001.700000) can0 {unk:03X}#AB R",
        f"(0000000001.800000) can0 {sync.frame_id:03X}# T",
    ]
    # python-can's reader sees the error frame as one (the flag and the bus-error class), and the direction
    back = list(can.io.CanutilsLogReader(io.StringIO(dump.stdout)))
    assert [m.is_error_frame for m in back] == [False, False, False, False, True, False, False]
    assert [m.is_rx for m in back if not m.is_error_frame] == [True] * 5 + [False]
    assert [f.frame_id for f in cantools.logreader.Parser(io.StringIO(dump.stdout))] == [
        fb.frame_id, 0x18FF0001, unk, sync.frame_id, unk, sync.frame_id]  # cantools skips error frames
    dec = invoke(app, "dump", path, "--decode").stderr.splitlines()
    assert dec[0].startswith(f"# :: {fb.name}(")
    assert dec[1] == "# :: unknown frame id 419364865 (0x18ff0001)"
    assert dec[2] == f"# :: unknown frame id {unk} ({unk:#x})" and dec[3] == f"# :: {sync.name} (remote request)"
    assert dec[4] == "# :: error frame"
    assert dec == invoke(app, "dump", path, "--decode").stderr.splitlines()

    stats = invoke(app, "stats", path, "--json")
    assert stats.exit_code == 0, stats.output
    s = json.loads(stats.stdout)
    assert s["error_frames"] == 1 and s["bit_ns"] == 2000
    assert s["unknown_frames"] == 3 and s["unknown_ids"] == [f"0x{unk:03X}", "0x18FF0001"]
    lst = json.loads(invoke(app, "list", path, "--json").stdout)
    assert {r["label"]: r["count"] for r in lst["rows"]} == {
        f"0x{fb.frame_id:03X}": 1, f"0x{sync.frame_id:03X}": 2, f"0x{unk:03X}": 2, "0x18FF0001": 1, "error": 1}
    assert lst["busy_ns"] == sum(r["bits"] for _t, r in recs) * 2000


# ----------------------------------------------------------------------------- damaged input


def _records_end(data: bytes) -> int:
    """Offset of the first record that does not fit in ``data`` (the readable end)."""
    pos = 8
    while pos + 9 <= len(data):
        _op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            break
        pos += 9 + length
    return pos


def _complete_chunk_frames(data: bytes):
    """/can/frames messages mcap's streaming reader gets out of the complete chunks."""
    out = []
    try:
        for _s, _c, m in NonSeekingReader(io.BytesIO(data)).iter_messages(topics=[FRAMES], log_time_order=False):
            out.append((m.log_time, json.loads(m.data)))
    except Exception:  # the cut
        pass
    return sorted(out, key=lambda x: x[0])


@pytest.mark.parametrize("where", ["header", "10%", "50%", "90%"])
def test_truncated_log(app, run, tmp_path, where):
    data = run["path"].read_bytes()
    if where == "header":
        (length,) = struct.unpack_from("<Q", data, 9)
        cut = 8 + 9 + length
    else:
        cut = len(data) * int(where[:-1]) // 100
    path = tmp_path / "run.mcap"
    path.write_bytes(data[:cut])
    expected = _complete_chunk_frames(data[:cut])
    if where == "header":
        assert expected == []
    elif where == "50%":
        assert 0 < len(expected) < len(run["frames"])
    elif where == "90%":
        assert len(expected) > 0.8 * len(run["frames"])
    readable = _records_end(data[:cut])
    note = f"cut short at byte {readable}"

    res = invoke(app, "list", tmp_path, "--json")
    assert res.exit_code == 0, res.output
    assert note in res.stderr and "Traceback" not in res.output
    out = json.loads(res.stdout)
    assert out["truncated"] and out["truncated_at"] == readable
    assert {r["id"]: r["count"] for r in out["rows"]} == dict(collections.Counter(m["id"] for _t, m in expected))
    assert invoke(app, "list", path).exit_code == 0

    res = invoke(app, "dump", path)
    assert res.exit_code == 0, res.output
    assert note in res.stderr
    parsed = list(cantools.logreader.Parser(io.StringIO(res.stdout)))
    assert [(f.frame_id, f.data) for f in parsed] == [(m["id"], bytes(m["data"])) for _t, m in expected]

    for cmd in (["stats", path], ["export", path, tmp_path / "out.csv"], ["dump", path, "--decode"]):
        res = invoke(app, *cmd)
        assert res.exit_code == 0 and note in res.stderr, (cmd, res.output)


@pytest.mark.parametrize("command", ["list", "dump", "stats", "export"])
def test_missing_and_non_mcap_inputs(app, tmp_path, command):
    extra = [tmp_path / "out.asc"] if command == "export" else []
    missing = tmp_path / "nope" / "run.mcap"
    text = tmp_path / "notes.mcap"
    text.write_text("these are not the frames you are looking for\n")
    empty_dir = tmp_path / "empty_run"
    empty_dir.mkdir()
    for path in (missing, text, empty_dir):
        res = invoke(app, command, path, *extra)
        assert res.exit_code == 2, res.output
        assert res.stderr.startswith("error: ") and str(path) in res.stderr
        assert "Traceback" not in res.output
    assert not (tmp_path / "out.asc").exists()


def test_one_drive_of_several_sees_only_its_own_frames_as_tx(app, tmp_path):
    """A logger on one drive of a three-drive bus (fig3_step, node ids 5-7): --node drive6 marks Tx
    the frames drive 6 sent (sender drive, node id 6 in the ID: ``id >> 5``), everything else Rx, the
    host's frames to drive 6 included (issue 11 review: --node drive marked every drive's frames Tx)."""
    import yaml

    from conftest import EXPERIMENTS

    data = yaml.safe_load((EXPERIMENTS / "fig3_step.yaml").read_text())
    data.update(duration=0.6)
    data["metrics"]["late_start"] = 0.55
    data.pop("assertions", None)
    spec = tmp_path / "arm.yaml"
    spec.write_text(yaml.safe_dump(data))
    r = runner.invoke(app, ["run", str(spec), "--out", str(tmp_path / "run")])
    assert r.exit_code in (0, 1), r.output
    frames = raw_frames(tmp_path / "run" / "run.mcap")
    mine = [m["sender"] == "drive" and m["id"] >> 5 == 6 for _t, m in frames]
    assert 0 < sum(mine) < sum(m["sender"] == "drive" for _t, m in frames)  # (other drives talk too)
    res = invoke(app, "dump", tmp_path / "run", "--node", "drive6")
    assert res.exit_code == 0, res.output
    back = list(can.io.CanutilsLogReader(io.StringIO(res.stdout)))
    assert [not b.is_rx for b in back] == mine
    out = tmp_path / "frames.asc"
    assert invoke(app, "export", tmp_path / "run", out, "--node", "drive6").exit_code == 0
    assert [not b.is_rx for b in can.ASCReader(str(out)) if not b.is_error_frame] == mine
    bad = invoke(app, "dump", tmp_path / "run", "--node", "drive9")
    assert bad.exit_code == 2 and "drive5" in bad.stderr
