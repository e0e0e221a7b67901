"""MCAP records as bytes, and back: the only module touching mcap's record-level internals.

mcap's documented API is its ``Writer``, its readers (``make_reader``, ``StreamReader``) and the
record dataclasses' fields.  What the lean writer and the reader need below that is used here
only: the record classes' ``write(RecordBuilder)`` and ``read(ReadDataStream)`` methods, and
``mcap.data_stream.RecordBuilder``/``ReadDataStream`` (undocumented; ``mcap.opcode`` is not needed:
the opcodes are the specification's, in :mod:`~smctl.runlog.mcap.format`).

* Encoding (the lean writer's rare records: header, schema, channel, metadata, attachment, the
  indexes, statistics, summary offsets, data end, footer): only with the internals.  Without
  them :data:`INTERNALS` is False and :mod:`~smctl.runlog.mcap.writer` gives loggers the
  writer over mcap's public ``Writer`` instead; whether the lean writer's whole file is still
  ``Writer``'s is checked there, at import.
* Parsing (the reader's schema, channel, metadata and attachment records): with the internals
  if they are there and read a probe (records packed here by ``struct`` from the
  specification) right; otherwise with mcap's public ``StreamReader`` over the one record.
  Both give ``(id, name)``, ``(id, topic, schema_id)``, ``(name, dict)``, ``(name, bytes)``.
"""

from __future__ import annotations

import io
import struct
from typing import Dict

from smctl.runlog.mcap.format import (
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_METADATA,
    OP_SCHEMA,
    PUBLIC_ONLY,
    REC,
)

try:
    from mcap.data_stream import ReadDataStream, RecordBuilder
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

    INTERNALS = not PUBLIC_ONLY
except ImportError:  # pragma: no cover (an mcap without them)
    INTERNALS = False


# --------------------------------------------------------------------------- encoding
# (defined only with the internals; each returns one complete record as bytes)


def _bytes(record) -> bytes:
    rb = RecordBuilder()
    record.write(rb)
    return rb.end()


def header(profile: str, library: str) -> bytes:
    return _bytes(Header(profile, library))


def schema(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return _bytes(Schema(id=schema_id, data=data, encoding=encoding, name=name))


def channel(channel_id: int, topic: str, message_encoding: str, schema_id: int) -> bytes:
    return _bytes(Channel(id=channel_id, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata={}))


def metadata(name: str, data: Dict[str, str]) -> bytes:
    return _bytes(Metadata(name=name, metadata=data))


def metadata_index(offset: int, length: int, name: str) -> bytes:
    return _bytes(MetadataIndex(offset=offset, length=length, name=name))


def attachment(create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> bytes:
    return _bytes(Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                             data=data))


def attachment_index(offset: int, length: int, create_time: int, log_time: int, data_size: int, name: str,
                     media_type: str) -> bytes:
    return _bytes(AttachmentIndex(offset=offset, length=length, create_time=create_time, log_time=log_time,
                                  data_size=data_size, name=name, media_type=media_type))


def chunk_index(message_start_time: int, message_end_time: int, chunk_start_offset: int, chunk_length: int,
                message_index_offsets: Dict[int, int], message_index_length: int, compression: str,
                compressed_size: int, uncompressed_size: int) -> bytes:
    return _bytes(ChunkIndex(
        message_start_time=message_start_time, message_end_time=message_end_time,
        chunk_start_offset=chunk_start_offset, chunk_length=chunk_length,
        message_index_offsets=message_index_offsets, message_index_length=message_index_length,
        compression=compression, compressed_size=compressed_size, uncompressed_size=uncompressed_size))


def statistics(message_count: int, schema_count: int, channel_count: int, attachment_count: int,
               metadata_count: int, chunk_count: int, message_start_time: int, message_end_time: int,
               channel_message_counts: Dict[int, int]) -> bytes:
    return _bytes(Statistics(
        attachment_count=attachment_count, channel_count=channel_count,
        channel_message_counts=channel_message_counts, chunk_count=chunk_count, message_count=message_count,
        metadata_count=metadata_count, message_start_time=message_start_time,
        message_end_time=message_end_time, schema_count=schema_count))


def summary_offset(group_opcode: int, group_start: int, group_length: int) -> bytes:
    return _bytes(SummaryOffset(group_opcode=group_opcode, group_start=group_start, group_length=group_length))


def data_end(data_section_crc: int = 0) -> bytes:
    return _bytes(DataEnd(data_section_crc))


def footer(summary_start: int, summary_offset_start: int, summary_crc: int) -> bytes:
    return _bytes(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                         summary_crc=summary_crc))


