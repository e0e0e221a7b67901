"""The joint-space controller kind: one drive node per joint (Fig. 1's single axis, Fig. 3's arm).

Each joint has its drive (the firmware node, through :class:`~smctl.sim.hal.SimHal`), the float
reference law of :mod:`smctl.shadow.joint` on the very same samples (the error the drive computed
and its ADC sample, in SI units), the per-tick record the metrics read, and its three log topics
(``/axis<j>/plant``, ``/fixed``, ``/float``; keys in :mod:`smctl.runlog.contract`). The host
(:class:`~smctl.sim.host.Host`) configures every drive and streams one Setpoint per drive and cycle.
"""

from __future__ import annotations

import math
import random
from array import array

import numpy as np

from smctl.metrics.joint import JointMetrics
from smctl.runlog import contract as L
from smctl.runlog import schemas
from smctl.runlog.contract import FIXED_KEYS, FLOAT_KEYS, IREF_LSB, PLANT_KEYS, POS_LSB
from smctl.shadow.joint import FloatEq17, FloatEq42, FloatSign
from smctl.sim.hal import SimHal
from smctl.sim.host import Host
from smctl.sim.reference import make_reference

#: the record's columns filled every tick (iref_fixed and iref_float only where the firmware runs a law);
#: :meth:`JointController.flush` hands them to the metrics (smctl.metrics.joint.JointMetrics)
RECORD_KEYS = ("t", "x1", "u", "xr", "sigma", "iref_fixed", "iref_float")


def float_law(c, nominal_gain, limit):
    """The float reference law of a joint's ControllerSpec."""
    if c.law == "eq42":
        return FloatEq42(c.T, c.C, c.d, nominal_gain, limit, c.base, c.derivative)
    if c.law == "sign":
        return FloatSign(c.T, c.C, c.F, limit, nominal_gain, c.derivative)
    return FloatEq17(c.T, c.C, c.d, nominal_gain, limit)


class Axis:
    """Everything of one joint in a run: drive, HAL, float law, record, log channels."""

    _array = array  # the record's column type (a test swaps it to interrupt a run between two appends)

    def __init__(self, j, ax_spec, ax_res, plant, spec, rng, bus, log, firmware):
        c = ax_spec.controller
        sensors = spec.sensors
        self.j = j
        self.C = c.C
        self.adc_lsb = 2.0 * sensors.current_adc_range / 2**sensors.current_adc_bits
        self.hal = SimHal(plant, j, 2.0 * math.pi / 2**sensors.encoder_bits, self.adc_lsb,
                          sensors.current_adc_bits, sensors.current_noise_rms, rng, bus)
        self.drive = firmware.drive_node(ax_res.node_id, self.hal)
        self.flaw = float_law(c, ax_res.gain_nominal, spec.actuator.current_limit)
        self.exact = getattr(self.flaw, "needs_exact", False)
        self.fw_active = ax_res.firmware_law != "off"
        self.sig_lsb = ax_res.compiled.lsb["sigma_raw"]
        self.ax_spec = ax_spec
        # the per-tick record of the last ticks: float arrays, handed to the metrics and emptied by flush
        new = self._array
        self.rec = {key: new("d") for key in RECORD_KEYS}
        self.fast_record = False  # the single-axis fast path leaves "t" and "u" to flush
        self.k0 = 0  # the tick of the record's first entry
        self.metrics = JointMetrics(spec, ax_spec, IREF_LSB)
        self.ch_plant = log.channel(L.axis_topic(j, "plant"), L.PLANT_SCHEMA, schemas.PLANT)
        self.ch_fixed = log.channel(L.axis_topic(j, "fixed"), L.FIXED_SCHEMA, schemas.LAW_FIXED) if self.fw_active else None
        self.ch_float = log.channel(L.axis_topic(j, "float"), L.FLOAT_SCHEMA, schemas.LAW_FLOAT)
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


