"""A run of the two-axis work-space controller (Fig. 4): one controller node for both joints.

Same structure as :func:`smctl.runner.run` (RunIO for log and bus, SYNC-aligned ticks), with the
work-space node of ``firmware_model.workspace`` and the float reference ``smctl.shadow.workspace``. Axis
topics are per work-space direction: ``/axis0`` is x, ``/axis1`` is y; each carries that
direction's position, error, sigma and force, and the current of the joint with the same index.
"""

from __future__ import annotations

import math
import random
import sys
import time

from firmware_model import protocol as P
from firmware_model.workspace import WorkspaceNode

from smctl.runlog import contract as L
from smctl.runlog import schemas
from smctl.runlog.contract import (F_LSB, IREF_LSB, MODE_NAMES, MODES, WS_FIXED_KEYS, WS_FLOAT_KEYS, WS_IN_LSB,
                                   WS_LSB, WS_PLANT_KEYS)
from smctl.bus.dbc import load_dbc
from smctl.sim.host import send_parameters
from smctl.resolve import nominal_force, nominal_mass_matrix, ws_manifold_slopes
from smctl.sim.plants import make_plant
from smctl.sim.loop import EventPump, RunResult, _Progress, make_reference
from smctl.metrics.workspace import compute_ws
from smctl.runlog.writer_process import sigint_ignored
from smctl.shadow.workspace import FloatWorkspace2

# the per-tick record of a work-space run (wsmetrics.compute_ws reads it): time, tip, reference, true
# contact forces, the currents that drive the plant, the branches, the fixed and the float currents
REC_KEYS = ("t", "x", "y", "xr", "yr", "fx", "fy", "u0", "u1", "bx", "by", "fix0", "fix1", "flt0", "flt1")


class WsShadow:
    """The float reference of a work-space run, and the logging of each tick's messages.

    ``tick`` takes this tick's raw values (the node's samples and outputs, the plant's state) and
    does the rest: the samples in SI units, the float law's step on them, and on a logged tick the
    six messages (plant, fixed, float per direction, in that order). When the firmware drives the
    plant nothing of this feeds back, so the run hands the object to its log (``log.bind``): with
    the log writer process it runs there, beside the log it fills, and ``record()`` gives back the
    float currents for the metrics. When the float law drives the plant it runs in the run itself
    and ``tick`` returns its currents and branches.

    The lists it is given (the node's ``enc2``, ``e``, ``iref2``, ..., the plant's ``q``, ``cur``,
    ...) are read, never changed; node and plant replace them every tick rather than change them,
    which the writer process relies on (they are encoded when their batch is handed over).
    """

    def __init__(self, log, law_args, layout, enc_lsb, adc_lsb, adc_offset):
        self.flaw = FloatWorkspace2(*law_args)
        self.write = log.records_writer(layout)
        self.flt = ([], [])
        self.enc_lsb, self.adc_lsb, self.adc_offset = enc_lsb, adc_lsb, adc_offset
        self.modes_seen = self.f_ref_seen = None

    def tick(self, t_ns, t, logged, enc2, adc2, force, ref, modes, f_ref, plant, node):
        """``modes``, ``f_ref``: the node's latched modes and force references (the shadow follows
        them); ``plant``: (tip, tip velocity, currents, contact forces, joint angles); ``node``: the
        node's (e, sp, sf, branch, clipped2, iref2, x); ``logged``: write this tick's messages."""
        flaw = self.flaw
        if modes != self.modes_seen:
            self.modes_seen = list(modes)
            flaw.modes = [MODE_NAMES[m] for m in modes]
        if f_ref != self.f_ref_seen:
            self.f_ref_seen = list(f_ref)
            flaw.f_ref = [f_ref[0] * F_LSB, f_ref[1] * F_LSB]
        enc_lsb, adc_lsb, adc_offset = self.enc_lsb, self.adc_lsb, self.adc_offset
        qs = (enc2[0] * enc_lsb, enc2[1] * enc_lsb)
        ims = ((adc2[0] - adc_offset) * adc_lsb, (adc2[1] - adc_offset) * adc_lsb)
        fm = (force[0] * F_LSB, force[1] * F_LSB)
        xref = (ref[0] * WS_LSB, ref[1] * WS_LSB)
        u = flaw.step(qs, ims, fm, xref)
        self.flt[0].append(u[0])
        self.flt[1].append(u[1])
        if logged:
            pos, vel, cur, f_true, q = plant
            e, sp, sf, branch, clipped2, iref2, x = node
            xf = flaw.x
            vals = []
            for i in (0, 1):
                vals += (t, pos[i], vel[i], cur[i], 0.0, xref[i], f_true[i], q[i], 0.0,
                         t, e[i] * WS_IN_LSB, sp[i] * WS_IN_LSB if not branch[i] else sf[i] * F_LSB,
                         iref2[i] * IREF_LSB, bool(clipped2[i]), branch[i], fm[i], e[i], sp[i], iref2[i], force[i],
                         enc2[i], adc2[i], x[i] * WS_IN_LSB,
                         t, xref[i] - xf[i], flaw.sigma[i], u[i], flaw.saturated[i],
                         1 if flaw.branch[i] == "force" else 0, fm[i], xf[i])
            self.write(t_ns, vals)
        return u, [1 if b == "force" else 0 for b in flaw.branch]

    def record(self):
        """The float law's currents of every tick so far, per joint."""
        return self.flt


