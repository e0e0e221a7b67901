"""Resolution of the work-space controller kind: one controller node for both joints of a two-link arm.

The checks of each direction's task (eq. 48: tracking, force, compliance, impedance), the nominal
model the node uses (inertia at the initial pose, manifold slopes, the force gain H1), its integer
registers, and the traffic of WsSetpoint and WsCommand per cycle, WsFeedback and WsForce per
telemetry cycle, one heartbeat.
"""

from __future__ import annotations

from firmware_model import protocol as WP
from firmware_model.params import CompileError, WsDesign, compile_workspace

from smctl.bus.bits import worst_case_bits
from smctl.errors import UserError
from smctl.plants.arm_model import Arm2
from smctl.resolve.reference import check_reference_range
from smctl.resolve.resolved import AxisResolved, Resolved
from smctl.resolve.timing import check_cycle, grid, traffic
from smctl.runlog.contract import MODES, WS_LSB
from smctl.spec.experiment import Spec


def nominal_mass_matrix(spec: Spec):
    """M_n of the work-space controller: the nominal model's inertia at the initial pose (2x2)."""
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


def contact_gains(spec: Spec):
    """H1 per direction: the nominal gain of the contact force on the acceleration the force law is
    designed with, k F_ref of eq. (45) at the operating point (``contact_damping`` times the nominal force)."""
    ws = spec.workspace
    return tuple(ws.controller.contact_damping * max(nominal_force(d), 1e-9) for d in ws.directions)


def impedance_damping(spec: Spec):
    """K_d per direction: the target damping of an impedance direction, 0 for the others."""
    return tuple(d.damping if d.mode == "impedance" else 0.0 for d in spec.workspace.directions)


def resolve_workspace(spec: Spec, file, runs_on=None) -> Resolved:
    """A work-space spec resolved (UserError naming the field for anything a run could not do)."""
    ws = spec.workspace
    c = ws.controller
    runs_on = runs_on or c.runs_on
    g = grid(spec, file, c.T, "workspace.controller.T")
    if int(round(ws.force_settle / c.T)) < 1:
        raise UserError(file, "workspace.force_settle", f"expected at least one control period T = {c.T:g} s "
                                                        f"(the settling window counts ticks), got {ws.force_settle:g} s")
    if ws.controller.nominal_masses is not None and len(ws.controller.nominal_masses) != 2:
        raise UserError(file, "workspace.controller.nominal_masses", "expected 2 masses")
    for i, dname in enumerate("xy"):
        for name, val in (("d", c.d[i]), ("d_force", c.d_force[i])):
            if not abs(1.0 - c.T * val) < 1.0:
                raise UserError(file, f"workspace.controller.{name}",
                                f"expected |1 - T*d| < 1 in {dname}: 0 < d < {2.0 / c.T:g} 1/s, got {val}")
        dspec = ws.directions[i]
        check_reference_range(file, f"workspace.directions.{i}.reference", dspec.reference, WS_LSB, "m",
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
    kt = spec.plant.torque_constant
    design = WsDesign(
        T=c.T, lengths=tuple(l.length for l in spec.plant.links), C=ws_manifold_slopes(spec), d=c.d, d_force=c.d_force,
        damping=impedance_damping(spec), h1=contact_gains(spec),
        walls=tuple(dspec.wall for dspec in ws.directions), modes=tuple(MODES[d.mode] for d in ws.directions),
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
    check_cycle(spec, file, g.host_ns, g.bit_ns, 1, WP.FMT_WS_SETPOINT.size, 2, WP.FMT_WS_FEEDBACK.size, 2)
    bits_per_s, frames_per_s, load = traffic(spec, file, g, bits, 3 + 2 / spec.can.telemetry_divider, 1)
    return Resolved(spec=spec, file=str(file), runs_on=runs_on, T_ns=g.T_ns, n_ticks=g.n_ticks, host_ns=g.host_ns,
                    bit_ns=g.bit_ns, hb_ns=g.hb_ns, axes=[ax], bus_bits_per_s_worst=bits_per_s,
                    bus_load_worst=load, frames_per_s=frames_per_s)
