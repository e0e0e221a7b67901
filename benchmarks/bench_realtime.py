"""Real-time factor of a 1 kHz run with full CAN traffic and full logging, plus a cProfile.

    python benchmarks/bench_realtime.py                 # 10 s of simulated time, about 15-30 s
    python benchmarks/bench_realtime.py --duration 20   # longer runs
    python benchmarks/bench_realtime.py --no-profile    # timing only

Spec: ``experiments/fig1c_eq42.yaml`` (law (42) on the fixed-point firmware, T = 1 ms, float
shadow, 1 kHz host cycle: SYNC + Setpoint, drive answers Feedback + CtrlState, heartbeats at
10 Hz, over python-can's virtual bus), loaded with ``smctl.spec.experiment.load_spec``, ``duration`` set to
10 s (everything else kept: ``log.decimation`` 1 and ``log.decode`` on, i.e. every tick's plant,
fixed and float law messages and every frame raw and DBC-decoded are logged), resolved with
``smctl.resolve.resolve`` and run with ``smctl.runner.run`` into a temporary directory, REPEATS
times (``frame_bit_length``'s memo cleared before each run, as in a fresh process). Reported:
simulated seconds / wall seconds (requirement: >= 10, i.e. 10x faster than real time; best and
median run, and the same from CPU time, steadier on a busy machine), frames logged (``/can/frames`` messages in the MCAP summary, checked
against the run's frame counter) and all messages logged (MCAP statistics, per channel).

Then one more run under cProfile; the top 15 functions by cumulative and by total (own) time
are printed.
"""

from __future__ import annotations

import argparse
import cProfile
import pathlib
import pstats
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT, best_median, contention_note, machine_line, repeat_wall_cpu, table  # noqa: E402

from mcap.reader import make_reader  # noqa: E402

from smctl.sim import loop as runner  # noqa: E402
from smctl.bus.bits import frame_bit_length  # noqa: E402
from smctl.resolve import resolve  # noqa: E402
from smctl.spec.experiment import load_spec  # noqa: E402

SPEC = ROOT / "experiments" / "fig1c_eq42.yaml"
LIMIT = 10.0


def mcap_counts(path):
    """(total messages, {topic: messages}) from the MCAP summary's statistics record."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    stats = summary.statistics
    by_topic = {summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()}
    return stats.message_count, by_topic


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile run")
    args = ap.parse_args(argv)

    spec, text = load_spec(SPEC)
    spec.duration = args.duration
    res = resolve(spec, SPEC)
    if spec.log.decimation != 1 or not spec.log.decode:
        raise SystemExit(f"{SPEC.name}: expected log.decimation 1 and log.decode on, got "
                         f"{spec.log.decimation} / {spec.log.decode}")
    sim_s = res.n_ticks * res.T_ns / 1e9
    print(f"real-time factor: {SPEC.relative_to(ROOT)} with duration {spec.duration:g} s: {res.n_ticks} ticks at "
          f"T = {res.T_ns / 1e6:g} ms, host cycle {res.host_ns / 1e6:g} ms, law {spec.axes[0].controller.law} on "
          f"{res.runs_on}, log decimation {spec.log.decimation}, decode {'on' if spec.log.decode else 'off'}")
    print(machine_line())

    with tempfile.TemporaryDirectory(prefix="smctl-bench-") as tmp:
        runs = []

        def once():
            d = pathlib.Path(tmp) / f"run{len(runs) + 1}"
            d.mkdir()
            out = runner.run(res, d / "run.mcap", text, progress=False)
            if out.status != "ok":
                raise SystemExit(f"run {out.status}: {out.message}")
            runs.append((d / "run.mcap", out))
            return out

        print("timing:")
        # frame_bit_length is memoised per process: a repeated identical run would find most frames'
        # bit lengths cached, which a fresh `smctl run` does not; clear it before each run
        times, cpus, last = repeat_wall_cpu(once, label="run", setup=frame_bit_length.cache_clear)
        path = runs[-1][0]
        total, by_topic = mcap_counts(path)
        size = path.stat().st_size
        frames_logged = by_topic.get("/can/frames", 0)
        if frames_logged != last.metrics["frames"]:
            raise SystemExit(f"/can/frames has {frames_logged} messages but the run counted "
                             f"{last.metrics['frames']} frames")

        if not args.no_profile:
            frame_bit_length.cache_clear()
            prof = cProfile.Profile()
            t0 = time.perf_counter()
            prof.enable()
            once()
            prof.disable()
            t_prof = time.perf_counter() - t0

    best, med = best_median(times)
    print()
    table(["run", "wall best s", "wall median s", "cpu best s", "sim s", "x real time (best)",
           "x real time (median)", "x real time (cpu best)"], [
        ("runner.run", f"{best:.3f}", f"{med:.3f}", f"{min(cpus):.3f}", f"{sim_s:g}", f"{sim_s / best:.1f}",
         f"{sim_s / med:.1f}", f"{sim_s / min(cpus):.1f}"),
    ])
    print()
    print(f"logged: {frames_logged} CAN frames ({frames_logged / sim_s:g} per simulated s), {total} messages in "
          f"total ({total / sim_s:g} per simulated s, {total / best:,.0f} per wall s at best), MCAP "
          f"{size / 1e6:.2f} MB")
    table(["topic", "messages"], sorted(by_topic.items(), key=lambda kv: -kv[1]))
    print(f"per tick (best): {best / res.n_ticks * 1e6:.1f} us wall per 1 ms simulated tick")
    ok = sim_s / best >= LIMIT
    note = contention_note(times, cpus)
    if note:
        print(note)
    print(f"ratio simulated / wall: {sim_s / best:.1f} (best), {sim_s / med:.1f} (median); "
          f"requirement >= {LIMIT:g}: {'PASS' if ok else 'FAIL'}")

    if not args.no_profile:
        st = pstats.Stats(prof, stream=sys.stdout).strip_dirs()
        print(f"\ncProfile of one run ({t_prof:.2f} s wall under the profiler), top 15 by cumulative time:")
        st.sort_stats("cumulative").print_stats(15)
        print("top 15 by total (own) time:")
        st.sort_stats("tottime").print_stats(15)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
