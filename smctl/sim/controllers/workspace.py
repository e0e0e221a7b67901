"""The work-space controller kind (Fig. 4): one controller node for both joints of a two-link arm.

The node (``firmware_model.workspace``, through :class:`~smctl.sim.hal.WsHal`) computes the tip's
kinematics, the task of each direction (tracking, force, compliance, impedance; eq. 48) and both
joint currents. The float reference (:mod:`smctl.shadow.workspace`) runs on its samples in
:class:`WsShadow`, which also builds each logged tick's messages. Axis topics are per work-space
direction: ``/axis0`` is x, ``/axis1`` is y; each carries that direction's position, error, sigma
and force, and the current of the joint with the same index. The host is
:class:`~smctl.sim.host.WsHost` (WsSetpoint every cycle, WsCommand when the task changes).
"""

from __future__ import annotations

import math

import numpy as np

from smctl.metrics.workspace import REC_KEYS, WsMetrics
from smctl.resolve.workspace import contact_gains, impedance_damping, nominal_mass_matrix, ws_manifold_slopes
from smctl.runlog import contract as L
from smctl.runlog import schemas
from smctl.runlog.contract import (F_LSB, IREF_LSB, MODE_NAMES, MODES, WS_FIXED_KEYS, WS_FLOAT_KEYS, WS_IN_LSB,
                                   WS_LSB, WS_PLANT_KEYS)
from smctl.shadow.workspace import FloatWorkspace2
from smctl.sim.hal import WsHal
from smctl.sim.host import WsHost
from smctl.sim.reference import make_reference



class WsShadow:
    """The float reference of a work-space run, and the logging of each tick's messages.

    ``tick`` takes this tick's raw values (the node's samples and outputs, the plant's state) and
    does the rest: the samples in SI units, the float law's step on them, and on a logged tick the
    six messages (plant, fixed, float per direction, in that order). When the firmware drives the
    plant nothing of this feeds back, so the run hands the object to its log (``log.bind``): with
    the log writer process it runs there, beside the log it fills, and ``record()`` gives back the
    float currents of the ticks since its last call, for the metrics (the run asks at every flush). When the float law drives the plant it runs in the run itself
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
        """The float law's currents of every tick since the last call, per joint (then forgotten)."""
        flt = self.flt
        self.flt = ([], [])
        return flt


