"""Fig. 1a end to end versus a bare loop of the same law and plant (no bus, no logging).

    python benchmarks/bench_fig1a_overhead.py            # the measurement (about 30 s)
    python benchmarks/bench_fig1a_overhead.py --profile  # also cProfile one end-to-end run

Measured, each REPEATS times (wall best and median, CPU best), the memoised
``smctl.bus.bits.frame_bit_length`` cleared before each end-to-end run (as in a fresh process):

* end to end: ``smctl.runner.run`` on ``experiments/fig1a_sign_1us.yaml`` (500 000 ticks of the
  sign law at T = 1 us, 1 kHz host cycle over python-can's virtual bus, MCAP log every 100 ticks,
  per-tick record, metrics), writing into a temporary directory; ``smctl.experiment.prepare`` (spec
  load and resolve) is not timed.
* bare loop: the same firmware objects, built as the runner builds them: ``make_plant(spec)``,
  ``runner.SimHal`` itself (so the encoder/ADC quantisation is the runner's by construction) with
  a bus stand-in that only counts the drive's transmit frames, a ``DriveNode`` configured by
  feeding ``on_can_frame`` the host's start-up frames (ParamWrite x N, ParamCommit, SetState(run),
  Setpoint, packed with the firmware's ``protocol.FMT_*`` formats) and one SYNC that latches the
  setpoint, and the same float shadow law. Per tick: ``drive.tick()``, the shadow step,
  ``plant.advance``. Nothing else: no bus, no log, no per-tick record, no metrics.

Requirement checked: end-to-end time <= 2 x bare loop time (wall, best against best; the CPU
ratio is printed beside it and is the steadier figure on a busy machine).

An untimed check first runs the bare loop once with the runner's per-tick record and
``smctl.metrics.joint.compute`` and compares its metrics with an end-to-end run's: they must be
identical, which shows the bare loop simulates exactly the same trajectory. That variant is also
timed (row "bare + record + metrics"), which splits the overhead into "per-tick record +
metrics" and "bus + logging + runner loop".
"""

from __future__ import annotations

import argparse
import math
import pathlib
import random
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT, best_median, contention_note, machine_line, repeat_wall_cpu, table  # noqa: E402

from firmware_model import protocol as P  # noqa: E402
from firmware_model.drive import DriveNode  # noqa: E402
from smctl.sim import loop as runner  # noqa: E402
from smctl.bus.bits import frame_bit_length  # noqa: E402
from smctl.shadow.joint import FloatEq17, FloatEq42, FloatSign  # noqa: E402
from smctl.metrics.joint import compute  # noqa: E402
from smctl.plants import make_plant  # noqa: E402
from smctl.experiment import prepare  # noqa: E402
from smctl.runlog.contract import IREF_LSB, POS_LSB  # noqa: E402
from smctl.sim.hal import SimHal  # noqa: E402
from smctl.sim.reference import make_reference  # noqa: E402

SPEC = ROOT / "experiments" / "fig1a_sign_1us.yaml"
LIMIT = 2.0


class _NoBus:
    """Takes the drive's transmit frames (Feedback, CtrlState, Heartbeat) and counts them."""

    def __init__(self):
        self.sent = 0

    def send(self, t_ns, sender, can_id, data):
        self.sent += 1


def startup_frames(node_id, values, reference):
    """The host's start-up frames, packed with the firmware's wire formats (``protocol.FMT_*``,
    byte-identical to the host's DBC encoding), in the order the bus delivers them when they
    are queued together (lowest ID first), then the first SYNC that latches the setpoint."""
    pos, vel = reference(0.0)
    frames = [(P.can_id(node_id, P.CMD_PARAM_WRITE), P.FMT_PARAM_WRITE.pack(i, v)) for i, v in sorted(values.items())]
    frames.append((P.can_id(node_id, P.CMD_PARAM_COMMIT), P.FMT_PARAM_COMMIT.pack(len(values), P.param_checksum(values))))
    frames.append((P.can_id(node_id, P.CMD_SET_STATE), P.FMT_SET_STATE.pack(P.STATE_RUN)))
    frames.append((P.can_id(node_id, P.CMD_SETPOINT), P.FMT_SETPOINT.pack(round(pos / POS_LSB), round(vel / POS_LSB))))
    frames.append((P.SYNC_ID, b""))
    return frames


