"""One run: build bus, host, drive (firmware), plant, float reference and logger; step them.

Simulated time is integer nanoseconds. The drive's control ticks are the fastest events and are
iterated directly; the sparse events (bus completions, host cycles) are checked with one integer
comparison per tick, so a 1 MHz law with a 1 kHz host cycle costs little more than its law.

Time origin: the host configures the drive from sim time 0 (parameters, commit, first setpoint,
run); the plant is held at rest meanwhile. The experiment's t = 0 is the completion of the first
SYNC, t0, aligned to the host-cycle grid; the drive's control grid is t0 + k T (the drive's
control timer is synchronised to SYNC, as in CANopen sync-synchronous operation). Every logged
message has ``log_time`` = sim ns since the run start and a field ``t`` = experiment time in s.
"""

from __future__ import annotations

import json
import math
import random
import sys
import time
from dataclasses import dataclass, field

from firmware_model.drive import DriveNode

from smctl import __version__
from smctl.runlog import schemas
from smctl.bus.bits import frame_bit_length, worst_case_bits
from smctl.bus.timed import TimedBus
from smctl.bus.dbc import load_dbc
from smctl.resolve import Resolved
from smctl.sim.host import Host
from smctl.shadow.joint import FloatEq17, FloatEq42, FloatSign
from smctl.runlog import contract as L
from smctl.runlog.contract import FIXED_KEYS, FLOAT_KEYS, IREF_LSB, PLANT_KEYS, POS_LSB
from smctl.runlog.frames import FrameLog
from smctl.runlog.writer_process import open_log, sigint_ignored
from smctl.metrics.joint import compute
from smctl.sim.plants import make_plant



class SimHal:
    """The drive's HAL for joint ``j``, implemented by the simulated plant and sensors."""

    def __init__(self, plant, j, enc_lsb, adc_lsb, adc_bits, noise_rms, rng, bus):
        self.q = plant.q
        self.plant = plant
        self.j = j
        self.inv_enc = 1.0 / enc_lsb
        self.inv_adc = 1.0 / adc_lsb
        self.adc_offset = 1 << (adc_bits - 1)
        self.adc_max = (1 << adc_bits) - 1
        self.noise = noise_rms
        self.rng = rng
        self.bus = bus
        self.now_ns = 0
        self.iref_raw = 0

    def read_encoder(self):
        return math.floor(self.plant.q[self.j] * self.inv_enc)

    def read_current_adc(self):
        i = self.plant.cur[self.j]
        if self.noise:
            i += self.rng.gauss(0.0, self.noise)
        c = math.floor(i * self.inv_adc + 0.5) + self.adc_offset
        if c < 0:
            return 0
        if c > self.adc_max:
            return self.adc_max
        return c

    def write_current_ref(self, iref_raw):
        self.iref_raw = iref_raw

    def can_send(self, can_id, data):
        self.bus.send(self.now_ns, "drive", can_id, data)


def make_reference(ref):
    """reference(t) -> (position, velocity) of a ReferenceSpec."""
    kind, t0, off = ref.kind, ref.time, ref.offset
    if kind == "step":
        pos = ref.position

        def f(t):
            return (off + pos if t >= t0 else off), 0.0
    elif kind == "cosine":
        a, w = ref.amplitude, 2.0 * math.pi * ref.frequency

        def f(t):
            if t < t0:
                return off + a, 0.0
            return off + a * math.cos(w * (t - t0)), -a * w * math.sin(w * (t - t0))
    elif kind == "sine":
        a, w = ref.amplitude, 2.0 * math.pi * ref.frequency

        def f(t):
            if t < t0:
                return off, 0.0
            return off + a * math.sin(w * (t - t0)), a * w * math.cos(w * (t - t0))
    elif kind == "ramp":
        rate = ref.rate if ref.position >= 0 else -ref.rate
        dur = abs(ref.position) / ref.rate

        def f(t):
            if t <= t0:
                return off, 0.0
            if t >= t0 + dur:
                return off + ref.position, 0.0
            return off + rate * (t - t0), rate
    else:

        def f(t):
            return off, 0.0

    return f


