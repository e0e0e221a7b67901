"""Check that smctl.runlog.mcaplog.McapLogger writes the same bytes as mcap's own Writer.

    python benchmarks/check_mcap_writer.py

McapLogger builds its records itself (a lean message path); this script replays randomised
sequences of logger calls (schemas, channels registered early and late, messages of many sizes
and out-of-order times, metadata and attachments in between, several chunk sizes and all three
compressions; messages through ``log``, ``log_bytes``, ``writer_for`` and ``pair_writer``) through McapLogger and through ``mcap.writer.Writer`` configured as the logger
documents, and compares the two files byte for byte. Exit status 0 if all are identical.
"""

from __future__ import annotations

import json
import pathlib
import random
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT  # noqa: E402,F401

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer  # noqa: E402

from smctl.runlog.mcaplog import McapLogger, _FlushThroughFile, _encode_json  # noqa: E402

COMP = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def script(seed):
    """A random list of logger calls."""
    rnd = random.Random(seed)
    ops = [("meta", "run", {"spec": "x" * rnd.randrange(50), "seed": str(seed)})]
    if rnd.random() < 0.8:
        ops.append(("att", "a.dbc", "text/plain", bytes(rnd.randrange(256) for _ in range(rnd.randrange(300)))))
    topics = []
    for i in range(rnd.randrange(1, 6)):
        topics.append(f"/t{i}")
        ops.append(("chan", f"/t{i}", f"S{i % 3}", {"type": "object", "k": i % 3}))
    t = 0
    for k in range(rnd.randrange(0, 6000)):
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
            if rnd.random() < 0.2:  # two messages at one time: McapLogger.pair_writer
                ops.append(("pair", rnd.choice(topics), rnd.choice(topics), tt, msg, {"j": k}))
            else:  # one message: log / log_bytes / writer_for, chosen by the op's index
                ops.append(("log", rnd.choice(topics), tt, msg))
    return ops


def write_logger(path, ops, chunk_size, compression):
    log = McapLogger(path, chunk_size=chunk_size, compression=compression, zstd_level=3)  # mcap's level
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
            key = (ids[op[1]], ids[op[2]])
            if key not in writers:
                writers[key] = log.pair_writer(*key)
            writers[key](op[3], _encode_json(op[4]).encode(), _encode_json(op[5]).encode())
        else:
            cid = ids[op[1]]
            how = k % 3
            if how == 0:
                log.log(cid, op[2], op[3])
            elif how == 1:
                log.log_bytes(cid, op[2], _encode_json(op[3]).encode())
            else:
                if cid not in writers:
                    writers[cid] = log.writer_for(cid)
                writers[cid](op[2], _encode_json(op[3]).encode())
    log.close()


def write_mcap(path, ops, chunk_size, compression):
    stream = _FlushThroughFile(path)
    w = Writer(stream, chunk_size=chunk_size, compression=COMP[compression], index_types=IndexType.ALL,
               repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
               use_summary_offsets=True)
    w.start(profile="smctl", library=f"smctl.runlog.mcaplog; {LIBRARY_IDENTIFIER}")
    schemas, ids, seq = {}, {}, {}
    for op in ops:
        if op[0] == "meta":
            w.add_metadata(op[1], dict(op[2]))
        elif op[0] == "att":
            w.add_attachment(create_time=0, log_time=0, name=op[1], media_type=op[2], data=op[3])
        elif op[0] == "chan":
            if op[2] not in schemas:
                schemas[op[2]] = w.register_schema(op[2], "jsonschema",
                                                   json.dumps(op[3], separators=(",", ":")).encode())
            ids[op[1]] = w.register_channel(op[1], "json", schemas[op[2]])
            seq[ids[op[1]]] = 0
        elif op[0] == "pair":
            for topic, msg in ((op[1], op[4]), (op[2], op[5])):
                cid = ids[topic]
                w.add_message(cid, op[3], _encode_json(msg).encode(), op[3], seq[cid])
                seq[cid] += 1
        else:
            cid = ids[op[1]]
            w.add_message(cid, op[2], _encode_json(op[3]).encode(), op[2], seq[cid])
            seq[cid] += 1
    w.finish()
    stream.close()


def main():
    bad = 0
    n = 0
    with tempfile.TemporaryDirectory() as tmp:
        a, b = pathlib.Path(tmp) / "a.mcap", pathlib.Path(tmp) / "b.mcap"
        for seed in range(12):
            ops = script(seed)
            for chunk_size in (1, 700, 4096, 64 * 1024):
                for compression in ("zstd", "lz4", "none"):
                    write_logger(a, ops, chunk_size, compression)
                    write_mcap(b, ops, chunk_size, compression)
                    n += 1
                    if a.read_bytes() != b.read_bytes():
                        bad += 1
                        print(f"DIFFERENT: seed {seed}, chunk_size {chunk_size}, {compression}")
    print(f"{n - bad} of {n} files identical to mcap.writer.Writer's")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
