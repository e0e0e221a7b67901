"""Reading a run log: :class:`RunLog`, :func:`open_run`, :class:`RunLogError`.

Reading uses the summary section of a complete file (chunk, metadata and attachment indexes,
through mcap's public ``SeekingReader.get_summary``) and otherwise scans the file record by
record from the start, stopping cleanly at the first record that is cut off or fails
validation; everything before that point is returned.  Chunks are decoded by the small
``struct``-based parser of :mod:`~smctl.runlog.mcap.chunks` rather than mcap's record classes,
which is several times faster than the bare mcap reader.

Dependency internals: none here.  Schema, channel, metadata and attachment records are parsed
by :data:`smctl.runlog.mcap._records.PARSERS` (mcap's record internals, or its public
``StreamReader``), payloads decoded by :func:`smctl.runlog.mcap._json.iter_loads` (CPython's
private scanner, or ``json.loads``).  A ``RunLog`` keeps one small block descriptor per chunk.
"""

from __future__ import annotations

import os
import pathlib
import struct
from itertools import chain
from typing import Any, Dict, Iterable, Iterator, List, Optional, Tuple, Union

from mcap.reader import SeekingReader

from smctl import _progress
from smctl.runlog.contract import RUN_FILE_NAME
from smctl.runlog.mcap._json import iter_loads
from smctl.runlog.mcap._records import PARSERS
from smctl.runlog.mcap.chunks import chunk_records, parse_records, read_exact
from smctl.runlog.mcap.errors import RunLogError
from smctl.runlog.runs import resolve_run
from smctl.runlog.mcap.format import (
    FOOTER_LEN,
    MAGIC,
    OP_ATTACHMENT,
    OP_CHANNEL,
    OP_CHUNK,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_METADATA,
    OP_SCHEMA,
    REC,
    T_MAX,
    U64,
)

