"""python-can plugin: read and write smctl MCAP run logs as CAN logs (suffix ``.mcap``).

Registered through the entry-point groups ``can.io.message_reader`` and
``can.io.message_writer`` (pyproject.toml) under the name ``.mcap``: python-can
4.6 looks plugins up by ``entry_point.name == suffix`` (``can/io/player.py``
``_update_reader_plugins``, ``can/io/logger.py`` ``_update_writer_plugins``; the
suffix is lower-cased and keeps its dot).  So, once the package is installed::

    python -m can.logconvert results/<spec>/<time>/run.mcap out.asc
    python -m can.player -i virtual results/<spec>/<time>/run.mcap
    can.LogReader("run.mcap")        # -> McapReader
    can.Logger("capture.mcap")       # -> McapWriter

:class:`McapReader` yields one :class:`can.Message` per ``/can/frames`` message, as a
logger on the bus would have recorded it: ``timestamp`` = the run's wall-clock start
(metadata ``smctl.run`` -> ``start_time``) + the log time (simulated time since the
run start), in seconds since 1970; ``is_rx`` False for the frames the chosen node sent
(``node`` keyword, default "host"), True for the others; ``channel`` "can0" (or the
``channel`` keyword), id / flags / dlc / data from the record.  A log without the
start (written before it was recorded) counts from 0 (1970) and a warning says so;
so does a log cut short by a crash, read up to its last complete chunk (warnings go
to the ``smctl.runlog.can_plugin`` logger).

:class:`McapWriter` writes received messages to ``/can/frames`` with the
contract's ``smctl.CanFrame`` schema (docs/mcap-layout.md): ``sender``
"host" for a message the logging bus sent (``is_rx`` False), else "unknown"
(so the reader's default node gives the same directions back), ``bits`` computed
with :func:`smctl.bus.bits.frame_bit_length` for
classic data/remote frames (0 for error frames and frames longer than 8 bytes),
``wait_ns`` 0 (the waiting time is not in a received message).  Log time is
``round(timestamp * 1e9)`` (a negative or missing timestamp is written as the
previous message's time): the messages' own time, so such a log has no ``smctl.run``
start and its reader adds nothing.  The bit time is not in a received message either:
pass ``bitrate=`` to record it (metadata ``smctl.can``: ``bitrate``,
``bit_ns``), otherwise bus-time figures of ``smctl can list/stats`` stay unknown.

This module is imported by python-can whenever it resolves a suffix, so it only
imports what reading/writing needs (no typer, rich or cantools).
"""

from __future__ import annotations

import logging
import os
from typing import Any, Iterator, Optional, Tuple

from can.io.generic import MessageReader, MessageWriter
from can.message import Message

from smctl.runlog.contract import CAN_METADATA, FRAMES_TOPIC, RUN_METADATA
from smctl.runlog.logger import McapLogger
from smctl.runlog.mcap.reader import RunLogError, open_run

__all__ = ["McapReader", "McapWriter", "FRAMES_TOPIC", "NODES", "VIEWPOINTS", "tx_of", "frame_message", "bit_ns_of", "start_of",
           "check_node"]

log = logging.getLogger("smctl.runlog.can_plugin")

DEFAULT_CHANNEL = "can0"
#: the bus nodes a run's frames name as their ``sender`` (smctl.sim.runio opens the bus with these)
NODES = ("host", "drive")
DEFAULT_NODE = "host"
#: one drive of several (``drive5``: the drive of node id 5, axis 0; IDs ``node_id << 5 | cmd``)
DRIVE_IDS = (5, 6, 7)
VIEWPOINTS = NODES + tuple(f"drive{n}" for n in DRIVE_IDS)


def _path_of(file) -> str:
    if isinstance(file, (str, os.PathLike)):
        return os.fspath(file)
    name = getattr(file, "name", None)  # an open file: use the file it names
    if isinstance(name, (str, os.PathLike)) and os.path.exists(name):
        return os.fspath(name)
    raise TypeError(
        f"smctl MCAP logs are read and written by path; got {type(file).__name__} {file!r}"
    )


