"""python-can speed-ups of :class:`~smctl.bus.timed.TimedBus`, with python-can's public API as fallback.

The only module of smctl that relies on python-can internals. What it touches (python-can 4.3-4.6):

* ``can.Message``'s slots: :class:`FastMessage` is a subclass that fills them directly (no
  ``Message.__init__`` argument handling) and deep-copies itself in one step (the generic
  ``Message.__deepcopy__`` deep-copies ``data``, a ``bytearray``, through the slow reduce path);
  the virtual bus deep-copies every frame once per receiver, most of a send's time.
* ``VirtualBus.send`` deep-copies the message for each receiver and keeps no reference to it: on
  a ``VirtualBus`` each sender's frames go out in one :class:`FastMessage`, refilled per frame.
* ``VirtualBus``'s receive queue (its ``queue`` attribute, listed in its ``channel`` list, under
  ``can.interfaces.virtual.channels_lock``): :func:`fast_receive_queue` swaps it for a C
  ``queue.SimpleQueue``.

Frames still go through python-can's ``send`` and ``recv``. Each trick is used only if what it
relies on looks as expected: :data:`MESSAGE_OK` (checked once at import: ``can.Message`` has the
expected slots and a :class:`FastMessage` equals, field for field and after a deep copy, the
``can.Message`` built the public way) and the queue checks in :func:`fast_receive_queue`.
Otherwise, or with :data:`ENABLED` ``False`` (or ``fast=False``), the fallback is python-can's
public path: a new ``can.Message(arbitration_id=..., data=..., is_extended_id=False,
timestamp=...)`` per frame, sent with ``bus.send``, and python-can's own receive queues.
"""

from __future__ import annotations

import contextlib
import copy
import queue

import can

#: False: every TimedBus opened afterwards takes the public path (tests compare the two)
ENABLED = True

_SLOTS = frozenset({"arbitration_id", "bitrate_switch", "channel", "data", "dlc", "error_state_indicator",
                    "is_error_frame", "is_extended_id", "is_fd", "is_remote_frame", "is_rx", "timestamp"})


class FastMessage(can.Message):
    """A :class:`can.Message` that is cheap to build and to deep-copy.

    Adds no state; :meth:`standard` gives the slot values of ``can.Message(arbitration_id=...,
    data=..., is_extended_id=False, timestamp=...)``; a deep copy is a new message with every slot
    copied and a new ``bytearray`` of the data (``channel`` is a string or None here, immutable).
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
        m = FastMessage.__new__(FastMessage)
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


def _fields(m):
    return tuple((name, getattr(m, name)) for name in sorted(_SLOTS))


def _message_ok() -> bool:
    """Whether :class:`FastMessage` gives what python-can's public constructor and deep copy give."""
    try:
        slots = set()
        for klass in can.Message.__mro__:
            slots.update(getattr(klass, "__slots__", ()))
        if slots - {"__weakref__"} != _SLOTS:
            return False
        for channel in (None, "ch"):
            fast = FastMessage.standard(0x123, b"\x01\x02\xff", 1.25)
            ref = can.Message(arbitration_id=0x123, data=b"\x01\x02\xff", is_extended_id=False, timestamp=1.25)
            fast.channel = ref.channel = channel
            fast_copy, ref_copy = copy.deepcopy(fast), copy.deepcopy(ref)
            if (_fields(fast) != _fields(ref) or _fields(fast_copy) != _fields(ref_copy)
                    or type(fast_copy) is not FastMessage or fast_copy.data is fast.data
                    or type(fast_copy.data) is not type(ref_copy.data)):
                return False
        return True
    except Exception:  # noqa: BLE001 - anything unexpected: the public path
        return False


#: FastMessage behaves as a public can.Message here (checked at import)
MESSAGE_OK = _message_ok()


def _virtual_bus_class():
    try:
        from can.interfaces import virtual
    except ImportError:  # pragma: no cover
        return None, None
    return getattr(virtual, "VirtualBus", None), getattr(virtual, "channels_lock", None)


def _use(fast):
    return (ENABLED if fast is None else bool(fast)) and MESSAGE_OK


def frame_sender(bus, fast=None):
    """``send(can_id, data, timestamp)``: send a standard (11-bit) data frame on python-can ``bus``.

    Fast path: on a ``VirtualBus`` one :class:`FastMessage` per sender, refilled per frame; on
    other interfaces a new :class:`FastMessage` per frame. Public path: a new ``can.Message``.
    ``fast``: None follows :data:`ENABLED`.
    """
    bus_send = bus.send
    if not _use(fast):
        Message = can.Message

        def send(can_id, data, timestamp):
            bus_send(Message(arbitration_id=can_id, data=data, is_extended_id=False, timestamp=timestamp))
    elif type(bus) is _virtual_bus_class()[0]:
        msg = FastMessage.standard(0, b"", 0.0)

        def send(can_id, data, timestamp):
            msg.timestamp = timestamp
            msg.arbitration_id = can_id
            msg.data = bytearray(data)
            msg.dlc = len(data)
            bus_send(msg)
    else:
        standard = FastMessage.standard

        def send(can_id, data, timestamp):
            bus_send(standard(can_id, data, timestamp))
    return send


def fast_receive_queue(bus, fast=None) -> bool:
    """Give a python-can virtual bus a C ``queue.SimpleQueue`` as receive queue; True if done.

    ``VirtualBus`` keeps one ``queue.Queue`` per bus (unbounded with the default
    ``rx_queue_size=0``) and lists it in its channel's list; its ``send`` calls ``put(copy,
    block=True, timeout=...)`` on every other bus's queue, its ``_recv_internal`` calls
    ``get(block=True, timeout=...)`` (``queue.Empty`` when nothing came) and ``shutdown`` removes
    it from the channel's list. ``queue.SimpleQueue`` has the same ``put``/``get`` signatures and
    semantics (unbounded FIFO, thread-safe, ``queue.Empty`` on timeout) in C, where ``queue.Queue``
    runs about ten Python-level calls per message. Done only if the bus looks exactly like that (a
    ``VirtualBus`` whose ``queue`` is an empty unbounded ``queue.Queue`` listed once in its
    ``channel``); otherwise the bus keeps python-can's own queue. ``fast``: None follows
    :data:`ENABLED`.
    """
    if not (ENABLED if fast is None else fast):
        return False
    virtual_bus, lock = _virtual_bus_class()
    if virtual_bus is None or type(bus) is not virtual_bus:
        return False
    with lock if lock is not None else contextlib.nullcontext():  # python-can's lock for channel lists
        q = getattr(bus, "queue", None)
        channel = getattr(bus, "channel", None)
        if (type(q) is not queue.Queue or q.maxsize != 0 or not q.empty() or not isinstance(channel, list)
                or sum(c is q for c in channel) != 1):
            return False
        sq = queue.SimpleQueue()
        channel[next(i for i, c in enumerate(channel) if c is q)] = sq
        bus.queue = sq
    return True
