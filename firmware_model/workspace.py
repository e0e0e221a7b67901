"""Two-axis work-space controller node: one law for tracking, force and compliance (eq. 48).

Integer-only. The node reads both joint encoders and current ADCs and the tip's force sensor,
computes the tip position and the Jacobian with the table sine (trig.py), and per work-space
direction an acceleration increment from its sliding-mode function:

* tracking: ``sp = C e + (e - e1)/T`` (Q32 m/s), ``da_p = (K1 sp - K0 sp1) >> KQ`` (Q16 m/s^2)
* force: ``sf = F_ref - F_s`` (2**-10 N; F_s the force pushing the tip out of the wall),
  ``da_f = wall * (G1 sf - G0 sf1) >> GQ``
* compliance: the larger of the two in the coordinate pointing out of the wall (world ``min``
  for a wall stopping +motion, ``max`` for one stopping -motion).
* impedance (Table 2, first order): ``sigma = (D/K) e + de/dt + F/K`` (F the force on the tip),
  through the tracking increment: on sigma = 0 the tip behaves as a spring D and damper K about
  its reference, ``K de/dt + D e = -F``.

Then ``dq = Jaco^-1 da`` (Q16 rad/s^2, one 64-bit division by det Jaco, guarded at DET_MIN) and
``iref_j = sat(base_j + (B dq)_j >> BQ)`` with ``B = KT^-1 M_n`` of the nominal model.

Scaling and overflow: lengths Q24 m (< 128 m), trig Q30: products < 2**62, kept at Q32 m for
the position (int64: the position's resolution, differentiated by the velocity estimate, sets how
close the fixed-point law comes to the float one); Jacobian entries Q24 m/rad; ``J * da`` <
2**25 * 2**31; det Q24 m^2. Increments are clipped to int32 before the
mapping. Stored state: the errors, sigmas and currents of the last tick (inputs, exact).

Every tick's outputs (``enc2``, ``adc2``, ``force``, ``x``, ``e``, ``sp``, ``sf``, ``branch``, ``clipped2``,
``iref2``) and the latched ``ref``, ``modes``, ``f_ref`` are new lists, never changed in place: the
host side logs them by reference (smctl.wsrun.WsShadow).
"""

from .drive import CAN_CURRENT_SHIFT, DriveNode
from .fixedpoint import div_round, sat, shr_round, wrap_ubits
from .protocol import (
    CMD_WS_COMMAND,
    CMD_WS_FEEDBACK,
    CMD_WS_FORCE,
    CMD_WS_SETPOINT,
    FMT_WS_COMMAND,
    FMT_WS_FEEDBACK,
    FMT_WS_FORCE,
    FMT_WS_SETPOINT,
    ST_SATURATED,
    STATE_RUN,
    WS_COMPLIANCE,
    WS_FORCE,
    WS_IMPEDANCE,
    can_id,
)
from .registers import BASE_PREVIOUS, WS_CAN_POS_Q, WS_INDEX, WS_POS_Q, WS_REGISTERS
from .trig import cos_q30, sin_q30

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
_R = WS_INDEX
_UP = WS_POS_Q - WS_CAN_POS_Q  # Q24 (bus, registers) -> Q32 (inside)


