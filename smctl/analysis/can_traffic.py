"""What ``smctl can ...`` computes: look at the CAN traffic of a run (list, dump, stats, export).

Library functions return data (dataclasses with ``to_dict()`` for ``--json``)
and :func:`dump_lines` streams the ``can dump`` text; the tables are drawn by
:mod:`smctl.cli.render` and the ``can`` commands live in :mod:`smctl.cli.can`.

A RUN is a run directory or its ``run.mcap`` (docs/mcap-layout.md), possibly a
file cut short by a crash: then everything in its complete chunks is used and
a warning on stderr says where it was cut short (``RunLog.truncated_at``).
Frames come from ``/can/frames``; message names from the DBC attached to the
log (``smctl.dbc``), else the packaged one; the bit time from metadata
``smctl.run`` -> ``resolved`` -> ``bit_ns`` (or ``smctl.can`` -> ``bit_ns`` for a
log written by :class:`smctl.runlog.can_plugin.McapWriter` with ``bitrate=``);
the run's wall-clock start from ``smctl.run`` -> ``start_time`` (a log without it:
0, 1970, with a note).

Definitions used throughout
---------------------------
* A frame logged at ``t`` (its completion on the bus) occupied the bus during
  ``[t - bits * bit_ns, t]`` (``bits`` includes stuffing, CRC, EOF and the 3-bit
  intermission).
* The *span* of a log is ``[start of the first frame, end of the last frame]``;
  bus load = sum of ``bits * bit_ns`` / span, idle = span - busy time.
* Mean rate of an ID = 1 / mean interval between its successive frames
  = ``(n - 1) / (t_last - t_first)`` (so a 1 ms cyclic frame reads 1000 Hz;
  one-shot frames have no rate).  Period min/max/std are those intervals (std:
  population standard deviation), in µs.
* Latency of a frame = ``wait_ns`` (queued until it started on the bus) + its
  transmission time ``bits * bit_ns``.
* A frame's absolute time (``can dump``, ``can export``) is the run's wall-clock
  start + its log time; ``--start``/``--end`` and the figures of ``list``/``stats``
  are in log time (simulated seconds since the run start).
* Its direction is seen from one node (``--node``, default the host): Tx for the
  frames that node sent, Rx for the others.
* ``can dump`` writes can-utils' ``candump -L -x`` lines (:mod:`smctl.analysis.candump`),
  as ``can export OUT.log`` does; with ``--decode`` each frame's signals go on a
  ``# :: ...`` line of their own (:func:`dump_decoded`), which the command writes to
  stderr: python-can's candump reader takes no line but a frame's.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import sys
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, Iterator, List, Optional, Tuple

from smctl.analysis.candump import CAN_ERR_MASK, CHANNEL, DECODED_PREFIX, candump_line
from smctl.analysis.export_formats import EXPORT_FORMATS, check_output_path
from smctl.errors import UserError
from smctl.runlog.can_plugin import DEFAULT_NODE, FRAMES_TOPIC, bit_ns_of, check_node, start_of, tx_of
from smctl.runlog.mcap.reader import RunLog, RunLogError, open_run

__all__ = [
    "CanRun", "open_can_run", "parse_can_id", "seconds_to_ns", "parse_node",
    "IdRow", "ListResult", "can_list",
    "select_frames", "format_candump", "SignalText", "format_decoded", "dump_lines", "dump_decoded",
    "write_lines", "write_pairs", "DECODED_PREFIX",
    "IdTiming", "StatsResult", "can_stats",
    "EXPORT_FORMATS", "ExportResult", "check_export_path", "export",
]

_EXT = 1 << 32  # aggregation key bit: extended ID
_ERR_KEY = -1  # aggregation key of error frames


# --------------------------------------------------------------------------- opening


@dataclass
class CanRun:
    """An opened run log with what the CAN commands need."""

    path: pathlib.Path  # the .mcap file
    log: RunLog
    db: Any  # cantools database
    dbc_source: str  # "attachment smctl.dbc" or "packaged smctl.dbc"
    bit_ns: Optional[int]
    t0_ns: Optional[int]
    notes: List[str] = field(default_factory=list)  # warnings for stderr
    start_ns: int = 0  # wall-clock time of log time 0, ns since 1970 (0: unknown)
    start_time: Optional[str] = None  # the same as recorded (ISO 8601 UTC), None when unknown
    dbc: Optional[bytes] = None  # the DBC file the names come from

    @property
    def truncated(self) -> bool:
        return self.log.truncated

    @property
    def truncated_at(self) -> Optional[int]:
        return self.log.truncated_at

    def names(self) -> Dict[int, str]:
        """Frame id -> message name from the DBC."""
        return {m.frame_id: m.name for m in self.db.messages}


def open_can_run(run) -> CanRun:
    """Open RUN (run directory or .mcap); :class:`UserError` if it cannot be read as MCAP."""
    try:
        log = open_run(run)
        meta = log.metadata()
        attachments = log.attachments()
    except RunLogError as exc:
        raise UserError(None, None, str(exc)) from None
    notes: List[str] = []
    if log.truncated:
        notes.append(
            f"warning: {log.path}: log cut short at byte {log.truncated_at} "
            f"({log.truncation_reason}); using what comes before it"
        )
    if FRAMES_TOPIC not in log.topics():
        where = "the readable part of this log" if log.truncated else "this log"
        notes.append(f"warning: {log.path}: no {FRAMES_TOPIC} topic in {where}")
    db, source, dbc = _load_db(attachments, log.path, notes)
    bit_ns = bit_ns_of(meta)
    if bit_ns is None and FRAMES_TOPIC in log.topics():
        notes.append(
            f"warning: {log.path}: no bit time in the metadata (smctl.run resolved.bit_ns); "
            "bus-time figures are unknown"
        )
    t0 = None
    try:
        t0 = int((meta.get("smctl.run") or {}).get("t0_ns", ""))
    except ValueError:
        pass
    start_ns, start_time, note = start_of(meta)
    if note and FRAMES_TOPIC in log.topics():
        notes.append(f"note: {log.path}: {note}")
    return CanRun(path=log.path, log=log, db=db, dbc_source=source, bit_ns=bit_ns, t0_ns=t0, notes=notes,
                  start_ns=start_ns, start_time=start_time, dbc=dbc)


def _load_db(attachments: Dict[str, bytes], path, notes):
    """(the database, where it comes from, its DBC text as bytes): the run's attachment, else the packaged DBC."""
    import cantools

    from smctl.bus.dbc import DBC_NAME, dbc_text, load_dbc

    data = attachments.get(DBC_NAME)
    if data is not None:
        try:
            db = cantools.database.load_string(data.decode(), database_format="dbc")
            return db, f"attachment {DBC_NAME}", data
        except Exception as exc:  # a damaged attachment: say so, use the packaged DBC
            notes.append(f"warning: {path}: attachment {DBC_NAME} is not a valid DBC ({exc}); "
                         "using the packaged one")
    return load_dbc(), f"packaged {DBC_NAME}", dbc_text().encode()


