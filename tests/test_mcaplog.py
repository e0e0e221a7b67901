"""Tests for the run log (smctl.runlog.logger, smctl.runlog.mcap): writer, reader, truncation
recovery and SIGKILL durability.

Expected values are computed here independently of smctl.runlog: message lists
are built by the test, and file structure (chunk offsets, message counts per
chunk, metadata/attachment record positions) is read with the mcap library's own
reader from the complete file.
"""

import importlib.util
import json
import os
import pathlib
import selectors
import signal
import struct
import subprocess
import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from smctl.runlog.logger import McapLogger  # noqa: E402
from smctl.runlog.mcap.reader import RunLog, RunLogError, open_run  # noqa: E402

CHILD = pathlib.Path(__file__).with_name("_mcap_writer_child.py")

SCHEMAS = {
    "MotorState": {
        "type": "object",
        "properties": {"omega": {"type": "number"}, "iq": {"type": "number"}},
    },
    "CanFrame": {
        "type": "object",
        "properties": {"id": {"type": "integer"}, "data": {"type": "array"}},
    },
}
TOPICS = {"/motor/state": "MotorState", "/motor/ref": "MotorState", "/can/rx": "CanFrame"}
DBC = b'VERSION ""\n\nBO_ 291 Drive: 8 Vector__XXX\n SG_ omega : 0|16@1- (0.01,0) [-300|300] "rad/s" Host\n'


def make_messages(n, step_ns=50_000):
    """(topic, log_time_ns, dict) in logging order; varied JSON types, some unicode."""
    names = list(TOPICS)
    out = []
    for i in range(n):
        topic = names[i % 3]
        t = i * step_ns
        if topic == "/can/rx":
            msg = {"id": 0x100 + i % 7, "data": [i & 255, (i >> 8) & 255, 0, 1], "ok": i % 2 == 0}
        else:
            msg = {"omega": 100.0 + i * 1.25e-3, "iq": -0.5 + (i % 97) * 1e-2, "k": i, "note": None}
            if i % 50 == 0:
                msg["label"] = f"säge-{i}"
        out.append((topic, t, msg))
    return out


def write_run(path, messages, chunk_size=64 * 1024, compression="zstd", mid_metadata=True):
    with McapLogger(path, chunk_size=chunk_size, compression=compression) as log:
        log.metadata("run", {"spec": "unit", "seed": "42"})
        log.attachment("drive.dbc", "text/x-dbc", DBC, log_time_ns=0)
        ids = {topic: log.channel(topic, schema, SCHEMAS[schema]) for topic, schema in TOPICS.items()}
        for k, (topic, t, msg) in enumerate(messages):
            log.log(ids[topic], t, msg)
            if mid_metadata and k == len(messages) // 2:
                log.metadata("mid", {"k": str(k)})
    return ids


def compact(msg):
    return json.dumps(msg, separators=(",", ":")).encode()


# --------------------------------------------------------------------------- round trip


@pytest.mark.parametrize("compression,chunk_size", [("zstd", 64 * 1024), ("zstd", 4096), ("lz4", 8192), ("none", 4096)])
def test_round_trip(tmp_path, compression, chunk_size):
    path = tmp_path / "run.mcap"
    msgs = make_messages(3000)
    write_run(path, msgs, chunk_size=chunk_size, compression=compression)

    run = open_run(path)
    assert isinstance(run, RunLog)
    assert run.path == path
    assert run.truncated is False and run.truncated_at is None
    assert run.topics() == TOPICS
    assert run.metadata() == {"run": {"spec": "unit", "seed": "42"}, "mid": {"k": "1500"}}
    assert run.attachments() == {"drive.dbc": DBC}
    assert list(run.messages()) == msgs
    assert list(run.raw_messages()) == [(tp, t, compact(m)) for tp, t, m in msgs]

    # standard reader: summary, schemas, channels, messages, metadata, attachments
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "smctl"
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(msgs)
        assert summary.statistics.chunk_count == len(summary.chunk_indexes) >= 1
        assert {s.name: (s.encoding, json.loads(s.data)) for s in summary.schemas.values()} == {
            name: ("jsonschema", schema) for name, schema in SCHEMAS.items()
        }
        assert len(summary.schemas) == 2  # deduplicated by name
        assert {c.topic: c.message_encoding for c in summary.channels.values()} == {
            t: "json" for t in TOPICS
        }
        got, seq = [], {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.name == TOPICS[channel.topic]
            assert message.publish_time == message.log_time
            assert message.sequence == seq.get(channel.id, 0)
            seq[channel.id] = message.sequence + 1
            got.append((channel.topic, message.log_time, json.loads(message.data)))
        assert got == msgs
        assert {m.name: m.metadata for m in reader.iter_metadata()} == run.metadata()
        atts = list(reader.iter_attachments())
        assert [(a.name, a.media_type, a.data) for a in atts] == [("drive.dbc", "text/x-dbc", DBC)]
    # a full linear pass with CRC validation (chunks and footer) also succeeds
    with open(path, "rb") as f:
        n = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False))
    assert n == len(msgs)


