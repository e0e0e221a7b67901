"""The frame files of ``smctl can export``, one writer per suffix, each stamped as a logger's file is.

Every writer takes the frames as ``write(t, record, sent)``: ``t`` the log time (simulated ns since the
run start, the MCAP ``log_time``), ``record`` the ``/can/frames`` message, ``sent`` whether the chosen
node sent it (Tx); it returns whether the format could hold the frame. A frame's absolute time is the
run's wall-clock start ``start_ns`` (ns since 1970, metadata ``smctl.run`` -> ``start_time``) + ``t``,
and each file says where its own time starts and that its times are the run's simulated times:

========  ==========================================================================================
``.log``  :class:`smctl.analysis.candump.CandumpWriter`: the lines of ``smctl can dump``
``.csv``  :class:`CsvWriter`: absolute time to the ns and the log time in their own columns, data in hex
``.asc``  ``can.ASCWriter``: ``date`` and ``Begin Triggerblock`` at the run's start second (python-can
          writes the milliseconds of those dates without leading zeros, which its reader takes as a
          fraction: a whole second is read back right), a comment event with the start; times from it
``.blf``  ``can.BLFWriter``: the file's start time at the run's start millisecond (what BLF holds), a
          global marker with the start at the start
``.trc``  ``can.TRCWriter``: ``$STARTTIME`` the run's start, offsets = simulated time; a comment line
``.mf4``  ``can.MF4Writer`` (asammdf): the header's start time the run's start, the channels' times the
          simulated seconds (the MCAP log time), the DBC attached, the header comment with the start
========  ==========================================================================================

python-can's writers are used through their public interface (constructor, ``log_event``,
``on_message_received``, ``stop``, the BLF ``start_timestamp`` and TRC ``first_timestamp`` and
``write_header``); only the MF4 start needs two private attributes of ``MF4Writer`` (``_mdf``,
``_start_time``), set in :func:`_mf4_at_run_start` alone: when python-can looks different, the file is
python-can's own (header at the export's time, times relative to it: the absolute times read back are
the same). ``tests/test_cancmd.py`` reads every file back with python-can's readers and asammdf.
"""

from __future__ import annotations

import os
import re
import tempfile
from typing import Optional

from smctl.analysis.candump import CHANNEL, CandumpWriter

__all__ = ["open_frame_writer", "CsvWriter", "time_base_text"]


def time_base_text(start_time: Optional[str]) -> str:
    """How an export's frame times relate to the run: one line for the files and the command's output."""
    if start_time is None:
        return "frame time = log time (simulated time since the run start; the run start is unknown: 1970)"
    return f"frame time = run start {start_time} (UTC) + simulated time (run.mcap log_time)"


def _abs_text(t_ns: int) -> str:
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}"


class CsvWriter:
    """``OUT.csv``: one row per frame. ``timestamp`` s since 1970 (to the ns), ``log_time_ns`` the
    simulated ns since the run start, ``id`` hex (``0x0A9``), ``extended``/``remote``/``error`` 0 or 1,
    ``dlc``, ``data`` hex (``0000000000020000``), ``direction`` Tx/Rx, ``sender`` the node that sent it."""

    COLUMNS = ("timestamp", "log_time_ns", "id", "extended", "remote", "error", "dlc", "data", "direction",
               "sender")

    def __init__(self, out, start_ns: int):
        import csv

        self._f = open(out, "w", encoding="utf-8", newline="")
        self._row = csv.writer(self._f, lineterminator="\r\n").writerow
        self._row(self.COLUMNS)
        self.start_ns = start_ns

    def write(self, t: int, m: dict, sent: bool) -> bool:
        ext = bool(m.get("is_extended"))
        self._row((_abs_text(self.start_ns + t), t, f"0x{m['id']:0{8 if ext else 3}X}", int(ext),
                   int(bool(m.get("is_remote"))), int(bool(m.get("is_error"))), m.get("dlc", len(m["data"])),
                   bytes(m["data"]).hex().upper(), "Tx" if sent else "Rx", str(m.get("sender") or "")))
        return True

    def close(self) -> None:
        self._f.close()


