"""Contract of smctl.bus._pycan_speedups: TimedBus with the python-can speed-ups equals python-can's public path.

The public path (``speedups=False``: a new ``can.Message(...)`` per frame, python-can's own
``queue.Queue`` receive queues, its own deep copy) is the reference. A random stream of frames
from three nodes, with replies sent from inside the receive handlers, is run both ways: every
node must receive the same messages (every public field of ``can.Message``: id, data, dlc,
timestamp, flags, channel, direction) in the same order, every handler and ``on_frame`` call
must be the same, and each received message must equal the ``can.Message`` built the public way
for its frame. Then a real run of experiments/fig1c_eq42.yaml with the speed-ups off must log the
same messages on every topic as with them on, byte for byte (the run logs a standard frame the same
way whichever message class python-can delivers it in). The speed-ups must be
in effect for the python-can versions pyproject.toml allows, and be left out where python-can
looks different.
"""

from __future__ import annotations

import copy
import json
import queue
import random

import can
import pytest
from can.interfaces.virtual import VirtualBus

from smctl.bus import _pycan_speedups
from smctl.bus._pycan_speedups import FastMessage
from smctl.bus.timed import TimedBus

from _runlog_payloads import run_payloads

FIELDS = ("arbitration_id", "dlc", "timestamp", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
          "is_rx", "channel", "bitrate_switch", "error_state_indicator")
NODES = ("host", "drive", "aux")


def fields(m):
    """Every public field of a python-can message (data as bytes, with its type's name)."""
    return tuple(getattr(m, k) for k in FIELDS) + (bytes(m.data), type(m.data).__name__)


def random_stream(seed, n=1500):
    """[(ready time ns, sender, id, data)] in time order: bursts (arbitration), gaps (an idle bus),
    repeated ids from different senders, empty and 8-byte payloads."""
    rnd = random.Random(seed)
    t = 0
    out = []
    for _ in range(n):
        t += rnd.choice((0, 0, 500, 7_000, 60_000, 250_000))
        n_bytes = rnd.choice((0, 1, 2, 6, 8, 8))
        out.append((t, rnd.choice(NODES), rnd.choice((0x000, 0x080, 0x123, 0x123, 0x7FF, rnd.randrange(0x800))),
                    bytes(rnd.randrange(256) for _ in range(n_bytes))))
    return out


def run_stream(stream, speedups):
    """Everything observable of a TimedBus over ``stream``: on_frame calls, handler calls and the
    python-can messages each node's bus returned, in order; the number of replies sent from
    handlers; and the bus (shut down)."""
    on_frame, handled, received, replies = [], [], [], []
    bus = TimedBus(1_000_000, NODES, channel="contract-stream", on_frame=lambda f, msg: on_frame.append(
        (f.can_id, f.data, f.sender, f.ready_ns, f.start_ns, f.end_ns, f.bits, f.seq, fields(msg), type(msg))),
        speedups=speedups)
    for name, b in bus.buses.items():
        def recv(timeout=None, _recv=b.recv, _name=name):  # the node's python-can bus, as it answers
            m = _recv(timeout)
            received.append((_name, fields(m), type(m)))
            return m
        b.recv = recv

    def handler(name):
        def h(can_id, data, t):
            handled.append((name, can_id, data, t))
            if name == "drive" and can_id == 0x123 and data[:1] and data[0] & 1:  # a reply during delivery
                replies.append(t)
                bus.send(t, "drive", 0x0A0 + (data[0] & 0x0F), data[::-1])
        return h

    for name in NODES:
        bus.attach(name, handler(name))
    i = 0
    while i < len(stream) or bus.next_ns < bus.INF:
        if i < len(stream) and stream[i][0] <= bus.next_ns:
            bus.send(*stream[i])
            i += 1
        else:
            bus.complete()
    bus.shutdown()
    return on_frame, handled, received, len(replies), bus


@pytest.mark.parametrize("seed", [1, 2])
def test_random_stream_same_with_and_without_speedups(seed):
    stream = random_stream(seed)
    fast = run_stream(stream, speedups=True)
    public = run_stream(stream, speedups=False)
    on_fast, handled_fast, rx_fast, replies_fast, bus_fast = fast
    on_public, handled_public, rx_public, replies, bus_public = public
    # both paths were taken: fast messages and C queues, or python-can's own everything
    assert {t for *_, t in rx_fast} == {FastMessage} and {t for *_, t in rx_public} == {can.Message}
    assert all(type(b.queue) is queue.SimpleQueue for b in bus_fast.buses.values())
    assert all(type(b.queue) is queue.Queue for b in bus_public.buses.values())
    # the same observable behaviour (the message classes aside)
    assert [r[:2] for r in rx_fast] == [r[:2] for r in rx_public]
    assert handled_fast == handled_public
    assert [c[:-1] for c in on_fast] == [c[:-1] for c in on_public]
    assert replies_fast == replies > 50  # frames queued from inside a handler
    assert len(on_public) == len(stream) + replies
    # and what python-can's public constructor gives for each frame, delivered to every other node in order
    expected_rx = []
    for can_id, data, sender, _ready, _start, end, *_ in on_public:
        want = can.Message(arbitration_id=can_id, data=data, is_extended_id=False, timestamp=end / 1e9,
                           channel=bus_public.channel, is_rx=True)
        expected_rx += [(name, fields(want)) for name in NODES if name != sender]
    assert [r[:2] for r in rx_public] == expected_rx
    assert handled_public == [(name, fr[0], fr[1], fr[5]) for fr in on_public for name in NODES if name != fr[2]]


