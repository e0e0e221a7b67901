"""candump -L lines: the one text format of ``smctl can dump`` and ``smctl can export OUT.log``.

A line is what can-utils' ``candump -L -x`` writes for a classic frame, which both python-can's
``can.CanutilsLogReader`` and cantools' ``-L`` parser (``CandumpDefaultLogPattern``) read::

    (1714566896.789063) can0 080# T
    (1714566896.789188) can0 0A9#0000000000020000 R

* the time: seconds since 1970 zero-padded to 10 digits, microseconds truncated like the kernel's
  timeval; a frame's time is the run's wall-clock start (metadata ``smctl.run`` -> ``start_time``)
  plus its log time (the simulated ns of ``run.mcap``), as a logger on the bus would stamp it;
* 3 hex digits for a standard ID, 8 for an extended one, uppercase data, ``R`` (+ the DLC when not
  0) for a remote frame, error frames with ``CAN_ERR_FLAG | CAN_ERR_BUSERROR`` in the ID;
* the direction, from the point of view of one node: `` T`` for a frame it sent, `` R`` for one it
  received (python-can reads it into ``Message.is_rx``; cantools' pattern ends in ``(\\s+[RT])?$``;
  can-utils' log2asc writes it as ``Tx``/``Rx``).

python-can's reader takes frame lines only: any other text on a line, and any comment line, stops
it (``ValueError``); cantools' parser skips lines it does not match and rejects any text after the
direction. So the DBC-decoded signals of ``can dump --decode`` go on lines of their own starting
with :data:`DECODED_PREFIX` (comments to can-utils and cantools), and never into the log itself.
"""

from __future__ import annotations

CHANNEL = "can0"
CAN_ERR_FLAG = 0x20000000  # linux/can.h: error frame flag in the CAN id
CAN_ERR_BUSERROR = 0x00000080  # error class "bus error" (what python-can writes too)
CAN_ERR_MASK = 0x1FFFFFFF

#: the start of a line with a frame's decoded signals (not a frame line to any candump reader)
DECODED_PREFIX = "# :: "


def frame_field(m: dict, channel: str = CHANNEL) -> str:
    """``can0 029#`` + payload part, as can-utils' sprint_canframe writes a classic frame."""
    cid = m["id"]
    if m.get("is_error"):
        head = f"{channel} {CAN_ERR_FLAG | CAN_ERR_BUSERROR | (cid & CAN_ERR_MASK):08X}#"
    elif m.get("is_extended"):
        head = f"{channel} {cid & CAN_ERR_MASK:08X}#"
    else:
        head = f"{channel} {cid & 0x7FF:03X}#"
    if m.get("is_remote") and not m.get("is_error"):
        dlc = m.get("dlc") or 0
        return head + (f"R{dlc:X}" if 0 < dlc <= 8 else "R")
    return head + bytes(m["data"]).hex().upper()


def candump_line(t_ns: int, m: dict, sent: bool, channel: str = CHANNEL) -> str:
    """One frame at ``t_ns`` (ns since 1970) as ``candump -L -x`` writes it, without the newline:
    ``(1714566896.789188) can0 0A9#0000000000020000 R`` (``T`` when ``sent``)."""
    sec, ns = divmod(t_ns, 1_000_000_000)
    return f"({sec:010d}.{ns // 1000:06d}) {frame_field(m, channel)} {'T' if sent else 'R'}"


class CandumpWriter:
    """``OUT.log`` of ``smctl can export``: the lines of ``smctl can dump`` (:func:`candump_line`) for
    frames logged at ``t`` (log time, ns) of a run that started at ``start_ns`` (ns since 1970)."""

    def __init__(self, out, start_ns: int, channel: str = CHANNEL):
        self._f = open(out, "w", encoding="ascii", newline="\n")
        self.start_ns = start_ns
        self.channel = channel

    def write(self, t: int, m: dict, sent: bool) -> bool:
        self._f.write(candump_line(self.start_ns + t, m, sent, self.channel) + "\n")
        return True

    def close(self) -> None:
        self._f.close()