class _PyCan:
    """A python-can writer fed :class:`can.Message` objects at the frames' absolute times."""

    def __init__(self, writer, start_ns: int, relative: bool = False, skip_special: bool = False):
        from smctl.runlog.can_plugin import frame_message

        self.writer = writer
        self.start_ns = 0 if relative else start_ns
        self.skip_special = skip_special  # TRC: remote and error frames (python-can only warns per frame)
        self._message = frame_message

    def write(self, t: int, m: dict, sent: bool) -> bool:
        if self.skip_special and (m.get("is_remote") or m.get("is_error")):
            return False
        msg = self._message(t, m, CHANNEL, self.start_ns, "")
        msg.is_rx = not sent
        self.writer.on_message_received(msg)
        return True

    def close(self) -> None:
        self.writer.stop()


def _asc(out, start_ns, start_time):
    import can

    f = open(out, "w+", encoding="utf-8")
    try:
        w = can.ASCWriter(f)
        w.log_event(f"smctl: {time_base_text(start_time)}; the run start is "
                    f"{(start_ns % 10**9) / 1e9:.6f} s after this block's start", start_ns // 10**9)
        f.flush()
        f.seek(0)
        head = f.read()
        # python-can dates its header "now": the file's date is the run's start, as the trigger block's
        block = re.search(r"^Begin Triggerblock (.*)$", head, re.M | re.I)
        if block:
            head = re.sub(r"^date .*$", lambda _m: f"date {block.group(1)}", head, count=1, flags=re.M)
        f.seek(0)
        f.truncate()
        f.write(head)
    except BaseException:
        f.close()
        raise
    return _PyCan(w, start_ns)


def _blf(out, start_ns, start_time):
    import can

    w = can.BLFWriter(str(out))
    w.start_timestamp = (start_ns // 1_000_000) / 1e3  # the header holds ms; offsets from it carry the rest
    w.log_event(f"smctl: {time_base_text(start_time)}", start_ns / 1e9)
    return _PyCan(w, start_ns)


def _trc(out, start_ns, start_time):
    import can

    w = can.TRCWriter(str(out))
    w.first_timestamp = start_ns / 1e9  # offsets from the run's start: the simulated time
    w.write_header(start_ns / 1e9)
    w.log_event(f";   smctl: {time_base_text(start_time)}", start_ns / 1e9)
    return _PyCan(w, start_ns, skip_special=True)


def _mf4(out, start_ns, start_time, dbc: Optional[bytes]):
    import can

    with tempfile.TemporaryDirectory(prefix="smctl-dbc-") as tmp:
        db_path = None
        if dbc is not None:  # python-can attaches a database it reads from a file; the name is kept
            db_path = os.path.join(tmp, "smctl.dbc")
            with open(db_path, "wb") as f:
                f.write(dbc)
        w = can.io.MF4Writer(str(out), database=db_path)
    relative = _mf4_at_run_start(w, start_ns, f"smctl: {time_base_text(start_time)}")
    return _PyCan(w, start_ns, relative=relative)


def _mf4_at_run_start(w, start_ns: int, comment: str) -> bool:
    """Start the MF4 file at the run's start (python-can starts it at the export's time): its header's
    start time, and 0 as the writer's time origin so the frames go in at their simulated seconds.
    False when the writer does not look as expected (then it is left as python-can made it)."""
    import datetime as dt

    mdf = getattr(w, "_mdf", None)
    header = getattr(mdf, "header", None)
    if header is None or not isinstance(getattr(w, "_start_time", None), float):
        return False
    header.start_time = dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc) + dt.timedelta(microseconds=start_ns // 1000)
    try:
        header.comment = comment
    except (AttributeError, TypeError, ValueError):
        pass
    w._start_time = 0.0
    w.last_timestamp = 0.0
    return True


def open_frame_writer(suffix: str, out, start_ns: int, start_time: Optional[str], dbc: Optional[bytes] = None):
    """The writer of ``OUT`` for its ``suffix`` (one of :data:`smctl.analysis.export_formats.EXPORT_FORMATS`).
    Raises OSError if the file cannot be made."""
    if suffix == ".log":
        return CandumpWriter(out, start_ns)
    if suffix == ".csv":
        return CsvWriter(out, start_ns)
    if suffix == ".asc":
        return _asc(out, start_ns, start_time)
    if suffix == ".blf":
        return _blf(out, start_ns, start_time)
    if suffix == ".trc":
        return _trc(out, start_ns, start_time)
    if suffix == ".mf4":
        return _mf4(out, start_ns, start_time, dbc)
    raise ValueError(f"no frame writer for {suffix!r}")