def test_filters(tmp_path):
    path = tmp_path / "run.mcap"
    msgs = make_messages(2000)
    write_run(path, msgs, chunk_size=4096)
    run = open_run(path)
    t0, t1 = 20_000_000, 60_000_000
    assert list(run.messages(topics=["/can/rx"])) == [m for m in msgs if m[0] == "/can/rx"]
    assert list(run.messages(topics="/motor/ref")) == [m for m in msgs if m[0] == "/motor/ref"]
    assert list(run.messages(start_ns=t0, end_ns=t1)) == [m for m in msgs if t0 <= m[1] < t1]
    assert list(run.raw_messages(topics={"/motor/state", "/can/rx"}, start_ns=t0)) == [
        (tp, t, compact(m)) for tp, t, m in msgs if tp != "/motor/ref" and t >= t0
    ]
    assert list(run.messages(topics=["/nope"])) == []
    assert list(run.messages(start_ns=t1, end_ns=t0)) == []


def test_log_time_order_with_out_of_order_writes(tmp_path):
    """Messages come sorted by log time; equal times keep the file's record order."""
    path = tmp_path / "run.mcap"
    with McapLogger(path, chunk_size=2048) as log:
        ch = log.channel("/x", "X", {"type": "object"})
        written = []
        for i in range(600):
            t = (i * 7919) % 251 * 1000  # scrambled, with many repeated times
            log.log(ch, t, {"i": i})
            written.append(("/x", t, {"i": i}))
    expected = [m for _, m in sorted(enumerate(written), key=lambda p: (p[1][1], p[0]))]
    run = open_run(path)
    assert list(run.messages()) == expected
    # same order when the summary is unavailable (streaming path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:-1])
    run2 = open_run(cut)
    assert run2.truncated
    assert list(run2.messages()) == expected


def test_logger_api(tmp_path):
    path = tmp_path / "run.mcap"
    log = McapLogger(path, chunk_size=4096)
    a = log.channel("/a", "S", {"type": "object"})
    b = log.channel("/b", "S", {"type": "object"})
    assert a != b
    assert log.channel("/a", "S", {"type": "object"}) == a  # same topic, same schema
    with pytest.raises(ValueError, match="different definition"):
        log.channel("/c", "S", {"type": "array"})
    with pytest.raises(ValueError, match="unknown channel"):
        log.log(999, 0, {})
    with pytest.raises(TypeError):
        log.metadata("bad", {"k": 1})
    with pytest.raises(TypeError):
        log.log(a, 0, {"x": object()})
    # rejected before anything reaches the open chunk (which must stay intact)
    with pytest.raises(TypeError, match="log_time_ns"):
        log.log(a, 1.5, {})
    with pytest.raises(ValueError, match="log_time_ns"):
        log.log(a, -1, {})
    with pytest.raises(TypeError):
        log.log_bytes(a, 1, "not bytes")
    log.log_bytes(b, 5, b'{"pre":"encoded"}')
    log.log(a, 6, {"x": 1})
    log.close()
    log.close()  # idempotent
    with pytest.raises(ValueError, match="closed"):
        log.log(a, 7, {})
    with pytest.raises(ValueError, match="closed"):
        log.metadata("late", {})
    run = open_run(path)
    assert list(run.messages()) == [("/b", 5, {"pre": "encoded"}), ("/a", 6, {"x": 1})]
    with pytest.raises(ValueError):
        McapLogger(tmp_path / "x.mcap", compression="brotli")


