"""MCAP run logs: a crash-tolerant writer and a fast reader.

Log contract (shared with Foxglove / the ``mcap`` CLI):

* messages are JSON (message encoding ``"json"``) on channels whose schemas are
  JSON Schema documents (schema encoding ``"jsonschema"``);
* ``log_time`` (and ``publish_time``) is the *simulated* time in integer ns;
* metadata records map a name to ``dict[str, str]``; attachments carry files such
  as the DBC used for a run.

Writing (:class:`McapLogger`) uses a lean writer (:class:`_LeanWriter`) that
produces the same file, byte for byte, as :class:`mcap.writer.Writer` with
chunking, all indexes, repeated schemas/channels, statistics and summary offsets
(at mcap's zstd level 3; run logs use level 1, see :class:`McapLogger`):
the rare records are built with mcap's own record classes, while a message is a
single ``struct`` pack appended to the open chunk (a ``bytearray``), which is
several times cheaper than ``Writer.add_message``.  Like mcap's writer, it keeps
the open chunk in memory and emits every other record (header, finished chunk,
its message indexes, metadata, attachments, summary) with a single
``stream.write`` call each.  The stream passes every ``write`` straight to an
unbuffered ``FileIO`` (a normal ``open(path, "wb")`` would keep writes that fit in
its 8 KiB buffer in Python, so a SIGKILL could lose finished chunks and the
run-start records): two ``write(2)`` calls per chunk (chunk, message indexes),
none per message, and whatever the writer has emitted is in the kernel.  A killed
run loses at most the chunk that was still open (<= ``chunk_size`` bytes of
uncompressed records; no fsync, so this is about process death, not power loss).

Reading (:func:`open_run` / :class:`RunLog`) uses the summary section of a
complete file (chunk, metadata and attachment indexes) and otherwise scans the
file record by record from the start, stopping cleanly at the first record that
is cut off or fails validation; everything before that point is returned.
Chunks are decoded by a small ``struct``-based parser rather than mcap's
record classes, which is several times faster than the bare mcap reader.
"""

from __future__ import annotations

import io
import json
import os
import pathlib
import struct
import zlib
from json.decoder import JSONDecoder
from json.encoder import JSONEncoder
from typing import Any, Dict, Iterable, Iterator, List, Optional, Tuple, Union

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType

from smctl.runlog.contract import MESSAGE_ENCODING, RUN_FILE_NAME, SCHEMA_ENCODING

try:  # pragma: no cover - both are dependencies of mcap's compressed chunks
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:  # pragma: no cover
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

__all__ = ["McapLogger", "RunLog", "RunLogError", "open_run", "RUN_FILE_NAME"]

MAGIC = b"\x89MCAP0\r\n"

# opcodes (mcap.opcode.Opcode values, as plain ints for the hot loops)
_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_MESSAGE_INDEX = 0x07
_OP_ATTACHMENT = 0x09
_OP_METADATA = 0x0C
_OP_DATA_END = 0x0F

_REC = struct.Struct("<BQ")  # opcode, record length
_MSG = struct.Struct("<BQHIQ")  # opcode, length, channel id, sequence, log_time
_MSG_REC = struct.Struct("<BQHIQQ")  # the same + publish_time: a message record's header
_MSG_INDEX = struct.Struct("<BQHI")  # opcode, length, channel id, records length
_CHUNK_REC = struct.Struct("<BQQQQII")  # opcode, length, start, end, uncompressed size, crc, len(compression)
_MSG_DATA = 9 + 2 + 4 + 8 + 8  # payload offset inside a message record
_CHUNK_HDR = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, len(compression)
_U64 = struct.Struct("<Q")
_FOOTER_LEN = 9 + 8 + 8 + 4
_T_MAX = 1 << 64  # log times are uint64; exclusive upper bound of "no limit"
_U64_MAX = _T_MAX - 1


# --------------------------------------------------------------------------- writer


def _json_default(obj: Any) -> Any:
    """Fallback for the JSON encoder: numpy scalars/arrays become Python values."""
    tolist = getattr(obj, "tolist", None)
    if tolist is not None:
        return tolist()
    raise TypeError(f"Object of type {obj.__class__.__name__} is not JSON serializable")


def _make_json_encoder():
    """Return ``f(obj) -> str`` producing ``json.dumps(obj, separators=(",", ":"))``.

    ``json.dumps`` with non-default arguments builds a new ``JSONEncoder`` per call
    and ``JSONEncoder.encode`` builds a new C encoder per call; together that is
    about half the cost of encoding a small message.  We build the C encoder once
    (no circular-reference bookkeeping: a self-referencing message raises
    ``RecursionError`` instead of ``ValueError``) and check that it reproduces
    ``json.dumps`` exactly, otherwise we fall back to a cached ``JSONEncoder``.
    """
    py_encode = JSONEncoder(separators=(",", ":"), default=_json_default).encode
    try:
        from json.encoder import c_make_encoder, encode_basestring_ascii

        if c_make_encoder is None or encode_basestring_ascii is None:
            raise ImportError
        c_enc = c_make_encoder(
            None, _json_default, encode_basestring_ascii, None, ":", ",", False, False, True
        )
        join = "".join

        def fast_encode(obj: Any) -> str:
            return join(c_enc(obj, 0))

        probe = {"a": [1, 2.5, -3e-9, None, True, "é\n\"x"], "b": {"c": float("nan")}, "d": []}
        if fast_encode(probe) != json.dumps(probe, separators=(",", ":")):
            raise ValueError("C encoder output differs from json.dumps")
        return fast_encode
    except Exception:  # pragma: no cover - exotic interpreters
        return py_encode


