"""Derived quantities of a spec, and the checks that need them (stability, formats, bus load).

Everything here runs before any output exists; a problem is a UserError naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware_model import protocol as P
from firmware_model.registers import POS_BITS_PER_REV, WS_CAN_POS_Q
from firmware_model.params import CompileError, Compiled, Design, compile_design

from smctl.bus.bits import worst_case_bits
from smctl.errors import UserError
from smctl.spec.experiment import Spec

NS = 1_000_000_000


def _ns(value, file, name):
    ns = value * NS
    r = round(ns)
    if r <= 0 or abs(ns - r) > 1e-6 * max(1.0, abs(ns)) + 1e-3:
        raise UserError(file, name, f"expected a positive whole number of nanoseconds, got {value!r} s")
    return int(r)


@dataclass
class AxisResolved:
    index: int
    node_id: int
    law: str
    gain_nominal: float
    pole: float | None  # 1 - T d of the law (eq17/eq42)
    robust_range: tuple[float, float] | None  # stable range of true/nominal gain ratio r (eq42)
    compiled: Compiled
    firmware_law: str  # law the firmware runs ("off" for eq17)

    def as_dict(self) -> dict:
        return {
            "axis": self.index,
            "node_id": self.node_id,
            "law": self.law,
            "nominal_gain": self.gain_nominal,
            "closed_loop_pole": self.pole,
            "robust_gain_ratio_range": list(self.robust_range) if self.robust_range else None,
            "firmware_law": self.firmware_law,
            "registers": self.compiled.named(),
            "q_formats": self.compiled.formats,
            "lsb": self.compiled.lsb,
            "accumulator_headroom_bits": self.compiled.headroom_bits,
            "tap_error_bound_lsb": self.compiled.coef_error_lsb,
            "taps": self.compiled.taps_si,
        }


@dataclass
class Resolved:
    spec: Spec
    file: str
    runs_on: str  # "fixed" | "float"
    T_ns: int
    n_ticks: int
    host_ns: int
    bit_ns: int
    hb_ns: int
    axes: list[AxisResolved]
    bus_bits_per_s_worst: float
    bus_load_worst: float  # fraction of the bitrate
    frames_per_s: float
    notes: list[str] = field(default_factory=list)

    # axis 0 shortcuts (single-axis code and reports)
    @property
    def compiled(self) -> Compiled:
        return self.axes[0].compiled

    @property
    def pole(self):
        return self.axes[0].pole

    @property
    def robust_range(self):
        return self.axes[0].robust_range

    @property
    def firmware_law(self):
        return self.axes[0].firmware_law

    @property
    def gain_nominal(self):
        return self.axes[0].gain_nominal

    def as_dict(self) -> dict:
        return {
            "runs_on": self.runs_on,
            "T_ns": self.T_ns,
            "n_ticks": self.n_ticks,
            "host_period_ns": self.host_ns,
            "bit_ns": self.bit_ns,
            "heartbeat_ns": self.hb_ns,
            "frames_per_s": self.frames_per_s,
            "bus_load_worst_case": self.bus_load_worst,
            "axes": [a.as_dict() for a in self.axes],
            # axis 0, flat (single-axis readers)
            **{k: v for k, v in self.axes[0].as_dict().items() if k not in ("axis",)},
        }


def cycle_frames(n_axes=1, telemetry_divider=1):
    """Frames of one host cycle, on average: (name, data length, frames per cycle)."""
    return [("Sync", 0, 1.0), ("Setpoint", P.FMT_SETPOINT.size, float(n_axes)),
            ("Feedback", P.FMT_FEEDBACK.size, n_axes / telemetry_divider),
            ("CtrlState", P.FMT_CTRL_STATE.size, n_axes / telemetry_divider)]


def nominal_gains(spec: Spec) -> list[float]:
    """Default nominal G*Bi per axis: the plant gain (second order), or for the arm ``KT_j (M^-1)_jj`` at
    the initial pose: the joint's own acceleration per ampere of its own current, the other joints'
    currents held (their effect is the coupling disturbance). ``KT_j / M_jj`` would understate it: on a
    coupled arm the ratio of true to nominal gain then reaches ~2.2, past the stable range
    4/(2 + T d) of the incremental law."""
    p = spec.plant
    if p.kind == "second_order":
        return [p.gain]
    from smctl.sim.plants.arm_model import ArmModel, solve

    model = ArmModel([l.length for l in p.links], [l.mass for l in p.links], p.rotor_inertia, p.gravity)
    M = model.mass_matrix(p.initial_position)
    n = len(M)
    gains = []
    for j, kt in enumerate(p.torque_constant):
        e = [1.0 if k == j else 0.0 for k in range(n)]
        gains.append(kt * solve(M, e)[j])
    return gains


def _resolve_axis(spec, file, i, ax, runs_on, T_ns, default_gain, prefix):
    c = ax.controller
    if round(c.T * NS) != T_ns:
        raise UserError(file, f"{prefix}controller.T", f"expected the same T on every axis ({T_ns / NS:g} s), got {c.T}")
    gain_nominal = c.nominal_gain or default_gain
    pole = None
    robust = None
    if c.law in ("eq17", "eq42"):
        if c.d is None:
            raise UserError(file, f"{prefix}controller.d", f"expected the Lyapunov decay d (1/s) for law {c.law}")
        pole = 1.0 - c.T * c.d
        if not abs(pole) < 1.0:
            raise UserError(
                file, f"{prefix}controller.d",
                f"expected |1 - T*d| < 1 (closed-loop pole inside the unit circle, eq. 18): 0 < d < {2.0 / c.T:g} 1/s; "
                f"got d = {c.d:g} with T = {c.T:g} s, pole {pole:g}",
            )
        # sigma(k+1) = (2 - r(1+Td)) sigma(k) - (1-r) sigma(k-1): stable for 0 < r < 4/(2+Td)
        robust = (0.0, 4.0 / (2.0 + c.T * c.d))
    if c.law == "eq17" and runs_on == "fixed":
        raise UserError(
            file, f"{prefix}controller.runs_on",
            "law eq17 needs the exact dsigma/dt, which a drive cannot measure: expected runs_on: float "
            "(or law eq42, the implementable form)",
        )
    if c.law == "eq17" and spec.plant.kind != "second_order":
        raise UserError(file, f"{prefix}controller.law", "law eq17 (exact dsigma/dt) is available for plant kind second_order only")
    if c.law == "sign" and c.F > spec.actuator.current_limit:
        raise UserError(file, f"{prefix}controller.F", f"expected F <= actuator.current_limit ({spec.actuator.current_limit} A), got {c.F} A")
    fw_law = {"sign": "sign", "eq42": "eq42", "eq17": "off"}[c.law]
    design = Design(
        law=fw_law, T=c.T, C=c.C, d=c.d or 0.0, gain=gain_nominal, F=c.F, base=c.base, derivative=c.derivative,
        current_limit=spec.actuator.current_limit, encoder_bits=spec.sensors.encoder_bits,
        adc_bits=spec.sensors.current_adc_bits, adc_range=spec.sensors.current_adc_range,
        err_max=c.err_max, heartbeat_period=spec.can.heartbeat_period, watchdog=c.watchdog,
        telemetry_divider=spec.can.telemetry_divider,
    )
    try:
        compiled = compile_design(design)
    except CompileError as exc:
        fld = exc.field if exc.field.startswith(("sensors", "actuator")) else prefix + exc.field
        raise UserError(file, fld, str(exc)) from None
    return AxisResolved(index=i, node_id=spec.can.node_id + i, law=c.law, gain_nominal=gain_nominal, pole=pole,
                        robust_range=robust, compiled=compiled, firmware_law=fw_law)


def _check_cycle(spec, file, host_ns, bit_ns, n_nodes, setpoint_bytes, setpoints_per_node, tlm_bytes, tlm_frames):
    """The heaviest host cycle must fit in one host period: SYNC, every node's setpoints, the
    telemetry of the nodes answering that SYNC (staggered: ceil(n / divider) of them) and one
    heartbeat (staggered too). Otherwise a setpoint can miss the next SYNC and a reference step is
    skipped, which the law's difference turns into a kick."""
    div = spec.can.telemetry_divider
    answering = -(-n_nodes // div)
    bits = (worst_case_bits(0) + n_nodes * setpoints_per_node * worst_case_bits(setpoint_bytes)
            + answering * tlm_frames * worst_case_bits(tlm_bytes) + worst_case_bits(P.FMT_HEARTBEAT.size))
    if bits * bit_ns > host_ns:
        raise UserError(
            file, "can.telemetry_divider",
            f"the heaviest host cycle needs {bits} bits ({bits * bit_ns / 1e6:.3f} ms at {spec.can.bitrate / 1000:g} kbit/s, "
            f"worst-case stuffing) but the host period is {host_ns / 1e6:g} ms; expected a larger can.telemetry_divider "
            f"(now {div}), a higher can.bitrate or a longer can.host_period")



def reference_bounds(ref):
    """(largest |position|, largest |velocity|) a reference of this spec can take (make_reference's cases)."""
    off = abs(ref.offset)
    if ref.kind in ("cosine", "sine"):
        return off + abs(ref.amplitude), abs(ref.amplitude) * 2.0 * math.pi * ref.frequency
    if ref.kind == "step":
        return max(off, abs(ref.offset + ref.position)), 0.0
    if ref.kind == "ramp":
        return max(off, abs(ref.offset + ref.position)), ref.rate
    return off, 0.0


def _check_reference_range(file, field, ref, lsb, unit, velocity=True):
    """A reference the Setpoint frame's int32 signals (scale ``lsb``) cannot carry is bad input."""
    limit = (2**31 - 1) * lsb
    pos, vel = reference_bounds(ref)
    if not pos <= limit:  # (NaN too)
        raise UserError(file, field, f"expected a reference within +-{limit:.6g} {unit} (the Setpoint frame's "
                                     f"int32 at {lsb:.6g} {unit} per count), got up to {pos:g} {unit}")
    if velocity and not vel <= limit:
        raise UserError(file, field, f"expected a reference velocity within +-{limit:.6g} {unit}/s (the Setpoint "
                                     f"frame's int32), got up to {vel:g} {unit}/s")


def resolve(spec: Spec, file, runs_on: str | None = None) -> Resolved:
    """Check a validated spec further and compute everything a run needs."""
    if spec.workspace is not None:
        return resolve_workspace(spec, file, runs_on)
    axes_spec = spec.axes
    single = spec.plant.kind == "second_order"
    c0 = axes_spec[0].controller
    runs_on = runs_on or c0.runs_on
    T_ns = _ns(c0.T, file, "controller.T" if single else "axes.0.controller.T")
    host_ns = _ns(spec.can.host_period, file, "can.host_period")
    hb_ns = _ns(spec.can.heartbeat_period, file, "can.heartbeat_period")
    dur_ns = _ns(spec.duration, file, "duration")
    if dur_ns % T_ns:
        raise UserError(file, "duration", f"expected a whole number of control periods T = {c0.T} s, got {spec.duration} s")
    n_ticks = dur_ns // T_ns
    if NS % spec.can.bitrate:
        raise UserError(file, "can.bitrate", f"expected a bitrate whose bit time is a whole number of ns (e.g. 125000, 250000, 500000, 1000000), got {spec.can.bitrate}")
    bit_ns = NS // spec.can.bitrate
    if spec.metrics.late_start >= spec.duration:
        raise UserError(file, "metrics.late_start", f"expected a time before the end of the run ({spec.duration} s), got {spec.metrics.late_start}")
    if spec.can.node_id + len(axes_spec) - 1 > P.FIRST_NODE_ID + P.MAX_AXES - 1:
        raise UserError(file, "can.node_id", f"expected node ids within {P.FIRST_NODE_ID}..{P.FIRST_NODE_ID + P.MAX_AXES - 1} for {len(axes_spec)} axes (the DBC defines those nodes)")
    gains = nominal_gains(spec)
    axes = []
    for i, ax in enumerate(axes_spec):
        prefix = "" if single else f"axes.{i}."
        if ax.reference.time >= spec.duration:
            raise UserError(file, f"{prefix}reference.time", f"expected a start time before the end of the run ({spec.duration} s)")
        _check_reference_range(file, f"{prefix}reference", ax.reference, 2.0 * math.pi / 2**POS_BITS_PER_REV, "rad")
        axes.append(_resolve_axis(spec, file, i, ax, runs_on, T_ns, gains[i], prefix))

    # bus load, worst-case stuffing (Davis et al.): per host cycle plus heartbeats
    frames = cycle_frames(len(axes), spec.can.telemetry_divider)
    cycle_bits = sum(worst_case_bits(n) * k for _, n, k in frames)
    n_hb = len(axes)
    bits_per_s = cycle_bits * NS / host_ns + n_hb * worst_case_bits(P.FMT_HEARTBEAT.size) * NS / hb_ns
    frames_per_s = sum(k for _, _, k in frames) * NS / host_ns + n_hb * NS / hb_ns
    load = bits_per_s / spec.can.bitrate
    _check_cycle(spec, file, host_ns, bit_ns, len(axes), P.FMT_SETPOINT.size, 1, P.FMT_FEEDBACK.size, 2)
    if load > 1.0:
        raise UserError(
            file, "can.bitrate",
            f"the bus cannot carry this traffic: it needs {bits_per_s / 1000:.1f} kbit/s worst case "
            f"({cycle_bits:.0f} bits per {spec.can.host_period * 1e3:g} ms host cycle plus heartbeats), the bus carries "
            f"{spec.can.bitrate / 1000:g} kbit/s ({100 * load:.0f} %); expected a higher can.bitrate, a longer "
            f"can.host_period or a larger can.telemetry_divider",
        )
    return Resolved(
        spec=spec, file=str(file), runs_on=runs_on, T_ns=T_ns, n_ticks=n_ticks, host_ns=host_ns,
        bit_ns=bit_ns, hb_ns=hb_ns, axes=axes, bus_bits_per_s_worst=bits_per_s, bus_load_worst=load,
        frames_per_s=frames_per_s,
    )


def nominal_mass_matrix(spec: Spec):
    """M_n of the work-space controller: the nominal model's inertia at the initial pose (2x2)."""
    from smctl.sim.plants.arm_model import Arm2

    p = spec.plant
    ws = spec.workspace.controller
    masses = ws.nominal_masses or [l.mass for l in p.links]
    model = Arm2([l.length for l in p.links], masses, p.rotor_inertia, p.gravity)
    return model.mass_matrix(p.initial_position)


def ws_manifold_slopes(spec: Spec):
    """C per direction: the controller's C, or D/K of an impedance direction's target."""
    ws = spec.workspace
    return tuple(d.stiffness / d.damping if d.mode == "impedance" else ws.controller.C[i]
                 for i, d in enumerate(ws.directions))


def nominal_force(dspec):
    """The force reference the force gain is designed for: the first positive one of the direction."""
    for f in [dspec.force, *(ch.force for ch in dspec.schedule)]:
        if f:
            return f
    return 0.0


def resolve_workspace(spec: Spec, file, runs_on=None) -> Resolved:
    from firmware_model import protocol as WP
    from firmware_model.params import WsDesign, compile_workspace

    ws = spec.workspace
    c = ws.controller
    runs_on = runs_on or c.runs_on
    T_ns = _ns(c.T, file, "workspace.controller.T")
    host_ns = _ns(spec.can.host_period, file, "can.host_period")
    hb_ns = _ns(spec.can.heartbeat_period, file, "can.heartbeat_period")
    dur_ns = _ns(spec.duration, file, "duration")
    if dur_ns % T_ns:
        raise UserError(file, "duration", f"expected a whole number of control periods T = {c.T} s")
    if NS % spec.can.bitrate:
        raise UserError(file, "can.bitrate", f"expected a bitrate whose bit time is a whole number of ns, got {spec.can.bitrate}")
    if ws.controller.nominal_masses is not None and len(ws.controller.nominal_masses) != 2:
        raise UserError(file, "workspace.controller.nominal_masses", "expected 2 masses")
    for i, dname in enumerate("xy"):
        for name, val in (("d", c.d[i]), ("d_force", c.d_force[i])):
            if not abs(1.0 - c.T * val) < 1.0:
                raise UserError(file, f"workspace.controller.{name}",
                                f"expected |1 - T*d| < 1 in {dname}: 0 < d < {2.0 / c.T:g} 1/s, got {val}")
        dspec = ws.directions[i]
        _check_reference_range(file, f"workspace.directions.{i}.reference", dspec.reference, 2.0**-WS_CAN_POS_Q, "m",
                               velocity=False)
        if dspec.mode == "impedance":
            if dspec.stiffness <= 0 or dspec.damping <= 0:
                raise UserError(file, f"workspace.directions.{i}.damping", "expected positive stiffness and damping for mode impedance")
        for j, ch in enumerate(dspec.schedule):
            if ch.mode in ("force", "compliance") and (dspec.wall == 0 or (ch.force if ch.force is not None else dspec.force) <= 0):
                raise UserError(file, f"workspace.directions.{i}.schedule.{j}",
                                f"expected a wall and a positive force reference for mode {ch.mode}")
            if ch.mode == "impedance" and (dspec.stiffness <= 0 or dspec.damping <= 0):
                raise UserError(file, f"workspace.directions.{i}.schedule.{j}", "expected stiffness and damping for mode impedance")
        if dspec.mode == "impedance":
            pass
        elif dspec.mode != "tracking":
            if dspec.wall == 0:
                raise UserError(file, f"workspace.directions.{i}.wall", f"expected +1 or -1 for mode {dspec.mode} (the wall's inward sign)")
            if dspec.force <= 0:
                raise UserError(file, f"workspace.directions.{i}.force", f"expected a positive force reference for mode {dspec.mode}")
    modes = {"tracking": WP.WS_TRACKING, "force": WP.WS_FORCE, "compliance": WP.WS_COMPLIANCE,
             "impedance": WP.WS_IMPEDANCE}
    kt = spec.plant.torque_constant
    design = WsDesign(
        T=c.T, lengths=tuple(l.length for l in spec.plant.links), C=ws_manifold_slopes(spec), d=c.d, d_force=c.d_force,
        damping=tuple(dd.damping if dd.mode == "impedance" else 0.0 for dd in ws.directions),
        h1=tuple(c.contact_damping * max(nominal_force(dspec), 1e-9) for dspec in ws.directions),
        walls=tuple(dspec.wall for dspec in ws.directions), modes=tuple(modes[d.mode] for d in ws.directions),
        force_capable=tuple(any(m in ("force", "compliance") for m in [d.mode, *(ch.mode for ch in d.schedule)])
                            for d in ws.directions),
        m_nominal=tuple(tuple(r) for r in nominal_mass_matrix(spec)), kt=tuple(kt), base=c.base,
        current_limit=spec.actuator.current_limit, encoder_bits=spec.sensors.encoder_bits,
        adc_bits=spec.sensors.current_adc_bits, adc_range=spec.sensors.current_adc_range, err_max=c.err_max,
        det_min=c.det_min, heartbeat_period=spec.can.heartbeat_period, telemetry_divider=spec.can.telemetry_divider,
    )
    try:
        compiled = compile_workspace(design)
    except CompileError as exc:
        raise UserError(file, exc.field, str(exc)) from None
    ax = AxisResolved(index=0, node_id=spec.can.node_id, law="workspace", gain_nominal=0.0,
                      pole=1.0 - c.T * c.d[0], robust_range=(0.0, 4.0 / (2.0 + c.T * c.d[0])), compiled=compiled,
                      firmware_law="workspace")
    bits = (worst_case_bits(0) + worst_case_bits(WP.FMT_WS_SETPOINT.size) + worst_case_bits(WP.FMT_WS_COMMAND.size)
            + (worst_case_bits(WP.FMT_WS_FEEDBACK.size) + worst_case_bits(WP.FMT_WS_FORCE.size)) / spec.can.telemetry_divider)
    bits_per_s = bits * NS / host_ns + worst_case_bits(WP.FMT_HEARTBEAT.size) * NS / hb_ns
    _check_cycle(spec, file, host_ns, NS // spec.can.bitrate, 1, WP.FMT_WS_SETPOINT.size, 2,
                 WP.FMT_WS_FEEDBACK.size, 2)
    frames_per_s = (3 + 2 / spec.can.telemetry_divider) * NS / host_ns + NS / hb_ns
    load = bits_per_s / spec.can.bitrate
    if load > 1.0:
        raise UserError(file, "can.bitrate", f"the bus cannot carry this traffic: it needs {bits_per_s / 1000:.1f} kbit/s worst case, "
                        f"the bus carries {spec.can.bitrate / 1000:g} kbit/s; expected a higher can.bitrate or a longer can.host_period")
    return Resolved(spec=spec, file=str(file), runs_on=runs_on, T_ns=T_ns, n_ticks=dur_ns // T_ns, host_ns=host_ns,
                    bit_ns=NS // spec.can.bitrate, hb_ns=hb_ns, axes=[ax], bus_bits_per_s_worst=bits_per_s,
                    bus_load_worst=load, frames_per_s=frames_per_s)
