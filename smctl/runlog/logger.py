"""The logger runs write with: :class:`McapLogger` (channels, messages, metadata, attachments).

Log contract (shared with Foxglove / the ``mcap`` CLI; names in :mod:`smctl.runlog.contract`):

* messages are JSON (message encoding ``"json"``) on channels whose schemas are
  JSON Schema documents (schema encoding ``"jsonschema"``);
* ``log_time`` (and ``publish_time``) is the *simulated* time in integer ns;
* metadata records map a name to ``dict[str, str]``; attachments carry files such
  as the DBC used for a run.

The logger writes through :data:`smctl.runlog.mcap.writer.ChunkWriter` (the lean writer, byte for
byte mcap's ``Writer`` at zstd level 3; or, where mcap's internals are not what it expects, a
writer over mcap's public ``Writer``) to a :class:`~smctl.runlog.mcap.stream.FlushThroughFile`.
Its hot paths (:meth:`McapLogger.writer_for`'s function, :meth:`McapLogger.records_writer`'s,
:meth:`McapLogger.log_bytes`) append each message record to the writer's open chunk themselves:
one ``struct`` pack, several times cheaper than ``Writer.add_message``.  A killed run loses at
most the chunk that was still open (<= ``chunk_size`` bytes of uncompressed records): two
``write(2)`` calls per chunk, none per message, and whatever the writer has emitted is in the
kernel (no fsync: process death, not power loss).

JSON: :mod:`smctl.runlog.mcap._json` (``encode_json``: ``json.dumps(..., separators=(",", ":"))``;
``encode_json_fast``: orjson where it gives the same values).  No dependency internals here.
The log-writer process (:mod:`smctl.runlog.writer_process`) runs one of these loggers.
"""

from __future__ import annotations

import json
import pathlib
from typing import Dict, List, Tuple

from mcap.writer import LIBRARY_IDENTIFIER

from smctl.runlog.contract import MESSAGE_ENCODING, SCHEMA_ENCODING
from smctl.runlog.mcap import writer as _writer
from smctl.runlog.mcap._json import encode_json as _encode_json
from smctl.runlog.mcap._json import orjson_dumps as _orjson_dumps
from smctl.runlog.mcap.format import MSG_REC, OP_MESSAGE, U64_MAX
from smctl.runlog.mcap.stream import FlushThroughFile
from smctl.runlog.mcap.writer import COMPRESSIONS

__all__ = ["McapLogger", "LIBRARY"]

#: the Header record's library field (the name the logger had when the format was fixed)
LIBRARY = f"smctl.mcaplog; {LIBRARY_IDENTIFIER}"


def _check_time(t) -> int:
    """Slow path of the log-time check: integer-like, 0 <= t < 2**64."""
    import operator

    try:
        t = operator.index(t)
    except TypeError:
        raise TypeError(
            f"log_time_ns must be an integer number of nanoseconds, got {type(t).__name__} {t!r}"
        ) from None
    if not 0 <= t <= U64_MAX:
        raise ValueError(f"log_time_ns must be in [0, 2**64), got {t}")
    return t


class McapLogger:
    """Write a run log; see the module docstring for the durability guarantee.

    ``McapLogger(path, chunk_size, compression, profile, zstd_level)``.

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
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"unknown compression {compression!r}; use one of 'zstd', 'lz4', 'none'"
            )
        if int(chunk_size) <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size!r}")
        self.path = pathlib.Path(path)
        self._stream = FlushThroughFile(self.path)
        try:
            self._writer = _writer.ChunkWriter(self._stream, int(chunk_size), COMPRESSIONS[compression],
                                               int(zstd_level))
            self._writer.start(profile=profile, library=LIBRARY)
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
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns <= U64_MAX:
            log_time_ns = _check_time(log_time_ns)
        self.log_bytes(channel_id, log_time_ns, _encode_json(msg).encode())

    def log_bytes(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        """Log an already JSON-encoded payload (bytes-like)."""
        if log_time_ns.__class__ is not int or not 0 <= log_time_ns <= U64_MAX:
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
        header = MSG_REC.pack(OP_MESSAGE, 22 + len(payload), channel_id, n & 0xFFFFFFFF, log_time_ns, log_time_ns)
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
        pack = MSG_REC.pack
        limit = self._chunk_size
        buf = w.buf
        chunk_index = w.chunk_index
        get = chunk_index.get
        finalize = w.finalize_chunk
        extend = buf.extend

        def write(log_time_ns: int, payload: bytes, _cid=channel_id, _op=OP_MESSAGE) -> None:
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