class WsHal:
    """HAL of the controller node: both joints' encoders, ADCs, current outputs; the force sensor."""

    def __init__(self, plant, enc_lsb, adc_lsb, adc_bits, bus):
        self.plant = plant
        self.inv_enc = 1.0 / enc_lsb
        self.inv_adc = 1.0 / adc_lsb
        self.adc_offset = 1 << (adc_bits - 1)
        self.adc_max = (1 << adc_bits) - 1
        self.bus = bus
        self.now_ns = 0
        self.iref_raw = [0, 0]

    def read_encoder_j(self, j):
        return math.floor(self.plant.q[j] * self.inv_enc)

    def read_current_adc_j(self, j):
        c = math.floor(self.plant.cur[j] * self.inv_adc + 0.5) + self.adc_offset
        return 0 if c < 0 else (self.adc_max if c > self.adc_max else c)

    def read_force(self, i):
        """Force sensor on the tip, 16 bits at 2**-10 N."""
        c = math.floor(self.plant.force[i] / F_LSB + 0.5)
        return -32768 if c < -32768 else (32767 if c > 32767 else c)

    def write_current_ref_j(self, j, raw):
        self.iref_raw[j] = raw

    # the drive-node base class' single-axis HAL, unused by the work-space tick
    def read_encoder(self):
        return self.read_encoder_j(0)

    def read_current_adc(self):
        return self.read_current_adc_j(0)

    def write_current_ref(self, raw):
        self.iref_raw[0] = raw

    def can_send(self, can_id, data):
        self.bus.send(self.now_ns, "drive", can_id, data)


class WsHost:
    """Configures the controller node and streams its references each host cycle."""

    def __init__(self, bus, node_id, registers, refs, forces, modes):
        db = load_dbc()
        self.bus = bus
        self.node_id = node_id
        self.registers = registers
        self.refs = refs
        self.forces = forces
        self.modes = modes
        self.schedules = []
        self._last_cmd = None
        ax = node_id - P.FIRST_NODE_ID
        self.m = {n: db.get_message_by_name(f"Axis{ax}_{n}") for n in
                  ("ParamWrite", "ParamCommit", "SetState", "WsSetpoint", "WsCommand")}
        self.heartbeats = 0
        self._id_setpoint = P.can_id(node_id, P.CMD_WS_SETPOINT)

    def _send(self, t_ns, name, strict=True, **sig):
        m = self.m[name]
        self.bus.send(t_ns, "host", m.frame_id, m.encode(sig, scaling=False, strict=strict))

    def configure(self, t_ns):
        send_parameters(lambda name, **sig: self._send(t_ns, name, **sig), self.registers)
        self.send_setpoints(t_ns, 0.0)
        self._send(t_ns, "SetState", State=P.STATE_RUN)

    def command(self, t_ref):
        """(forces, modes) at time t_ref: the initial ones, then the schedules' changes."""
        forces, modes = list(self.forces), list(self.modes)
        for i, sched in enumerate(self.schedules):
            for ch in sched:
                if ch.time <= t_ref:
                    modes[i] = MODES[ch.mode]
                    if ch.force is not None:
                        forces[i] = ch.force
        return forces, modes

    def send_setpoints(self, t_ns, t_ref):
        """Each cycle: the tip reference; the command (force references, modes) when it changes."""
        x = self.refs[0](t_ref)[0]
        y = self.refs[1](t_ref)[0]
        # cyclic frame: saturated to its int32 signals and packed with the protocol's struct layout
        # (the DBC's WsSetpoint is generated from it; tests/test_protocol.py checks they agree)
        X = min(max(round(x / WS_LSB), -(1 << 31)), (1 << 31) - 1)
        Y = min(max(round(y / WS_LSB), -(1 << 31)), (1 << 31) - 1)
        self.bus.send(t_ns, "host", self._id_setpoint, P.FMT_WS_SETPOINT.pack(X, Y))
        forces, modes = self.command(t_ref) if self.schedules else (self.forces, self.modes)
        cmd = (round(forces[0] / F_LSB), round(forces[1] / F_LSB), modes[0], modes[1])
        if cmd != self._last_cmd:
            self._send(t_ns, "WsCommand", ForceX=cmd[0], ForceY=cmd[1], ModeX=cmd[2], ModeY=cmd[3])
            self._last_cmd = cmd

    def sync(self, t_ns):
        self.bus.send(t_ns, "host", P.SYNC_ID, b"")

    def on_frame(self, can_id, data, t_ns):
        if can_id == (self.node_id << 5 | P.CMD_HEARTBEAT):
            self.heartbeats += 1