def tx_of(node: str):
    """``is_tx(record)``: whether a ``/can/frames`` record was sent by ``node`` (:data:`VIEWPOINTS`):
    ``host``, ``drive`` (any drive) or one drive, ``drive5`` .. ``drive7``, whose frames are the
    drive's with its node id in the ID (the host's frames to it carry that id too, and stay Rx)."""
    if node.startswith("drive") and node != "drive":
        nid = int(node[5:])
        return lambda m: m.get("sender") == "drive" and (m.get("id", 0) >> 5) == nid
    return lambda m: m.get("sender") == node


def frame_message(t_ns: int, m: dict, channel: Any = DEFAULT_CHANNEL, start_ns: int = 0,
                  node: str = DEFAULT_NODE, is_tx=None) -> Message:
    """The :class:`can.Message` of one ``/can/frames`` record logged at ``t_ns``: at ``start_ns + t_ns``
    (ns since 1970), sent (``is_rx`` False) when ``node`` is its sender (``is_tx``: :func:`tx_of`'s
    predicate, if the caller has one)."""
    data = m.get("data") or ()
    return Message(
        timestamp=(start_ns + t_ns) / 1e9,
        arbitration_id=m.get("id", 0),
        is_extended_id=bool(m.get("is_extended", False)),
        is_remote_frame=bool(m.get("is_remote", False)),
        is_error_frame=bool(m.get("is_error", False)),
        is_rx=not (is_tx(m) if is_tx is not None else m.get("sender") == node),
        dlc=m.get("dlc", len(data)),
        data=bytes(data),
        channel=channel,
        check=False,
    )


def check_node(node: str) -> str:
    """``node`` if it is one of :data:`VIEWPOINTS`; ValueError otherwise."""
    if node not in VIEWPOINTS:
        raise ValueError(f"expected one of {', '.join(VIEWPOINTS)} (the node whose frames are Tx; drive: every "
                         f"drive, drive5..drive7: the drive of that node id), got {node!r}")
    return node


def start_of(metadata: dict) -> Tuple[int, Optional[str], Optional[str]]:
    """``(start_ns, start_time, note)``: the wall-clock time of log time 0 in ns since 1970 and as recorded
    (``smctl.run`` -> ``start_time``, ISO 8601 UTC), and a note for the user when it is not known.

    A log written by :class:`McapWriter` (metadata ``smctl.can``, no ``smctl.run``) logs the messages'
    own timestamps: 0, no note. Any other log without a valid start (a run logged before the start was
    recorded): 0 (1970-01-01) and a note saying so.
    """
    import datetime as dt

    run = metadata.get(RUN_METADATA)
    text = (run or {}).get("start_time")
    if text is None and run is None and CAN_METADATA in metadata:
        return 0, None, None
    if text is not None:
        try:
            d = dt.datetime.fromisoformat(str(text).replace("Z", "+00:00"))
            if d.utcoffset() is not None:
                us = (d - dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)) // dt.timedelta(microseconds=1)
                return us * 1000, str(text), None
        except ValueError:
            pass
        why = f"metadata {RUN_METADATA} start_time {text!r} is not an ISO 8601 time with a time zone"
    else:
        why = f"no run start in the metadata ({RUN_METADATA} start_time: a log written before it was recorded)"
    return 0, None, f"{why}; frame times are log times since 1970-01-01 00:00:00 UTC"


def bit_ns_of(metadata: dict) -> Optional[int]:
    """The bit time (ns) recorded in a log's metadata, or None.

    ``smctl.run`` -> ``resolved`` (JSON) -> ``bit_ns`` for a run; ``smctl.can`` ->
    ``bit_ns`` for a log written by :class:`McapWriter` with ``bitrate=``.
    """
    import json

    run = metadata.get(RUN_METADATA) or {}
    try:
        v = json.loads(run.get("resolved", "")).get("bit_ns")
        if isinstance(v, (int, float)) and v > 0:
            return int(v)
    except (ValueError, AttributeError):
        pass
    try:
        v = int((metadata.get("smctl.can") or {}).get("bit_ns", ""))
        return v if v > 0 else None
    except ValueError:
        return None