def parse_can_id(text: str) -> int:
    """A CAN ID given as hex (``0x29``) or decimal (``41``); :class:`UserError` otherwise."""
    s = str(text).strip()
    try:
        value = int(s[2:], 16) if s.lower().startswith("0x") else int(s, 10)
    except ValueError:
        raise UserError(None, "--id", f"{text!r} is not a CAN ID (hex like 0x29 or decimal like 41)") from None
    if not 0 <= value <= CAN_ERR_MASK:
        raise UserError(None, "--id", f"{text!r} is out of range (0 .. 0x1FFFFFFF)")
    return value


def parse_node(node: str) -> str:
    """The node whose frames are Tx (``--node``); :class:`UserError` for a name that is not a bus node."""
    try:
        return check_node(str(node))
    except ValueError as exc:
        raise UserError(None, "--node", str(exc)) from None


def seconds_to_ns(value: Optional[float], option: str) -> Optional[int]:
    if value is None:
        return None
    if not math.isfinite(value) or value < 0:
        raise UserError(None, option, f"expected a time >= 0 in seconds of log time, got {value!r}")
    return round(value * 1e9)


def _key_label(key: int) -> str:
    if key == _ERR_KEY:
        return "error"
    if key & _EXT:
        return f"0x{key & CAN_ERR_MASK:08X}"
    return f"0x{key:03X}"


def _key_fields(key: int) -> Dict[str, Any]:
    if key == _ERR_KEY:
        return {"id": None, "extended": False, "error": True}
    return {"id": key & CAN_ERR_MASK, "extended": bool(key & _EXT), "error": False}


def _sort_key(key: int):
    return (key == _ERR_KEY, bool(key & _EXT) if key != _ERR_KEY else True, key)


