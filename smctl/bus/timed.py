"""Timed CAN bus: real python-can buses carry the frames, this model decides when.

Each node (host, drive) has its own python-can ``Bus`` on one channel (``interface="virtual"``
by default). A frame queued by a node waits until the bus is idle; when several wait, the lowest
ID wins arbitration (as the wired-AND of the ID bits would decide); the frame then occupies the
bus for its exact bit count (:mod:`smctl.bus.bits`: stuffing, CRC-15, intermission) and is sent
through python-can at its completion time, with that time as its timestamp. Receivers read it
from their own python-can bus and their handlers run at the completion time.

Cost of the python-can leg (every frame, so it matters): the message is a :class:`_Message`
(a ``can.Message`` that is cheap to build and to deep-copy), one per sending node, refilled
for each frame on the virtual interface (``VirtualBus.send`` deep-copies it for the receivers
and keeps no reference); and each virtual bus's receive queue is a C ``queue.SimpleQueue``
instead of a ``queue.Queue`` (:func:`_use_simple_queue`; ``TimedBus.FAST_QUEUES = False``
turns that off). Frames still go through ``VirtualBus.send`` and ``BusABC.recv``.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import queue

import can

from smctl.bus.bits import _frame_bit_length, frame_bit_length  # noqa: F401  (the memoised core)

_channel_counter = itertools.count()


class _Message(can.Message):
    """A :class:`can.Message` that is cheap to build and to deep-copy.

    The virtual bus deep-copies every message once per receiver (``copy.deepcopy``), and the
    generic ``Message.__deepcopy__`` goes through ``copy.deepcopy`` again for ``channel`` and
    ``data`` (a ``bytearray``: the slow reduce/reconstruct path); most of a send's time. This
    subclass adds no state and copies the same way: a new message with every slot copied and
    a new ``bytearray`` of the data (``channel`` is a string or None here, immutable). It is
    built without ``Message.__init__``'s argument handling, with the same slot values as
    ``can.Message(arbitration_id=..., data=..., is_extended_id=False, timestamp=...)``.
    """

    __slots__ = ()

    @classmethod
    def standard(cls, can_id, data, timestamp):
        m = cls.__new__(cls)
        m.timestamp = timestamp
        m.arbitration_id = can_id
        m.is_extended_id = False
        m.is_remote_frame = False
        m.is_error_frame = False
        m.channel = None
        m.is_fd = False
        m.is_rx = True
        m.bitrate_switch = False
        m.error_state_indicator = False
        m.data = bytearray(data)
        m.dlc = len(data)
        return m

    def __deepcopy__(self, memo):
        m = _Message.__new__(_Message)
        m.timestamp = self.timestamp
        m.arbitration_id = self.arbitration_id
        m.is_extended_id = self.is_extended_id
        m.is_remote_frame = self.is_remote_frame
        m.is_error_frame = self.is_error_frame
        channel = self.channel
        m.channel = channel if channel is None or channel.__class__ is str else copy.deepcopy(channel, memo)
        m.is_fd = self.is_fd
        m.is_rx = self.is_rx
        m.bitrate_switch = self.bitrate_switch
        m.error_state_indicator = self.error_state_indicator
        m.data = bytearray(self.data)
        m.dlc = self.dlc
        return m


def _use_simple_queue(bus):
    """Swap a python-can virtual bus's receive queue for an equivalent, cheaper one.

    ``VirtualBus`` keeps one ``queue.Queue`` per bus (unbounded with the default
    ``rx_queue_size=0``) and lists it in its channel's list; its ``send`` deep-copies the message
    and calls ``put(copy, block=True, timeout=...)`` on every other bus's queue, its
    ``_recv_internal`` calls ``get(block=True, timeout=...)`` (``queue.Empty`` when nothing
    came) and ``shutdown`` removes it from the channel's list. That is all it does with it.
    ``queue.SimpleQueue`` has the same ``put``/``get`` signatures and semantics (unbounded FIFO,
    thread-safe, ``queue.Empty`` on timeout) implemented in C, where ``queue.Queue`` runs about
    ten Python-level calls (lock, conditions, notify) per message. Messages still go through
    python-can's ``send`` and ``recv``. Done only if the bus looks exactly like that (a
    ``VirtualBus`` whose ``queue`` is an empty unbounded ``queue.Queue`` listed once in its
    ``channel``), so another python-can version is simply left as it is.
    """
    try:
        from can.interfaces import virtual
    except ImportError:  # pragma: no cover
        return False
    with getattr(virtual, "channels_lock", contextlib.nullcontext()):  # python-can's lock for channel lists
        q = getattr(bus, "queue", None)
        channel = getattr(bus, "channel", None)
        if (type(bus) is not getattr(virtual, "VirtualBus", None) or type(q) is not queue.Queue or q.maxsize != 0
                or not q.empty() or not isinstance(channel, list) or sum(c is q for c in channel) != 1):
            return False
        sq = queue.SimpleQueue()
        channel[next(i for i, c in enumerate(channel) if c is q)] = sq
        bus.queue = sq
    return True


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
    """

    INF = 1 << 62
    #: give each virtual bus a C ``queue.SimpleQueue`` as its receive queue (see _use_simple_queue)
    FAST_QUEUES = True

    def __init__(self, bitrate, node_names, interface="virtual", channel=None, on_frame=None, recv_timeout=None):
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
        if interface == "virtual" and self.FAST_QUEUES:
            for bus in self.buses.values():
                _use_simple_queue(bus)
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
        """sender -> (its bus, its reusable message or None, ((name, bus, handler), ...) of the others).

        The virtual bus deep-copies a sent message for every receiver and keeps no reference
        to it, so each sender's frames go out in one message object, refilled per frame; other
        interfaces get a new message per frame.
        """
        buses = self.buses
        reuse = self.interface == "virtual"
        self._routes = {
            sender: (bus, _Message.standard(0, b"", 0.0) if reuse else None,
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
        tx_bus, msg, receivers = (self._routes or self._make_routes())[f.sender]
        data = f.data
        if msg is None:
            msg = _Message.standard(f.can_id, data, t / 1e9)
        else:
            msg.timestamp = t / 1e9
            msg.arbitration_id = f.can_id
            msg.data = bytearray(data)
            msg.dlc = len(data)
        tx_bus.send(msg)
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
