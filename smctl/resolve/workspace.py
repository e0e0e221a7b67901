"""Resolution of the work-space controller kind: one controller node for both joints of a two-link arm.

The checks of each direction's task (eq. 48: tracking, force, compliance, impedance), the nominal
model the node uses (inertia at the initial pose, manifold slopes, the force gain H1), its integer
registers, the robust ranges of each direction's loops (:mod:`smctl.resolve.robust`) with a warning
where the plant lies outside one, and the traffic of WsSetpoint and WsCommand per cycle, WsFeedback and
WsForce per telemetry cycle, one heartbeat.
"""

from __future__ import annotations

from firmware_model import protocol as WP
from firmware_model.params import CompileError, WsDesign, compile_workspace

from smctl.bus.bits import worst_case_bits
from smctl.errors import UserError
from smctl.plants.arm import mass_states
from smctl.plants.arm_model import Arm2
from smctl.resolve import robust
from smctl.resolve.reference import check_reference_range
from smctl.resolve.resolved import AxisResolved, Resolved, SpecWarning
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


def workspace_gain_ratios(spec: Spec):
    """The arm's true/nominal work-space gain per direction, ``diag(Jaco M^-1 M_n Jaco^-1)`` at the
    initial pose: at t = 0 (the plant's masses) and after each scheduled mass change
    (``[(label, field, (rx, ry), matrix)]``). The coupling between the directions (the off-diagonal
    terms) is left out of the per-direction loops."""
    import numpy as np

    p = spec.plant
    q0 = p.initial_position
    M_n = nominal_mass_matrix(spec)
    lengths = [l.length for l in p.links]
    states = [("", "workspace.controller.nominal_masses", [l.mass for l in p.links])]
    states += [(label, f"plant.mass_changes.{j}", masses) for j, label, masses in mass_states(p)]
    out = []
    for label, fld, ms in states:
        model = Arm2(lengths, ms, p.rotor_inertia, p.gravity)
        J = model.jacobian(q0)
        R = np.array(J) @ np.linalg.solve(np.array(model.mass_matrix(q0)), np.array(M_n)) @ np.linalg.inv(J)
        out.append((label, fld, (float(R[0, 0]), float(R[1, 1])), R.tolist()))
    return out


def _reference_start(ref):
    """The reference's value at t = 0 (ReferenceSpec's kinds)."""
    if ref.kind == "step":
        return ref.offset + (ref.position if ref.time <= 0 else 0.0)
    if ref.kind == "cosine":
        return ref.offset + ref.amplitude
    return ref.offset


def plant_wall(spec: Spec, i):
    """The plant's first wall acting in direction ``i`` (0 = x), or None."""
    for w in spec.plant.walls:
        if w.direction == "xy"[i]:
            return w
    return None


def impedance_contact(spec: Spec, i):
    """``(Ks, c, K, F0)`` of an impedance direction resting against its wall at t = 0 (the target spring
    D against the contact (45): ``D (p_ref - dz) = H dz^1.5``, ``p_ref`` the reference's penetration), or
    None when the reference lies outside the wall (no contact at rest)."""
    d = spec.workspace.directions[i]
    w = plant_wall(spec, i)
    if w is None or d.stiffness <= 0 or d.damping <= 0:
        return None
    p_ref = w.side * (_reference_start(d.reference) - w.position)
    if p_ref <= 0:
        return None
    lo, hi = 0.0, p_ref
    for _ in range(200):
        m = 0.5 * (lo + hi)
        if d.stiffness * (p_ref - m) > w.stiffness * m**1.5:
            lo = m
        else:
            hi = m
    f0 = w.stiffness * lo**1.5
    if f0 <= 0:
        return None
    ks, c = robust.contact_linear(w.stiffness, w.damping, f0)
    return ks, c, d.damping, f0


