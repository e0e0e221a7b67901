"""Fig. 4 (6 s, two axes, full CAN traffic and logging): simulated seconds per wall second.

Requirement (issue 4): at least 10x faster than real time. Run: python benchmarks/bench_fig4.py

Both log writers are measured, alternating, best of ``--repeats``: ``process`` (the default of
``smctl run`` on a machine with two CPUs: the log is encoded by a forked writer process,
smctl.runlog.writer_process) and ``inline`` (everything in the run's process, as a sweep point runs). The CPU
seconds of the run's process and of the writer are given apart: their sum is the work, the
wall time what a user waits.
"""

import argparse
import pathlib
import resource
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from smctl.sim import loop as runner  # noqa: E402
from smctl.bus.bits import frame_bit_length  # noqa: E402
from smctl.experiment import prepare  # noqa: E402


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    spec, text, res = prepare(ROOT / "experiments" / "fig4_compliance.yaml")
    stats = {w: {"wall": [], "cpu": [], "writer": []} for w in ("process", "inline")}
    for _ in range(args.repeats):
        for writer, st in stats.items():
            cache_clear = getattr(frame_bit_length, "cache_clear", None)
            if cache_clear:
                cache_clear()
            with tempfile.TemporaryDirectory() as d:
                w0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
                result = runner.run(res, pathlib.Path(d) / "run.mcap", text, progress=False, writer=writer)
                st["wall"].append(time.perf_counter() - w0)
                st["cpu"].append(time.process_time() - c0)
                st["writer"].append(_children_cpu() - k0)
            assert result.status == "ok"
    print(f"fig4_compliance: {spec.duration:g} s simulated, best of {args.repeats} (median)")
    for writer, st in stats.items():
        wall = sorted(st["wall"])
        best, med = wall[0], wall[len(wall) // 2]
        cpu, wcpu = min(st["cpu"]), min(st["writer"])
        print(f"  writer {writer:7s}: wall {best:.3f} s ({med:.3f}) = {spec.duration / best:.1f}x real time "
              f"({spec.duration / med:.1f}x); cpu: run {cpu:.3f} s + writer {wcpu:.3f} s")
    ratio = min(stats["process"]["wall"]) / min(stats["inline"]["wall"])
    print(f"  process / inline wall: {ratio:.2f}; requirement >= 10x real time (smctl run's default: process)")


if __name__ == "__main__":
    main()