class McapReader(MessageReader):
    """Iterate the CAN frames (``/can/frames``) of an smctl MCAP log as :class:`can.Message`.

    :param file: the ``.mcap`` file (or a run directory containing ``run.mcap``)
    :param channel: the ``channel`` given to every message (default "can0")
    :param node: the node whose frames are sent (``is_rx`` False): "host" (default), "drive" (every
        drive) or one drive, "drive5" .. "drive7"
    :raises ValueError: the file is missing or not an MCAP file (message names it), or an unknown node
    """

    def __init__(self, file, channel: Any = DEFAULT_CHANNEL, node: str = DEFAULT_NODE, **kwargs: Any) -> None:
        path = _path_of(file)
        self.node = check_node(node)
        try:
            self._log = open_run(path)
            self.start_ns, self.start_time, note = start_of(self._log.metadata())
        except RunLogError as exc:
            raise ValueError(str(exc)) from None
        if note:
            log.warning("%s: %s", self._log.path, note)
        self.channel = channel
        self.truncated = self._log.truncated
        self.truncated_at = self._log.truncated_at
        if self.truncated:
            log.warning(
                "%s: log cut short at byte %s (%s); reading the frames before it",
                self._log.path, self._log.truncated_at, self._log.truncation_reason,
            )

    def __iter__(self) -> Iterator[Message]:
        channel, start, node, is_tx = self.channel, self.start_ns, self.node, tx_of(self.node)
        for _topic, t, m in self._log.messages(FRAMES_TOPIC):
            yield frame_message(t, m, channel, start, node, is_tx)

    def stop(self) -> None:  # nothing is kept open between reads
        pass


class McapWriter(MessageWriter):
    """Write received :class:`can.Message` objects to ``/can/frames`` of a new MCAP log.

    :param file: path of the ``.mcap`` file to create
    :param bitrate: the bus bit rate (bit/s), recorded as metadata ``smctl.can``
    :param chunk_size: MCAP chunk size (bytes, uncompressed)
    """

    def __init__(
        self,
        file,
        bitrate: Optional[int] = None,
        append: bool = False,
        chunk_size: int = 64 * 1024,
        **kwargs: Any,
    ) -> None:
        if append:
            raise ValueError(f"{type(self).__name__} cannot append to an existing MCAP file")
        from smctl.runlog.schemas import CAN_FRAME

        self._logger = McapLogger(_path_of(file), chunk_size=chunk_size)
        self._channel = self._logger.channel(FRAMES_TOPIC, "smctl.CanFrame", CAN_FRAME)
        meta = {"writer": "smctl.runlog.can_plugin.McapWriter"}
        if bitrate:
            bitrate = int(bitrate)
            if bitrate <= 0:
                raise ValueError(f"bitrate must be positive, got {bitrate}")
            meta["bitrate"] = str(bitrate)
            meta["bit_ns"] = str(1_000_000_000 // bitrate)
        self._logger.metadata(CAN_METADATA, meta)
        self._last_ns = 0
        self.count = 0

    def on_message_received(self, msg: Message) -> None:
        from smctl.bus.bits import frame_bit_length

        ts = msg.timestamp
        t = round(ts * 1e9) if ts is not None and ts >= 0 else self._last_ns
        self._last_ns = t
        data = bytes(msg.data or b"")
        is_ext = bool(msg.is_extended_id)
        is_remote = bool(msg.is_remote_frame)
        is_error = bool(msg.is_error_frame)
        bits = 0
        if not is_error and not msg.is_fd and len(data) <= 8 and msg.dlc <= 8:
            try:
                bits = frame_bit_length(
                    msg.arbitration_id, bytes(msg.dlc) if is_remote else data, is_ext, is_remote
                )
            except ValueError:  # an ID out of range for its format
                bits = 0
        self._logger.log(self._channel, t, {
            "timestamp": {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000},
            "id": msg.arbitration_id, "is_extended": is_ext, "is_remote": is_remote,
            "is_error": is_error, "dlc": msg.dlc, "data": list(data),
            "sender": DEFAULT_NODE if msg.is_rx is False else "unknown",
            "bits": bits, "wait_ns": 0,
        })
        self.count += 1

    def stop(self) -> None:
        self._logger.close()