def build(res):
    """Plant, HAL, configured drive and float shadow law of axis 0, as ``runner.run`` builds them."""
    spec = res.spec
    if len(spec.axes) != 1:
        raise SystemExit("the bare loop models a single-axis spec")
    ss = spec.sensors
    ax, ax_res = spec.axes[0], res.axes[0]
    c = ax.controller
    rng = random.Random(spec.seed)
    plant = make_plant(spec)
    enc_lsb = 2.0 * math.pi / 2**ss.encoder_bits
    adc_lsb = 2.0 * ss.current_adc_range / 2**ss.current_adc_bits
    hal = SimHal(plant, 0, enc_lsb, adc_lsb, ss.current_adc_bits, ss.current_noise_rms, rng, _NoBus())
    drive = DriveNode(ax_res.node_id, hal)
    reference = make_reference(ax.reference)
    for can_id, data in startup_frames(ax_res.node_id, ax_res.compiled.values, reference):
        drive.on_can_frame(can_id, data)
    # the bare loop keeps this setpoint: only valid for a reference that is constant from t = 0
    if ax.reference.kind not in ("step", "hold") or (ax.reference.kind == "step" and ax.reference.time > 0):
        raise SystemExit("the bare loop needs a reference that is constant from t = 0")
    want_ref = round(reference(0.0)[0] / POS_LSB)
    if drive.state != P.STATE_RUN or drive.rx_bad or drive.active != dict(ax_res.compiled.values) \
            or drive.ref_pos != want_ref:
        raise SystemExit(f"bare loop: drive not configured as in a run (state {drive.state}, rx_bad "
                         f"{drive.rx_bad}, ref_pos {drive.ref_pos} != {want_ref})")
    limit = spec.actuator.current_limit
    g = ax_res.gain_nominal
    if c.law == "eq42":
        flaw = FloatEq42(c.T, c.C, c.d, g, limit, c.base, c.derivative)
    elif c.law == "sign":
        flaw = FloatSign(c.T, c.C, c.F, limit, g, c.derivative)
    else:
        flaw = FloatEq17(c.T, c.C, c.d, g, limit)
    return plant, hal, drive, flaw, adc_lsb


def bare_loop(res):
    """tick, shadow step, plant.advance; n_ticks times. Returns the final plant state."""
    plant, hal, drive, flaw, adc_lsb = build(res)
    T = res.T_ns / 1e9
    n = res.n_ticks
    runs_fixed = res.runs_on == "fixed"
    exact = getattr(flaw, "needs_exact", False)
    C = res.spec.axes[0].controller.C
    adc_off = hal.adc_offset
    tick = drive.tick
    advance = plant.advance
    q, qd, cur = plant.q, plant.qd, plant.cur
    us = [0.0]
    for k in range(n):
        t = k * T
        if exact:
            x1, x2, u_prev = q[0], qd[0], cur[0]
            tick()
            u_float = flaw.step_exact(C * (drive.ref_pos * POS_LSB - x1) + (drive.ref_vel * POS_LSB - x2),
                                      -C * x2 - plant.acceleration(t, u_prev))
        else:
            tick()
            u_float = flaw.step(drive.err * POS_LSB, (drive.adc - adc_off) * adc_lsb)
        us[0] = drive.iref * IREF_LSB if runs_fixed else u_float
        advance(t, T, us)
    return plant.q[0], plant.qd[0]


def bare_loop_recorded(res):
    """The bare loop plus the runner's per-tick record and ``metrics.compute`` (no bus, no log)."""
    plant, hal, drive, flaw, adc_lsb = build(res)
    spec = res.spec
    T = res.T_ns / 1e9
    n = res.n_ticks
    runs_fixed = res.runs_on == "fixed"
    exact = getattr(flaw, "needs_exact", False)
    fw_active = res.axes[0].firmware_law != "off"
    C = spec.axes[0].controller.C
    adc_off = hal.adc_offset
    q, qd, cur = plant.q, plant.qd, plant.cur
    us = [0.0]
    rec = {"t": [], "x1": [], "x2": [], "u": [], "xr": [], "sigma": [], "iref_fixed": [], "iref_float": []}
    r_t, r_x1, r_x2, r_u, r_xr, r_sig = rec["t"], rec["x1"], rec["x2"], rec["u"], rec["xr"], rec["sigma"]
    r_fx, r_fl = rec["iref_fixed"], rec["iref_float"]
    for k in range(n):
        t = k * T
        x1 = q[0]
        x2 = qd[0]
        u_prev = cur[0]
        drive.tick()
        xr = drive.ref_pos * POS_LSB
        sigma_true = C * (xr - x1) + (drive.ref_vel * POS_LSB - x2)
        if exact:
            u_float = flaw.step_exact(sigma_true, -C * x2 - plant.acceleration(t, u_prev))
        else:
            u_float = flaw.step(drive.err * POS_LSB, (drive.adc - adc_off) * adc_lsb)
        iref_fixed = drive.iref * IREF_LSB
        u = iref_fixed if runs_fixed else u_float
        us[0] = u
        r_t.append(t)
        r_x1.append(x1)
        r_x2.append(x2)
        r_u.append(u)
        r_xr.append(xr)
        r_sig.append(sigma_true)
        if fw_active:
            r_fx.append(iref_fixed)
            r_fl.append(u_float)
        plant.advance(t, T, us)
    return compute(rec, spec, IREF_LSB, spec.axes[0])