# --------------------------------------------------------------------------- list


@dataclass
class IdRow:
    """One CAN ID of ``can list``."""

    label: str  # 0x029, 0x18FF0001 (extended) or "error"
    id: Optional[int]
    extended: bool
    error: bool
    name: Optional[str]  # DBC message name (None: unknown to the DBC)
    senders: List[str]
    count: int
    rate_hz: Optional[float]  # 1 / mean interval
    period_min_us: Optional[float]
    period_max_us: Optional[float]
    period_std_us: Optional[float]
    bytes: int  # payload total
    bits: int  # bus bits total
    bus_ns: Optional[int]  # bits * bit_ns
    share_pct: Optional[float]  # bus_ns / span


@dataclass
class ListResult:
    path: str
    truncated: bool
    truncated_at: Optional[int]
    dbc: str
    bit_ns: Optional[int]
    span_start_ns: Optional[int]
    span_end_ns: Optional[int]
    span_ns: int
    frames: int
    bytes: int
    busy_ns: Optional[int]
    load_pct: Optional[float]  # total bus load over the span
    idle_ns: Optional[int]
    idle_pct: Optional[float]
    rows: List[IdRow]

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


def can_list(run: CanRun) -> ListResult:
    """Per-ID counts, rates, period jitter, payload bytes and bus-time shares."""
    acc: Dict[int, list] = {}
    get = acc.get
    first_start = None
    t_last = None
    # hot path: one dict lookup and a few integer updates per frame; the payload is
    # decoded by RunLog.messages (C JSON scanner on each payload).
    for _topic, t, m in run.log.messages(FRAMES_TOPIC):
        if m.get("is_error"):
            key = _ERR_KEY
        elif m.get("is_extended"):
            key = m["id"] | _EXT
        else:
            key = m["id"]
        a = get(key)
        if a is None:
            # [count, last t, min dt, max dt, sum dt, sum dt^2, bytes, bits, senders, first t]
            a = acc[key] = [0, t, None, None, 0, 0, 0, 0, set(), t]
            if first_start is None:
                first_start = (t, m.get("bits") or 0)
        else:
            dt = t - a[1]
            a[1] = t
            if a[2] is None:
                a[2] = a[3] = dt
            elif dt < a[2]:
                a[2] = dt
            elif dt > a[3]:
                a[3] = dt
            a[4] += dt
            a[5] += dt * dt
        a[0] += 1
        a[6] += len(m["data"])
        a[7] += m.get("bits") or 0
        a[8].add(m.get("sender") or "?")
        t_last = t
    return _list_result(run, acc, first_start, t_last)


def _list_result(run: CanRun, acc, first_start, t_last) -> ListResult:
    bit_ns = run.bit_ns
    names = run.names()
    if first_start is None:
        span_start = span_end = None
        span = 0
    else:
        t_first, bits_first = first_start
        span_start = t_first - bits_first * bit_ns if bit_ns else t_first
        span_end = t_last
        span = max(0, span_end - span_start)
    rows = []
    total_bits = 0
    for key in sorted(acc, key=_sort_key):
        n, _last, dmin, dmax, dsum, dsq, nbytes, bits, senders, first = acc[key]
        total_bits += bits
        f = _key_fields(key)
        rate = std = None
        if n >= 2 and dsum > 0:
            rate = (n - 1) * 1e9 / dsum
            k = n - 1
            std = math.sqrt(max(0, k * dsq - dsum * dsum)) / k / 1e3
        bus_ns = bits * bit_ns if bit_ns else None
        rows.append(IdRow(
            label=_key_label(key), id=f["id"], extended=f["extended"], error=f["error"],
            name=None if f["error"] or f["extended"] else names.get(f["id"]),
            senders=sorted(senders), count=n, rate_hz=rate,
            period_min_us=None if dmin is None else dmin / 1e3,
            period_max_us=None if dmax is None else dmax / 1e3,
            period_std_us=std, bytes=nbytes, bits=bits, bus_ns=bus_ns,
            share_pct=(100.0 * bus_ns / span) if bus_ns is not None and span else None,
        ))
    busy = total_bits * bit_ns if bit_ns else None
    return ListResult(
        path=str(run.path), truncated=run.truncated, truncated_at=run.truncated_at, dbc=run.dbc_source,
        bit_ns=bit_ns, span_start_ns=span_start, span_end_ns=span_end, span_ns=span,
        frames=sum(r.count for r in rows), bytes=sum(r.bytes for r in rows), busy_ns=busy,
        load_pct=(100.0 * busy / span) if busy is not None and span else None,
        idle_ns=(span - busy) if busy is not None and span else None,
        idle_pct=(100.0 * (span - busy) / span) if busy is not None and span else None,
        rows=rows,
    )


