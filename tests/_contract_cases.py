"""Random cases for the contract tests of smctl.runlog's dependency internals (not a test module).

Shared by ``tests/test_contract_mcap.py`` / ``tests/test_contract_json.py`` (few cases, in CI)
and ``benchmarks/check_mcap_writer.py`` / ``benchmarks/check_encoders.py`` (many cases).

* :func:`script` is a random list of logger calls; :func:`write_logger` replays it through
  :class:`~smctl.runlog.logger.McapLogger` with a chosen chunk writer (the lean one or the one over
  mcap's public ``Writer``), :func:`write_mcap` through ``mcap.writer.Writer`` itself, configured
  as the logger documents, with payloads encoded by ``json.dumps`` (and orjson for the
  ``records_writer`` calls): the expected file, computed without smctl.
* :func:`message` is a random JSON message (floats from random bit patterns, big ints, NaN,
  non-ASCII text, numpy scalars...), :func:`same` compares two decoded values exactly.
"""

from __future__ import annotations

import contextlib
import json
import math
import pathlib
import random
import struct
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mcap.writer import CompressionType, IndexType, Writer  # noqa: E402

COMP = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
RECORD_KEYS = ("t", "position", "velocity", "count")


# --------------------------------------------------------------------------- mcap writer


def script(seed, max_messages=6000):
    """A random list of logger calls."""
    rnd = random.Random(seed)
    ops = [("meta", "run", {"spec": "x" * rnd.randrange(50), "seed": str(seed), "ключ": "é"})]
    if rnd.random() < 0.8:
        ops.append(("att", "a.dbc", "text/plain", bytes(rnd.randrange(256) for _ in range(rnd.randrange(300)))))
    topics = []
    for i in range(rnd.randrange(1, 6)):
        topics.append(f"/t{i}")
        ops.append(("chan", f"/t{i}", f"S{i % 3}", {"type": "object", "k": i % 3}))
    t = 0
    for k in range(rnd.randrange(max_messages // 2, max_messages)):
        r = rnd.random()
        if r < 0.002:
            topics.append(f"/late{k}")
            ops.append(("chan", f"/late{k}", "L", {"type": "object"}))
        elif r < 0.004:
            ops.append(("meta", f"m{k}", {"k": str(k)}))
        elif r < 0.005:
            ops.append(("att", f"x{k}", "application/octet-stream", b"\x00" * rnd.randrange(20)))
        else:
            t += rnd.choice([0, 1, 1000, 1_000_000])
            tt = max(0, t - rnd.choice([0, 0, 0, 5000]))
            msg = {"i": k, "v": rnd.random(), "s": "p" * rnd.randrange(0, 400)}
            if r < 0.15:  # two messages at one time: McapLogger.pair_writer
                ops.append(("pair", rnd.choice(topics), rnd.choice(topics), tt, msg, {"j": k}))
            elif r < 0.25:  # records_writer: two objects of RECORD_KEYS at one time
                values = [rnd.random() * 10 ** rnd.randrange(-9, 9) for _ in range(3)] + [k]
                values += [rnd.choice([1.5, -0.0, 2 ** 70, math.nan]), 0.1, 0.2, k]
                ops.append(("records", rnd.choice(topics), rnd.choice(topics), tt, values))
            else:  # one message: log / log_bytes / writer_for, chosen by the op's index
                ops.append(("log", rnd.choice(topics), tt, msg))
    return ops


def dumps(msg) -> bytes:
    return json.dumps(msg, separators=(",", ":")).encode()


def dumps_fast(msg) -> bytes:
    """What ``records_writer`` must write for ``msg``: orjson's bytes where they carry the same
    values (no ``null``: NaN/None; no TypeError: big ints), else ``json.dumps``'."""
    try:
        import orjson

        out = orjson.dumps(msg)
    except (ImportError, TypeError):
        return dumps(msg)
    return dumps(msg) if b"null" in out else out


@contextlib.contextmanager
def chunk_writer(cls):
    """Loggers made in the block write through the chunk writer ``cls``."""
    from smctl.runlog.mcap import writer

    old = writer.ChunkWriter
    writer.ChunkWriter = cls
    try:
        yield
    finally:
        writer.ChunkWriter = old


def write_logger(path, ops, chunk_size, compression, writer_cls):
    """``ops`` through McapLogger (mcap's zstd level 3) writing through ``writer_cls``."""
    from smctl.runlog.logger import McapLogger

    with chunk_writer(writer_cls):
        log = McapLogger(path, chunk_size=chunk_size, compression=compression, zstd_level=3)
    ids = {}
    writers = {}
    for k, op in enumerate(ops):
        if op[0] == "meta":
            log.metadata(op[1], op[2])
        elif op[0] == "att":
            log.attachment(op[1], op[2], op[3])
        elif op[0] == "chan":
            ids[op[1]] = log.channel(op[1], op[2], op[3])
        elif op[0] == "pair":
            key = ("pair", ids[op[1]], ids[op[2]])
            if key not in writers:
                writers[key] = log.pair_writer(*key[1:])
            writers[key](op[3], dumps(op[4]), dumps(op[5]))
        elif op[0] == "records":
            key = ("records", ids[op[1]], ids[op[2]])
            if key not in writers:
                writers[key] = log.records_writer([(key[1], RECORD_KEYS), (key[2], RECORD_KEYS)])
            writers[key](op[3], op[4])
        else:
            cid = ids[op[1]]
            how = k % 3
            if how == 0:
                log.log(cid, op[2], op[3])
            elif how == 1:
                log.log_bytes(cid, op[2], dumps(op[3]))
            else:
                if cid not in writers:
                    writers[cid] = log.writer_for(cid)
                writers[cid](op[2], dumps(op[3]))
    log.close()


def write_mcap(path, ops, chunk_size, compression, library):
    """``ops`` through mcap's own Writer, as McapLogger documents its file (the expected bytes)."""
    with open(path, "wb") as stream:
        w = Writer(stream, chunk_size=chunk_size, compression=COMP[compression], index_types=IndexType.ALL,
                   repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
                   use_summary_offsets=True)
        w.start(profile="smctl", library=library)
        schemas, ids, seq = {}, {}, {}

        def message(topic, t, payload):
            cid = ids[topic]
            w.add_message(cid, t, payload, t, seq[cid])
            seq[cid] += 1

        for op in ops:
            if op[0] == "meta":
                w.add_metadata(op[1], dict(op[2]))
            elif op[0] == "att":
                w.add_attachment(create_time=0, log_time=0, name=op[1], media_type=op[2], data=op[3])
            elif op[0] == "chan":
                if op[1] in ids:
                    continue
                if op[2] not in schemas:
                    schemas[op[2]] = w.register_schema(op[2], "jsonschema", dumps(op[3]))
                ids[op[1]] = w.register_channel(op[1], "json", schemas[op[2]])
                seq[ids[op[1]]] = 0
            elif op[0] == "pair":
                message(op[1], op[3], dumps(op[4]))
                message(op[2], op[3], dumps(op[5]))
            elif op[0] == "records":
                n = len(RECORD_KEYS)
                message(op[1], op[3], dumps_fast(dict(zip(RECORD_KEYS, op[4][:n]))))
                message(op[2], op[3], dumps_fast(dict(zip(RECORD_KEYS, op[4][n:]))))
            else:
                message(op[1], op[2], dumps(op[3]))
        w.finish()


# --------------------------------------------------------------------------- JSON


def same(a, b) -> bool:
    """Same decoded JSON values: same types, floats bit for bit (NaN for NaN), same key order."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def value(rnd, numpy=True):
    r = rnd.random()
    if r < 0.45:
        return struct.unpack("<d", rnd.getrandbits(64).to_bytes(8, "little"))[0]
    if r < 0.6:
        return rnd.uniform(-1, 1) * 10 ** rnd.uniform(-12, 8)
    if r < 0.65:
        return rnd.choice([0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1e16, 1e-5, 123456789.0])
    if r < 0.75:
        return rnd.choice([rnd.randrange(-2**31, 2**31), rnd.randrange(-2**63, 2**64), 2**70, -2**65])
    if r < 0.8:
        return rnd.choice([True, False, None])
    if r < 0.87:
        return rnd.choice(["", "drive", "säge", "null", "a\"b\\c\n", "日本", "\x00\x1f\u2028"])
    if r < 0.93 or not numpy:
        return [value(rnd, numpy) for _ in range(rnd.randrange(4))]
    import numpy as np

    return rnd.choice([np.float64(rnd.random()), np.int64(rnd.randrange(1000)), np.float32(0.5)])


def message(rnd, numpy=True):
    """A random message: a dict of 1-8 random values (nested lists, some numpy scalars)."""
    msg = {f"k{j}": value(rnd, numpy) for j in range(rnd.randrange(1, 9))}
    if rnd.random() < 0.1:
        msg["nested"] = {"a": value(rnd, numpy), "b": [value(rnd, numpy)]}
    return msg


def numpy_default(obj):
    """``json.dumps``' ``default`` for numpy values (what the logger's encoder documents)."""
    return obj.tolist()