_encode_json = _make_json_encoder()

try:  # a faster encoder for the run's hot topics (optional: without it, the one above)
    from orjson import dumps as _orjson_dumps
except ImportError:  # pragma: no cover

    def _orjson_dumps(obj):
        raise TypeError("orjson is not installed")


def encode_json_fast(obj: Any) -> bytes:
    """Compact JSON of ``obj`` as bytes, with the same values as :data:`_encode_json` gives.

    orjson where it applies, otherwise the encoder above. orjson writes every float as its
    shortest round-trip form (the digits of ``repr``, possibly positioned differently: ``1e-7``
    for ``1e-07``), so a reader gets back the same float; but it writes NaN and infinities as
    ``null``, so any output containing ``null`` (a None, a non-finite float, or the text in a
    string) is made again by the standard encoder, which writes ``NaN``/``Infinity`` as
    before. Anything orjson rejects (non-str keys, ints beyond 64 bits, numpy scalars) goes
    to the standard encoder too. Not byte-identical to ``json.dumps`` (floats, non-ASCII
    text), value-identical.
    """
    try:
        out = _orjson_dumps(obj)
    except TypeError:
        pass
    else:
        if b"null" not in out:
            return out
    return _encode_json(obj).encode()

try:
    from json.scanner import c_make_scanner as _make_scanner
except ImportError:  # pragma: no cover
    _make_scanner = None
if _make_scanner is None:  # pragma: no cover
    from json.scanner import py_make_scanner as _make_scanner
_scan_json = _make_scanner(JSONDecoder())  # (text, index) -> (object, end index)


def _check_time(t) -> int:
    """Slow path of the log-time check: integer-like, 0 <= t < 2**64."""
    import operator

    try:
        t = operator.index(t)
    except TypeError:
        raise TypeError(
            f"log_time_ns must be an integer number of nanoseconds, got {type(t).__name__} {t!r}"
        ) from None
    if not 0 <= t <= _U64_MAX:
        raise ValueError(f"log_time_ns must be in [0, 2**64), got {t}")
    return t


class _FlushThroughFile:
    """Write-only stream for :class:`mcap.writer.Writer`: every write reaches the OS.

    The writer only writes at record boundaries (never per message, the open chunk
    lives in memory), so writing through costs a few syscalls per chunk.  It is
    deliberately *not* an ``io.RawIOBase``: the writer would wrap one in a
    ``BufferedWriter`` again.  ``tell`` is answered from a counter (no lseek).
    """

    __slots__ = ("_raw", "_pos")

    def __init__(self, path: Union[str, os.PathLike]):
        self._raw = open(path, "wb", buffering=0)
        self._pos = 0

    def write(self, data) -> int:
        n = len(data)
        if n:
            view = memoryview(data)
            done = self._raw.write(view)
            while done < n:  # short writes: disk full, signals
                done += self._raw.write(view[done:])
            self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:  # nothing is buffered here
        pass

    def close(self) -> None:
        self._raw.close()

    @property
    def closed(self) -> bool:
        return self._raw.closed


_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
    "": CompressionType.NONE,
}


