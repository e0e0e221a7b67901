"""The lean chunk writer (byte for byte mcap's ``Writer``), and which writer a logger gets.

:class:`LeanWriter` writes the same file, byte for byte, as ``mcap.writer.Writer(stream,
chunk_size, compression, index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
use_chunking=True, use_statistics=True, use_summary_offsets=True)`` (CRCs of chunks and summary
on, data section CRC off) at mcap's zstd level 3, with a fast message path: a message is one
``struct`` pack appended by the logger to the open chunk (:attr:`LeanWriter.buf`, a
``bytearray``) and two ints appended to its channel's list in :attr:`LeanWriter.chunk_index`.
Like ``Writer``, the open chunk is closed once its records exceed ``chunk_size`` bytes, and every
other record (header, finished chunk, its message indexes, metadata, attachments, summary) goes
to the stream with one ``write`` each: two writes per chunk (chunk record, then its message
indexes), none per message.

Memory is bounded: besides the open chunk, the writer keeps per channel its message count, and
per chunk only its chunk index record, already serialised (about 80 bytes + 10 per channel in
the chunk, in one ``bytearray``); schemas, channels and the metadata/attachment indexes are kept
as their serialised records too.  (``Writer`` keeps a ``ChunkIndex`` object with a dict per chunk.)

Dependency internals: the rare records come from :mod:`~smctl.runlog.mcap._records` (mcap's
record classes); the per-chunk records (chunk, message indexes, chunk index) are packed here with
``struct`` from the specification's layout; zstandard's and lz4's public compressors.

Which writer a logger gets (:data:`ChunkWriter`) is decided at import: :class:`LeanWriter` if
mcap's record internals are there and a probe file (schemas, channels, messages over several
chunks, out of order and on a late channel, metadata, an attachment; zstd and lz4) comes out byte for byte as from
:class:`~smctl.runlog.mcap.public_writer.PublicWriter`, i.e. mcap's public ``Writer``; else
``PublicWriter`` (slower, and at zstd level 3 whatever the logger asks).
"""

from __future__ import annotations

import io
import struct
import zlib
from typing import Dict

from smctl.runlog.mcap import _records
from smctl.runlog.mcap.format import (
    append_message,
    CHUNK_REC,
    MAGIC,
    MSG_INDEX,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_MESSAGE_INDEX,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    U64,
)
from smctl.runlog.mcap.public_writer import PublicWriter

try:  # both are dependencies of mcap's compressed chunks
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

__all__ = ["LeanWriter", "PublicWriter", "ChunkWriter", "COMPRESSIONS", "LEAN_OK"]

#: a logger's compression name -> the chunk records' compression field
COMPRESSIONS = {"zstd": "zstd", "lz4": "lz4", "none": "", "": ""}

_CI_HEAD = struct.Struct("<BQQQQQI")  # opcode, length, start, end, chunk offset, chunk length, map bytes
_CI_ENTRY = struct.Struct("<HQ")  # channel id, message index offset
_CI_TAIL = struct.Struct("<QI")  # message index length, len(compression)
_CI_SIZES = struct.Struct("<QQ")  # compressed size, uncompressed size


class UnsupportedCompression(Exception):
    """A compression whose package is missing (as mcap's ``UnsupportedCompressionError``)."""


def _unsupported(name):
    try:
        from mcap.exceptions import UnsupportedCompressionError

        return UnsupportedCompressionError(name)
    except ImportError:  # pragma: no cover
        return UnsupportedCompression(name)