def _same(a, b):
    """Equal, counting NaN as equal to NaN."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def end_to_end(res, text, tmp):
    counter = [0]

    def once():
        counter[0] += 1
        d = pathlib.Path(tmp) / f"run{counter[0]}"
        d.mkdir()
        out = runner.run(res, d / "run.mcap", text, progress=False)
        out.extra["mcap_bytes"] = (d / "run.mcap").stat().st_size
        if out.status != "ok":
            raise SystemExit(f"end-to-end run {out.status}: {out.message}")
        return out

    return once


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", action="store_true", help="also cProfile one end-to-end run")
    args = ap.parse_args(argv)

    spec, text, res = prepare(SPEC)
    print(f"Fig. 1a overhead: {SPEC.relative_to(ROOT)}, {res.n_ticks} ticks at T = {res.T_ns} ns, "
          f"law {spec.axes[0].controller.law} on {res.runs_on}")
    print(machine_line())

    with tempfile.TemporaryDirectory(prefix="smctl-bench-") as tmp:
        e2e = end_to_end(res, text, tmp)

        # --- same-trajectory check (untimed)
        ref = e2e()
        m_bare = bare_loop_recorded(res)
        keys = ("ticks", "late_error_max", "reaching_time", "sigma_rms_after_reaching", "overshoot",
                "control_tv_per_s", "control_hf_rms", "fixed_float_max_diff")
        diff = [k for k in keys if not _same(ref.metrics.get(k), m_bare.get(k))]
        if diff:
            raise SystemExit("bare loop does not reproduce the run: " +
                             ", ".join(f"{k}: {ref.metrics.get(k)!r} vs {m_bare.get(k)!r}" for k in diff))
        print(f"check: bare loop reproduces the run's metrics exactly ({', '.join(keys)})")

        print("timing:")
        # frame_bit_length is memoised per process: a repeated identical run would find every
        # frame's bit length cached, which a fresh `smctl run` does not; clear it before each run
        w_e2e, c_e2e, last = repeat_wall_cpu(e2e, label="end to end", setup=frame_bit_length.cache_clear)
        w_bare, c_bare, _ = repeat_wall_cpu(lambda: bare_loop(res), label="bare loop")
        w_rec, c_rec, _ = repeat_wall_cpu(lambda: bare_loop_recorded(res), label="bare + record + metrics")

        if args.profile:
            import cProfile
            import pstats

            frame_bit_length.cache_clear()
            prof = cProfile.Profile()
            prof.enable()
            e2e()
            prof.disable()
            st = pstats.Stats(prof, stream=sys.stdout).strip_dirs()
            print("\ncProfile of one end-to-end run, top 15 by cumulative time:")
            st.sort_stats("cumulative").print_stats(15)
            print("top 15 by total (own) time:")
            st.sort_stats("tottime").print_stats(15)

    us = 1e6 / res.n_ticks
    b_bare = min(w_bare)
    rows = []
    for name, w, c in (("end to end (runner.run)", w_e2e, c_e2e), ("bare loop (tick+shadow+plant)", w_bare, c_bare),
                       ("bare + record + metrics", w_rec, c_rec)):
        b, m = best_median(w)
        rows.append((name, f"{b:.3f}", f"{m:.3f}", f"{min(c):.3f}", f"{b * us:.2f}", f"{b / b_bare:.2f}"))
    print()
    table(["measurement", "wall best s", "wall median s", "cpu best s", "best us/tick", "x bare (best)"], rows)
    print()
    print(f"end-to-end run: {last.metrics['frames']} CAN frames, MCAP {last.extra['mcap_bytes'] / 1e6:.2f} MB, "
          f"runner wall_s {last.wall_s:.3f} s")
    print(f"overhead split (wall best): per-tick record + metrics {min(w_rec) - b_bare:+.3f} s, "
          f"bus + logging + runner loop {min(w_e2e) - min(w_rec):+.3f} s")
    ratio_best = min(w_e2e) / b_bare
    ratio_med = best_median(w_e2e)[1] / best_median(w_bare)[1]
    ratio_cpu = min(c_e2e) / min(c_bare)
    ok = ratio_best <= LIMIT
    note = contention_note(w_e2e + w_bare + w_rec, c_e2e + c_bare + c_rec)
    if note:
        print(note)
    print(f"ratio end-to-end / bare: {ratio_best:.2f} (wall best/best), {ratio_med:.2f} (wall median/median), "
          f"{ratio_cpu:.2f} (cpu best/best); requirement <= {LIMIT:g} (wall best): {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