def test_module_switch_forces_the_public_path(monkeypatch):
    monkeypatch.setattr(_pycan_speedups, "ENABLED", False)
    on_frame, _, received, _, bus = run_stream(random_stream(3, n=50), speedups=None)
    assert not bus.speedups
    assert {t for *_, t in received} == {can.Message} and {c[-1] for c in on_frame} == {can.Message}
    assert all(type(b.queue) is queue.Queue for b in bus.buses.values())


def test_speedups_in_effect_for_this_python_can():
    """pyproject.toml's python-can bounds are the versions this passes on: the fast path must not
    have turned itself off there."""
    assert _pycan_speedups.MESSAGE_OK, can.__version__
    b = can.Bus(interface="virtual", channel="contract-fast", preserve_timestamps=True)
    try:
        assert _pycan_speedups.fast_receive_queue(b)
        assert type(b.queue) is queue.SimpleQueue
    finally:
        b.shutdown()


def test_fast_message_is_a_public_message():
    """FastMessage.standard and its deep copy give the fields of python-can's own constructor and copy."""
    rnd = random.Random(5)
    for _ in range(200):
        cid, data, ts = rnd.randrange(0x800), bytes(rnd.randrange(256) for _ in range(rnd.randrange(9))), rnd.random()
        fast = FastMessage.standard(cid, data, ts)
        ref = can.Message(arbitration_id=cid, data=data, is_extended_id=False, timestamp=ts)
        assert fields(fast) == fields(ref)
        for m in (fast, ref):
            m.channel = "ch"
        fast_copy, ref_copy = copy.deepcopy(fast), copy.deepcopy(ref)
        assert fields(fast_copy) == fields(ref_copy) and fast_copy.data is not fast.data
        assert fast_copy.equals(ref_copy, timestamp_delta=0.0)


def test_python_can_looking_different_gives_the_public_path(monkeypatch):
    """Internals not as expected: the message check fails, queues stay python-can's own."""
    init = can.Message.__init__

    def init_with_other_defaults(self, *a, **kw):  # e.g. a version whose constructor sets another default
        init(self, *a, **kw)
        self.is_rx = False

    monkeypatch.setattr(can.Message, "__init__", init_with_other_defaults)
    assert not _pycan_speedups._message_ok()
    monkeypatch.undo()
    assert _pycan_speedups._message_ok()
    monkeypatch.setattr(_pycan_speedups, "MESSAGE_OK", False)
    b = can.Bus(interface="virtual", channel="contract-other", preserve_timestamps=True)
    rx = can.Bus(interface="virtual", channel="contract-other", preserve_timestamps=True, rx_queue_size=4)
    try:
        send = _pycan_speedups.frame_sender(b, True)
        send(0x321, b"\x01\x02", 2.5)
        got = rx.recv(0)
        assert type(got) is can.Message and fields(got) == fields(can.Message(
            arbitration_id=0x321, data=b"\x01\x02", is_extended_id=False, timestamp=2.5, channel="contract-other"))
        assert not _pycan_speedups.fast_receive_queue(rx)  # a bounded queue: left alone
        assert type(rx.queue) is queue.Queue
    finally:
        b.shutdown()
        rx.shutdown()


@pytest.fixture(scope="module")
def real_runs(tmp_path_factory):
    """{topic: [(log time, payload)]} of experiments/fig1c_eq42.yaml with the speed-ups on and off,
    and the classes of the messages python-can's VirtualBus.send was given in each run."""
    out = {}
    send = VirtualBus.send
    for name, enabled in (("fast", True), ("public", False)):
        sent_types = set()

        def spy(self, msg, timeout=None, _seen=sent_types):
            _seen.add(type(msg))
            return send(self, msg, timeout)

        VirtualBus.send, _pycan_speedups.ENABLED = spy, enabled
        try:
            out[name] = run_payloads("fig1c_eq42.yaml", tmp_path_factory.mktemp(name)), sent_types
        finally:
            VirtualBus.send, _pycan_speedups.ENABLED = send, True
    return out


def test_real_run_logs_the_same_messages_without_speedups(real_runs):
    """Every topic's log times and payload values the same; every payload byte-identical but for
    the float formatting of some decoded signals (see the next test)."""
    (fast, fast_types), (public, public_types) = real_runs["fast"], real_runs["public"]
    assert fast_types == {FastMessage} and public_types == {can.Message}
    assert len(fast["/can/frames"]) > 1000 and sum(t.startswith("/can/decoded/") for t in fast) > 5
    assert list(fast) == list(public)
    for topic in fast:
        assert [t for t, _ in fast[topic]] == [t for t, _ in public[topic]], topic
        if topic.startswith("/can/decoded/"):
            for (_, a), (_, b) in zip(fast[topic], public[topic]):
                va, vb = json.loads(a), json.loads(b)
                assert va == vb and list(va) == list(vb), topic
                assert [type(v) for v in va.values()] == [type(v) for v in vb.values()], topic
        else:
            assert fast[topic] == public[topic], topic


def test_real_run_payloads_byte_identical_without_speedups(real_runs):
    fast, public = real_runs["fast"][0], real_runs["public"][0]
    assert fast == public