class LeanWriter:
    """The subset of ``mcap.writer.Writer`` a run log uses, with a fast message path (module doc).

    ``compression`` is a chunk compression field: ``"zstd"``, ``"lz4"`` or ``""``.  The logger
    appends each message record to :attr:`buf` and ``(log_time, offset in buf)`` to its channel's
    list in :attr:`chunk_index`, then calls :meth:`finalize_chunk` once ``len(buf)`` exceeds
    ``chunk_size``; both objects live as long as the writer (emptied in place when a chunk is
    written), so hot loops may hold on to them.
    """

    def __init__(self, stream, chunk_size: int, compression: str, zstd_level: int = 3):
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._zstd = None
        if compression == "lz4" and lz4_frame is None:  # pragma: no cover
            raise _unsupported("lz4")
        if compression == "zstd":
            if zstandard is None:  # pragma: no cover
                raise _unsupported("zstandard")
            # what zstandard.compress(data) (mcap's writer, level 3) does, without a new context
            # per chunk, at the logger's level (a bad level fails here, not at the first chunk)
            self._zstd = zstandard.ZstdCompressor(level=zstd_level)
        # what the summary needs, serialised: bounded per chunk (see the module docstring)
        self._schemas = bytearray()  # the schema records, in id order
        self._channels = bytearray()  # the channel records, in id order
        self._chunk_indexes = bytearray()  # one chunk index record per written chunk
        self._attachment_indexes = bytearray()
        self._metadata_indexes = bytearray()
        self._n_schemas = 0
        self._n_channels = 0
        self._counts: Dict[int, int] = {}  # channel id -> messages, in first-message order
        self._t_start = 0
        self._t_end = 0
        self._n_messages = 0
        self._n_chunks = 0
        self._n_attachments = 0
        self._n_metadata = 0
        # the open chunk: its records, and channel id -> [t, offset, t, offset, ...] of its messages
        self.buf = bytearray()
        self.chunk_index: Dict[int, list] = {}

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC)
        self._stream.write(_records.header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._n_schemas += 1
        rec = _records.schema(self._n_schemas, name, encoding, data)
        self._schemas += rec
        self._add_chunk_record(rec)
        return self._n_schemas

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        self._n_channels += 1
        rec = _records.channel(self._n_channels, topic, message_encoding, schema_id)
        self._channels += rec
        self._add_chunk_record(rec)
        return self._n_channels

    def _add_chunk_record(self, rec: bytes) -> None:
        self.buf += rec
        if len(self.buf) > self._chunk_size:
            self.finalize_chunk()

    def add_message(self, channel_id: int, log_time: int, data: bytes, sequence: int) -> None:
        """One message, as the logger's hot paths add it (for the probe and slow callers)."""
        if append_message(self.buf, self.chunk_index, channel_id, log_time, data, sequence) > self._chunk_size:
            self.finalize_chunk()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        offset = self._stream.tell()
        rec = _records.metadata(name, data)
        self._n_metadata += 1
        self._metadata_indexes += _records.metadata_index(offset, len(rec), name)
        self._stream.write(rec)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        offset = self._stream.tell()
        rec = _records.attachment(create_time, log_time, name, media_type, data)
        self._n_attachments += 1
        self._attachment_indexes += _records.attachment_index(offset, len(rec), create_time, log_time, len(data),
                                                              name, media_type)
        self._stream.write(rec)

    def finalize_chunk(self) -> None:
        """Close the open chunk (if it holds a message): write it and its message indexes."""
        index = self.chunk_index
        if not index:  # no message in it (schema/channel records only): stays open, as in Writer
            return
        t_start = min(min(v[0::2]) for v in index.values())
        t_end = max(0, max(max(v[0::2]) for v in index.values()))
        counts = self._counts
        for cid, v in index.items():
            counts[cid] = counts.get(cid, 0) + (len(v) >> 1)
        self._t_start = t_start if not self._n_messages else min(self._t_start, t_start)
        self._t_end = max(self._t_end, t_end)
        self._n_messages += sum(len(v) for v in index.values()) >> 1
        self._n_chunks += 1
        chunk_data = bytes(self.buf)
        compression = self._compression
        if compression == "zstd":
            compressed = self._zstd.compress(chunk_data)
        elif compression == "lz4":
            compressed = lz4_frame.compress(chunk_data)
        else:
            compressed = chunk_data
        stream = self._stream
        chunk_start = stream.tell()
        comp = compression.encode()
        header = CHUNK_REC.pack(OP_CHUNK, 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(compressed), t_start, t_end,
                                len(chunk_data), zlib.crc32(chunk_data), len(comp))
        record = b"".join((header, comp, U64.pack(len(compressed)), compressed))
        stream.write(record)
        mi_start = stream.tell()
        parts = []
        entries = []
        pos = 0
        for cid, v in index.items():
            n = len(v)
            part = MSG_INDEX.pack(OP_MESSAGE_INDEX, 6 + 8 * n, cid, 8 * n) + struct.pack(f"<{n}Q", *v)
            entries.append(_CI_ENTRY.pack(cid, mi_start + pos))
            parts.append(part)
            pos += len(part)
        stream.write(b"".join(parts))
        # the chunk's index record, as ChunkIndex.write would give it (kept as bytes, not an object)
        n_map = 10 * len(entries)
        self._chunk_indexes += b"".join((
            _CI_HEAD.pack(OP_CHUNK_INDEX, 8 * 4 + 4 + n_map + 8 + 4 + len(comp) + 16, t_start, t_end,
                          chunk_start, len(record), n_map),
            *entries, _CI_TAIL.pack(pos, len(comp)), comp, _CI_SIZES.pack(len(compressed), len(chunk_data))))
        self.buf.clear()
        index.clear()

    def finish(self) -> None:
        """Last chunk, data end, summary (as ``Writer.finish``), footer, magic."""
        self.finalize_chunk()
        stream = self._stream
        stream.write(_records.data_end(0))
        summary_start = stream.tell()
        stats = _records.statistics(
            message_count=self._n_messages, schema_count=self._n_schemas, channel_count=self._n_channels,
            attachment_count=self._n_attachments, metadata_count=self._n_metadata, chunk_count=self._n_chunks,
            message_start_time=self._t_start, message_end_time=self._t_end, channel_message_counts=self._counts)
        groups = ((OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels), (OP_STATISTICS, stats),
                  (OP_CHUNK_INDEX, self._chunk_indexes), (OP_ATTACHMENT_INDEX, self._attachment_indexes),
                  (OP_METADATA_INDEX, self._metadata_indexes))
        parts = []
        offsets = []
        pos = summary_start
        for opcode, data in groups:
            parts.append(data)
            offsets.append(_records.summary_offset(opcode, pos, len(data)))
            pos += len(data)
        summary_offset_start = pos
        parts.extend(offsets)
        summary = b"".join(parts)
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 8 + 8 + 4, 0 if not summary else summary_start,
                                     summary_offset_start), crc)
        stream.write(summary)
        stream.write(_records.footer(0 if not summary else summary_start, summary_offset_start, crc))
        stream.write(MAGIC)


