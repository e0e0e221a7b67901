"""Chunk records and record areas, for the reader: decompression, CRC check, message parsing.

A small ``struct``-based parser of the specification's layout (several times faster than
reading through mcap's record classes); no mcap internals.  zstandard's and lz4's public
decompressors.
"""

from __future__ import annotations

import struct
import zlib
from typing import Dict, List, Tuple

from smctl.runlog.mcap.errors import RunLogError
from smctl.runlog.mcap.format import CHUNK_HDR, MSG, MSG_DATA, OP_CHUNK, OP_MESSAGE, REC, U64

try:  # both are dependencies of mcap's compressed chunks
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None


def read_exact(f, n: int) -> bytes:
    """Up to ``n`` bytes of ``f`` (fewer only at its end)."""
    data = f.read(n)
    if len(data) == n:
        return data
    parts = [data]
    got = len(data)
    while got < n:
        more = f.read(n - got)
        if not more:
            break
        parts.append(more)
        got += len(more)
    return b"".join(parts)


_ZSTD_DCTX = None


def decompress(compression: str, data, size: int) -> bytes:
    global _ZSTD_DCTX
    if compression == "zstd":
        if zstandard is None:
            raise RunLogError("zstd-compressed chunk but the zstandard package is missing")
        if _ZSTD_DCTX is None:
            _ZSTD_DCTX = zstandard.ZstdDecompressor()
        return _ZSTD_DCTX.decompress(data, max_output_size=size)
    if compression == "lz4":
        if lz4_frame is None:
            raise RunLogError("lz4-compressed chunk but the lz4 package is missing")
        return lz4_frame.decompress(data)
    if compression == "":
        return bytes(data)
    raise RunLogError(f"unsupported chunk compression {compression!r}")


def chunk_records(rec: bytes, where: str) -> bytes:
    """Decompressed, CRC-checked record area of a complete chunk record ``rec``."""
    try:
        opcode, length = REC.unpack_from(rec, 0)
        if opcode != OP_CHUNK or length + 9 != len(rec):
            raise ValueError("not a complete chunk record")
        _start, _end, usize, ucrc, clen = CHUNK_HDR.unpack_from(rec, 9)
        p = 9 + CHUNK_HDR.size
        compression = rec[p : p + clen].decode()
        p += clen
        (dlen,) = U64.unpack_from(rec, p)
        p += 8
        if p + dlen > len(rec):
            raise ValueError("chunk data runs past the record")
        data = decompress(compression, memoryview(rec)[p : p + dlen], usize)
    except RunLogError as exc:
        raise RunLogError(f"{where}: {exc}") from None
    except Exception as exc:
        raise ValueError(f"{where}: undecodable chunk ({exc})") from None
    if len(data) != usize:
        raise ValueError(f"{where}: chunk decompressed to {len(data)} bytes, expected {usize}")
    if ucrc and zlib.crc32(data) != ucrc:
        raise ValueError(f"{where}: chunk CRC mismatch")
    return data


def parse_records(data: bytes, topic_of: Dict[int, str], t0: int, t1: int):
    """Messages in a record area: (list of (topic, log_time, payload), in_order).

    Only channels in ``topic_of`` and log times in ``[t0, t1)`` are kept.
    """
    out: List[Tuple[str, int, bytes]] = []
    append = out.append
    unpack = MSG.unpack_from
    get = topic_of.get
    pos = 0
    n = len(data)
    prev = -1
    ordered = True
    while pos < n:
        try:
            op, ln, cid, _seq, lt = unpack(data, pos)
        except struct.error:  # a record shorter than a message header
            op, ln = REC.unpack_from(data, pos)
            pos += 9 + ln
            continue
        end = pos + 9 + ln
        if op == OP_MESSAGE:
            topic = get(cid)
            if topic is not None and t0 <= lt < t1:
                append((topic, lt, data[pos + MSG_DATA : end]))
                if lt < prev:
                    ordered = False
                prev = lt
        pos = end
    return out, ordered