class WorkspaceController:
    """The :class:`~smctl.sim.controllers.base.Controller` of a work-space run."""

    kind = "workspace"
    n_axes = 2

    def __init__(self, res, io, plant, firmware):
        spec = res.spec
        self.res = res
        self.spec = spec
        self.plant = plant
        ws = spec.workspace
        wc = ws.controller
        ss = spec.sensors
        log, bus = io.log, io.bus
        enc_lsb = 2.0 * math.pi / 2**ss.encoder_bits
        adc_lsb = 2.0 * ss.current_adc_range / 2**ss.current_adc_bits
        self.hal = hal = WsHal(plant, enc_lsb, adc_lsb, ss.current_adc_bits, bus)
        self.node_id = node_id = spec.can.node_id
        self.node = node = firmware.workspace_node(node_id, hal)
        refs = [make_reference(d.reference) for d in ws.directions]
        forces = [d.force for d in ws.directions]
        self.host = host = WsHost(bus, node_id, res.compiled.values, refs, forces, [MODES[d.mode] for d in ws.directions])
        if any(d.schedule for d in ws.directions):
            host.schedules = [sorted(d.schedule, key=lambda ch: ch.time) for d in ws.directions]
        l1, l2 = (link.length for link in spec.plant.links)
        # the float law designed with the nominal quantities the firmware's registers come from
        law_args = (
            wc.T, l1, l2, ws_manifold_slopes(spec), wc.d, wc.d_force, list(contact_gains(spec)),
            forces, [d.wall for d in ws.directions], [d.mode for d in ws.directions], nominal_mass_matrix(spec),
            spec.plant.torque_constant, spec.actuator.current_limit, wc.base, list(impedance_damping(spec)))

        def on_frame(can_id, data, t_ns):
            hal.now_ns = t_ns
            node.on_can_frame(can_id, data)

        self.on_frame = on_frame
        # each logged tick: per direction, the plant, fixed and float messages (values of their keys)
        layout = [(log.channel(topic, name, schema), keys) for i in range(2) for topic, name, schema, keys in (
            (L.axis_topic(i, "plant"), L.PLANT_SCHEMA, schemas.PLANT, WS_PLANT_KEYS),
            (L.axis_topic(i, "fixed"), L.FIXED_SCHEMA, schemas.LAW_FIXED, WS_FIXED_KEYS),
            (L.axis_topic(i, "float"), L.FLOAT_SCHEMA, schemas.LAW_FLOAT, WS_FLOAT_KEYS))]
        self.runs_fixed = res.runs_on == "fixed"
        shadow_args = (law_args, layout, enc_lsb, adc_lsb, hal.adc_offset)
        if self.runs_fixed:  # the float law does not feed back: it runs beside the log (see WsShadow)
            self.shadow_tick, self.shadow_record = log.bind(WsShadow, shadow_args, ("tick",), results=("record",))
        else:
            shadow = WsShadow(log, *shadow_args)
            self.shadow_tick, self.shadow_record = shadow.tick, shadow.record
        self.rows = []  # per tick since the last flush, the values of REC_KEYS[:13]
        self.acc = WsMetrics(spec)

    def set_now(self, t_ns):
        self.hal.now_ns = t_ns

    def metadata(self):
        return {"law": "workspace", "directions": ",".join(d.mode for d in self.spec.workspace.directions)}

    def configured_message(self, t0):
        return f"configured the work-space controller (node {self.node_id}); experiment starts at {t0} ns"

    def tick(self, t_ns, t, logged):
        """One tick of the node and its shadow (WsShadow.tick); returns the currents that drive the plant."""
        self.hal.now_ns = t_ns
        plant = self.plant
        node = self.node
        q = plant.q
        xt, yt = plant.tip
        cur = plant.cur  # (the plant replaces these lists, it does not change them)
        f_true = plant.force
        node.tick()
        xref = (node.ref[0] * WS_LSB, node.ref[1] * WS_LSB)
        u_fixed = (node.iref2[0] * IREF_LSB, node.iref2[1] * IREF_LSB)
        out = self.shadow_tick(t_ns, t, logged, node.enc2, node.adc2, node.force, node.ref, node.modes,
                               node.f_ref, (plant.tip, plant.tip_velocity, cur, f_true, q),
                               (node.e, node.sp, node.sf, node.branch, node.clipped2, node.iref2, node.x))
        if self.runs_fixed:
            us, branch = u_fixed, node.branch
        else:
            us, branch = out
        self.rows.append((t, xt, yt, xref[0], xref[1], f_true[0], f_true[1], us[0], us[1], branch[0], branch[1],
                          u_fixed[0], u_fixed[1]))
        return us

    def diverged(self):
        return not all(abs(v) < 1e3 for v in self.plant.q)

    def ticks_done(self):
        return self.acc.n + len(self.rows)

    def flush(self, T):
        """Hand the record since the last flush (the rows, and the float currents from the shadow, which
        may run in the log writer) to the metrics, cut to the ticks both have (a Ctrl-C can come between
        the shadow's tick and the row)."""
        rows = self.rows
        flt = self.shadow_record()
        n = min(len(rows), len(flt[0]), len(flt[1]))
        if n:
            cols = dict(zip(REC_KEYS, np.array(rows[:n], dtype=np.float64).T))
            cols["flt0"] = np.array(flt[0][:n], dtype=np.float64)
            cols["flt1"] = np.array(flt[1][:n], dtype=np.float64)
            self.acc.feed(cols)
        self.rows = []

    def metrics(self):
        """``(first, last)``: the work-space metrics, and nothing after the run's common ones."""
        try:
            return (self.acc.result() if self.acc.n else {}), {}
        finally:
            self.acc.close()

    def close(self):
        self.acc.close()

    def node_counters(self):
        return {"drive_rx_bad": self.node.rx_bad, "drive_status": [self.node.status]}