def probe(writer_cls, compression: str) -> bytes:
    """The probe file written with ``writer_cls`` (see the module docstring), as bytes."""
    out = io.BytesIO()
    w = writer_cls(out, 300, compression, 3)
    w.start("smctl", "probe")
    w.add_metadata("run", {"spec": "probe", "ключ": "é"})
    w.add_attachment(0, 0, "a.dbc", "text/plain", b"VERSION \"\"\n")
    s1 = w.register_schema("S", "jsonschema", b'{"type":"object"}')
    a = w.register_channel("/a", "json", s1)
    b = w.register_channel("/b", "json", s1)
    seq = {a: 0, b: 0}
    for i in range(24):
        cid = a if i % 3 else b
        w.add_message(cid, 1000 * i - (500 if i % 7 == 3 else 0), b'{"i":%d,"pad":"%s"}' % (i, b"x" * (i % 11)),
                      seq[cid])
        seq[cid] += 1
        if i == 11:
            c = w.register_channel("/late", "json", w.register_schema("L", "jsonschema", b"{}"))
            seq[c] = 0
            w.add_metadata("mid", {"i": str(i)})
        if i == 15:
            w.add_message(c, 5, b"{}", seq[c])
            seq[c] += 1
    w.finish()
    return out.getvalue()


def lean_matches_public() -> bool:
    """The probe files of :class:`LeanWriter` and :class:`PublicWriter` are the same bytes."""
    if not _records.INTERNALS:
        return False
    try:
        for compression in ("zstd", "lz4"):  # ("": as lz4 without the compressor call)
            if compression == "zstd" and zstandard is None or compression == "lz4" and lz4_frame is None:
                continue
            if probe(LeanWriter, compression) != probe(PublicWriter, compression):
                return False
        return True
    except Exception:  # noqa: BLE001 (internals that changed shape)
        return False


#: the lean writer's output is mcap's Writer's here (decided at import)
LEAN_OK = lean_matches_public()
#: the writer a logger gets: ``ChunkWriter(stream, chunk_size, compression, zstd_level)``
ChunkWriter = LeanWriter if LEAN_OK else PublicWriter
