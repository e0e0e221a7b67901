"""Memory a run log's writer keeps as it goes: bytes per written chunk, and the peak RSS.

    python benchmarks/bench_log_memory.py                      # 3 million messages
    python benchmarks/bench_log_memory.py --messages 1000000 --channels 12
    PYTHONPATH=/path/to/older/checkout python benchmarks/bench_log_memory.py   # another version

A one-hour run writes tens of millions of messages; whatever the writer keeps per message or
per chunk until ``close`` grows with the run. This script logs ``--messages`` small messages
(about 40 bytes of JSON, round-robin over ``--channels`` channels, through ``writer_for``, the
run's hot path) with the run's defaults (64 KiB zstd chunks, level 1) to a file in a temporary
directory, and reports:

* ``tracemalloc``: the Python memory still allocated just before ``close`` minus that after the
  first 50,000 messages (the open chunk's buffers have reached their size by then), per chunk
  written in between: what the writer keeps per chunk;
* ``ru_maxrss`` of this process (peak resident set, whole process).

The logger is ``smctl.runlog.logger.McapLogger`` (or, for a checkout from before the split,
``smctl.runlog.logger.McapLogger``).
"""

from __future__ import annotations

import argparse
import pathlib
import resource
import sys
import tempfile
import time
import tracemalloc

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import _common  # noqa: E402,F401

try:
    from smctl.runlog.logger import McapLogger  # noqa: E402
except ImportError:  # an older checkout
    from smctl.runlog.logger import McapLogger  # noqa: E402


def measure(n_messages: int, channels: int, trace: bool = True) -> dict:
    warm = 50_000
    with tempfile.TemporaryDirectory() as d:
        log = McapLogger(pathlib.Path(d) / "run.mcap")
        writers = [log.writer_for(log.channel(f"/c{i}", "S", {"type": "object"})) for i in range(channels)]
        payloads = [b'{"t":%d.001,"position":-0.125,"v":%d}' % (k % 1000, k % 7) for k in range(1000)]
        t0 = time.perf_counter()
        for k in range(warm):
            writers[k % channels](k * 1000, payloads[k % 1000])
        if trace:
            tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0] if trace else 0
        chunks0 = _chunks(log)
        for k in range(warm, n_messages):
            writers[k % channels](k * 1000, payloads[k % 1000])
        grown = tracemalloc.get_traced_memory()[0] - before if trace else 0
        chunks = _chunks(log) - chunks0
        if trace:
            tracemalloc.stop()
        log.close()
        seconds = time.perf_counter() - t0
        size = (pathlib.Path(d) / "run.mcap").stat().st_size
    return {"messages": n_messages, "chunks": chunks, "grown": grown, "per_chunk": grown / max(1, chunks),
            "seconds": seconds, "file_bytes": size}


def _chunks(log) -> int:
    return log._writer._n_chunks  # (both versions' lean writers count them)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=3_000_000)
    ap.add_argument("--channels", type=int, default=6)
    ap.add_argument("--no-trace", action="store_true", help="without tracemalloc: RSS and time only")
    args = ap.parse_args(argv)
    r = measure(args.messages, args.channels, trace=not args.no_trace)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    print(f"{McapLogger.__module__}: {r['messages']:,} messages on {args.channels} channels, "
          f"{r['chunks']:,} chunks ({r['file_bytes'] / 1e6:.1f} MB file) in {r['seconds']:.1f} s")
    if not args.no_trace:
        print(f"  kept by the writer: {r['grown'] / 1e6:.2f} MB over {r['chunks']:,} chunks "
              f"= {r['per_chunk']:.0f} bytes per chunk ({r['grown'] / max(1, r['messages']):.2f} per message)")
    print(f"  peak RSS of the process: {rss / 1024:.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
