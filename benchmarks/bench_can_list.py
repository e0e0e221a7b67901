"""``smctl can list`` on a 1 000 000-frame log vs bare iteration with the mcap reader.

    python benchmarks/bench_can_list.py                      # 1 000 000 frames, about 2 minutes
    python benchmarks/bench_can_list.py --messages 200000    # quicker
    python benchmarks/bench_can_list.py --keep /tmp/big.mcap # keep (or reuse) the synthetic file

The file: a synthetic smctl-layout MCAP written with ``smctl.runlog.logger.McapLogger`` (64 KiB zstd
chunks, as a run writes them): the ``smctl.dbc`` attachment, metadata ``smctl.run`` with
``resolved`` (``bit_ns`` 1000, i.e. 1 Mbit/s, ``T_ns`` 1 ms) and ``t0_ns``, and ``--messages``
``/can/frames`` messages like a real run's (schema ``smctl.CanFrame``): a 1 ms host cycle of SYNC
(0x080, no data, host), Setpoint (0x02C, host), Feedback (0x029, drive), CtrlState (0x02A, drive),
plus a Heartbeat (0x021, drive) every 100 ms, 8-byte payloads drawn from a pool of 64 per ID,
``bits`` from ``smctl.bus.bits.frame_bit_length`` and a random ``wait_ns`` (0..199 bit times);
log time = completion time of the frame. Only ``/can/frames`` is in the file, so both sides
decode exactly the same messages.

Measured (REPEATS times each, best and median):

* ``can list``: ``smctl.analysis.can_traffic.can_list(open_can_run(path))``, the library function behind
  the command (open + summary/scan + one pass over the frames + per-ID aggregation);
* bare: ``mcap.reader.make_reader(f).iter_messages()`` over the same file with ``json.loads`` of
  every payload (no aggregation at all).

Requirement: ``can list`` at least half as fast as the bare iteration, i.e.
time(list) <= 2 x time(bare), on the best times; the script exits 1 if it does not hold. The
per-ID counts of ``can list`` are checked against the counts of the bare pass.
"""

from __future__ import annotations

import argparse
import collections
import json
import pathlib
import random
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import best_median, machine_line, repeat, table  # noqa: E402

from mcap.reader import make_reader  # noqa: E402

from smctl.runlog import schemas# noqa: E402
from smctl.bus.bits import frame_bit_length  # noqa: E402
from smctl.analysis.can_traffic import can_list, open_can_run  # noqa: E402
from smctl.bus.dbc import dbc_text  # noqa: E402
from smctl.runlog.logger import McapLogger  # noqa: E402

BIT_NS = 1000  # 1 Mbit/s
CYCLE_NS = 1_000_000  # host cycle 1 ms
CYCLE = [(0x080, 0, "host"), (0x02C, 8, "host"), (0x029, 8, "drive"), (0x02A, 8, "drive")]
HEARTBEAT = (0x021, 8, "drive")
HEARTBEAT_EVERY = 100  # cycles
POOL = 64


def build(path, n_messages: int, seed: int = 1) -> int:
    """Write the synthetic log; returns the number of /can/frames messages."""
    rnd = random.Random(seed)
    pools = {}
    for cid, ln, _sender in CYCLE + [HEARTBEAT]:
        entries = []
        for _ in range(POOL):
            data = bytes(rnd.randrange(256) for _ in range(ln))
            entries.append((list(data), frame_bit_length(cid, data)))
        pools[cid] = entries
    written = 0
    with McapLogger(path) as log:
        ch = log.channel("/can/frames", "smctl.CanFrame", schemas.CAN_FRAME)
        log.attachment("smctl.dbc", "text/plain", dbc_text().encode())
        log.metadata("smctl.run", {
            "resolved": json.dumps({"bit_ns": BIT_NS, "T_ns": CYCLE_NS, "host_period_ns": CYCLE_NS}),
            "t0_ns": "0",
        })
        getrandbits = rnd.getrandbits
        k = 0
        while written < n_messages:
            t = k * CYCLE_NS
            frames = CYCLE + [HEARTBEAT] if k % HEARTBEAT_EVERY == 0 else CYCLE
            for cid, ln, sender in frames:
                if written >= n_messages:
                    break
                data, bits = pools[cid][getrandbits(6)]
                wait = (getrandbits(8) % 200) * BIT_NS
                t += wait + bits * BIT_NS
                log.log(ch, t, {
                    "timestamp": {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000},
                    "id": cid, "is_extended": False, "is_remote": False, "is_error": False,
                    "dlc": ln, "data": data, "sender": sender, "bits": bits, "wait_ns": wait,
                })
                written += 1
            k += 1
    return written


def bare(path):
    counts = collections.Counter()
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages():
            counts[json.loads(message.data)["id"]] += 1
    return counts


def can_list_counts(path):
    res = can_list(open_can_run(path))
    return {r.id: r.count for r in res.rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000, help="frames in the synthetic log")
    ap.add_argument("--repeats", type=int, default=3, help="repetitions per measurement")
    ap.add_argument("--keep", type=pathlib.Path, default=None,
                    help="write the synthetic log here and keep it (reused if it exists)")
    args = ap.parse_args(argv)

    import time

    with tempfile.TemporaryDirectory() as tmp:
        path = args.keep or pathlib.Path(tmp) / "synthetic.mcap"
        if args.keep and path.exists():
            print(f"reusing {path}")
        else:
            t0 = time.perf_counter()
            n = build(path, args.messages)
            print(f"built {path}: {n} /can/frames messages, {path.stat().st_size / 1e6:.1f} MB "
                  f"in {time.perf_counter() - t0:.1f} s")
        t_bare, counts_bare = repeat(lambda: bare(path), args.repeats, "bare mcap reader + json.loads")
        t_list, counts_list = repeat(lambda: can_list_counts(path), args.repeats, "can list")

    if dict(counts_bare) != counts_list:
        print(f"MISMATCH: bare counts {dict(counts_bare)} != can list counts {counts_list}")
        return 1
    n = sum(counts_list.values())
    (bb, bm), (lb, lm) = best_median(t_bare), best_median(t_list)
    print()
    print(machine_line() if args.repeats == 3 else
          f"python {sys.version.split()[0]} on {sys.platform}, {args.repeats} repetitions per measurement")
    table(["measurement", "best s", "median s", "µs per message"], [
        ["bare: make_reader().iter_messages() + json.loads", f"{bb:.3f}", f"{bm:.3f}", f"{1e6 * bb / n:.2f}"],
        ["can list: can_list(open_can_run(path))", f"{lb:.3f}", f"{lm:.3f}", f"{1e6 * lb / n:.2f}"],
    ])
    ratio = lb / bb
    ok = ratio <= 2.0
    print(f"\ntime(list) / time(bare) = {ratio:.2f} (best times; median {lm / bm:.2f}); "
          f"requirement <= 2.00: {'holds' if ok else 'FAILS'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
