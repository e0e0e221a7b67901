"""Contract of smctl.runlog's use of mcap internals: both paths give mcap's own results.

* Writing: McapLogger through the lean writer (mcap's record internals) and through the writer
  over mcap's public ``Writer`` (the fallback) write, for random call sequences, chunk sizes and
  compressions, the same bytes as ``mcap.writer.Writer`` driven directly (mcap's zstd level 3).
* Reading: the record parsers over mcap's internals and over its public ``StreamReader`` read
  the same values, which are those mcap's ``make_reader`` gives; a RunLog reads the same
  whichever parsers it has.
* Selection at import: the internals are used here (this mcap is the one the pins cover); a
  missing or differently behaving internal makes the selection pick the public path; the
  environment switch ``SMCTL_RUNLOG_PUBLIC_API=1`` picks every public path, and the file is the
  same.
* Memory: the lean writer keeps per written chunk only its serialised chunk index.
"""

import io
import json
import os
import pathlib
import struct
import subprocess
import sys
import tracemalloc

import lz4.frame
import pytest
import zstandard
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import _contract_cases as cases  # noqa: E402

from smctl.runlog import logger  # noqa: E402
from smctl.runlog.mcap import _records, reader, writer  # noqa: E402
from smctl.runlog.mcap.public_writer import PublicWriter  # noqa: E402
from smctl.runlog.mcap.writer import LeanWriter  # noqa: E402

CASES = [(seed, chunk_size, compression)
         for seed in range(3) for chunk_size in (1, 700, 64 * 1024) for compression in ("zstd", "lz4", "none")]


@pytest.mark.parametrize("seed,chunk_size,compression", CASES)
def test_both_writers_write_mcaps_writer_bytes(tmp_path, seed, chunk_size, compression):
    ops = cases.script(seed, max_messages=1500)
    expected = tmp_path / "mcap.mcap"
    cases.write_mcap(expected, ops, chunk_size, compression, logger.LIBRARY)
    want = expected.read_bytes()
    for cls in (LeanWriter, PublicWriter):
        got = tmp_path / f"{cls.__name__}.mcap"
        cases.write_logger(got, ops, chunk_size, compression, cls)
        assert got.read_bytes() == want, (cls.__name__, seed, chunk_size, compression)


def test_the_lean_writer_is_selected_here():
    """This mcap's internals are what the lean writer expects (the pins in pyproject.toml)."""
    assert _records.INTERNALS and writer.LEAN_OK
    assert writer.ChunkWriter is LeanWriter
    assert _records.PARSERS.internals


def test_missing_internals_select_the_public_writer(monkeypatch):
    monkeypatch.setattr(_records, "INTERNALS", False)
    assert writer.lean_matches_public() is False


def test_internals_that_write_other_bytes_select_the_public_writer(monkeypatch):
    """An mcap whose record classes changed (here: a Header record one byte longer)."""
    good = _records.header
    monkeypatch.setattr(_records, "header", lambda profile, library: good(profile, library + "!"))
    assert writer.lean_matches_public() is False
    monkeypatch.setattr(_records, "header", lambda profile, library: 1 / 0)  # or that fail
    assert writer.lean_matches_public() is False


def test_a_changed_writer_selects_the_public_writer(monkeypatch):
    """mcap's Writer behaving otherwise (here: no statistics) no longer matches the lean writer."""
    import mcap.writer

    real = mcap.writer.Writer

    def other(*args, **kwargs):
        kwargs["use_statistics"] = False
        return real(*args, **kwargs)

    monkeypatch.setattr(mcap.writer, "Writer", other)
    assert writer.lean_matches_public() is False


