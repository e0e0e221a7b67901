"""Speed of the shadow comparison (``smctl compare RUN``) against bare reading of the same log.

    python benchmarks/bench_compare.py                    # 1 000 000 messages (~1 min in all)
    python benchmarks/bench_compare.py --messages 200000  # quicker

A synthetic log in the smctl layout (docs/mcap-layout.md) is written with
``smctl.runlog.logger.McapLogger`` (64 KiB zstd chunks, the runner's defaults): ``/axis0/fixed`` and
``/axis0/float`` messages alternating at 1 kHz (half the messages each), shaped like the real ones
(``t, error, sigma, iref, saturated`` plus the raw integers on the fixed topic; float values
within a fraction of an LSB of the fixed ones) and an ``smctl.run`` metadata record (``lsb``,
``spec_resolved`` with ``controller.base: measured``, ``t0_ns``, ``axes``).

Timed, REPEATS times each (best and median):

* bare: ``mcap.reader.make_reader(f).iter_messages()`` over the whole file with
  ``json.loads(message.data)`` for every message (decode only, nothing computed);
* compare: ``smctl.analysis.compare.shadow_compare(path)`` (open, read both topics, match by log time,
  max/RMS/LSB/bits of every common signal, tolerance check).

Requirement: compare at least half as fast as bare reading, i.e. time(compare) <= 2 x time(bare).
Exit 1 if it does not hold.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import best_median, machine_line, repeat, table  # noqa: E402

import numpy as np  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from smctl.runlog import schemas# noqa: E402
from smctl.analysis.compare import shadow_compare  # noqa: E402
from smctl.runlog.logger import McapLogger  # noqa: E402

T_NS = 1_000_000
T0_NS = 4_000_000
POS_LSB = 2 * np.pi / 2**24
IREF_LSB = 2.0**-16
SIG_LSB = POS_LSB * 2.0**-16
LSB = {"position_raw": POS_LSB, "error_raw": POS_LSB, "iref_raw": IREF_LSB, "sigma_raw": SIG_LSB,
       "current_adc": 0.01953125, "encoder_count": 2 * POS_LSB}
SPEC = {"name": "bench_compare", "description": "synthetic log for benchmarks/bench_compare.py",
        "duration": None, "controller": {"law": "eq42", "runs_on": "fixed", "T": 1e-3, "C": 100.0,
                                         "d": 800.0, "base": "measured", "derivative": "zoh"}}


def write_log(path: pathlib.Path, n_messages: int, seed: int = 0) -> int:
    """Write the synthetic log; returns the number of messages written."""
    ticks = n_messages // 2
    rng = np.random.default_rng(seed)
    k = np.arange(ticks)
    t = k * 1e-3
    err_raw = np.round(26702 * np.exp(-t / 0.01) + rng.normal(0, 3, ticks)).astype(np.int64)
    sig_raw = np.round(rng.normal(0, 3e8, ticks)).astype(np.int64)
    iref_raw = np.round(327680 + 30000 * np.sin(25.84 * t) + rng.normal(0, 5000, ticks)).astype(np.int64)
    iref_float = iref_raw * IREF_LSB + rng.uniform(-0.5, 0.5, ticks) * IREF_LSB
    sig_float = sig_raw * SIG_LSB + rng.normal(0, 1e-7, ticks)
    enc = np.round(rng.normal(0, 10, ticks)).astype(np.int64)
    adc = np.round(2048 + rng.normal(0, 200, ticks)).astype(np.int64)
    spec = dict(SPEC, duration=ticks * 1e-3)
    with McapLogger(path) as log:
        log.metadata("smctl.run", {
            "spec": "synthetic", "spec_resolved": json.dumps(spec), "lsb": json.dumps(LSB), "t0_ns": str(T0_NS),
            "controller": "fixed", "law": "eq42", "firmware_law": "eq42", "axes": "1",
        })
        ch_fixed = log.channel("/axis0/fixed", "smctl.LawFixed", schemas.LAW_FIXED)
        ch_float = log.channel("/axis0/float", "smctl.LawFloat", schemas.LAW_FLOAT)
        rows = zip(t.tolist(), err_raw.tolist(), sig_raw.tolist(), iref_raw.tolist(), iref_float.tolist(),
                   sig_float.tolist(), enc.tolist(), adc.tolist())
        add = log.log
        for i, (ti, e, s, u, uf, sf, en, ad) in enumerate(rows):
            lt = T0_NS + i * T_NS
            sat = abs(u) >= 1310720
            add(ch_fixed, lt, {"t": ti, "error": e * POS_LSB, "sigma": s * SIG_LSB, "iref": u * IREF_LSB,
                               "saturated": sat, "error_raw": e, "sigma_raw": s, "iref_raw": u, "encoder": en,
                               "current_adc": ad})
            add(ch_float, lt, {"t": ti, "error": e * POS_LSB, "sigma": sf, "iref": uf, "saturated": sat})
    return 2 * ticks


def bare_read(path) -> int:
    n = 0
    loads = json.loads
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages():
            loads(message.data)
            n += 1
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=1_000_000, help="messages in the synthetic log")
    ap.add_argument("--keep", type=pathlib.Path, default=None, help="write the log here and keep it")
    args = ap.parse_args(argv)
    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        path = args.keep or pathlib.Path(tmp) / "run.mcap"
        (_w,), n = repeat(lambda: write_log(path, args.messages), repeats=1)
        print(f"synthetic log: {n} messages, {path.stat().st_size / 1e6:.1f} MB, written in {_w:.1f} s")
        t_bare, n_bare = repeat(lambda: bare_read(path), label="bare mcap reader + json.loads")
        t_cmp, rep = repeat(lambda: shadow_compare(path), label="shadow_compare")
        assert n_bare == n, (n_bare, n)
        assert rep.within and all(s.samples == n // 2 for s in rep.signals), rep
    b_best, b_med = best_median(t_bare)
    c_best, c_med = best_median(t_cmp)
    ratio = c_med / b_med
    table(["what", "best s", "median s", "us/message (median)"], [
        ["bare mcap reader + json.loads", f"{b_best:.3f}", f"{b_med:.3f}", f"{1e6 * b_med / n:.2f}"],
        ["shadow_compare", f"{c_best:.3f}", f"{c_med:.3f}", f"{1e6 * c_med / n:.2f}"],
    ])
    iref = next(s for s in rep.signals if s.signal == "iref")
    print(f"compare/bare (median): {ratio:.2f} (requirement <= 2.00): {'ok' if ratio <= 2.0 else 'FAIL'}; "
          f"iref max {iref.max_lsb:.3f} LSB over {iref.samples} matched ticks")
    return 0 if ratio <= 2.0 else 1


if __name__ == "__main__":
    sys.exit(main())