# --------------------------------------------------------------------------- dump


def select_frames(
    run: CanRun,
    ids: Optional[Iterable[int]] = None,
    start_ns: Optional[int] = None,
    end_ns: Optional[int] = None,
) -> Iterator[Tuple[int, dict]]:
    """``(log time ns, /can/frames record)`` with ``start_ns <= t < end_ns`` and id in ``ids``."""
    wanted = None if ids is None else frozenset(ids)
    msgs = run.log.messages(FRAMES_TOPIC, start_ns, end_ns)
    if wanted is None:
        for _topic, t, m in msgs:
            yield t, m
    else:
        for _topic, t, m in msgs:
            if m["id"] in wanted:
                yield t, m


def format_candump(run: CanRun, t_ns: int, m: dict, node: str = DEFAULT_NODE, channel: str = CHANNEL) -> str:
    """The ``candump -L -x`` line of a frame logged at ``t_ns`` (log time) in ``run``:
    ``(1714566896.789188) can0 0A9#0000000000020000 R`` (:func:`smctl.analysis.candump.candump_line`)."""
    return candump_line(run.start_ns + t_ns, m, tx_of(node)(m), channel)


class SignalText:
    """Format the DBC-decoded signals of a frame: ``Axis0_Feedback(Position: 0.01 rad, Iq: 5.0 A, ...)``.

    Values are printed as cantools decode prints them (``str``: ints as ints, floats by
    their repr, so exactly), each followed by its DBC unit when it has one.
    """

    def __init__(self, db):
        from smctl.bus.dbc import Decoder

        self.decoder = Decoder(db)
        self.by_id = {m.frame_id: m for m in db.messages}
        self._units: Dict[int, Dict[str, str]] = {}

    def units(self, msg) -> Dict[str, str]:
        u = self._units.get(msg.frame_id)
        if u is None:
            u = self._units[msg.frame_id] = {s.name: (f" {s.unit}" if s.unit else "") for s in msg.signals}
        return u

    def __call__(self, m: dict) -> str:
        if m.get("is_error"):
            return "error frame"
        cid = m["id"]
        msg = None if m.get("is_extended") else self.by_id.get(cid)
        if msg is None:
            return f"unknown frame id {cid} (0x{cid:x})"
        if m.get("is_remote"):
            return f"{msg.name} (remote request)"
        name, signals = self.decoder.decode(cid, bytes(m["data"]))
        if name is None:
            return f"{msg.name}: cannot decode {len(m['data'])} data bytes (DBC length {msg.length})"
        units = self.units(msg)
        return f"{name}(" + ", ".join(f"{k}: {v}{units.get(k, '')}" for k, v in signals.items()) + ")"


def format_decoded(db, m: dict) -> str:
    """One frame's decoded signals (see :class:`SignalText`; use that for many frames)."""
    return SignalText(db)(m)


def dump_lines(
    run: CanRun,
    ids: Optional[Iterable[int]] = None,
    start_ns: Optional[int] = None,
    end_ns: Optional[int] = None,
    node: str = DEFAULT_NODE,
    channel: str = CHANNEL,
) -> Iterator[str]:
    """Text of ``can dump`` (lines ending in newline), streamed frame by frame: one ``candump -L -x``
    line per frame (:mod:`smctl.analysis.candump`), Tx for the frames ``node`` sent."""
    start, is_tx = run.start_ns, tx_of(node)
    for t, m in select_frames(run, ids, start_ns, end_ns):
        yield candump_line(start + t, m, is_tx(m), channel) + "\n"