def _records_of(path):
    """Every schema, channel, metadata and attachment record of a file (top level and inside
    chunks), as bytes: found by walking the records with mcap's StreamReader's chunks."""
    data = path.read_bytes()
    found = []
    pos = 8
    while pos + 9 <= len(data):
        op = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        rec = data[pos:pos + 9 + length]
        if op in (0x03, 0x04, 0x0C, 0x09):
            found.append(rec)
        elif op == 0x06:
            chunk = next(iter(StreamReader(io.BytesIO(rec), skip_magic=True, emit_chunks=True).records))
            inner = {"zstd": lambda d: zstandard.decompress(d, chunk.uncompressed_size),
                     "lz4": lz4.frame.decompress, "": bytes}[chunk.compression](chunk.data)
            p = 0
            while p < len(inner):
                (ln,) = struct.unpack_from("<Q", inner, p + 1)
                if inner[p] in (0x03, 0x04):
                    found.append(inner[p:p + 9 + ln])
                p += 9 + ln
        elif op == 0x02:
            break
        pos += 9 + length
    return found


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_both_parsers_read_what_mcaps_reader_reads(tmp_path, compression):
    path = tmp_path / "run.mcap"
    cases.write_logger(path, cases.script(4, max_messages=800), 2000, compression, LeanWriter)
    with open(path, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        want = {
            "schema": {(s.id, s.name) for s in summary.schemas.values()},
            "channel": {(c.id, c.topic, c.schema_id) for c in summary.channels.values()},
            "metadata": [(m.name, dict(m.metadata)) for m in r.iter_metadata()],
            "attachment": [(a.name, bytes(a.data)) for a in r.iter_attachments()],
        }
    recs = _records_of(path)
    kinds = {0x03: "schema", 0x04: "channel", 0x0C: "metadata", 0x09: "attachment"}
    for internals in (True, False):
        p = _records.Parsers(internals)
        got = {"schema": set(), "channel": set(), "metadata": [], "attachment": []}
        for rec in recs:
            kind = kinds[rec[0]]
            value = getattr(p, kind)(rec)
            if kind in ("schema", "channel"):
                got[kind].add(value)
            else:
                got[kind].append(value)
        assert got == want, internals
        assert len(got["metadata"]) >= 1 and len(got["channel"]) >= 1


def test_both_parsers_read_the_probe_records():
    """Records packed by the specification (in _records.probe_records, by struct, not by mcap)."""
    for internals in (True, False):
        p = _records.Parsers(internals)
        for kind, rec, want in _records.probe_records():
            assert getattr(p, kind)(rec) == want, (internals, kind)
            with pytest.raises(Exception):
                getattr(p, kind)(rec[:-1])  # cut off
        with pytest.raises(ValueError):
            p.schema(_records.probe_records()[1][1])  # a channel record is not a schema


def test_broken_internal_parsers_select_the_public_ones(monkeypatch):
    assert _records._select().internals
    monkeypatch.setattr(_records, "_internal_read", lambda cls, record: cls(id=0, name="", encoding="", data=b""))
    assert not _records._select().internals
    monkeypatch.setattr(_records, "INTERNALS", False)
    assert not _records._select().internals


def _read_all(path):
    run = reader.open_run(path)
    return (run.truncated, run.truncated_at, run.topics(), run.metadata(), run.attachments(),
            list(run.raw_messages()))


def test_run_log_reads_the_same_with_either_parsers(tmp_path, monkeypatch):
    path = tmp_path / "run.mcap"
    cases.write_logger(path, cases.script(5, max_messages=1500), 4096, "zstd", LeanWriter)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # no summary: records are scanned and parsed
    with open(path, "rb") as f:
        r = make_reader(f)
        want = [(c.topic, m.log_time, m.data) for _s, c, m in r.iter_messages(log_time_order=False)]
    results = {}
    for internals in (True, False):
        monkeypatch.setattr(reader, "PARSERS", _records.Parsers(internals))
        results[internals] = (_read_all(path), _read_all(cut))
    assert results[True] == results[False]
    full, part = results[True]
    assert not full[0] and part[0]
    assert sorted(full[5], key=lambda m: m[1]) == sorted(want, key=lambda m: m[1])
    assert len(part[5]) > 0 and part[3]  # the cut file still has messages and metadata


def test_the_public_switch_picks_every_fallback_and_writes_the_same_file(tmp_path):
    """``SMCTL_RUNLOG_PUBLIC_API=1``: public writer, parsers and JSON; the same bytes as here.

    (Without ``records_writer`` calls: without orjson their payloads are ``json.dumps``', the
    same values in other bytes; tests/test_contract_json.py compares those.)"""
    ops = [op for op in cases.script(6, max_messages=1000) if op[0] != "records"]
    here = tmp_path / "here.mcap"
    cases.write_logger(here, ops, 4096, "zstd", writer.ChunkWriter)
    there = tmp_path / "there.mcap"
    code = f"""
import sys, json
sys.path.insert(0, {str(ROOT / "tests")!r})
import _contract_cases as cases
from smctl.runlog.mcap import _json, _records, writer, reader
ops = [op for op in cases.script(6, max_messages=1000) if op[0] != "records"]
cases.write_logger({str(there)!r}, ops, 4096, "zstd", writer.ChunkWriter)
run = reader.open_run({str(there)!r})
print(json.dumps([writer.ChunkWriter.__name__, _records.PARSERS.internals, _json.IMPLEMENTATION,
                  len(list(run.messages())), run.metadata()]))
"""
    env = dict(os.environ, SMCTL_RUNLOG_PUBLIC_API="1",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    name, internals, json_impl, n, meta = json.loads(out.stdout)
    assert name == "PublicWriter" and internals is False
    assert json_impl == {"encode_json": "json.JSONEncoder", "orjson": "none", "iter_loads": "json.loads"}
    assert there.read_bytes() == here.read_bytes()
    run = reader.open_run(here)
    assert n == len(list(run.messages())) and meta == run.metadata()


def _retained_per_chunk(n_messages, channels=3, payload=b'{"x":1.25,"y":-3}'):
    """Bytes the lean writer still holds after ``n_messages`` (per written chunk), by tracemalloc."""

    class Null:
        pos = 0

        def write(self, data):
            self.pos += len(data)

        def tell(self):
            return self.pos

    w = LeanWriter(Null(), 4096, "zstd", 1)
    w.start("smctl", "t")
    ids = [w.register_channel(f"/c{i}", "json", w.register_schema(f"S{i}", "jsonschema", b"{}"))
           for i in range(channels)]
    for k in range(200):  # warm up: the open chunk's buffers reach their size
        w.add_message(ids[k % channels], k, payload, k)
    w.finalize_chunk()
    chunks0 = w._n_chunks
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(n_messages):
        w.add_message(ids[k % channels], 1000 + k, payload, k)
    w.finalize_chunk()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename"))
    return grown / (w._n_chunks - chunks0), w._n_chunks - chunks0


def test_lean_writer_memory_per_chunk_is_its_chunk_index_record():
    per_chunk, chunks = _retained_per_chunk(60_000)
    assert chunks > 500
    index_record = 9 + 8 * 4 + 4 + 3 * 10 + 8 + 4 + len("zstd") + 16  # 3 channels in each chunk
    # (a bytearray over-allocates by about 1/8; a ChunkIndex object with its dict was ~1 KiB)
    assert per_chunk <= 1.25 * index_record, (per_chunk, index_record)