@pytest.mark.parametrize("chunk_writer", ["LeanWriter", "PublicWriter"])
def test_everything_emitted_is_on_the_os_side_while_running(tmp_path, monkeypatch, chunk_writer):
    """Without close(): the file on disk holds everything except the open chunk (with the lean
    writer, and with the fallback over mcap's public Writer)."""
    from smctl.runlog.mcap import public_writer, writer

    monkeypatch.setattr(writer, "ChunkWriter", {"LeanWriter": writer.LeanWriter,
                                                "PublicWriter": public_writer.PublicWriter}[chunk_writer])
    path = tmp_path / "live.mcap"
    log = McapLogger(path, chunk_size=4096)
    log.metadata("run", {"spec": "live"})
    log.attachment("drive.dbc", "text/x-dbc", DBC)
    live = open_run(path)  # header, metadata and attachment are already in the file
    assert live.truncated
    assert live.metadata() == {"run": {"spec": "live"}} and live.attachments() == {"drive.dbc": DBC}
    ch = log.channel("/x", "X", {"type": "object"})
    msgs = [("/x", i * 10, {"i": i, "pad": "p" * (i % 13)}) for i in range(1500)]
    for tp, t, m in msgs:
        log.log(ch, t, m)
    size_live = path.stat().st_size
    live = open_run(path)
    got = list(live.messages())
    assert live.truncated and 0 < len(got) < len(msgs)
    assert got == msgs[: len(got)]
    # whatever is not on disk yet fits in one open chunk (4096 bytes of records)
    min_record = 31 + min(len(compact(m)) for _, _, m in msgs)
    assert len(msgs) - len(got) <= 4096 // min_record
    log.close()
    assert path.stat().st_size > size_live
    assert list(open_run(path).messages()) == msgs


# --------------------------------------------------------------------------- truncation


@pytest.fixture(scope="module")
def chunked_run(tmp_path_factory):
    """A complete multi-chunk file plus its structure read with mcap's own reader."""
    d = tmp_path_factory.mktemp("trunc")
    path = d / "run.mcap"
    msgs = make_messages(2500)
    write_run(path, msgs, chunk_size=4096)
    data = path.read_bytes()
    chunk_ends, counts = [], []
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)  # skip opcode + record length
            chunk = Chunk.read(ReadDataStream(f))
            n = sum(isinstance(r, Message) for r in breakup_chunk(chunk))
            chunk_ends.append(ci.chunk_start_offset + ci.chunk_length)
            counts.append(n)
        meta_ends = {m.name: m.offset + m.length for m in summary.metadata_indexes}
        att_ends = {a.name: a.offset + a.length for a in summary.attachment_indexes}
    footer_start = len(data) - 8 - 29
    (summary_start,) = struct.unpack_from("<Q", data, footer_start + 9)  # Footer.summary_start
    assert sum(counts) == len(msgs) and len(counts) > 20
    return {
        "dir": d,
        "data": data,
        "msgs": msgs,
        "chunk_ends": chunk_ends,
        "counts": counts,
        "meta_ends": meta_ends,
        "att_ends": att_ends,
        "summary_start": summary_start,
        "footer_start": footer_start,
        "chunk_starts": [
            ci.chunk_start_offset
            for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        ],
    }


def check_cut(run_info, cut):
    data, msgs = run_info["data"], run_info["msgs"]
    path = run_info["dir"] / f"cut_{cut}.mcap"
    path.write_bytes(data[:cut])
    try:
        run = open_run(path)
        got = list(run.messages())
        meta = run.metadata()
        atts = run.attachments()
        topics = run.topics()
    finally:
        path.unlink()
    expected_n = sum(n for end, n in zip(run_info["chunk_ends"], run_info["counts"]) if end <= cut)
    assert run.truncated is True, cut
    assert run.truncated_at is not None and 0 <= run.truncated_at <= cut
    # every message of every chunk that ends before the cut, nothing of a cut chunk
    assert len(got) == expected_n, (cut, len(got), expected_n)
    assert got == msgs[: len(got)]
    assert set(meta) == {name for name, end in run_info["meta_ends"].items() if end <= cut}
    assert set(atts) == {name for name, end in run_info["att_ends"].items() if end <= cut}
    if "drive.dbc" in atts:
        assert atts["drive.dbc"] == DBC
    if got:
        assert topics == TOPICS  # channels are inside the first chunk
    complete_before = [end for end in run_info["chunk_ends"] if end <= cut]
    if complete_before:
        assert run.truncated_at >= complete_before[-1]
    return len(got)


