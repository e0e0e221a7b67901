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

:class:`McapReader` yields one :class:`can.Message` per ``/can/frames`` message:
``timestamp`` = log time in seconds (simulated time since the run start),
``channel`` "can0" (or the ``channel`` keyword), id / flags / dlc / data from the
record.  A log cut short by a crash is read up to its last complete chunk and a
warning saying so goes to the ``smctl.runlog.can_plugin`` logger.

:class:`McapWriter` writes received messages to ``/can/frames`` with the
contract's ``smctl.CanFrame`` schema (docs/mcap-layout.md): ``sender``
"unknown", ``bits`` computed with :func:`smctl.bus.bits.frame_bit_length` for
classic data/remote frames (0 for error frames and frames longer than 8 bytes),
``wait_ns`` 0 (the waiting time is not in a received message).  Log time is
``round(timestamp * 1e9)`` (a negative or missing timestamp is written as the
previous message's time).  The bit time is not in a received message either:
pass ``bitrate=`` to record it (metadata ``smctl.can``: ``bitrate``,
``bit_ns``), otherwise bus-time figures of ``smctl can list/stats`` stay unknown.

This module is imported by python-can whenever it resolves a suffix, so it only
imports what reading/writing needs (no typer, rich or cantools).
"""

from __future__ import annotations

import logging
import os
from typing import Any, Iterator, Optional

from can.io.generic import MessageReader, MessageWriter
from can.message import Message

from smctl.runlog.contract import FRAMES_TOPIC, RUN_METADATA
from smctl.runlog.logger import McapLogger
from smctl.runlog.mcap.reader import RunLogError, open_run

__all__ = ["McapReader", "McapWriter", "FRAMES_TOPIC", "frame_message", "bit_ns_of"]

log = logging.getLogger("smctl.runlog.can_plugin")

DEFAULT_CHANNEL = "can0"


def _path_of(file) -> str:
    if isinstance(file, (str, os.PathLike)):
        return os.fspath(file)
    name = getattr(file, "name", None)  # an open file: use the file it names
    if isinstance(name, (str, os.PathLike)) and os.path.exists(name):
        return os.fspath(name)
    raise TypeError(
        f"smctl MCAP logs are read and written by path; got {type(file).__name__} {file!r}"
    )


def frame_message(t_ns: int, m: dict, channel: Any = DEFAULT_CHANNEL) -> Message:
    """The :class:`can.Message` of one ``/can/frames`` record logged at ``t_ns``."""
    data = m.get("data") or ()
    return Message(
        timestamp=t_ns / 1e9,
        arbitration_id=m.get("id", 0),
        is_extended_id=bool(m.get("is_extended", False)),
        is_remote_frame=bool(m.get("is_remote", False)),
        is_error_frame=bool(m.get("is_error", False)),
        dlc=m.get("dlc", len(data)),
        data=bytes(data),
        channel=channel,
        check=False,
    )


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
    :raises ValueError: the file is missing or not an MCAP file (message names it)
    """

    def __init__(self, file, channel: Any = DEFAULT_CHANNEL, **kwargs: Any) -> None:
        path = _path_of(file)
        try:
            self._log = open_run(path)
        except RunLogError as exc:
            raise ValueError(str(exc)) from None
        self.channel = channel
        self.truncated = self._log.truncated
        self.truncated_at = self._log.truncated_at
        if self.truncated:
            log.warning(
                "%s: log cut short at byte %s (%s); reading the frames before it",
                self._log.path, self._log.truncated_at, self._log.truncation_reason,
            )

    def __iter__(self) -> Iterator[Message]:
        channel = self.channel
        for _topic, t, m in self._log.messages(FRAMES_TOPIC):
            yield frame_message(t, m, channel)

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
        self._logger.metadata("smctl.can", meta)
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
            "is_error": is_error, "dlc": msg.dlc, "data": list(data), "sender": "unknown",
            "bits": bits, "wait_ns": 0,
        })
        self.count += 1

    def stop(self) -> None:
        self._logger.close()