def dump_decoded(
    run: CanRun,
    ids: Optional[Iterable[int]] = None,
    start_ns: Optional[int] = None,
    end_ns: Optional[int] = None,
    node: str = DEFAULT_NODE,
    channel: str = CHANNEL,
) -> Iterator[Tuple[str, str]]:
    """``can dump --decode``: per frame, its ``candump -L -x`` line and the line with its decoded signals,
    ``# :: <Message>(<signal>: <value> <unit>, ...)`` (both ending in newline).

    The decoded line is never part of the log: python-can's candump reader takes no other line than a
    frame's (``ValueError`` on anything else), cantools' parser rejects any text after the direction;
    a line not starting with ``(`` is a comment to can-utils and skipped by cantools. See
    :func:`write_pairs`.
    """
    text = SignalText(run.db)
    start, is_tx = run.start_ns, tx_of(node)
    for t, m in select_frames(run, ids, start_ns, end_ns):
        yield (candump_line(start + t, m, is_tx(m), channel) + "\n",
               f"{DECODED_PREFIX}{text(m)}\n")


def write_pairs(pairs: Iterable[Tuple[str, str]], first=None, second=None, batch: int = 256) -> int:
    """Write ``(frame line, decoded line)`` pairs: frames to ``first`` (stdout), decoded lines to
    ``second`` (stderr) after the frames of their batch; both to ``first`` in order when ``second`` is
    None (the two streams are one file, e.g. a terminal or ``2>&1``). Returns the number of pairs."""
    first = sys.stdout if first is None else first
    if second is None:
        return write_lines((f + d for f, d in pairs), first, batch)
    n = 0
    frames: List[str] = []
    decoded: List[str] = []
    for f, d in pairs:
        frames.append(f)
        decoded.append(d)
        if len(frames) >= batch:
            first.write("".join(frames))
            first.flush()
            second.write("".join(decoded))
            second.flush()
            n += len(frames)
            frames.clear()
            decoded.clear()
    if frames:
        first.write("".join(frames))
        first.flush()
        second.write("".join(decoded))
        n += len(frames)
    second.flush()
    return n


def write_lines(lines: Iterable[str], stream=None, batch: int = 256) -> int:
    """Write ``lines`` to ``stream`` (stdout) in small batches; returns the number written."""
    stream = sys.stdout if stream is None else stream
    write = stream.write
    buf: List[str] = []
    n = 0
    for line in lines:
        buf.append(line)
        if len(buf) >= batch:
            write("".join(buf))
            n += len(buf)
            buf.clear()
    if buf:
        write("".join(buf))
        n += len(buf)
    stream.flush()
    return n


# --------------------------------------------------------------------------- stats


@dataclass
class IdTiming:
    label: str
    id: Optional[int]
    extended: bool
    error: bool
    name: Optional[str]
    count: int
    wait_mean_us: float
    wait_max_us: float
    latency_max_us: Optional[float]  # max(wait + bits * bit_ns)


@dataclass
class StatsResult:
    path: str
    truncated: bool
    truncated_at: Optional[int]
    bit_ns: Optional[int]
    window_ms: float
    windows: int  # complete windows used for max/mean (0: the span is shorter than one window)
    load_max_pct: Optional[float]
    load_max_at_s: Optional[float]  # start of the busiest window, log time
    load_mean_pct: Optional[float]
    frames: int
    wait_mean_us: Optional[float]
    wait_max_us: Optional[float]
    error_frames: int
    unknown_frames: int
    unknown_ids: List[str]
    rows: List[IdTiming]
    series: List[Tuple[float, float]]  # (window start s, load %) for each complete window

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)