# --------------------------------------------------------------------------- parsing
# ``record``: one complete record (opcode, length, body), bytes-like


def _internal_read(cls, record):
    return cls.read(ReadDataStream(io.BytesIO(bytes(record[9:]))))


def _public_read(cls, record):
    from mcap.stream_reader import StreamReader  # public: reads records from a stream

    got = next(iter(StreamReader(io.BytesIO(bytes(record)), skip_magic=True).records))
    if type(got).__name__ != cls:
        raise ValueError(f"expected a {cls} record, read a {type(got).__name__}")
    return got


def _check(record, opcode: int) -> None:
    op, length = REC.unpack_from(record, 0)
    if op != opcode:
        raise ValueError(f"expected opcode 0x{opcode:02x}, found 0x{op:02x}")
    if 9 + length != len(record):
        raise ValueError("record length does not match its data")


class Parsers:
    """The four record parsers, over the internals (``internals=True``) or the public reader.

    Each raises (``ValueError``, ``struct.error``, mcap's ``EndOfFile``...) on a bad record."""

    def __init__(self, internals: bool):
        if internals:
            read = _internal_read
            self._classes = {"Schema": Schema, "Channel": Channel, "Metadata": Metadata, "Attachment": Attachment}
        else:
            read = _public_read
            self._classes = {name: name for name in ("Schema", "Channel", "Metadata", "Attachment")}
        self._read = read
        self.internals = internals

    def schema(self, record):
        """``(id, name)`` of a schema record."""
        _check(record, OP_SCHEMA)
        s = self._read(self._classes["Schema"], record)
        return s.id, s.name

    def channel(self, record):
        """``(id, topic, schema_id)`` of a channel record."""
        _check(record, OP_CHANNEL)
        c = self._read(self._classes["Channel"], record)
        return c.id, c.topic, c.schema_id

    def metadata(self, record):
        """``(name, dict)`` of a metadata record."""
        _check(record, OP_METADATA)
        m = self._read(self._classes["Metadata"], record)
        return m.name, dict(m.metadata)

    def attachment(self, record):
        """``(name, data)`` of an attachment record."""
        _check(record, OP_ATTACHMENT)
        a = self._read(self._classes["Attachment"], record)
        return a.name, bytes(a.data)


def _s(text: str) -> bytes:
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def _rec(opcode: int, body: bytes) -> bytes:
    return REC.pack(opcode, len(body)) + body


def probe_records():
    """Records packed from the specification, with what a parser must read from each."""
    meta = _s("k") + _s("v") + _s("ключ") + _s("")
    data = bytes(range(7))
    return [
        ("schema", _rec(OP_SCHEMA, struct.pack("<H", 3) + _s("Säge") + _s("jsonschema") + _s('{"a":1}')),
         (3, "Säge")),
        ("channel", _rec(OP_CHANNEL, struct.pack("<HH", 5, 3) + _s("/axis0/plant") + _s("json")
                         + struct.pack("<I", 0)), (5, "/axis0/plant", 3)),
        ("metadata", _rec(OP_METADATA, _s("run") + struct.pack("<I", len(meta)) + meta),
         ("run", {"k": "v", "ключ": ""})),
        ("attachment", _rec(OP_ATTACHMENT, struct.pack("<QQ", 5, 0) + _s("a.dbc") + _s("text/plain")
                            + struct.pack("<Q", len(data)) + data + struct.pack("<I", 0)), ("a.dbc", data)),
    ]


def _parsers_work(p: Parsers) -> bool:
    try:
        return all(getattr(p, kind)(rec) == want for kind, rec, want in probe_records())
    except Exception:  # noqa: BLE001
        return False


def _select() -> Parsers:
    if INTERNALS:
        p = Parsers(True)
        if _parsers_work(p):
            return p
    return Parsers(False)


#: the reader's record parsers: over the internals if they read the probe right, else public
PARSERS: Parsers = _select()