def run_workspace(res, io, spec_text, progress, wall0) -> RunResult:
    """The work-space run on ``io`` (a :class:`~smctl.sim.loop.RunIO`), started at ``wall0``."""
    spec = res.spec
    ws = spec.workspace
    wc = ws.controller
    ss = spec.sensors
    random.Random(spec.seed)  # no random inputs in this task; the seed is kept for the record
    plant = make_plant(spec)
    log, bus = io.log, io.bus
    enc_lsb = 2.0 * math.pi / 2**ss.encoder_bits
    adc_lsb = 2.0 * ss.current_adc_range / 2**ss.current_adc_bits
    hal = WsHal(plant, enc_lsb, adc_lsb, ss.current_adc_bits, bus)
    node_id = spec.can.node_id
    node = WorkspaceNode(node_id, hal)
    refs = [make_reference(d.reference) for d in ws.directions]
    forces = [d.force for d in ws.directions]
    host = WsHost(bus, node_id, res.compiled.values, refs, forces, [MODES[d.mode] for d in ws.directions])
    if any(d.schedule for d in ws.directions):
        host.schedules = [sorted(d.schedule, key=lambda ch: ch.time) for d in ws.directions]
    l1, l2 = (link.length for link in spec.plant.links)
    law_args = (
        wc.T, l1, l2, ws_manifold_slopes(spec), wc.d, wc.d_force,
        [wc.contact_damping * max(nominal_force(d), 1e-9) for d in ws.directions],
        forces, [d.wall for d in ws.directions], [d.mode for d in ws.directions], nominal_mass_matrix(spec),
        spec.plant.torque_constant, spec.actuator.current_limit, wc.base,
        [d.damping if d.mode == "impedance" else 0.0 for d in ws.directions])

    def drive_rx(can_id, data, t_ns):
        hal.now_ns = t_ns
        node.on_can_frame(can_id, data)

    bus.attach("drive", drive_rx)
    bus.attach("host", host.on_frame)

    def set_now(t_ns):
        hal.now_ns = t_ns

    host.configure(0)
    cfg_end = io.configure(set_now)
    t0, phase_ns = io.cycle_timing(res, cfg_end)
    meta = io.base_metadata(res, spec, spec_text, t0, phase_ns, 2)
    meta["law"] = "workspace"
    meta["directions"] = ",".join(d.mode for d in ws.directions)
    log.metadata(L.RUN_METADATA, meta)
    io.event(0, 2, f"configured the work-space controller (node {node_id}); experiment starts at {t0} ns")

    # each logged tick: per direction, the plant, fixed and float messages (values of their keys)
    layout = [(log.channel(topic, name, schema), keys) for i in range(2) for topic, name, schema, keys in (
        (L.axis_topic(i, "plant"), L.PLANT_SCHEMA, schemas.PLANT, WS_PLANT_KEYS),
        (L.axis_topic(i, "fixed"), L.FIXED_SCHEMA, schemas.LAW_FIXED, WS_FIXED_KEYS),
        (L.axis_topic(i, "float"), L.FLOAT_SCHEMA, schemas.LAW_FLOAT, WS_FLOAT_KEYS))]
    runs_fixed = res.runs_on == "fixed"
    shadow_args = (law_args, layout, enc_lsb, adc_lsb, hal.adc_offset)
    if runs_fixed:  # the float law does not feed back: it runs beside the log (see WsShadow)
        shadow_tick, shadow_record = log.bind(WsShadow, shadow_args, ("tick",), results=("record",))
    else:
        shadow = WsShadow(log, *shadow_args)
        shadow_tick, shadow_record = shadow.tick, shadow.record
    T_ns, host_ns, n = res.T_ns, res.host_ns, res.n_ticks
    T = T_ns / 1e9
    decim = spec.log.decimation
    pump = EventPump(bus, host, t0, phase_ns, host_ns, set_now)
    busy0, frames0 = bus.busy_ns, io.frames
    rows = []  # per tick, the values of REC_KEYS (columns after the loop)
    row = rows.append
    prog = _Progress(n, progress if progress is not None else (sys.stderr.isatty() and n >= 200_000))
    status, stop_k, message = "ok", n, ""
    mass_events = list(spec.plant.mass_changes)
    try:
        for k in range(n):
            t_ns = t0 + k * T_ns
            pump.run_until(t_ns)
            t = k * T
            hal.now_ns = t_ns
            while mass_events and mass_events[0].time <= t + 1e-12:
                me = mass_events.pop(0)
                io.event(t_ns, 2, f"link {me.link} mass -> {me.mass} kg")
            q = plant.q
            xt, yt = plant.tip
            cur = plant.cur  # (the plant replaces these lists, it does not change them)
            f_true = plant.force
            node.tick()
            # the float shadow on the node's samples, and the tick's messages (WsShadow.tick)
            xref = (node.ref[0] * WS_LSB, node.ref[1] * WS_LSB)
            u_fixed = (node.iref2[0] * IREF_LSB, node.iref2[1] * IREF_LSB)
            out = shadow_tick(t_ns, t, k % decim == 0, node.enc2, node.adc2, node.force, node.ref, node.modes,
                              node.f_ref, (plant.tip, plant.tip_velocity, cur, f_true, q),
                              (node.e, node.sp, node.sf, node.branch, node.clipped2, node.iref2, node.x))
            if runs_fixed:
                us, branch = u_fixed, node.branch
            else:
                us, branch = out
            row((t, xt, yt, xref[0], xref[1], f_true[0], f_true[1], us[0], us[1], branch[0], branch[1],
                 u_fixed[0], u_fixed[1]))
            if k & 0x3FFF == 0:
                prog.update(k)
                if not all(abs(v) < 1e3 for v in q):
                    status, stop_k, message = "failed", k, f"diverged at t = {t:.6f} s (q = {q!r})"
                    break
            plant.advance(t, T, us)
        else:
            pump.drain(t0 + n * T_ns)
    except KeyboardInterrupt:
        status = "interrupted"
        stop_k = len(rows)
        message = f"interrupted at t = {stop_k * T:.6f} s"
    finally:
        prog.stop()
        if message:
            io.event(t0 + stop_k * T_ns, 4 if status == "failed" else 3, message)
        bus.shutdown()
    with sigint_ignored():  # the run is complete: a Ctrl-C now would only lose its end
        flt = shadow_record()  # the float currents (from the log writer, where the shadow ran there)
        nrec = min(len(rows), len(flt[0]), len(flt[1]))  # (a Ctrl-C between the shadow's tick and the row)
        rec = {key: list(col) for key, col in zip(REC_KEYS, zip(*rows[:nrec]))} if nrec else {}
        if nrec:
            rec["flt0"], rec["flt1"] = list(flt[0][:nrec]), list(flt[1][:nrec])
        m = compute_ws(rec, spec) if nrec else {}
        span = max(1, stop_k * T_ns)
        m["frames"] = io.frames
        m["frames_during_run"] = io.frames - frames0
        m["bus_load_percent"] = 100.0 * (bus.busy_ns - busy0) / span
        m["heartbeats_received"] = host.heartbeats
        m["drive_rx_bad"] = node.rx_bad
        m["drive_status"] = [node.status]
        import json

        log.metadata(L.RESULT_METADATA, {"status": status, "message": message, "metrics": json.dumps(m)})
        log.close()
    return RunResult(status=status, metrics=m, stopped_at=stop_k * T if status != "ok" else None,
                     message=message, wall_s=time.perf_counter() - wall0)