def workspace_robust(spec: Spec):
    """Per direction and loop: ``[(i, kind, RobustRange, check)]``, ``check(r)`` the spectral radius
    at the arm's gain ratio ``r`` with the plant's contact, plus the warnings of the contact gain.

    Loops: ``tracking`` (tracking and compliance directions, free space), ``impedance`` (resting
    against its wall: the contact's force term in sigma), ``force`` (force and compliance directions
    against the plant's wall in that direction, linearised at the design force ``F_ref``): its range in
    the arm's gain ratio ``r`` (the contact as in the plant) and in the contact-gain ratio
    ``rho = k F_ref / H1`` (the plant's ``k`` against ``contact_damping``)."""
    ws = spec.workspace
    c = ws.controller
    slopes = ws_manifold_slopes(spec)
    h1 = contact_gains(spec)
    loops = []
    warnings = []
    for i, dspec in enumerate(ws.directions):
        dn = "xy"[i]
        modes = {dspec.mode, *(ch.mode for ch in dspec.schedule)}
        if modes & {"tracking", "compliance"}:
            loop = robust.tracking_loop(c.T, slopes[i], c.d[i])
            rr = robust.robust_range(loop, f"{dn} tracking", "true/nominal work-space gain (arm)",
                                     "tracking law, difference estimate, on a double integrator under ZOH")
            loops.append((i, "tracking", rr, loop.radius))
        if "impedance" in modes:
            contact = impedance_contact(spec, i)
            if contact is None:
                loop = robust.tracking_loop(c.T, slopes[i], c.d[i])
                model = f"impedance as tracking with C = D/K = {slopes[i]:g}, no contact at rest, under ZOH"
            else:
                ks, cc, K, f0 = contact
                loop = robust.tracking_loop(c.T, slopes[i], c.d[i], (ks, cc, K))
                model = (f"impedance law with C = D/K = {slopes[i]:g} and the force term F/K, against the contact (45) "
                         f"linearised at its resting force {f0:.3g} N (Ks = {ks:.4g} N/m, c = {cc:.3g} N s/m), under ZOH")
            rr = robust.robust_range(loop, f"{dn} impedance", "true/nominal work-space gain (arm)", model)
            loops.append((i, "impedance", rr, loop.radius))
        if modes & {"force", "compliance"} and dspec.wall:
            w = plant_wall(spec, i)
            f_ref = nominal_force(dspec)
            if w is None or f_ref <= 0:
                continue
            ks, c_true = robust.contact_linear(w.stiffness, w.damping, f_ref)
            rho = c_true / h1[i]
            model = (f"law (47) against the contact (45) linearised at F_ref = {f_ref:g} N (H = {w.stiffness:g} N/m^1.5: "
                     f"Ks = {ks:.4g} N/m; k = {w.damping:g} s/m) with H1 = {h1[i]:.4g} N s/m, under ZOH; the tip's "
                     "reaction to the contact force left out")
            loop = robust.force_loop(c.T, c.d_force[i], h1[i], ks, h1[i], "gain", rho)
            rr = robust.robust_range(loop, f"{dn} force", "true/nominal work-space gain (arm)", model)
            loops.append((i, "force", rr, loop.radius))
            cloop = robust.force_loop(c.T, c.d_force[i], h1[i], ks, h1[i], "contact", 1.0)
            crr = robust.robust_range(cloop, f"{dn} force contact", "true contact gain k F_ref / nominal H1", model,
                                      symbol="rho")
            loops.append((i, "force contact", crr, cloop.radius))
            # the contact gain of the plant against H1, at the design force and at every other force reference
            forces = sorted({f for f in [dspec.force, *(ch.force for ch in dspec.schedule)] if f and f > 0})
            for f in forces:
                ks_f, c_f = robust.contact_linear(w.stiffness, w.damping, f)
                rho_f = c_f / h1[i]
                radius = robust.force_loop(c.T, c.d_force[i], h1[i], ks_f, h1[i], "contact", 1.0).radius(rho_f)
                if radius >= 1.0:
                    fld = (f"workspace.directions.{i}.force" if f != f_ref else "workspace.controller.contact_damping")
                    warnings.append(SpecWarning(fld, (
                        f"{dn} force loop at F_ref = {f:g} N: the plant's contact gain k F = {w.damping:g} * {f:g} = "
                        f"{c_f:.4g} N s/m against the nominal H1 = {h1[i]:.4g} is a ratio rho = {rho_f:.4g}, outside "
                        f"the robust range {crr.text()} (at F_ref = {f_ref:g} N) of the full sampled loop (spectral "
                        f"radius {radius:.4g}): expect the force to oscillate")))
    # the design itself (r = 1, and for the force loop rho = 1): stable?
    for i, kind, rr, _radius_of in loops:
        if kind != "force" and not rr.contains_one:
            fld = "workspace.controller." + ("d_force" if kind == "force contact" else "d")
            warnings.append(SpecWarning(fld, (
                f"{rr.loop} loop: the nominal loop itself is unstable (spectral radius {rr.radius_at_one:.4g} "
                f"at ratio 1 of the full sampled loop: {rr.model}); {rr.text()}")))
    # the arm's work-space gain ratio at t = 0 and after each mass change against every loop's range
    for label, fld, ratios, _R in workspace_gain_ratios(spec):
        for i, kind, rr, radius_of in loops:
            r = ratios[i]
            if kind == "force contact" or abs(r - 1.0) < 1e-9:
                continue
            radius = radius_of(r)
            if radius < 1.0:
                continue
            where = f" {label}" if label else ""
            warnings.append(SpecWarning(fld, (
                f"{rr.loop} loop{where}: the arm's work-space gain diag(Jaco M^-1 M_n Jaco^-1) in {'xy'[i]} is "
                f"{r:.4g} times the nominal, outside the robust range {rr.text()} of the full sampled loop "
                f"(spectral radius {radius:.4g} at that ratio): expect the currents to oscillate or to reach the limit")))
    return loops, warnings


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
                      pole=1.0 - c.T * c.d[0], robust_range=robust.sigma_only_range(c.T, c.d[0]), compiled=compiled,
                      firmware_law="workspace")
    loops, warnings = workspace_robust(spec)
    bits = (worst_case_bits(0) + worst_case_bits(WP.FMT_WS_SETPOINT.size) + worst_case_bits(WP.FMT_WS_COMMAND.size)
            + (worst_case_bits(WP.FMT_WS_FEEDBACK.size) + worst_case_bits(WP.FMT_WS_FORCE.size)) / spec.can.telemetry_divider)
    check_cycle(spec, file, g.host_ns, g.bit_ns, 1, WP.FMT_WS_SETPOINT.size, 2, WP.FMT_WS_FEEDBACK.size, 2)
    bits_per_s, frames_per_s, load = traffic(spec, file, g, bits, 3 + 2 / spec.can.telemetry_divider, 1)
    return Resolved(spec=spec, file=str(file), runs_on=runs_on, T_ns=g.T_ns, n_ticks=g.n_ticks, host_ns=g.host_ns,
                    bit_ns=g.bit_ns, hb_ns=g.hb_ns, axes=[ax], bus_bits_per_s_worst=bits_per_s,
                    bus_load_worst=load, frames_per_s=frames_per_s, warnings=warnings,
                    robust_workspace=[rr for _i, _kind, rr, _radius in loops])
