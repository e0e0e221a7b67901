"""The writer interface of :class:`~smctl.runlog.mcap.writer.LeanWriter` over mcap's public ``Writer``.

The fallback for an mcap whose record internals are missing or whose ``Writer`` no longer
writes what the lean writer writes: documented API only (``mcap.writer.Writer``,
``CompressionType``, ``IndexType``), so the file is by construction the one ``Writer`` writes.

The logger's hot paths stay as they are: they append message records (the specification's
layout) to :attr:`PublicWriter.buf` and index entries to :attr:`PublicWriter.chunk_index`, and
call :meth:`PublicWriter.finalize_chunk` once ``buf`` exceeds ``chunk_size``.  Here the records
in ``buf`` are handed to ``Writer.add_message`` in order, before any other call reaches
``Writer`` (so ``Writer`` sees exactly the calls a direct user would make).  ``buf`` also gets a
stand-in of each schema and channel record's size, so that it mirrors ``Writer``'s open chunk
and ``Writer`` closes its chunks where the logger's limit falls: a killed run still loses at most
the open chunk.  Slower than the lean writer (every message is parsed and handed on); zstd at
mcap's level 3 whatever ``zstd_level`` is; ``Writer``'s own bookkeeping per chunk.
"""

from __future__ import annotations

from typing import Dict

from smctl.runlog.mcap.format import MSG_BODY, MSG_DATA, OP_CHANNEL, OP_MESSAGE, OP_SCHEMA, REC, append_message

__all__ = ["PublicWriter"]


def _str_len(text: str) -> int:
    return 4 + len(text.encode())


class PublicWriter:
    """``LeanWriter``'s interface, writing through ``mcap.writer.Writer`` (module docstring)."""

    def __init__(self, stream, chunk_size: int, compression: str, zstd_level: int = 3):
        from mcap.writer import CompressionType, IndexType, Writer

        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}[compression]
        self._writer = Writer(stream, chunk_size=chunk_size, compression=kind, index_types=IndexType.ALL,
                              repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
                              use_summary_offsets=True)
        self._chunk_size = chunk_size
        self._fed = 0  # bytes of buf already handed to the Writer
        self.buf = bytearray()
        self.chunk_index: Dict[int, list] = {}

    def _drain(self) -> None:
        """Hand the messages in ``buf`` not handed over yet to ``Writer.add_message``."""
        buf = self.buf
        pos = self._fed
        n = len(buf)
        add = self._writer.add_message
        unpack_rec = REC.unpack_from
        unpack_msg = MSG_BODY.unpack_from
        while pos < n:
            op, length = unpack_rec(buf, pos)
            end = pos + 9 + length
            if op == OP_MESSAGE:
                cid, seq, log_time, publish_time = unpack_msg(buf, pos + 9)
                add(cid, log_time, bytes(buf[pos + MSG_DATA : end]), publish_time, seq)
            pos = end
        self._fed = pos

    def _stand_in(self, opcode: int, body_length: int) -> None:
        """A record of the size ``Writer`` just put in its open chunk (skipped by :meth:`_drain`)."""
        self.buf += REC.pack(opcode, body_length)
        self.buf += bytes(body_length)
        self._fed = len(self.buf)
        if len(self.buf) > self._chunk_size:
            self.finalize_chunk()

    def start(self, profile: str, library: str) -> None:
        self._writer.start(profile=profile, library=library)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._drain()
        schema_id = self._writer.register_schema(name, encoding, data)
        self._stand_in(OP_SCHEMA, 2 + _str_len(name) + _str_len(encoding) + 4 + len(data))
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        self._drain()
        channel_id = self._writer.register_channel(topic, message_encoding, schema_id)
        self._stand_in(OP_CHANNEL, 2 + 2 + _str_len(topic) + _str_len(message_encoding) + 4)
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, sequence: int) -> None:
        """One message, as the logger's hot paths add it (for the probe and slow callers)."""
        if append_message(self.buf, self.chunk_index, channel_id, log_time, data, sequence) > self._chunk_size:
            self.finalize_chunk()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        self._drain()
        self._writer.add_metadata(name, data)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        self._drain()
        self._writer.add_attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                                    data=data)

    def finalize_chunk(self) -> None:
        """Hand the open chunk's messages over (``Writer`` closes its chunk as it sees fit)."""
        if not self.chunk_index:  # no message in it: stays open, as in Writer
            return
        self._drain()
        self.buf.clear()
        self.chunk_index.clear()
        self._fed = 0

    def finish(self) -> None:
        self._drain()
        self._writer.finish()