def step_reference(spec):
    return make_reference(spec.axes[0].reference)


@dataclass
class RunResult:
    status: str  # "ok" | "interrupted" | "failed"
    metrics: dict
    stopped_at: float | None = None  # experiment time where the run stopped, s
    message: str = ""
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)


class _Progress:
    def __init__(self, total, enabled):
        self.enabled = enabled
        self.total = total
        self._bar = None
        if enabled:
            from rich.progress import Progress

            self._bar = Progress(transient=True)
            self._bar.start()
            self._task = self._bar.add_task("simulating", total=total)

    def update(self, k):
        if self._bar is not None:
            self._bar.update(self._task, completed=k)

    def stop(self):
        if self._bar is not None:
            self._bar.stop()


class BusUnavailable(Exception):
    """The python-can interface of the spec cannot be opened (nothing was run or written)."""

    def __init__(self, interface, channel, exc):
        super().__init__(f"could not open python-can interface {interface!r} (channel {channel!r}): {exc}")


class RunIO:
    """The run's log (with the CAN topics) and the timed bus whose frames it logs.

    ``writer``: where the log is encoded and written (:func:`smctl.runlog.writer_process.open_log`: "auto",
    "process" or "inline"); the file is the same either way.
    """

    from smctl.bus.timed import _Message

    def __init__(self, spec, mcap_path, writer="auto"):
        try:  # the bus first: if it cannot be opened, nothing is written
            self.bus = TimedBus(spec.can.bitrate, ["host", "drive"], interface=spec.can.interface,
                                channel=spec.can.channel, on_frame=self.on_frame)
        except Exception as exc:  # noqa: BLE001 (backends raise CanError, OSError, ValueError, ImportError, ...)
            raise BusUnavailable(spec.can.interface, spec.can.channel, exc) from exc
        load_dbc()  # parsed once, before a log writer is forked: both processes need it
        try:
            log = self.log = open_log(mcap_path, chunk_size=spec.log.chunk_size, writer=writer)
        except BaseException:
            self.bus.shutdown()
            raise
        try:
            self._standard, self._dicts, self.event = log.bind(
                FrameLog, (bool(spec.log.decode),), ("standard", "dicts", "event"))
        except BaseException:
            self.bus.shutdown()
            log.close()
            raise

    @property
    def frames(self):
        """Frames completed on the bus so far (each one logged)."""
        return self.bus.frames

    def on_frame(self, f, msg):
        """Log a completed frame: as one of TimedBus's own messages (a standard data frame, flags
        False, as it built it, with the frame's id and length) from its values; else from ``msg``."""
        data = f.data
        if msg.__class__ is self._Message and msg.arbitration_id == f.can_id and msg.dlc == len(data):
            self._standard(f.end_ns, f.can_id, f.sender, data, f.bits, f.start_ns - f.ready_ns)
        else:
            self._dicts(f.end_ns, msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.is_error_frame,
                        msg.dlc, data, f.sender, f.bits, f.start_ns - f.ready_ns)

    def close(self):
        """Finish the log and shut the bus down (idempotent): after a normal end, and when a run
        stops by an exception."""
        try:
            self.log.close()
        finally:
            self.bus.shutdown()

    def configure(self, set_now):
        """Run the bus until idle (the start-up frames); returns the time of the last completion."""
        bus = self.bus
        end = 0
        while bus.next_ns < bus.INF:
            end = bus.next_ns
            set_now(end)
            bus.complete()
        return end

    @staticmethod
    def cycle_timing(res, cfg_end):
        """(t0, phase_ns): the experiment's t = 0 and how early each host cycle opens before its tick.

        SYNC wins arbitration against every drive frame, so opened a worst-case 8-byte frame plus
        its own length before the tick it completes before the tick, and the setpoints it latches
        apply at that tick.
        """
        phase_ns = (worst_case_bits(8) + frame_bit_length(0x080, b"")) * res.bit_ns
        host_ns = res.host_ns
        return -(-(cfg_end + phase_ns) // host_ns) * host_ns, phase_ns

    def base_metadata(self, res, spec, spec_text, t0, phase_ns, n_axes):
        return {
            "spec": spec_text,
            "spec_resolved": spec.model_dump_json(),
            "resolved": json.dumps(res.as_dict()),
            "registers": json.dumps(res.compiled.named()),
            "q_formats": json.dumps(res.compiled.formats),
            "lsb": json.dumps(res.compiled.lsb),
            "t0_ns": str(t0),
            "sync_phase_ns": str(phase_ns),
            "controller": res.runs_on,
            "firmware_law": res.firmware_law,
            "axes": str(n_axes),
            "versions": json.dumps({"smctl": __version__, "python": sys.version.split()[0]}),
        }


class EventPump:
    """The sparse events between control ticks, in time order: bus completions and host cycles.

    ``host`` has ``sync(t_ns)`` and ``send_setpoints(t_ns, t_ref_s)``; each cycle opens ``phase_ns``
    before its tick and sends the setpoints for the tick after the next SYNC. A completion and a
    cycle at the same instant: the completion first. Every run's loop calls :meth:`run_until`
    before each tick (the single-axis loop only when an event is due: most of Fig. 1a's 1 us ticks
    have none).
    """

    def __init__(self, bus, host, t0, phase_ns, host_ns, set_now):
        self.bus = bus
        self.host = host
        self.t0 = t0
        self.host_ns = host_ns
        self.set_now = set_now
        self.next_host = t0 - phase_ns
        self.ref_dt = (host_ns + phase_ns) / 1e9

    def run_until(self, t_ns):
        """Process every event at or before ``t_ns``."""
        bus = self.bus
        while True:
            bn = bus.next_ns
            nh = self.next_host
            if bn <= nh:
                if bn > t_ns:
                    return
                self.set_now(bn)
                bus.complete()
            else:
                if nh > t_ns:
                    return
                self.set_now(nh)
                self.host.sync(nh)
                self.host.send_setpoints(nh, (nh - self.t0) / 1e9 + self.ref_dt)
                self.next_host = nh + self.host_ns

    def drain(self, t_end):
        """Finish the frames that complete by ``t_end`` (no new host cycles)."""
        bus = self.bus
        while bus.next_ns <= t_end:
            self.set_now(bus.next_ns)
            bus.complete()




class _Axis:
    """Everything of one axis in a run: drive, HAL, float law, record, log channels."""

    from array import array as _array

    def __init__(self, j, ax_spec, ax_res, plant, sensors, spec, rng, bus, log, nominal_gain):
        c = ax_spec.controller
        self.j = j
        self.C = c.C
        self.hal = SimHal(plant, j, 2.0 * math.pi / 2**sensors.encoder_bits,
                          2.0 * sensors.current_adc_range / 2**sensors.current_adc_bits,
                          sensors.current_adc_bits, sensors.current_noise_rms, rng, bus)
        self.adc_lsb = 2.0 * sensors.current_adc_range / 2**sensors.current_adc_bits
        self.drive = DriveNode(ax_res.node_id, self.hal)
        limit = spec.actuator.current_limit
        if c.law == "eq42":
            self.flaw = FloatEq42(c.T, c.C, c.d, nominal_gain, limit, c.base, c.derivative)
        elif c.law == "sign":
            self.flaw = FloatSign(c.T, c.C, c.F, limit, nominal_gain, c.derivative)
        else:
            self.flaw = FloatEq17(c.T, c.C, c.d, nominal_gain, limit)
        self.exact = getattr(self.flaw, "needs_exact", False)
        self.fw_active = ax_res.firmware_law != "off"
        self.sig_lsb = ax_res.compiled.lsb["sigma_raw"]
        # the per-tick record: float arrays (same values as lists of floats; metrics read them
        # through the buffer protocol, without converting element by element)
        array = self._array
        self.rec = {"t": array("d"), "x1": array("d"), "x2": array("d"), "u": array("d"), "xr": array("d"),
                    "sigma": array("d"), "iref_fixed": array("d"), "iref_float": array("d")}
        self.ch_plant = log.channel(L.axis_topic(j, "plant"), L.PLANT_SCHEMA, schemas.PLANT)
        self.ch_fixed = log.channel(L.axis_topic(j, "fixed"), L.FIXED_SCHEMA, schemas.LAW_FIXED) if self.fw_active else None
        self.ch_float = log.channel(L.axis_topic(j, "float"), L.FLOAT_SCHEMA, schemas.LAW_FLOAT)
        self.log = log
        self._w_tick = log.records_writer(
            ((self.ch_plant, PLANT_KEYS),) + (((self.ch_fixed, FIXED_KEYS),) if self.fw_active else ())
            + ((self.ch_float, FLOAT_KEYS),))

    def log_tick(self, t_ns, t, x1, x2, u_prev, load_current, xr, sigma_true, iref_fixed, u_float):
        """Log this tick's plant, fixed-law and float-law messages (the values of their keys)."""
        drive = self.drive
        flaw = self.flaw
        err = drive.err * POS_LSB
        e_float = (xr - x1) if self.exact else err
        if self.fw_active:
            law = drive.law
            self._w_tick(t_ns, (t, x1, x2, u_prev, load_current, xr, sigma_true,
                                t, err, law.sigma * self.sig_lsb, iref_fixed, bool(law.clipped), drive.err,
                                law.sigma, drive.iref, drive.enc, drive.adc,
                                t, e_float, flaw.sigma, u_float, flaw.saturated))
        else:
            self._w_tick(t_ns, (t, x1, x2, u_prev, load_current, xr, sigma_true,
                                t, e_float, flaw.sigma, u_float, flaw.saturated))


def run(res: Resolved, mcap_path, spec_text: str, progress: bool | None = None, writer: str = "auto") -> RunResult:
    """Run a resolved spec, writing the MCAP log to ``mcap_path`` (``writer``: see :class:`RunIO`).

    The log is finished however the run ends (an exception included).
    """
    wall0 = time.perf_counter()
    io = RunIO(res.spec, mcap_path, writer)
    try:
        if res.spec.workspace is not None:
            from smctl.sim.wsrun import run_workspace

            return run_workspace(res, io, spec_text, progress, wall0)
        return _run_axes(res, io, spec_text, progress, wall0)
    finally:
        io.close()


def _run_axes(res, io, spec_text, progress, wall0) -> RunResult:
    """The joint-space run: one drive node per axis."""
    spec = res.spec
    ss = spec.sensors
    rng = random.Random(spec.seed)
    plant = make_plant(spec)
    log, bus, event = io.log, io.bus, io.event
    axes = [_Axis(j, ax_spec, res.axes[j], plant, ss, spec, rng, bus, log, res.axes[j].gain_nominal)
            for j, ax_spec in enumerate(spec.axes)]
    host = Host(bus, [(res.axes[j].node_id, res.axes[j].compiled.values, make_reference(ax.reference))
                      for j, ax in enumerate(spec.axes)])

    if len(axes) == 1:
        hal0, on_can_frame0 = axes[0].hal, axes[0].drive.on_can_frame

        def drive_rx(can_id, data, t_ns):
            hal0.now_ns = t_ns
            on_can_frame0(can_id, data)
    else:

        def drive_rx(can_id, data, t_ns):
            # every drive node sees every frame (they share the bus); each filters its own ID range
            for a in axes:
                a.hal.now_ns = t_ns
                a.drive.on_can_frame(can_id, data)

    bus.attach("drive", drive_rx)
    bus.attach("host", host.on_frame)

    def set_now(t_ns):
        for a in axes:
            a.hal.now_ns = t_ns

    # ---- configuration phase (plant held at rest)
    host.configure(0, 0.0)
    cfg_end = io.configure(set_now)
    t0, phase_ns = io.cycle_timing(res, cfg_end)
    host_ns = res.host_ns
    meta = io.base_metadata(res, spec, spec_text, t0, phase_ns, len(axes))
    meta["law"] = spec.axes[0].controller.law
    log.metadata(L.RUN_METADATA, meta)
    event(0, 2, f"configured {len(axes)} drive(s): {len(res.compiled.values)} registers each; experiment starts at {t0} ns")

    # ---- main loop
    T_ns = res.T_ns
    T = T_ns / 1e9
    n = res.n_ticks
    decim = spec.log.decimation
    runs_fixed = res.runs_on == "fixed"
    bus_busy0 = bus.busy_ns
    frames0 = io.frames
    prog = _Progress(n, progress if progress is not None else (sys.stderr.isatty() and n >= 200_000))
    status = "ok"
    stop_k = n
    message = ""
    load_current = plant.load_current
    q = plant.q
    qd = plant.qd
    cur = plant.cur
    us = [0.0] * len(axes)
    single = len(axes) == 1
    try:
        if single:
            # one axis: the loop of the general case below with everything looked up once, the
            # rare per-tick work (log, progress, divergence check) behind one comparison, the
            # record's "t" made after the loop (k * T, the same floats) and its "u" the same
            # array as the law output that drives the plant
            a = axes[0]
            j = a.j
            drive = a.drive
            hal = a.hal
            tick = drive.tick
            flaw = a.flaw
            exact = a.exact
            step = flaw.step_exact if exact else flaw.step
            acceleration = plant.acceleration
            C = a.C
            adc_off = hal.adc_offset
            adc_lsb = a.adc_lsb
            fw_active = a.fw_active
            rec = a.rec
            r_x1, r_x2, r_u = rec["x1"].append, rec["x2"].append, rec["u"].append
            r_xr, r_sig = rec["xr"].append, rec["sigma"].append
            r_fx, r_fl = rec["iref_fixed"].append, rec["iref_float"].append
            log_tick = a.log_tick
            advance = plant.advance
            pos_lsb = POS_LSB
            iref_lsb = IREF_LSB
            next_log = 0
            next_prog = 0
            next_rare = 0
            t_ns = t0
            pump = EventPump(bus, host, t0, phase_ns, host_ns, set_now)
            run_until = pump.run_until
            for k in range(n):
                if t_ns >= pump.next_host or t_ns >= bus.next_ns:  # (most ticks of Fig. 1a have no event)
                    run_until(t_ns)
                t = k * T
                hal.now_ns = t_ns
                x1 = q[j]
                x2 = qd[j]
                tick()
                xr = drive.ref_pos * pos_lsb
                sigma_true = C * (xr - x1) + (drive.ref_vel * pos_lsb - x2)
                if exact:
                    acc = acceleration(t, cur[j])
                    u_float = step(sigma_true, -C * x2 - acc)
                else:
                    u_float = step(drive.err * pos_lsb, (drive.adc - adc_off) * adc_lsb)
                iref_fixed = drive.iref * iref_lsb
                u = iref_fixed if runs_fixed else u_float
                us[j] = u
                r_x1(x1)
                r_x2(x2)
                r_xr(xr)
                r_sig(sigma_true)
                if fw_active:
                    r_fx(iref_fixed)
                    r_fl(u_float)
                else:
                    r_u(u)
                if k == next_rare:
                    if k == next_log:  # (cur[j] is still the current held over the last interval)
                        log_tick(t_ns, t, x1, x2, cur[j], load_current(t), xr, sigma_true, iref_fixed, u_float)
                        next_log += decim
                    if k == next_prog:
                        next_prog += 0x4000
                        prog.update(k)
                        if not all(abs(v) < 1e6 for v in q) or not all(abs(v) < 1e9 for v in qd):
                            status, stop_k, message = "failed", k, f"diverged at t = {t:.6f} s (q = {q!r})"
                            break
                    next_rare = next_log if next_log < next_prog else next_prog
                advance(t, T, us)
                t_ns += T_ns
            else:
                pump.drain(t0 + n * T_ns)
        else:
            pump = EventPump(bus, host, t0, phase_ns, host_ns, set_now)
            for k in range(n):
                t_ns = t0 + k * T_ns
                pump.run_until(t_ns)
                t = k * T
                logging = k % decim == 0
                q = plant.q
                qd = plant.qd
                cur = plant.cur
                for a in axes:
                    j = a.j
                    drive = a.drive
                    a.hal.now_ns = t_ns
                    x1 = q[j]
                    x2 = qd[j]
                    u_prev = cur[j]
                    drive.tick()
                    xr = drive.ref_pos * POS_LSB
                    sigma_true = a.C * (xr - x1) + (drive.ref_vel * POS_LSB - x2)
                    flaw = a.flaw
                    if a.exact:
                        acc = plant.acceleration(t, u_prev)
                        u_float = flaw.step_exact(sigma_true, -a.C * x2 - acc)
                    else:
                        u_float = flaw.step(drive.err * POS_LSB, (drive.adc - a.hal.adc_offset) * a.adc_lsb)
                    iref_fixed = drive.iref * IREF_LSB
                    u = iref_fixed if runs_fixed else u_float
                    us[j] = u
                    rec = a.rec
                    rec["t"].append(t)
                    rec["x1"].append(x1)
                    rec["x2"].append(x2)
                    rec["u"].append(u)
                    rec["xr"].append(xr)
                    rec["sigma"].append(sigma_true)
                    if a.fw_active:
                        rec["iref_fixed"].append(iref_fixed)
                        rec["iref_float"].append(u_float)
                    if logging:
                        a.log_tick(t_ns, t, x1, x2, u_prev, load_current(t), xr, sigma_true, iref_fixed, u_float)
                if k & 0x3FFF == 0:
                    prog.update(k)
                    if not all(abs(v) < 1e6 for v in q) or not all(abs(v) < 1e9 for v in qd):
                        status, stop_k, message = "failed", k, f"diverged at t = {t:.6f} s (q = {q!r})"
                        break
                plant.advance(t, T, us)
            else:
                pump.drain(t0 + n * T_ns)
    except KeyboardInterrupt:
        status = "interrupted"
        stop_k = len(axes[0].rec["x1"])
        message = f"interrupted at t = {stop_k * T:.6f} s"
    finally:
        prog.stop()
        end_ns = t0 + stop_k * T_ns
        if message:
            event(end_ns, 4 if status == "failed" else 3, message)
        bus.shutdown()

    with sigint_ignored():  # the run is complete: a Ctrl-C now would only lose its end
        if single:  # the record's "t" and "u" (see the single-axis loop)
            import numpy as np

            rec = axes[0].rec
            rec["t"].frombytes((np.arange(len(rec["x1"]), dtype=np.float64) * T).tobytes())
            if axes[0].fw_active:
                rec["u"] = rec["iref_fixed"] if runs_fixed else rec["iref_float"]
        per_axis = []
        for a, ax_spec in zip(axes, spec.axes):
            rec = a.rec
            # the columns filled every tick; a Ctrl-C between two of their appends (a signal's exception
            # comes after any call) leaves the first ones a tick longer: all are cut to the shortest
            filled = [key for key in rec if a.fw_active or key not in ("iref_fixed", "iref_float")]
            nmin = min(len(rec[key]) for key in filled)
            if nmin:
                per_axis.append(compute({k2: (v if len(v) == nmin or k2 not in filled else v[:nmin])
                                         for k2, v in rec.items()}, spec, IREF_LSB, ax_spec))
            else:
                per_axis.append({})
        m = dict(per_axis[0])
        span = max(1, stop_k * T_ns)
        m["frames"] = io.frames
        m["frames_during_run"] = io.frames - frames0
        m["bus_load_percent"] = 100.0 * (bus.busy_ns - bus_busy0) / span
        m["heartbeats_received"] = host.heartbeats
        m["drive_rx_bad"] = sum(a.drive.rx_bad for a in axes)
        m["drive_status"] = [a.drive.status for a in axes]
        if not single:
            m["axes"] = per_axis
        log.metadata(L.RESULT_METADATA, {"status": status, "message": message, "metrics": json.dumps(m)})
        log.close()
    return RunResult(status=status, metrics=m, stopped_at=stop_k * T if status != "ok" else None,
                     message=message, wall_s=time.perf_counter() - wall0)