class WorkspaceNode(DriveNode):
    """Controller node of a two-link arm; ``hal`` reads both joints and the force sensor."""

    REGS = WS_REGISTERS

    def __init__(self, node_id, hal):
        super().__init__(node_id, hal)
        self.id_ws_feedback = can_id(node_id, CMD_WS_FEEDBACK)
        self.id_ws_force = can_id(node_id, CMD_WS_FORCE)
        self.g = {}
        self.pending_ws = None
        self.pending_cmd = None
        self.ref = [0, 0]
        self.f_ref = [0, 0]
        self.modes = [0, 0]
        self.walls = [0, 0]
        self.iref2 = [0, 0]
        self.i_meas2 = [0, 0]
        self.enc2 = [0, 0]
        self.adc2 = [0, 0]
        self.force = [0, 0]
        self.x = [0, 0]
        self.e = [0, 0]
        self.sp = [0, 0]
        self.sf = [0, 0]
        self.da = [0, 0]
        self.branch = [0, 0]
        self.clipped2 = [0, 0]
        self._started = 0
        self._e1 = [0, 0]
        self._sp1 = [0, 0]
        self._sf1 = [0, 0]
        self.ctrl = None  # the control block (see _apply)

    # ------------------------------------------------------------------ frames
    def on_can_frame(self, arbitration_id, data):
        if (arbitration_id & ~0x1F) == self.base_id:
            cmd = arbitration_id & 0x1F
            if cmd == CMD_WS_SETPOINT:
                if len(data) == FMT_WS_SETPOINT.size:
                    self.pending_ws = FMT_WS_SETPOINT.unpack(data)
                else:
                    self._bad()
                return
            if cmd == CMD_WS_COMMAND:
                if len(data) == FMT_WS_COMMAND.size:
                    self.pending_cmd = FMT_WS_COMMAND.unpack(data)
                else:
                    self._bad()
                return
            if cmd in (CMD_WS_FEEDBACK, CMD_WS_FORCE):
                return
        super().on_can_frame(arbitration_id, data)

    def _on_enable(self):
        self._started = 0
        self.iref2 = [0, 0]

    def _apply(self, reg):
        self.active = reg
        self.g = {name: reg.get(i, 0) for i, name in WS_REGISTERS.items()}
        g = self.g
        self.modes = [g["MODE_X"], g["MODE_Y"]]
        self.walls = [g["WALL_X"], g["WALL_Y"]]
        self.enc_shift = g["ENC_SHIFT"]
        self.adc_gain = g["ADC_GAIN"]
        self.adc_offset = g["ADC_OFFSET"]
        self.hb_ticks = g["HB_TICKS"]
        self.hb_left = self.hb_ticks + self.node_id
        self.tlm_div = max(1, g["TLM_DIV"])
        self.sync_count = self.node_id % self.tlm_div
        self._started = 0
        self.law.reset()
        # the control block: the committed gains in the order tick() reads them (a DSP would copy
        # them into its control structure on commit, not look them up by name every tick)
        self.ctrl = (g.get("L1", 0), g.get("L2", 0), g.get("ERR_MAX", 0) << _UP, g.get("SQ", 0), g.get("KQ", 0),
                  g.get("GQ", 0), (g.get("SC_X", 0), g.get("SC_Y", 0)), (g.get("K1_X", 0), g.get("K1_Y", 0)),
                  (g.get("G1_X", 0), g.get("G1_Y", 0)), (g.get("G0_X", 0), g.get("G0_Y", 0)), g.get("K0", 0),
                  g.get("SF", 0), (g.get("FI_X", 0), g.get("FI_Y", 0)), g.get("DET_MIN", 0), g.get("BQ", 0),
                  g.get("I_MAX", 0), g.get("BASE", 0) == BASE_PREVIOUS,
                  g.get("B00", 0), g.get("B01", 0), g.get("B10", 0), g.get("B11", 0))

    def _on_sync(self):
        if self.pending_ws is not None:
            self.ref = list(self.pending_ws)
            self.pending_ws = None
        if self.pending_cmd is not None:
            fx, fy, mx, my = self.pending_cmd
            self.f_ref = [fx, fy]
            self.modes = [mx, my]
            self.pending_cmd = None
        self.sync_count += 1
        if self.sync_count < self.tlm_div:
            return
        self.sync_count = 0
        send = self.hal.can_send
        send(self.id_ws_feedback, FMT_WS_FEEDBACK.pack(sat(shr_round(self.x[0], _UP), INT32_MIN, INT32_MAX),
                                                       sat(shr_round(self.x[1], _UP), INT32_MIN, INT32_MAX)))
        send(self.id_ws_force, FMT_WS_FORCE.pack(
            sat(self.force[0], -32768, 32767), sat(self.force[1], -32768, 32767),
            self.branch[0] | (self.branch[1] << 1), self.clipped2[0] | (self.clipped2[1] << 1)))

    # ------------------------------------------------------------------ tick
    def tick(self):
        hal = self.hal
        g = self.g
        enc = [hal.read_encoder_j(0), hal.read_encoder_j(1)]
        adc = [hal.read_current_adc_j(0), hal.read_current_adc_j(1)]
        force = [hal.read_force(0), hal.read_force(1)]
        self.enc2, self.adc2, self.force = enc, adc, force
        shift = self.enc_shift
        q1 = enc[0] << shift
        q2 = enc[1] << shift
        i_meas = [(adc[0] - self.adc_offset) * self.adc_gain, (adc[1] - self.adc_offset) * self.adc_gain]
        self.i_meas2 = i_meas
        self.tick_count = wrap_ubits(self.tick_count + 1, 32)
        k = self.ctrl
        L1, L2 = (0, 0) if k is None else (k[0], k[1])
        # forward kinematics (Q32 m) and Jacobian (Q24 m/rad); lengths are Q24 m
        c1, s1 = cos_q30(q1), sin_q30(q1)
        c12, s12 = cos_q30(q1 + q2), sin_q30(q1 + q2)
        a1, b1 = L1 * c1, L1 * s1  # Q54
        a2, b2 = L2 * c12, L2 * s12
        x = [shr_round(a1 + a2, 54 - WS_POS_Q), shr_round(b1 + b2, 54 - WS_POS_Q)]
        self.x = x
        if self.state != STATE_RUN or not g:
            self.iref2 = [0, 0]
            hal.write_current_ref_j(0, 0)
            hal.write_current_ref_j(1, 0)
            self._heartbeat_tick()
            return
        (_, _, err_max, sq, kq, gq, sc, k1, g1, g0, k0, sfq, fi, dmin, bq, i_max, base_prev,
         B00, B01, B10, B11) = k
        j11 = -shr_round(b1 + b2, 30)
        j12 = -shr_round(b2, 30)
        j21 = shr_round(a1 + a2, 30)
        j22 = shr_round(a2, 30)
        ref = self.ref
        x0 = (ref[0] << _UP) - x[0]
        x1 = (ref[1] << _UP) - x[1]
        e = [sat(x0, -err_max, err_max), sat(x1, -err_max, err_max)]
        walls = self.walls
        modes = self.modes
        f_ref = self.f_ref
        fs = [-walls[0] * force[0], -walls[1] * force[1]]  # force pushing out of each wall
        sf = [f_ref[0] - fs[0], f_ref[1] - fs[1]]
        if not self._started:
            self._e1 = list(e)
            self._sp1 = [shr_round(sc[0] * e[0], sq), shr_round(sc[1] * e[1], sq)]
            self._sf1 = list(sf)
            self._started = 1
        e1, sp1, sf1 = self._e1, self._sp1, self._sf1
        da = [0, 0]
        sp = [0, 0]
        branch = [0, 0]
        for i in (0, 1):
            ei = e[i]
            mode = modes[i]
            # impedance: sigma = (D/K) e + de/dt + F/K with the world force on the tip (first-order target)
            f_term = fi[i] * force[i] if mode == WS_IMPEDANCE else 0
            sp[i] = spi = shr_round(sc[i] * ei + sfq * (ei - e1[i]) + f_term, sq)
            dap = sat(shr_round(k1[i] * spi - k0 * sp1[i], kq), INT32_MIN, INT32_MAX)
            w = walls[i]
            if not w:
                da[i] = dap
                continue
            daf = sat(w * shr_round(g1[i] * sf[i] - g0[i] * sf1[i], gq), INT32_MIN, INT32_MAX)
            if mode == WS_FORCE:
                da[i], branch[i] = daf, 1
            elif mode == WS_COMPLIANCE:
                # the larger increment in the coordinate pointing out of the wall (-w)
                if -w * dap >= -w * daf:
                    da[i] = dap
                else:
                    da[i], branch[i] = daf, 1
            else:
                da[i] = dap
        self._e1 = e
        self._sp1 = sp
        self._sf1 = sf
        self.e, self.sp, self.sf, self.da, self.branch = e, sp, sf, da, branch
        det = shr_round(j11 * j22 - j12 * j21, 24)
        if -dmin < det < dmin:
            det = dmin if det >= 0 else -dmin
        da0, da1 = da
        dq0 = div_round(j22 * da0 - j12 * da1, det)
        dq1 = div_round(-j21 * da0 + j11 * da1, det)
        base = self.iref2 if base_prev else i_meas
        u0 = base[0] + shr_round(B00 * dq0 + B01 * dq1, bq)
        u1 = base[1] + shr_round(B10 * dq0 + B11 * dq1, bq)
        clipped = [0, 0]
        if u0 > i_max or u0 < -i_max:
            clipped[0] = 1
            u0 = sat(u0, -i_max, i_max)
        if u1 > i_max or u1 < -i_max:
            clipped[1] = 1
            u1 = sat(u1, -i_max, i_max)
        self.iref2 = [u0, u1]
        self.clipped2 = clipped
        if clipped[0] or clipped[1]:
            self.status |= ST_SATURATED
            self.sat_count = wrap_ubits(self.sat_count + 1, 16)
        else:
            self.status &= ~ST_SATURATED
        hal.write_current_ref_j(0, u0)
        hal.write_current_ref_j(1, u1)
        self._heartbeat_tick()

    def _heartbeat_tick(self):
        if self.hb_ticks:
            self.hb_left -= 1
            if self.hb_left <= 0:
                self.hb_left = self.hb_ticks
                self.heartbeat()


__all__ = ["WorkspaceNode", "CAN_CURRENT_SHIFT"]
