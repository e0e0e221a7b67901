"""The run's input/output: the timed CAN bus and the log (:class:`RunIO`), and the sparse events
between control ticks (:class:`EventPump`: bus completions and host cycles, in time order).

Time origin: the host configures the firmware from sim time 0 (parameters, commit, first setpoint,
run); the plant is held at rest meanwhile. The experiment's t = 0 is the completion of the first
SYNC, t0, aligned to the host-cycle grid; the firmware's control grid is t0 + k T (its control timer
is synchronised to SYNC, as in CANopen sync-synchronous operation).
"""

from __future__ import annotations

import json
import sys

from smctl import __version__
from smctl.bus.bits import frame_bit_length, worst_case_bits
from smctl.bus.dbc import load_dbc
from smctl.bus.timed import TimedBus
from smctl.runlog.frames import FrameLog
from smctl.runlog.writer_process import open_log


class BusUnavailable(Exception):
    """The python-can interface of the spec cannot be opened (nothing was run or written)."""

    def __init__(self, interface, channel, exc):
        super().__init__(f"could not open python-can interface {interface!r} (channel {channel!r}): {exc}")


class RunIO:
    """The run's log (with the CAN topics) and the timed bus whose frames it logs.

    ``writer``: where the log is encoded and written (:func:`smctl.runlog.writer_process.open_log`: "auto",
    "process" or "inline"); the file is the same either way.
    """

    def __init__(self, spec, mcap_path, writer="auto"):
        try:  # the bus first: if it cannot be opened, nothing is written
            self.bus = TimedBus(spec.can.bitrate, ["host", "drive"], interface=spec.can.interface,
                                channel=spec.can.channel, on_frame=self.on_frame)
        except Exception as exc:  # noqa: BLE001 (backends raise CanError, OSError, ValueError, ImportError, ...)
            raise BusUnavailable(spec.can.interface, spec.can.channel, exc) from exc
        load_dbc()  # parsed once, before a log writer is forked: both processes need it
        try:
            log = self.log = open_log(mcap_path, chunk_size=spec.log.chunk_size, writer=writer)
        except BaseException:
            self.bus.shutdown()
            raise
        try:
            self._standard, self._dicts, self.event = log.bind(
                FrameLog, (bool(spec.log.decode),), ("standard", "dicts", "event"))
        except BaseException:
            self.bus.shutdown()
            log.close()
            raise

    @property
    def frames(self):
        """Frames completed on the bus so far (each one logged)."""
        return self.bus.frames

    def on_frame(self, f, msg):
        """Log a completed frame: a standard data frame (11-bit id, not remote, not an error frame) with
        the frame's id and length from the frame's values; anything else from ``msg`` as received."""
        data = f.data
        if (msg.arbitration_id == f.can_id and msg.dlc == len(data) and not msg.is_extended_id
                and not msg.is_remote_frame and not msg.is_error_frame):
            self._standard(f.end_ns, f.can_id, f.sender, data, f.bits, f.start_ns - f.ready_ns)
        else:
            self._dicts(f.end_ns, msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame,
                        msg.dlc, data, f.sender, f.bits, f.start_ns - f.ready_ns)

    def close(self):
        """Finish the log and shut the bus down (idempotent): after a normal end, and when a run
        stops by an exception."""
        try:
            self.log.close()
        finally:
            self.bus.shutdown()

    def configure(self, set_now):
        """Run the bus until idle (the start-up frames); returns the time of the last completion."""
        bus = self.bus
        end = 0
        while bus.next_ns < bus.INF:
            end = bus.next_ns
            set_now(end)
            bus.complete()
        return end

    @staticmethod
    def cycle_timing(res, cfg_end):
        """(t0, phase_ns): the experiment's t = 0 and how early each host cycle opens before its tick.

        SYNC wins arbitration against every drive frame, so opened a worst-case 8-byte frame plus
        its own length before the tick it completes before the tick, and the setpoints it latches
        apply at that tick.
        """
        phase_ns = (worst_case_bits(8) + frame_bit_length(0x080, b"")) * res.bit_ns
        host_ns = res.host_ns
        return -(-(cfg_end + phase_ns) // host_ns) * host_ns, phase_ns

    def base_metadata(self, res, spec, spec_text, t0, phase_ns, n_axes, start_time=None):
        from datetime import datetime, timezone

        from smctl.spec.experiment import start_time_text

        start = spec.log.start_time or start_time_text(start_time or datetime.now(timezone.utc))

        return {
            "spec": spec_text,
            "spec_resolved": spec.model_dump_json(),
            "resolved": json.dumps(res.as_dict()),
            "registers": json.dumps(res.compiled.named()),
            "q_formats": json.dumps(res.compiled.formats),
            "lsb": json.dumps(res.compiled.lsb),
            "t0_ns": str(t0),
            "start_time": start,
            "sync_phase_ns": str(phase_ns),
            "controller": res.runs_on,
            "firmware_law": res.firmware_law,
            "axes": str(n_axes),
            "versions": json.dumps({"smctl": __version__, "python": sys.version.split()[0]}),
        }


class EventPump:
    """The sparse events between control ticks, in time order: bus completions and host cycles.

    ``host`` has ``sync(t_ns)`` and ``send_setpoints(t_ns, t_ref_s)``; each cycle opens ``phase_ns``
    before its tick and sends the setpoints for the tick after the next SYNC. A completion and a
    cycle at the same instant: the completion first. Every run's loop calls :meth:`run_until`
    before each tick (the single-axis loop only when an event is due: most of Fig. 1a's 1 us ticks
    have none).
    """

    def __init__(self, bus, host, t0, phase_ns, host_ns, set_now):
        self.bus = bus
        self.host = host
        self.t0 = t0
        self.host_ns = host_ns
        self.set_now = set_now
        self.next_host = t0 - phase_ns
        self.ref_dt = (host_ns + phase_ns) / 1e9

    def run_until(self, t_ns):
        """Process every event at or before ``t_ns``."""
        bus = self.bus
        while True:
            bn = bus.next_ns
            nh = self.next_host
            if bn <= nh:
                if bn > t_ns:
                    return
                self.set_now(bn)
                bus.complete()
            else:
                if nh > t_ns:
                    return
                self.set_now(nh)
                self.host.sync(nh)
                self.host.send_setpoints(nh, (nh - self.t0) / 1e9 + self.ref_dt)
                self.next_host = nh + self.host_ns

    def drain(self, t_end):
        """Finish the frames that complete by ``t_end`` (no new host cycles)."""
        bus = self.bus
        while bus.next_ns <= t_end:
            self.set_now(bus.next_ns)
            bus.complete()
