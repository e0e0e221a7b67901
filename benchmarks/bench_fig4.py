"""Fig. 4 (6 s, two axes, full CAN traffic and logging): simulated seconds per wall second.

Requirement (issue 4): at least 10x faster than real time. Run: python benchmarks/bench_fig4.py
"""

import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from smctl import runner  # noqa: E402
from smctl.canbits import frame_bit_length  # noqa: E402
from smctl.runcmd import prepare  # noqa: E402


def main(repeats=5):
    spec, text, res = prepare(ROOT / "experiments" / "fig4_compliance.yaml")
    walls, cpus = [], []
    for _ in range(repeats):
        cache_clear = getattr(frame_bit_length, "cache_clear", None)
        if cache_clear:
            cache_clear()
        with tempfile.TemporaryDirectory() as d:
            w0, c0 = time.perf_counter(), time.process_time()
            result = runner.run(res, pathlib.Path(d) / "run.mcap", text, progress=False)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        assert result.status == "ok"
    walls.sort()
    cpus.sort()
    print(f"fig4_compliance: {spec.duration:g} s simulated")
    print(f"  wall best {walls[0]:.2f} s, median {walls[len(walls) // 2]:.2f} s; cpu best {cpus[0]:.2f} s")
    print(f"  faster than real time: {spec.duration / walls[0]:.1f}x (wall), {spec.duration / cpus[0]:.1f}x (cpu); requirement >= 10x")


if __name__ == "__main__":
    main()