class JointController:
    """The :class:`~smctl.sim.controllers.base.Controller` of a joint-space run."""

    kind = "joint"

    def __init__(self, res, io, plant, firmware):
        spec = res.spec
        self.res = res
        self.spec = spec
        self.plant = plant
        self.firmware = firmware
        self.runs_fixed = res.runs_on == "fixed"
        rng = random.Random(spec.seed)
        self.axes = axes = [Axis(j, ax_spec, res.axes[j], plant, spec, rng, io.bus, io.log, firmware)
                            for j, ax_spec in enumerate(spec.axes)]
        self.host = Host(io.bus, [(res.axes[j].node_id, res.axes[j].compiled.values, make_reference(ax.reference))
                                  for j, ax in enumerate(spec.axes)])
        self.n_axes = len(axes)
        self.us = [0.0] * len(axes)
        if len(axes) == 1:
            hal0, on_can_frame0 = axes[0].hal, axes[0].drive.on_can_frame

            def on_frame(can_id, data, t_ns):
                hal0.now_ns = t_ns
                on_can_frame0(can_id, data)
        else:

            def on_frame(can_id, data, t_ns):
                # every drive node sees every frame (they share the bus); each filters its own ID range
                for a in axes:
                    a.hal.now_ns = t_ns
                    a.drive.on_can_frame(can_id, data)

        self.on_frame = on_frame

    def set_now(self, t_ns):
        for a in self.axes:
            a.hal.now_ns = t_ns

    def metadata(self):
        return {"law": self.spec.axes[0].controller.law}

    def configured_message(self, t0):
        return (f"configured {len(self.axes)} drive(s): {len(self.res.compiled.values)} registers each; "
                f"experiment starts at {t0} ns")

    def tick(self, t_ns, t, logged):
        """One control tick of every drive and its shadow; returns the currents that drive the plant."""
        plant = self.plant
        q = plant.q
        qd = plant.qd
        cur = plant.cur
        us = self.us
        runs_fixed = self.runs_fixed
        for a in self.axes:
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
            rec["u"].append(u)
            rec["xr"].append(xr)
            rec["sigma"].append(sigma_true)
            if a.fw_active:
                rec["iref_fixed"].append(iref_fixed)
                rec["iref_float"].append(u_float)
            if logged:
                a.log_tick(t_ns, t, x1, x2, u_prev, plant.load_current(t), xr, sigma_true, iref_fixed, u_float)
        return us

    def diverged(self):
        plant = self.plant
        return not all(abs(v) < 1e6 for v in plant.q) or not all(abs(v) < 1e9 for v in plant.qd)

    def ticks_done(self):
        """Ticks recorded so far (the first column filled each tick)."""
        a = self.axes[0]
        return a.k0 + len(a.rec["x1"])

    def flush(self, T):
        """Hand each axis' record of the last ticks to its metrics and empty it, cut to the ticks complete
        in every column. The fast path leaves "t" (k T, the same floats) and "u" (the law output that
        drove the plant) to here."""
        for a in self.axes:
            rec = a.rec
            # the columns filled every tick; a Ctrl-C between two of their appends (a signal's exception
            # comes after any call) leaves the first ones a tick longer: all are cut to the shortest
            keys = ["x1", "xr", "sigma"] + (["iref_fixed", "iref_float"] if a.fw_active else [])
            if not a.fast_record:
                keys += ["t", "u"]
            elif not a.fw_active:
                keys += ["u"]
            n = min(len(rec[key]) for key in keys)
            cols = {key: np.frombuffer(rec[key], dtype=np.float64, count=n).copy() if n else np.empty(0)
                    for key in keys}
            if a.fast_record:
                cols["t"] = np.arange(a.k0, a.k0 + n, dtype=np.float64) * T
                if a.fw_active:
                    cols["u"] = cols["iref_fixed"] if self.runs_fixed else cols["iref_float"]
            if n:
                a.metrics.feed(cols["t"], cols["x1"], cols["xr"], cols["sigma"], cols["u"],
                               cols.get("iref_fixed"), cols.get("iref_float"))
            for col in rec.values():
                del col[:]
            a.k0 += n

    def metrics(self):
        """``(first, last)``: the joint metrics of axis 0 (the top level of the run's metrics), and
        every axis' metrics under ``axes`` for several axes (after the run's common metrics)."""
        per_axis = []
        for a in self.axes:
            per_axis.append(a.metrics.result() if a.metrics.n else {})
            a.metrics.close()
        return dict(per_axis[0]), ({"axes": per_axis} if len(self.axes) > 1 else {})

    def close(self):
        for a in self.axes:
            a.metrics.close()

    def node_counters(self):
        return {"drive_rx_bad": sum(a.drive.rx_bad for a in self.axes),
                "drive_status": [a.drive.status for a in self.axes]}
