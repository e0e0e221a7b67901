"""Bus timing: exact frame durations, arbitration by ID, delivery through python-can at completion."""

import json

from smctl.bus.bits import frame_bit_length
from smctl.bus.timed import TimedBus
from smctl.runlog.mcap.reader import open_run


def _bus():
    got = []
    bus = TimedBus(500_000, ["a", "b"], on_frame=lambda f, msg: got.append((f, msg)))
    rx = []
    bus.attach("b", lambda cid, data, t: rx.append((cid, data, t)))
    bus.attach("a", lambda cid, data, t: rx.append((cid, data, t)))
    return bus, got, rx


def _drain(bus):
    while bus.next_ns < bus.INF:
        bus.complete()


def test_frame_occupies_its_bit_count_and_is_delivered_at_completion():
    bus, got, rx = _bus()
    bus.send(1000, "a", 0x123, b"\x01\x02\x03")
    _drain(bus)
    bits = frame_bit_length(0x123, b"\x01\x02\x03")
    assert got[0][0].end_ns == 1000 + bits * 2000  # 500 kbit/s: 2000 ns per bit
    assert rx == [(0x123, b"\x01\x02\x03", 1000 + bits * 2000)]
    msg = got[0][1]  # the python-can message as received by node b
    assert msg.timestamp * 1e9 == (1000 + bits * 2000)
    assert msg.arbitration_id == 0x123 and bytes(msg.data) == b"\x01\x02\x03"
    bus.shutdown()


def test_lowest_id_wins_arbitration_and_nothing_preempts():
    bus, got, rx = _bus()
    bus.send(0, "a", 0x300, b"\xff" * 8)  # bus idle: starts at once
    bus.send(10, "b", 0x200, b"\x00")  # both wait for the bus ...
    bus.send(20, "a", 0x100, b"\x00\x00")  # ... and 0x100 wins the next arbitration
    _drain(bus)
    ids = [f.can_id for f, _ in got]
    assert ids == [0x300, 0x100, 0x200]
    f300, f100, f200 = (f for f, _ in got)
    assert f100.start_ns == f300.end_ns and f200.start_ns == f100.end_ns
    assert f100.start_ns - f100.ready_ns == f300.end_ns - 20  # its arbitration wait
    assert [r[0] for r in rx] == ids
    bus.shutdown()


def test_run_bus_load_is_the_logged_bus_time(small_run):
    log = open_run(small_run)
    meta = log.metadata()
    bit_ns = json.loads(meta["smctl.run"]["resolved"])["bit_ns"]
    t0 = int(meta["smctl.run"]["t0_ns"])
    first_cycle = t0 - int(meta["smctl.run"]["sync_phase_ns"])  # the first SYNC is sent this early
    metrics = json.loads(meta["smctl.result"]["metrics"])
    frames = [m for _, _, m in log.messages(["/can/frames"])]
    assert len(frames) == metrics["frames"]
    for m in frames:  # every logged frame's bit count is its own
        assert m["bits"] == frame_bit_length(m["id"], bytes(m["data"]))
    span = 500 * 1_000_000  # 500 ticks of 1 ms
    busy = sum(m["bits"] * bit_ns for _, t, m in log.messages(["/can/frames"]) if t > first_cycle)
    # frames completing inside the experiment; one frame may straddle the end
    assert abs(100.0 * busy / span - metrics["bus_load_percent"]) < 100.0 * 135 * bit_ns / span
    # the host cycle: one SYNC per millisecond
    syncs = [t for _, t, m in log.messages(["/can/frames"]) if m["id"] == 0x080 and t >= first_cycle]
    assert len(syncs) == 500
    assert all(b - a == 1_000_000 for a, b in zip(syncs, syncs[1:]))


def test_frame_logging_fast_path_equals_the_dict_path(tmp_path):
    """RunIO.on_frame writes each frame from per-route byte templates (FrameLog.standard, in the run's
    process or in the log writer's); FrameLog.dicts builds the same messages as dicts for the
    logger's encoder. Every DBC message (random payloads, also too short for its layout), an unknown
    ID, an empty frame and two senders: same messages read back."""
    import random

    from smctl.bus.timed import Frame, _Message
    from smctl.bus.dbc import load_dbc
    from smctl.runlog.frames import FrameLog
    from smctl.runlog.logger import McapLogger
    from smctl.experiment import prepare
    from smctl.sim.runio import RunIO

    from conftest import EXPERIMENTS

    spec, _, _ = prepare(EXPERIMENTS / "fig1c_eq42.yaml")
    rnd = random.Random(7)
    frames = []
    for m in load_dbc().messages:
        for n in {m.length, max(0, m.length - 1), 8}:
            for _ in range(3):
                frames.append((m.frame_id, bytes(rnd.randrange(256) for _ in range(n)), rnd.choice(["host", "drive"])))
    frames += [(0x7FF, b"\x01\x02", "host"), (0x080, b"", "host"), (0x7FF, b"", "drive")]
    frames += [fr for fr in frames[:20] + frames[-3:] for _ in range(2)]  # repeated payloads (FrameLog's memo)
    logs = {}
    for path in ("inline", "process", "dicts"):
        if path == "dicts":
            log = McapLogger(tmp_path / f"{path}.mcap")
            fl = FrameLog(log)
        else:
            io = RunIO(spec, tmp_path / f"{path}.mcap", writer=path)
            assert io.log.__class__.__name__ == ("McapLogger" if path == "inline" else "ProcessLog")
        for seq, (cid, data, sender) in enumerate(frames):
            t = 1_000_000_007 * (seq + 1)
            f = Frame(cid, data, sender, t - 5000, seq)
            f.start_ns, f.end_ns, f.bits = t - 3000, t, 3000
            msg = _Message.standard(cid, data, t / 1e9)
            if path == "dicts":
                fl.dicts(t, cid, False, False, False, len(data), data, sender, 3000, 2000)
            else:
                io.on_frame(f, msg)
        if path == "dicts":
            log.close()
        else:
            io.bus.shutdown()
            io.close()
        logs[path] = [m for m in open_run(tmp_path / f"{path}.mcap").messages() if m[0].startswith("/can/")]
    assert len(logs["inline"]) > len(frames)  # decoded messages too
    assert logs["inline"] == logs["dicts"]
    assert logs["process"] == logs["dicts"]