class _LeanWriter:
    """The subset of :class:`mcap.writer.Writer` a run log uses, with a fast message path.

    Same records, same order, same bytes as ``Writer(stream, chunk_size, compression,
    index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True, use_chunking=True,
    use_statistics=True, use_summary_offsets=True)`` (CRCs of chunks and summary on, data
    section CRC off): every record except the messages and their message indexes is built
    with mcap's own record classes; a message is one ``struct`` pack appended to the open
    chunk (a ``bytearray``), its index entry two ints appended to a list.  Like ``Writer``,
    the open chunk is closed once its records exceed ``chunk_size`` bytes, and a closed chunk
    goes to the stream as two writes (chunk record, then its message indexes).
    """

    def __init__(self, stream, chunk_size: int, compression: CompressionType, zstd_level: int = 3):
        self._stream = stream
        self._zstd_level = zstd_level
        self._rb = RecordBuilder()
        self._chunk_size = chunk_size
        self._compression = compression
        self._schemas: Dict[int, Schema] = {}
        self._channels: Dict[int, Channel] = {}
        self._chunk_indexes: List[ChunkIndex] = []
        self._attachment_indexes: List[AttachmentIndex] = []
        self._metadata_indexes: List[MetadataIndex] = []
        self._counts: Dict[int, int] = {}  # channel id -> messages, in first-message order
        self._t_start = 0
        self._t_end = 0
        self._n_messages = 0
        self._n_chunks = 0
        self._n_attachments = 0
        self._n_metadata = 0
        # the open chunk: its records, and channel id -> [t, offset, t, offset, ...] of its
        # messages (in first-message order); both objects live as long as the writer (emptied
        # in place when a chunk is written), so hot loops may hold on to them
        self.buf = bytearray()
        self.chunk_index: Dict[int, list] = {}
        self._zstd = None
        if compression == CompressionType.LZ4 and lz4_frame is None:  # pragma: no cover
            raise UnsupportedCompressionError("lz4")
        if compression == CompressionType.ZSTD and zstandard is None:  # pragma: no cover
            raise UnsupportedCompressionError("zstandard")
        if compression == CompressionType.ZSTD:  # a bad level fails here, not at the first chunk
            self._zstd = zstandard.ZstdCompressor(level=zstd_level)

    def _flush(self) -> None:
        self._stream.write(self._rb.end())

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC)
        Header(profile, library).write(self._rb)
        self._flush()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._schemas[schema_id] = schema
        self._add_chunk_record(schema)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(id=channel_id, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={})
        self._channels[channel_id] = channel
        self._add_chunk_record(channel)
        return channel_id

    def _add_chunk_record(self, record) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self.buf += rb.end()
        if len(self.buf) > self._chunk_size:
            self.finalize_chunk()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        self._flush()
        offset = self._stream.tell()
        self._n_metadata += 1
        Metadata(name=name, metadata=data).write(self._rb)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._rb.count, name=name))
        self._flush()

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        self._flush()
        offset = self._stream.tell()
        self._n_attachments += 1
        att = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        att.write(self._rb)
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=self._rb.count, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))
        self._flush()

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
        if self._compression == CompressionType.LZ4:
            compression = "lz4"
            compressed = lz4_frame.compress(chunk_data)
        elif self._compression == CompressionType.ZSTD:
            compression = "zstd"
            # what zstandard.compress(chunk_data) (mcap's writer, level 3) does, without a new context
            # each time, at the logger's level
            if self._zstd is None:
                self._zstd = zstandard.ZstdCompressor(level=self._zstd_level)
            compressed = self._zstd.compress(chunk_data)
        else:
            compression = ""
            compressed = chunk_data
        self._flush()
        stream = self._stream
        chunk_start = stream.tell()
        comp = compression.encode()
        header = _CHUNK_REC.pack(_OP_CHUNK, 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(compressed), t_start, t_end,
                                 len(chunk_data), zlib.crc32(chunk_data), len(comp))
        record = b"".join((header, comp, _U64.pack(len(compressed)), compressed))
        stream.write(record)
        mi_start = stream.tell()
        offsets = {}
        parts = []
        pos = 0
        for cid, v in index.items():
            offsets[cid] = mi_start + pos
            n = len(v)
            part = _MSG_INDEX.pack(_OP_MESSAGE_INDEX, 6 + 8 * n, cid, 8 * n) + struct.pack(f"<{n}Q", *v)
            parts.append(part)
            pos += len(part)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t_start, message_end_time=t_end, chunk_start_offset=chunk_start,
            chunk_length=len(record), message_index_offsets=offsets, message_index_length=pos,
            compression=compression, compressed_size=len(compressed), uncompressed_size=len(chunk_data)))
        stream.write(b"".join(parts))
        self.buf.clear()
        index.clear()

    def finish(self) -> None:
        """Last chunk, data end, summary (as ``Writer.finish``), footer, magic."""
        self.finalize_chunk()
        rb = self._rb
        DataEnd(0).write(rb)
        self._flush()
        stream = self._stream
        summary_start = stream.tell()
        sb = RecordBuilder()
        offsets = []

        def group(opcode, records):
            g0 = sb.count
            for r in records:
                r.write(sb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0,
                                         group_length=sb.count - g0))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        stats = Statistics(
            attachment_count=self._n_attachments, channel_count=len(self._channels),
            channel_message_counts=self._counts, chunk_count=self._n_chunks, message_count=self._n_messages,
            metadata_count=self._n_metadata, message_start_time=self._t_start, message_end_time=self._t_end,
            schema_count=len(self._schemas))
        group(Opcode.STATISTICS, (stats,))
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + sb.count
        for o in offsets:
            o.write(sb)
        summary = sb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4,
                                     0 if not summary else summary_start, summary_offset_start), crc)
        stream.write(summary)
        Footer(summary_start=0 if not summary else summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(rb)
        self._flush()
        stream.write(MAGIC)


class McapLogger:
    """Write a run log; see the module docstring for the durability guarantee.

    ``chunk_size`` is the uncompressed size after which the open chunk is closed,
    compressed and written (mcap closes it at the first message that makes it
    exceed ``chunk_size``).  ``compression`` is ``"zstd"``, ``"lz4"`` or ``"none"``.
    ``zstd_level`` 1 (the default) compresses run logs 1-3 % less than mcap's level 3 in
    20-30 % less time (measured on the experiments' chunks); at level 3 the file is byte
    for byte mcap's ``Writer``'s.
    """

    def __init__(
        self,
        path,
        chunk_size: int = 64 * 1024,
        compression: str = "zstd",
        profile: str = "smctl",
        zstd_level: int = 1,
    ):
        if compression not in _COMPRESSION:
            raise ValueError(
                f"unknown compression {compression!r}; use one of 'zstd', 'lz4', 'none'"
            )
        if int(chunk_size) <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size!r}")
        self.path = pathlib.Path(path)
        self._stream = _FlushThroughFile(self.path)
        try:
            self._writer = _LeanWriter(self._stream, int(chunk_size), _COMPRESSION[compression], int(zstd_level))
            self._writer.start(profile=profile, library=f"smctl.mcaplog; {LIBRARY_IDENTIFIER}")
        except BaseException:
            self._stream.close()
            raise
        self._closed = False
        self._chunk_size = int(chunk_size)
        self._schemas: Dict[str, Tuple[int, dict]] = {}  # name -> (id, schema)
        self._channels: Dict[str, Tuple[int, str]] = {}  # topic -> (id, schema name)
        self._seq: Dict[int, List[int]] = {}  # channel id -> [next sequence number]; emptied on close()

    # -- registration -----------------------------------------------------------------

    def channel(self, topic: str, schema_name: str, json_schema: dict) -> int:
        """Register ``topic`` with a JSON schema; returns the channel id.

        Schemas are shared by name; registering a name again with a different schema
        raises ``ValueError``.  Registering an existing topic with the same schema name
        returns the existing channel id.
        """
        self._check_open()
        if not isinstance(topic, str) or not topic:
            raise ValueError(f"topic must be a non-empty string, got {topic!r}")
        if not isinstance(schema_name, str) or not schema_name:
            raise ValueError(f"schema_name must be a non-empty string, got {schema_name!r}")
        if not isinstance(json_schema, dict):
            raise TypeError(f"json_schema must be a dict, got {type(json_schema).__name__}")
        known = self._schemas.get(schema_name)
        if known is None:
            data = json.dumps(json_schema, separators=(",", ":")).encode()
            schema_id = self._writer.register_schema(schema_name, SCHEMA_ENCODING, data)
            self._schemas[schema_name] = (schema_id, json.loads(data))
        else:
            schema_id, registered = known
            if registered != json_schema:
                raise ValueError(
                    f"schema {schema_name!r} is already registered with a different definition"
                )
        existing = self._channels.get(topic)
        if existing is not None:
            channel_id, existing_schema = existing
            if existing_schema != schema_name:
                raise ValueError(
                    f"topic {topic!r} is already registered with schema {existing_schema!r}"
                )
            return channel_id
        channel_id = self._writer.register_channel(topic, MESSAGE_ENCODING, schema_id)
        self._channels[topic] = (channel_id, schema_name)
        self._seq[channel_id] = [0]
        return channel_id

    # -- hot path ---------------------------------------------------------------------

    # Arguments are validated before anything is appended to the open chunk, so a bad
    # time (float, negative) or payload never leaves a half-written record behind.

    def log(self, channel_id: int, log_time_ns: int, msg: dict) -> None:
        """Log ``msg`` (compact JSON) at simulated time ``log_time_ns``."""
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns <= _U64_MAX:
            log_time_ns = _check_time(log_time_ns)
        self.log_bytes(channel_id, log_time_ns, _encode_json(msg).encode())

    def log_bytes(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        """Log an already JSON-encoded payload (bytes-like)."""
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns <= _U64_MAX:
            log_time_ns = _check_time(log_time_ns)
        if payload.__class__ is not bytes:
            payload = bytes(payload)  # TypeError for str
        try:
            seq = self._seq[channel_id]
        except KeyError:
            raise self._bad_channel(channel_id) from None
        w = self._writer
        buf = w.buf
        n = seq[0]
        header = _MSG_REC.pack(_OP_MESSAGE, 22 + len(payload), channel_id, n & 0xFFFFFFFF, log_time_ns, log_time_ns)
        index = w.chunk_index.get(channel_id)
        if index is None:
            index = w.chunk_index[channel_id] = []
        index += (log_time_ns, len(buf))
        seq[0] = n + 1
        buf += header
        buf += payload
        if len(buf) > self._chunk_size:
            w.finalize_chunk()

    def writer_for(self, channel_id: int):
        """``f(log_time_ns, payload)``: :meth:`log_bytes` bound to one channel, for hot loops.

        The caller promises ``log_time_ns`` is an int in [0, 2**64) and ``payload`` is
        ``bytes`` (JSON); the channel is checked here, once.  After :meth:`close` the
        function raises ``ValueError``.
        """
        try:
            seq = self._seq[channel_id]
        except KeyError:
            raise self._bad_channel(channel_id) from None
        w = self._writer
        pack = _MSG_REC.pack
        limit = self._chunk_size
        buf = w.buf
        chunk_index = w.chunk_index
        get = chunk_index.get
        finalize = w.finalize_chunk
        extend = buf.extend

        def write(log_time_ns: int, payload: bytes, _cid=channel_id, _op=_OP_MESSAGE) -> None:
            if self._closed:
                self._check_open()
            n = seq[0]
            header = pack(_op, 22 + len(payload), _cid, n & 0xFFFFFFFF, log_time_ns, log_time_ns)  # may raise
            index = get(_cid)
            if index is None:
                index = chunk_index[_cid] = []
            index += (log_time_ns, len(buf))
            seq[0] = n + 1
            extend(header)
            extend(payload)
            if len(buf) > limit:
                finalize()

        return write

    def pair_writer(self, channel_a: int, channel_b: int):
        """``f(log_time_ns, payload_a, payload_b)``: two messages at one time on two channels,
        exactly ``writer_for(channel_a)(t, payload_a)`` then ``writer_for(channel_b)(t, payload_b)``.
        Same promises as :meth:`writer_for`."""
        wa = self.writer_for(channel_a)
        wb = self.writer_for(channel_b)

        def write(log_time_ns: int, payload_a: bytes, payload_b: bytes) -> None:
            wa(log_time_ns, payload_a)
            wb(log_time_ns, payload_b)

        return write

    def records_writer(self, layout):
        """``f(log_time_ns, values)``: one JSON object per ``(channel_id, keys)`` of ``layout``, in
        that order, all at one time; ``values`` holds the values of all their keys one after the
        other (each object is ``dict(zip(keys, its values))``, encoded as :func:`encode_json_fast`
        does). Same promises as :meth:`writer_for`."""
        parts = tuple((self.writer_for(channel_id), tuple(keys)) for channel_id, keys in layout)
        dumps = _orjson_dumps

        def write(log_time_ns: int, values) -> None:
            it = iter(values)
            for w, keys in parts:
                m = dict(zip(keys, it))  # (zip stops at the end of keys: it takes len(keys) values)
                try:  # encode_json_fast, inlined
                    out = dumps(m)
                    if b"null" in out:
                        out = _encode_json(m).encode()
                except TypeError:
                    out = _encode_json(m).encode()
                w(log_time_ns, out)

        return write

    def bind(self, factory, args, methods, results=()):
        """The methods named ``methods``, then those named ``results``, of ``factory(self, *args)``,
        an object that writes to this log. (The logger of :mod:`smctl.runlog.writer_process` builds it in its
        writer process instead: there ``methods`` are queued and return nothing, ``results`` wait
        for their return value.)"""
        obj = factory(self, *args)
        return tuple(getattr(obj, name) for name in tuple(methods) + tuple(results))

    # -- metadata / attachments -------------------------------------------------------

    def metadata(self, name: str, data: Dict[str, str]) -> None:
        """Write a metadata record now (it is in the file immediately)."""
        self._check_open()
        if not isinstance(name, str):
            raise TypeError(f"metadata name must be a string, got {type(name).__name__}")
        bad = [(k, v) for k, v in data.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise TypeError(
                f"metadata {name!r}: keys and values must be strings, got {bad[0]!r}"
            )
        self._writer.add_metadata(name, dict(data))

    def attachment(self, name: str, media_type: str, data: bytes, log_time_ns: int = 0) -> None:
        """Write an attachment record now (create_time is 0: "not available")."""
        self._check_open()
        if not isinstance(name, str) or not isinstance(media_type, str):
            raise TypeError("attachment name and media_type must be strings")
        self._writer.add_attachment(
            create_time=0,
            log_time=_check_time(log_time_ns),
            name=name,
            media_type=media_type,
            data=bytes(data),
        )

    # -- lifecycle --------------------------------------------------------------------

    def close(self) -> None:
        """Write the last chunk, the summary and the footer; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._seq = {}  # log()/log_bytes() now raise "closed"
        try:
            self._writer.finish()
        finally:
            self._stream.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> "McapLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"McapLogger for {self.path} is closed")

    def _bad_channel(self, channel_id) -> Exception:
        if self._closed:
            return ValueError(f"McapLogger for {self.path} is closed")
        return ValueError(f"unknown channel id {channel_id!r} (register it with channel())")


# --------------------------------------------------------------------------- reader


class RunLogError(Exception):
    """A run log cannot be opened or read (message names the file and the problem)."""


class _Block:
    """A run of message records: a chunk record, or loose (unchunked) messages."""

    __slots__ = ("offset", "length", "start", "end", "channels", "chunk")

    def __init__(self, offset, length, start, end, channels, chunk):
        self.offset = offset  # file offset of the (first) record
        self.length = length  # bytes from offset
        self.start = start  # min log time
        self.end = end  # max log time
        self.channels = channels  # frozenset of channel ids, or None if unknown
        self.chunk = chunk  # True: one chunk record; False: loose records


class _Cut(Exception):
    """Internal: the data stops being readable at ``offset``."""

    def __init__(self, offset: int, reason: str):
        super().__init__(reason)
        self.offset = offset
        self.reason = reason


def _read_exact(f, n: int) -> bytes:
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


def _decompress(compression: str, data, size: int) -> bytes:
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


def _chunk_records(rec: bytes, where: str) -> bytes:
    """Decompressed, CRC-checked record area of a complete chunk record ``rec``."""
    try:
        opcode, length = _REC.unpack_from(rec, 0)
        if opcode != _OP_CHUNK or length + 9 != len(rec):
            raise ValueError("not a complete chunk record")
        _start, _end, usize, ucrc, clen = _CHUNK_HDR.unpack_from(rec, 9)
        p = 9 + _CHUNK_HDR.size
        compression = rec[p : p + clen].decode()
        p += clen
        (dlen,) = _U64.unpack_from(rec, p)
        p += 8
        if p + dlen > len(rec):
            raise ValueError("chunk data runs past the record")
        data = _decompress(compression, memoryview(rec)[p : p + dlen], usize)
    except RunLogError as exc:
        raise RunLogError(f"{where}: {exc}") from None
    except Exception as exc:
        raise ValueError(f"{where}: undecodable chunk ({exc})") from None
    if len(data) != usize:
        raise ValueError(f"{where}: chunk decompressed to {len(data)} bytes, expected {usize}")
    if ucrc and zlib.crc32(data) != ucrc:
        raise ValueError(f"{where}: chunk CRC mismatch")
    return data


def _parse_records(data: bytes, topic_of: Dict[int, str], t0: int, t1: int):
    """Messages in a record area: (list of (topic, log_time, payload), in_order).

    Only channels in ``topic_of`` and log times in ``[t0, t1)`` are kept.
    """
    out: List[Tuple[str, int, bytes]] = []
    append = out.append
    unpack = _MSG.unpack_from
    get = topic_of.get
    pos = 0
    n = len(data)
    prev = -1
    ordered = True
    while pos < n:
        try:
            op, ln, cid, _seq, lt = unpack(data, pos)
        except struct.error:  # a record shorter than a message header
            op, ln = _REC.unpack_from(data, pos)
            pos += 9 + ln
            continue
        end = pos + 9 + ln
        if op == _OP_MESSAGE:
            topic = get(cid)
            if topic is not None and t0 <= lt < t1:
                append((topic, lt, data[pos + _MSG_DATA : end]))
                if lt < prev:
                    ordered = False
                prev = lt
        pos = end
    return out, ordered


def _parse_record(cls, body: bytes):
    return cls.read(ReadDataStream(io.BytesIO(body)))


class RunLog:
    """A run log opened with :func:`open_run`.

    Attributes: ``path`` (the .mcap file), ``truncated`` (the file ends before a
    valid footer, or a record is cut off / fails validation), ``truncated_at``
    (byte offset where reading stopped, i.e. the end of the last valid record, or
    ``None``) and ``truncation_reason`` (human-readable, or ``None``).
    """

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.truncated = False
        self.truncated_at: Optional[int] = None
        self.truncation_reason: Optional[str] = None
        self.indexed = False  # True if the summary section was used
        self._schemas: Dict[int, str] = {}  # schema id -> name
        self._channels: Dict[int, Tuple[str, int]] = {}  # channel id -> (topic, schema id)
        self._blocks: List[_Block] = []
        self._metadata_offsets: List[int] = []
        self._attachment_offsets: List[int] = []
        try:
            with open(self.path, "rb") as f:
                size = os.fstat(f.fileno()).st_size
                head = f.read(8)
                if head != MAGIC[: len(head)]:
                    raise RunLogError(
                        f"{self.path}: not an MCAP file (starts with {head!r}, "
                        f"expected the MCAP magic {MAGIC!r})"
                    )
                if not self._load_indexed(f, size):
                    self._load_scan(f, size)
        except FileNotFoundError:
            raise RunLogError(f"{self.path}: no such run log") from None
        except IsADirectoryError:
            raise RunLogError(f"{self.path}: is a directory, not an MCAP file") from None
        except OSError as exc:
            raise RunLogError(f"{self.path}: cannot read run log: {exc}") from None

    def __repr__(self) -> str:
        state = f"truncated at {self.truncated_at}" if self.truncated else "complete"
        return f"RunLog({str(self.path)!r}, {state})"

    # -- loading ----------------------------------------------------------------------

    def _load_indexed(self, f, size: int) -> bool:
        """Use the summary of a complete file; False if there is none usable."""
        if size < 8 + _FOOTER_LEN + 8:
            return False
        f.seek(size - 8 - _FOOTER_LEN)
        tail = f.read(_FOOTER_LEN + 8)
        if tail[-8:] != MAGIC:
            return False
        opcode, length = _REC.unpack_from(tail, 0)
        summary_start = _U64.unpack_from(tail, 9)[0]
        if opcode != _OP_FOOTER or length != 20 or not 8 < summary_start < size - 8 - _FOOTER_LEN:
            return False
        try:
            f.seek(0)
            summary = SeekingReader(f).get_summary()
        except Exception:
            return False
        stats = summary.statistics if summary is not None else None
        if stats is None:
            return False
        if (
            stats.chunk_count != len(summary.chunk_indexes)
            or stats.metadata_count != len(summary.metadata_indexes)
            or stats.attachment_count != len(summary.attachment_indexes)
            or stats.channel_count != len(summary.channels)
            or (stats.message_count and not summary.chunk_indexes)  # unchunked messages
        ):
            return False
        channels = {cid: (ch.topic, ch.schema_id) for cid, ch in summary.channels.items()}
        blocks = []
        for ci in summary.chunk_indexes:
            ids = frozenset(ci.message_index_offsets) or None
            if ids is not None and not ids <= channels.keys():
                return False
            blocks.append(
                _Block(
                    ci.chunk_start_offset,
                    ci.chunk_length,
                    ci.message_start_time,
                    ci.message_end_time,
                    ids,
                    True,
                )
            )
        self._schemas = {sid: s.name for sid, s in summary.schemas.items()}
        self._channels = channels
        self._blocks = blocks
        self._metadata_offsets = [m.offset for m in summary.metadata_indexes]
        self._attachment_offsets = [a.offset for a in summary.attachment_indexes]
        self.indexed = True
        return True

    def _load_scan(self, f, size: int) -> None:
        """Walk the records from the start; stop at the first incomplete/invalid one."""
        try:
            if size < 8:
                raise _Cut(0, "file ends inside the leading magic")
            self._scan_records(f, size)
        except _Cut as cut:
            self.truncated = True
            self.truncated_at = cut.offset
            self.truncation_reason = cut.reason

    def _scan_records(self, f, size: int) -> None:
        self._loose = None  # [offset, end, tmin, tmax, channel ids] of a run of loose messages
        try:
            self._scan_records_inner(f, size)
        finally:  # loose messages before a cut are kept too
            self._flush_loose(self._loose)
            self._loose = None

    def _scan_records_inner(self, f, size: int) -> None:
        pos = 8
        f.seek(pos)
        first = True
        while True:
            hdr = f.read(9)
            if len(hdr) < 9:
                raise _Cut(pos, "file ends before the footer" if not hdr else "record header cut off")
            opcode, length = _REC.unpack(hdr)
            end = pos + 9 + length
            if end > size:
                raise _Cut(pos, f"record (opcode 0x{opcode:02x}) at offset {pos} is cut off")
            if first:
                if opcode != _OP_HEADER:
                    raise RunLogError(
                        f"{self.path}: not a valid MCAP file: first record has opcode "
                        f"0x{opcode:02x}, expected a Header"
                    )
                first = False
            if opcode == _OP_MESSAGE:
                body = _read_exact(f, length)
                if length < 22:
                    raise _Cut(pos, f"message record at offset {pos} is too short")
                cid, _seq, lt = struct.unpack_from("<HIQ", body, 0)
                if self._loose is not None and self._loose[1] == pos:
                    self._loose[1] = end
                    self._loose[2] = min(self._loose[2], lt)
                    self._loose[3] = max(self._loose[3], lt)
                    self._loose[4].add(cid)
                else:
                    self._flush_loose(self._loose)
                    self._loose = [pos, end, lt, lt, {cid}]
            elif opcode == _OP_CHUNK:
                rec = hdr + _read_exact(f, length)
                try:
                    data = _chunk_records(rec, f"chunk at offset {pos}")
                    ids, tmin, tmax = self._scan_chunk(data)
                except RunLogError:
                    raise
                except Exception as exc:  # undecodable / CRC mismatch / bad inner record
                    raise _Cut(pos, f"invalid chunk at offset {pos}: {exc}") from None
                if ids:
                    self._blocks.append(_Block(pos, 9 + length, tmin, tmax, frozenset(ids), True))
            elif opcode in (_OP_SCHEMA, _OP_CHANNEL, _OP_METADATA, _OP_ATTACHMENT):
                body = _read_exact(f, length)
                try:
                    if opcode == _OP_SCHEMA:
                        s = _parse_record(Schema, body)
                        self._schemas[s.id] = s.name
                    elif opcode == _OP_CHANNEL:
                        c = _parse_record(Channel, body)
                        self._channels[c.id] = (c.topic, c.schema_id)
                    elif opcode == _OP_METADATA:
                        _parse_record(Metadata, body)
                        self._metadata_offsets.append(pos)
                    else:
                        _parse_record(Attachment, body)
                        self._attachment_offsets.append(pos)
                except Exception as exc:
                    raise _Cut(pos, f"invalid record (opcode 0x{opcode:02x}) at {pos}: {exc}") from None
            elif opcode == _OP_FOOTER:
                self._flush_loose(self._loose)
                self._loose = None
                f.seek(end)
                if _read_exact(f, 8) != MAGIC:
                    raise _Cut(end, "file ends inside the trailing magic")
                return
            else:  # header, indexes, statistics, data end, summary offsets, unknown
                f.seek(end)
            if opcode != _OP_MESSAGE and self._loose is not None:
                self._flush_loose(self._loose)
                self._loose = None
            pos = end

    def _flush_loose(self, loose) -> None:
        if loose is not None:
            off, end, tmin, tmax, ids = loose
            self._blocks.append(_Block(off, end - off, tmin, tmax, frozenset(ids), False))

    def _scan_chunk(self, data: bytes):
        """Register schemas/channels in a chunk; return (channel ids, min time, max time)."""
        ids = set()
        tmin = _T_MAX
        tmax = -1
        pos = 0
        n = len(data)
        unpack = _REC.unpack_from
        while pos < n:
            if pos + 9 > n:
                raise ValueError("record header cut off inside chunk")
            op, ln = unpack(data, pos)
            end = pos + 9 + ln
            if end > n:
                raise ValueError("record runs past the end of its chunk")
            if op == _OP_MESSAGE:
                if ln < 22:
                    raise ValueError("message record too short inside chunk")
                cid, _seq, lt = struct.unpack_from("<HIQ", data, pos + 9)
                ids.add(cid)
                if lt < tmin:
                    tmin = lt
                if lt > tmax:
                    tmax = lt
            elif op == _OP_SCHEMA:
                s = _parse_record(Schema, data[pos + 9 : end])
                self._schemas[s.id] = s.name
            elif op == _OP_CHANNEL:
                c = _parse_record(Channel, data[pos + 9 : end])
                self._channels[c.id] = (c.topic, c.schema_id)
            pos = end
        return ids, tmin, tmax

    # -- queries ----------------------------------------------------------------------

    def topics(self) -> Dict[str, str]:
        """Topic -> schema name ("" for a channel without schema)."""
        return {
            topic: self._schemas.get(schema_id, "")
            for topic, schema_id in self._channels.values()
        }

    def _records_at(self, offsets: List[int], opcode: int, cls):
        out = []
        if not offsets:
            return out
        with open(self.path, "rb") as f:
            for off in offsets:
                f.seek(off)
                hdr = _read_exact(f, 9)
                try:
                    op, length = _REC.unpack(hdr)
                    if op != opcode:
                        raise ValueError(f"expected opcode 0x{opcode:02x}, found 0x{op:02x}")
                    body = _read_exact(f, length)
                    if len(body) != length:
                        raise ValueError("record is cut off")
                    out.append(_parse_record(cls, body))
                except Exception as exc:
                    raise RunLogError(
                        f"{self.path}: bad {cls.__name__.lower()} record at offset {off}: {exc}"
                    ) from None
        return out

    def metadata(self) -> Dict[str, Dict[str, str]]:
        """Metadata records, name -> dict (a later record with the same name wins)."""
        return {
            m.name: dict(m.metadata)
            for m in self._records_at(self._metadata_offsets, _OP_METADATA, Metadata)
        }

    def attachments(self) -> Dict[str, bytes]:
        """Attachments, name -> data (a later attachment with the same name wins)."""
        return {
            a.name: bytes(a.data)
            for a in self._records_at(self._attachment_offsets, _OP_ATTACHMENT, Attachment)
        }

    def _select(self, topics, start_ns, end_ns):
        """Iterator of message lists for the query (see :meth:`raw_messages`)."""
        if isinstance(topics, str):
            topics = (topics,)
        wanted = None if topics is None else set(topics)
        topic_of = {
            cid: topic
            for cid, (topic, _sid) in self._channels.items()
            if wanted is None or topic in wanted
        }
        t0 = 0 if start_ns is None else max(0, int(start_ns))
        t1 = _T_MAX if end_ns is None else int(end_ns)
        if not topic_of or t0 >= t1:
            return iter(())
        ids = frozenset(topic_of)
        blocks = [
            b
            for b in self._blocks
            if b.end >= t0 and b.start < t1 and (b.channels is None or not b.channels.isdisjoint(ids))
        ]
        return self._iter_groups(blocks, topic_of, t0, t1)

    def raw_messages(
        self,
        topics: Union[str, Iterable[str], None] = None,
        start_ns: Optional[int] = None,
        end_ns: Optional[int] = None,
    ) -> Iterator[Tuple[str, int, bytes]]:
        """Yield ``(topic, log_time_ns, payload bytes)`` with ``start_ns <= t < end_ns``.

        ``topics`` is a topic, an iterable of topics or None (all).  Messages come in
        log-time order; messages with equal log time keep the file's record order
        (for a run logged in simulated-time order this is exactly the file's record
        order, and nothing is buffered beyond one chunk).
        """
        for msgs in self._select(topics, start_ns, end_ns):
            yield from msgs

    def messages(
        self,
        topics: Union[str, Iterable[str], None] = None,
        start_ns: Optional[int] = None,
        end_ns: Optional[int] = None,
    ) -> Iterator[Tuple[str, int, Any]]:
        """Like :meth:`raw_messages`, with each payload decoded as by ``json.loads``."""
        # json.loads(bytes) = detect encoding + decode + whitespace regexes + scanner;
        # calling the C scanner on the UTF-8 text directly halves the decode cost.  Any
        # payload it does not take verbatim goes through json.loads (same result/error).
        scan = _scan_json
        loads = json.loads
        for msgs in self._select(topics, start_ns, end_ns):
            for topic, t, payload in msgs:
                try:
                    text = payload.decode()
                    obj, end = scan(text, 0)
                    if end != len(text):
                        obj = loads(payload)
                except (StopIteration, ValueError):
                    obj = loads(payload)
                yield topic, t, obj

    def _iter_groups(self, blocks: List[_Block], topic_of, t0: int, t1: int):
        """Yield lists of messages, group by group, in log-time order.

        Blocks whose time ranges overlap are grouped (sweep in start-time order); a
        group of one block is yielded as is (sorted if needed), larger groups are
        merged with a stable sort over their messages concatenated in file order.
        """
        blocks = sorted(blocks, key=lambda b: (b.start, b.offset))
        groups: List[List[_Block]] = []
        g_end = -1
        g_max_off = -1
        for b in blocks:
            if groups and (b.start < g_end or (b.start == g_end and b.offset < g_max_off)):
                groups[-1].append(b)
                g_end = max(g_end, b.end)
                g_max_off = max(g_max_off, b.offset)
            else:
                groups.append([b])
                g_end = b.end
                g_max_off = b.offset
        try:
            f = open(self.path, "rb")
        except OSError as exc:
            raise RunLogError(f"{self.path}: cannot read run log: {exc}") from None
        with f:
            for group in groups:
                if len(group) == 1:
                    msgs, ordered = self._load_block(f, group[0], topic_of, t0, t1)
                    if not ordered:
                        msgs.sort(key=_log_time)
                else:
                    msgs = []
                    for b in sorted(group, key=lambda b: b.offset):
                        msgs.extend(self._load_block(f, b, topic_of, t0, t1)[0])
                    msgs.sort(key=_log_time)
                yield msgs

    def _load_block(self, f, b: _Block, topic_of, t0, t1):
        f.seek(b.offset)
        rec = _read_exact(f, b.length)
        if len(rec) != b.length:
            raise RunLogError(f"{self.path}: file shrank while reading (offset {b.offset})")
        if b.chunk:
            try:
                data = _chunk_records(rec, f"chunk at offset {b.offset}")
            except ValueError as exc:
                raise RunLogError(f"{self.path}: {exc}") from None
        else:
            data = rec
        try:
            return _parse_records(data, topic_of, t0, t1)
        except struct.error as exc:
            raise RunLogError(f"{self.path}: corrupt records in block at offset {b.offset}: {exc}") from None


def _log_time(m):
    return m[1]


def open_run(path) -> RunLog:
    """Open a run log: a run directory containing ``run.mcap``, or the .mcap file."""
    p = pathlib.Path(path)
    if p.is_dir():
        candidate = p / RUN_FILE_NAME
        if not candidate.is_file():
            raise RunLogError(f"{p}: run directory has no {RUN_FILE_NAME}")
        p = candidate
    elif not p.exists():
        raise RunLogError(f"{p}: no such run directory or MCAP file")
    return RunLog(p)