def test_truncation_at_interesting_offsets(chunked_run):
    r = chunked_run
    size = len(r["data"])
    ends, starts = r["chunk_ends"], r["chunk_starts"]
    cuts = {
        0,  # empty file
        4,  # inside the leading magic
        8,  # right after the magic
        12,  # inside the header record
        starts[0],  # before the first chunk (after header/metadata/attachment)
        starts[0] + 40,  # inside the first chunk
        ends[0],  # right after the first chunk (its message index not yet written)
        ends[0] + 5,  # inside the first message index
        starts[1],  # right before the second chunk
        ends[5] - 1,  # one byte short of a chunk
        ends[5],
        (starts[10] + ends[10]) // 2,
        ends[-1],  # right after the last chunk
        r["summary_start"] - 1,  # inside the data end record
        r["summary_start"],  # data section complete, no summary
        r["summary_start"] + 10,  # inside the summary
        r["footer_start"],  # summary complete, no footer
        r["footer_start"] + 20,  # inside the footer
        size - 8,  # footer complete, no trailing magic
        size - 3,
        size - 1,
    }
    for name, end in r["meta_ends"].items():
        cuts.update({end - 1, end})
    counts = {cut: check_cut(r, cut) for cut in sorted(cuts)}
    assert counts[0] == counts[starts[0]] == 0
    assert counts[ends[0]] == r["counts"][0] > 0
    assert counts[size - 1] == counts[r["summary_start"]] == len(r["msgs"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frac=st.floats(min_value=0.0, max_value=1.0, exclude_max=True))
def test_truncation_at_any_offset(chunked_run, frac):
    check_cut(chunked_run, int(frac * len(chunked_run["data"])))


def test_untruncated_file_is_not_flagged(chunked_run):
    path = chunked_run["dir"] / "full.mcap"
    path.write_bytes(chunked_run["data"])
    run = open_run(path)
    assert not run.truncated and run.truncated_at is None
    assert list(run.messages()) == chunked_run["msgs"]


# --------------------------------------------------------------------------- SIGKILL


def _load_child_module():
    spec = importlib.util.spec_from_file_location("_mcap_writer_child", CHILD)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_loses_at_most_the_open_chunk(tmp_path):
    child = _load_child_module()
    chunk = 64 * 1024
    # messages in a chunk record: 31 bytes of header + payload; the open chunk holds
    # at most `chunk` bytes of records (mcap closes it once it exceeds chunk_size)
    min_record = 31 + len(compact(child.make_message(0)))
    per_chunk_max = chunk // min_record
    every = 100
    target = 5 * per_chunk_max  # several chunks written before the kill
    path = tmp_path / "run.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, str(CHILD), str(path), str(every), str(200 * per_chunk_max)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    reported = 0
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + 15
        while reported < target:
            left = deadline - time.monotonic()
            assert left > 0, "child did not log enough in time"
            if not sel.select(timeout=left):
                continue
            line = proc.stdout.readline().decode()
            assert line, f"child exited early: {proc.stderr.read().decode()}"
            if line.startswith("logged "):
                reported = int(line.split()[1])
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    # the child's true last report may be later than the line that triggered the kill
    rest = proc.stdout.read().decode().split()
    assert "done" not in rest
    for word, nxt in zip(rest, rest[1:]):
        if word == "logged":
            reported = max(reported, int(nxt))
    proc.stdout.close()
    proc.stderr.close()

    run = open_run(tmp_path)  # the run directory holds run.mcap
    assert run.truncated is True
    got = list(run.messages())
    n = len(got)
    assert got == [("/drive/state", i * child.STEP_NS, child.make_message(i)) for i in range(n)]
    lost = reported - n
    # logged at the kill >= reported and < reported + every; the open chunk holds
    # at most per_chunk_max messages
    assert lost <= per_chunk_max, (reported, n, per_chunk_max)
    assert n < reported + every
    assert n >= target - per_chunk_max > 0
    assert run.metadata() == {"run": child.METADATA}
    assert run.attachments() == {"drive.dbc": child.DBC}
    assert run.topics() == {"/drive/state": "DriveState"}


# --------------------------------------------------------------------------- open_run


def test_open_run_on_directory(tmp_path):
    msgs = make_messages(30)
    write_run(tmp_path / "run.mcap", msgs)
    run = open_run(tmp_path)
    assert run.path == tmp_path / "run.mcap"
    assert list(run.messages()) == msgs
    assert open_run(str(tmp_path / "run.mcap")).path == tmp_path / "run.mcap"


def test_open_run_errors(tmp_path):
    missing = tmp_path / "nope" / "run.mcap"
    with pytest.raises(RunLogError, match="no such") as exc:
        open_run(missing)
    assert str(missing) in str(exc.value)

    empty_dir = tmp_path / "emptyrun"
    empty_dir.mkdir()
    with pytest.raises(RunLogError, match="run.mcap") as exc:
        open_run(empty_dir)
    assert str(empty_dir) in str(exc.value)

    text = tmp_path / "notes.mcap"
    text.write_text("this is not an mcap file\n" * 10)
    with pytest.raises(RunLogError, match="not an MCAP file") as exc:
        open_run(text)
    assert str(text) in str(exc.value)

    # right magic, but the first record is not a header
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"\x89MCAP0\r\n" + b"\x05" + (40).to_bytes(8, "little") + bytes(40))
    with pytest.raises(RunLogError, match="Header") as exc:
        open_run(bogus)
    assert str(bogus) in str(exc.value)
    assert issubclass(RunLogError, Exception)
