"""Timed CAN bus: real python-can buses carry the frames, this model decides when.

Each node (host, drive) has its own python-can ``Bus`` on one channel (``interface="virtual"``
by default). A frame queued by a node waits until the bus is idle; when several wait, the lowest
ID wins arbitration (as the wired-AND of the ID bits would decide); the frame then occupies the
bus for its exact bit count (:mod:`smctl.bus.bits`: stuffing, CRC-15, intermission) and is sent
through python-can at its completion time, with that time as its timestamp. Receivers read it
from their own python-can bus and their handlers run at the completion time.

The python-can leg costs time on every frame; its speed-ups (a cheap-to-copy message, refilled
per frame on the virtual interface, and C receive queues) are in :mod:`smctl.bus._pycan_speedups`,
the only module that relies on python-can internals, with python-can's public path as fallback
(``TimedBus(..., speedups=False)`` or ``_pycan_speedups.ENABLED = False`` force it). Frames go
through ``bus.send`` and ``BusABC.recv`` either way.
"""

from __future__ import annotations

import itertools

import can

from smctl.bus import _pycan_speedups
from smctl.bus._pycan_speedups import FastMessage as _Message  # noqa: F401  (RunIO recognises TimedBus's messages)
from smctl.bus.bits import _frame_bit_length, frame_bit_length  # noqa: F401  (the memoised core)

_channel_counter = itertools.count()


class Frame:
    __slots__ = ("can_id", "data", "sender", "ready_ns", "start_ns", "end_ns", "bits", "seq")

    def __init__(self, can_id, data, sender, ready_ns, seq):
        self.can_id = can_id
        self.data = data
        self.sender = sender
        self.ready_ns = ready_ns
        self.seq = seq
        self.start_ns = 0
        self.end_ns = 0
        self.bits = 0


_new_frame = object.__new__


class TimedBus:
    """Bus arbitration and timing over python-can buses, one per node.

    ``nodes`` maps a node name to its receive handler ``handler(can_id, data, t_ns)``.
    ``on_frame(frame, msg)`` is called at each completion with the python-can message as received.
    ``speedups``: use :mod:`smctl.bus._pycan_speedups` where it applies (None: its ``ENABLED``);
    False: python-can's public path only.
    """

    INF = 1 << 62
    #: with the speed-ups, give each virtual bus a C ``queue.SimpleQueue`` as its receive queue
    FAST_QUEUES = True

    def __init__(self, bitrate, node_names, interface="virtual", channel=None, on_frame=None, recv_timeout=None,
                 speedups=None):
        self.bit_ns = 1_000_000_000 // bitrate
        self.interface = interface
        if channel is None and interface == "virtual":  # a private channel per run
            channel = f"smctl-{next(_channel_counter)}"
        self.channel = channel
        kwargs = {"interface": interface, "channel": channel, "bitrate": bitrate}
        if interface == "virtual":
            kwargs = {"interface": "virtual", "channel": channel, "preserve_timestamps": True,
                      "receive_own_messages": False}
        self.buses = {}
        try:
            for name in node_names:
                self.buses[name] = can.Bus(**kwargs)
        except BaseException:
            self.shutdown()  # the ones already open
            raise
        self.speedups = _pycan_speedups.ENABLED if speedups is None else bool(speedups)
        if interface == "virtual" and self.FAST_QUEUES and self.speedups:
            for bus in self.buses.values():
                _pycan_speedups.fast_receive_queue(bus)
        self.handlers = {}
        self.recv_timeout = 0.0 if interface == "virtual" else (recv_timeout or 1.0)
        self.on_frame = on_frame
        self.pending = []
        self.current = None
        self.next_ns = self.INF
        self.seq = 0
        self.busy_ns = 0
        self.frames = 0
        self._delivering = False
        self._routes = None  # see _make_routes

    def attach(self, name, handler):
        self.handlers[name] = handler
        self._routes = None

    def _make_routes(self):
        """sender -> (its ``send(can_id, data, timestamp)`` on its bus, ((name, bus, handler), ...) of the others)."""
        buses = self.buses
        self._routes = {
            sender: (_pycan_speedups.frame_sender(bus, self.speedups),
                     tuple((name, b, self.handlers.get(name)) for name, b in buses.items() if name != sender))
            for sender, bus in buses.items()
        }
        return self._routes

    def send(self, t_ns, sender, can_id, data):
        """Queue a frame from ``sender`` at time ``t_ns``."""
        self.seq = seq = self.seq + 1
        f = _new_frame(Frame)  # Frame(can_id, bytes(data), sender, t_ns, seq) without the call
        f.can_id = can_id
        f.data = data = bytes(data)
        f.sender = sender
        f.ready_ns = t_ns
        f.seq = seq
        f.start_ns = f.end_ns = f.bits = 0
        if self.current is None and not self._delivering:
            if self.pending:  # (not reached: frames wait only while the bus is busy)
                self.pending.append(f)
                self._start(t_ns)
            else:  # idle bus, nothing waiting: the frame starts now, as _start would
                f.start_ns = t_ns
                f.bits = bits = _frame_bit_length(can_id, data, False, False)
                f.end_ns = end = t_ns + bits * self.bit_ns
                self.current = f
                self.next_ns = end
        else:
            self.pending.append(f)

    def _start(self, t_ns):
        pending = self.pending
        if len(pending) == 1:
            f = pending.pop()
        else:
            best = 0
            b = pending[0]
            for i in range(1, len(pending)):
                f = pending[i]
                if f.can_id < b.can_id or (f.can_id == b.can_id and f.seq < b.seq):
                    best = i
                    b = f
            f = pending.pop(best)
        ready = f.ready_ns
        f.start_ns = start = t_ns if t_ns > ready else ready
        f.bits = bits = _frame_bit_length(f.can_id, f.data, False, False)
        f.end_ns = end = start + bits * self.bit_ns
        self.current = f
        self.next_ns = end

    def complete(self):
        """Finish the frame on the bus at ``self.next_ns``: deliver it, start the next one."""
        f = self.current
        t = f.end_ns
        self.current = None
        self.next_ns = self.INF
        self.busy_ns += t - f.start_ns
        self.frames += 1
        send, receivers = (self._routes or self._make_routes())[f.sender]
        send(f.can_id, f.data, t / 1e9)
        received = None
        self._delivering = True
        timeout = self.recv_timeout
        for name, bus, handler in receivers:
            rx = bus.recv(timeout)
            if rx is None:
                raise RuntimeError(f"CAN frame 0x{f.can_id:03X} from {f.sender} did not arrive at {name}")
            if received is None:
                received = rx
            if handler is not None:
                handler(rx.arbitration_id, bytes(rx.data), t)
        self._delivering = False
        if self.on_frame is not None:
            self.on_frame(f, received)
        pending = self.pending
        if pending:
            if len(pending) == 1:  # _start(t) with one frame waiting
                f = pending.pop()
                ready = f.ready_ns
                f.start_ns = start = t if t > ready else ready
                f.bits = bits = _frame_bit_length(f.can_id, f.data, False, False)
                f.end_ns = end = start + bits * self.bit_ns
                self.current = f
                self.next_ns = end
            else:
                self._start(t)

    def shutdown(self):
        for bus in self.buses.values():
            bus.shutdown()