def can_stats(run: CanRun, window_ns: int = 10_000_000) -> StatsResult:
    """Bus load per window, arbitration delays, worst-case latencies, errors, unknown IDs."""
    if window_ns <= 0:
        raise UserError(None, "--window", f"must be positive, got {window_ns} ns")
    bit_ns = run.bit_ns or 0
    W = window_ns
    busy: Dict[int, int] = {}
    acc: Dict[int, list] = {}  # key -> [count, wait sum, wait max, latency max]
    span_start = None
    t_last = None
    for _topic, t, m in run.log.messages(FRAMES_TOPIC):
        if m.get("is_error"):
            key = _ERR_KEY
        elif m.get("is_extended"):
            key = m["id"] | _EXT
        else:
            key = m["id"]
        dur = (m.get("bits") or 0) * bit_ns
        wait = m.get("wait_ns") or 0
        s = t - dur
        if span_start is None:
            span_start = s
        t_last = t
        if dur:
            k0 = s // W
            k1 = (t - 1) // W
            if k0 == k1:
                busy[k0] = busy.get(k0, 0) + dur
            else:
                for k in range(k0, k1 + 1):
                    busy[k] = busy.get(k, 0) + min(t, (k + 1) * W) - max(s, k * W)
        a = acc.get(key)
        lat = wait + dur
        if a is None:
            acc[key] = [1, wait, wait, lat]
        else:
            a[0] += 1
            a[1] += wait
            if wait > a[2]:
                a[2] = wait
            if lat > a[3]:
                a[3] = lat
    names = run.names()
    rows = []
    unknown_ids = []
    unknown = errors = 0
    wsum = 0
    wmax = None
    for key in sorted(acc, key=_sort_key):
        n, ws, wm, lm = acc[key]
        f = _key_fields(key)
        name = None if f["error"] or f["extended"] else names.get(f["id"])
        if f["error"]:
            errors += n
        elif name is None:
            unknown += n
            unknown_ids.append(_key_label(key))
        wsum += ws
        wmax = wm if wmax is None else max(wmax, wm)
        rows.append(IdTiming(label=_key_label(key), id=f["id"], extended=f["extended"], error=f["error"],
                             name=name, count=n, wait_mean_us=ws / n / 1e3, wait_max_us=wm / 1e3,
                             latency_max_us=lm / 1e3 if bit_ns else None))
    frames = sum(r.count for r in rows)
    series: List[Tuple[float, float]] = []
    lmax = lmax_at = lmean = None
    nwin = 0
    if bit_ns and span_start is not None and t_last > span_start:
        k_first = -(-span_start // W)  # first window starting at or after the span start
        k_end = t_last // W  # windows k < k_end end at or before the span end
        series = [(k * W / 1e9, 100.0 * busy.get(k, 0) / W) for k in range(k_first, k_end)]
        nwin = len(series)
        if series:
            lmax_at, lmax = max(series, key=lambda p: p[1])
            lmean = sum(p[1] for p in series) / nwin
        else:  # the span is shorter than one window: the span itself
            lmax = lmean = 100.0 * sum(busy.values()) / (t_last - span_start)
            lmax_at = span_start / 1e9
    return StatsResult(
        path=str(run.path), truncated=run.truncated, truncated_at=run.truncated_at, bit_ns=run.bit_ns,
        window_ms=W / 1e6, windows=nwin, load_max_pct=lmax, load_max_at_s=lmax_at, load_mean_pct=lmean,
        frames=frames, wait_mean_us=(wsum / frames / 1e3) if frames else None,
        wait_max_us=None if wmax is None else wmax / 1e3, error_frames=errors,
        unknown_frames=unknown, unknown_ids=unknown_ids, rows=rows, series=series,
    )


# --------------------------------------------------------------------------- export


@dataclass
class ExportResult:
    path: str
    format: str
    frames: int  # messages handed to the writer
    not_written: int  # of those, frames the format cannot hold (TRC: remote and error frames)
    node: str = DEFAULT_NODE  # the frames this node sent are Tx
    start_time: Optional[str] = None  # the run's wall-clock start (None: unknown, times from 1970)
    time_base: str = ""  # how the file's frame times relate to the run (frame_writers.time_base_text)


def check_export_path(out) -> str:
    """OUT's suffix, checked before anything is read or written (:func:`~smctl.analysis.export_formats.check_output_path`)."""
    return check_output_path(out, EXPORT_FORMATS)


def export(run: CanRun, out, node: str = DEFAULT_NODE) -> ExportResult:
    """Write every frame to ``out`` in the format of its suffix (:mod:`smctl.analysis.frame_writers`), at
    the run's wall-clock start + its log time, Tx for the frames ``node`` sent."""
    from smctl.analysis.frame_writers import open_frame_writer, time_base_text

    out = pathlib.Path(out)
    suffix = check_export_path(out)
    node = parse_node(node)
    try:
        writer = open_frame_writer(suffix, out, run.start_ns, run.start_time, run.dbc)
    except OSError as exc:
        raise UserError(out, None, f"cannot write: {exc.strerror or exc}") from None
    n = dropped = 0
    is_tx = tx_of(node)
    try:
        write = writer.write
        for _topic, t, m in run.log.messages(FRAMES_TOPIC):
            if write(t, m, is_tx(m)):
                n += 1
            else:
                dropped += 1
    except OSError as exc:
        raise UserError(out, None, f"write failed: {exc.strerror or exc}") from None
    finally:
        writer.close()
    return ExportResult(path=str(out), format=EXPORT_FORMATS[suffix], frames=n + dropped, not_written=dropped,
                        node=node, start_time=run.start_time, time_base=time_base_text(run.start_time))