__all__ = ["RunLog", "RunLogError", "open_run", "RUN_FILE_NAME"]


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
        if size < 8 + FOOTER_LEN + 8:
            return False
        f.seek(size - 8 - FOOTER_LEN)
        tail = f.read(FOOTER_LEN + 8)
        if tail[-8:] != MAGIC:
            return False
        opcode, length = REC.unpack_from(tail, 0)
        summary_start = U64.unpack_from(tail, 9)[0]
        if opcode != OP_FOOTER or length != 20 or not 8 < summary_start < size - 8 - FOOTER_LEN:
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
            opcode, length = REC.unpack(hdr)
            end = pos + 9 + length
            if end > size:
                raise _Cut(pos, f"record (opcode 0x{opcode:02x}) at offset {pos} is cut off")
            if first:
                if opcode != OP_HEADER:
                    raise RunLogError(
                        f"{self.path}: not a valid MCAP file: first record has opcode "
                        f"0x{opcode:02x}, expected a Header"
                    )
                first = False
            if opcode == OP_MESSAGE:
                body = read_exact(f, length)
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
            elif opcode == OP_CHUNK:
                rec = hdr + read_exact(f, length)
                try:
                    data = chunk_records(rec, f"chunk at offset {pos}")
                    ids, tmin, tmax = self._scan_chunk(data)
                except RunLogError:
                    raise
                except Exception as exc:  # undecodable / CRC mismatch / bad inner record
                    raise _Cut(pos, f"invalid chunk at offset {pos}: {exc}") from None
                if ids:
                    self._blocks.append(_Block(pos, 9 + length, tmin, tmax, frozenset(ids), True))
            elif opcode in (OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_ATTACHMENT):
                rec = hdr + read_exact(f, length)
                try:
                    if opcode == OP_SCHEMA:
                        sid, name = PARSERS.schema(rec)
                        self._schemas[sid] = name
                    elif opcode == OP_CHANNEL:
                        cid, topic, sid = PARSERS.channel(rec)
                        self._channels[cid] = (topic, sid)
                    elif opcode == OP_METADATA:
                        PARSERS.metadata(rec)
                        self._metadata_offsets.append(pos)
                    else:
                        PARSERS.attachment(rec)
                        self._attachment_offsets.append(pos)
                except Exception as exc:
                    raise _Cut(pos, f"invalid record (opcode 0x{opcode:02x}) at {pos}: {exc}") from None
            elif opcode == OP_FOOTER:
                self._flush_loose(self._loose)
                self._loose = None
                f.seek(end)
                if read_exact(f, 8) != MAGIC:
                    raise _Cut(end, "file ends inside the trailing magic")
                return
            else:  # header, indexes, statistics, data end, summary offsets, unknown
                f.seek(end)
            if opcode != OP_MESSAGE and self._loose is not None:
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
        tmin = T_MAX
        tmax = -1
        pos = 0
        n = len(data)
        unpack = REC.unpack_from
        while pos < n:
            if pos + 9 > n:
                raise ValueError("record header cut off inside chunk")
            op, ln = unpack(data, pos)
            end = pos + 9 + ln
            if end > n:
                raise ValueError("record runs past the end of its chunk")
            if op == OP_MESSAGE:
                if ln < 22:
                    raise ValueError("message record too short inside chunk")
                cid, _seq, lt = struct.unpack_from("<HIQ", data, pos + 9)
                ids.add(cid)
                if lt < tmin:
                    tmin = lt
                if lt > tmax:
                    tmax = lt
            elif op == OP_SCHEMA:
                sid, name = PARSERS.schema(data[pos:end])
                self._schemas[sid] = name
            elif op == OP_CHANNEL:
                cid, topic, sid = PARSERS.channel(data[pos:end])
                self._channels[cid] = (topic, sid)
            pos = end
        return ids, tmin, tmax

    # -- queries ----------------------------------------------------------------------

    def topics(self) -> Dict[str, str]:
        """Topic -> schema name ("" for a channel without schema)."""
        return {
            topic: self._schemas.get(schema_id, "")
            for topic, schema_id in self._channels.values()
        }

    def _records_at(self, offsets: List[int], opcode: int, kind: str):
        """The records of type ``kind`` ("metadata", "attachment") at ``offsets``, parsed."""
        parse = getattr(PARSERS, kind)
        out = []
        if not offsets:
            return out
        with open(self.path, "rb") as f:
            for off in offsets:
                f.seek(off)
                hdr = read_exact(f, 9)
                try:
                    op, length = REC.unpack(hdr)
                    if op != opcode:
                        raise ValueError(f"expected opcode 0x{opcode:02x}, found 0x{op:02x}")
                    body = read_exact(f, length)
                    if len(body) != length:
                        raise ValueError("record is cut off")
                    out.append(parse(hdr + body))
                except Exception as exc:
                    raise RunLogError(
                        f"{self.path}: bad {kind} record at offset {off}: {exc}"
                    ) from None
        return out

    def metadata(self) -> Dict[str, Dict[str, str]]:
        """Metadata records, name -> dict (a later record with the same name wins)."""
        return dict(self._records_at(self._metadata_offsets, OP_METADATA, "metadata"))

    def attachments(self) -> Dict[str, bytes]:
        """Attachments, name -> data (a later attachment with the same name wins)."""
        return dict(self._records_at(self._attachment_offsets, OP_ATTACHMENT, "attachment"))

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
        t1 = T_MAX if end_ns is None else int(end_ns)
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
        # the payloads decoded as by json.loads (see smctl.runlog.mcap._json.iter_loads)
        yield from iter_loads(chain.from_iterable(self._select(topics, start_ns, end_ns)))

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
        done = 0  # bytes, for the progress of a long read (smctl._progress: a bar on the command line's terminal)
        with f, _progress.task(f"reading {self.path.name}", sum(b.length for b in blocks), "bytes") as prog:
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
                for b in group:
                    done += b.length
                prog.update(done)
                yield msgs

    def _load_block(self, f, b: _Block, topic_of, t0, t1):
        f.seek(b.offset)
        rec = read_exact(f, b.length)
        if len(rec) != b.length:
            raise RunLogError(f"{self.path}: file shrank while reading (offset {b.offset})")
        if b.chunk:
            try:
                data = chunk_records(rec, f"chunk at offset {b.offset}")
            except ValueError as exc:
                raise RunLogError(f"{self.path}: {exc}") from None
        else:
            data = rec
        try:
            return parse_records(data, topic_of, t0, t1)
        except struct.error as exc:
            raise RunLogError(f"{self.path}: corrupt records in block at offset {b.offset}: {exc}") from None


def _log_time(m):
    return m[1]


def open_run(path) -> RunLog:
    """Open a run log: a run directory containing ``run.mcap``, or the .mcap file; ``latest`` or
    ``DIR/latest`` for the newest run (:func:`smctl.runlog.runs.resolve_run`)."""
    p = resolve_run(path)
    if p.is_dir():
        candidate = p / RUN_FILE_NAME
        if not candidate.is_file():
            raise RunLogError(f"{p}: run directory has no {RUN_FILE_NAME}")
        p = candidate
    elif not p.exists():
        raise RunLogError(f"{p}: no such run directory or MCAP file")
    return RunLog(p)
