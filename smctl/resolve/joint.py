"""Resolution of the joint-space controller kind: one drive per joint, law (5), (17) or (42) each.

Per axis: the nominal gain, the closed-loop pole, the robust range of the gain ratio (the sigma-only
model's and the full sampled loop's, :mod:`smctl.resolve.robust`) and a warning when the plant's true
gain lies outside it, the checks a law needs, and the firmware's integer registers from the parameter
compiler; then the traffic of one Setpoint per drive and cycle, Feedback and CtrlState per drive per
telemetry cycle, a heartbeat per drive.
"""

from __future__ import annotations

from firmware_model import protocol as P
from firmware_model.params import CompileError, Design, compile_design

from smctl.bus.bits import worst_case_bits
from smctl.errors import UserError
from smctl import plants
from smctl.resolve import robust
from smctl.resolve.reference import check_reference_range
from smctl.resolve.resolved import AxisResolved, Resolved, SpecWarning
from smctl.resolve.timing import NS, check_cycle, grid, traffic
from smctl.runlog.contract import POS_LSB
from smctl.spec.experiment import Spec


def cycle_frames(n_axes=1, telemetry_divider=1):
    """Frames of one host cycle, on average: (name, data length, frames per cycle)."""
    return [("Sync", 0, 1.0), ("Setpoint", P.FMT_SETPOINT.size, float(n_axes)),
            ("Feedback", P.FMT_FEEDBACK.size, n_axes / telemetry_divider),
            ("CtrlState", P.FMT_CTRL_STATE.size, n_axes / telemetry_divider)]


def nominal_gains(spec: Spec) -> list[float]:
    """Default nominal G*Bi per axis: the plant kind's own (:func:`smctl.plants.nominal_gains`)."""
    return plants.nominal_gains(spec)


def _resolve_axis(spec, file, i, ax, runs_on, T_ns, default_gain, prefix):
    c = ax.controller
    if round(c.T * NS) != T_ns:
        raise UserError(file, f"{prefix}controller.T", f"expected the same T on every axis ({T_ns / NS:g} s), got {c.T}")
    gain_nominal = c.nominal_gain or default_gain
    pole = None
    robust_sigma = None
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
        robust_sigma = robust.sigma_only_range(c.T, c.d)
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
    full = None
    if c.law in ("eq17", "eq42"):
        full = robust.joint_range(c.law, c.T, c.C, c.d, gain_nominal, c.derivative, c.base,
                                  f"axis {i}" if prefix else "axis 0")
    return AxisResolved(index=i, node_id=spec.can.node_id + i, law=c.law, gain_nominal=gain_nominal, pole=pole,
                        robust_range=robust_sigma, compiled=compiled, firmware_law=fw_law, robust_full=full)


def true_gains(spec: Spec):
    """The plant's true G*Bi per axis at t = 0 and after each scheduled mass change (an arm's
    ``KT_j (M^-1)_jj`` at the initial pose with the masses then): ``[(label, field, [gain per axis])]``."""
    out = [("", "plant.gain" if spec.plant.kind == "second_order" else None, plants.nominal_gains(spec))]
    if spec.plant.kind == "arm":
        from smctl.plants import arm

        out += [(label, f"plant.mass_changes.{j}", arm.nominal_gains(spec, masses))
                for j, label, masses in arm.mass_states(spec.plant)]
    return out


def gain_warnings(spec: Spec, axes, prefix_of) -> list:
    """A warning per axis and plant state whose true/nominal gain ratio the full loop does not keep
    stable (or whose nominal loop, r = 1, is unstable already)."""
    warnings = []
    states = true_gains(spec)
    for ax in axes:
        full = ax.robust_full
        if full is None:
            continue
        c = spec.axes[ax.index].controller
        p = prefix_of(ax.index)
        loop, _model = robust.joint_loop(c.law, c.T, c.C, c.d, ax.gain_nominal, c.derivative, c.base)
        nominal_field = f"{p}controller.nominal_gain" if c.nominal_gain else "the plant's own gain (default)"
        if not full.contains_one:
            warnings.append(SpecWarning(
                f"{p}controller", f"the nominal loop itself (r = 1) is unstable: spectral radius {full.radius_at_one:.4g} "
                f"of the full sampled loop ({full.model}); {full.text()}"))
            continue
        for label, fld, gains in states:
            ratio = gains[ax.index] / ax.gain_nominal
            if abs(ratio - 1.0) < 1e-12:
                continue
            radius = loop.radius(ratio)
            if radius < 1.0:
                continue
            where = f" {label}" if label else ""
            warnings.append(SpecWarning(
                fld or f"{p}controller.nominal_gain", f"{'axis %d: ' % ax.index if len(axes) > 1 else ''}the plant's gain{where} "
                f"{gains[ax.index]:.6g} (rad/s^2)/A against the nominal {ax.gain_nominal:.6g} ({nominal_field}) is a "
                f"ratio r = {ratio:.4g}, outside the robust range {full.text()} of the full sampled loop "
                f"(spectral radius {radius:.4g} at that r): the linear loop grows; expect divergence or a limit "
                f"cycle at the current limit"))
    return warnings


def resolve_joint(spec: Spec, file, runs_on: str | None = None) -> Resolved:
    """A joint-space spec resolved (UserError naming the field for anything a run could not do)."""
    axes_spec = spec.axes
    single = spec.plant.kind != "arm"  # one axis, its fields at the top level
    c0 = axes_spec[0].controller
    runs_on = runs_on or c0.runs_on
    g = grid(spec, file, c0.T, "controller.T" if single else "axes.0.controller.T")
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
        check_reference_range(file, f"{prefix}reference", ax.reference, POS_LSB, "rad")
        axes.append(_resolve_axis(spec, file, i, ax, runs_on, g.T_ns, gains[i], prefix))
        axes[-1].gain_true = gains[i]  # (the plant kind's default nominal is its true gain at t = 0)

    # bus load, worst-case stuffing (Davis et al.): per host cycle plus heartbeats
    frames = cycle_frames(len(axes), spec.can.telemetry_divider)
    cycle_bits = sum(worst_case_bits(n) * k for _, n, k in frames)
    check_cycle(spec, file, g.host_ns, g.bit_ns, len(axes), P.FMT_SETPOINT.size, 1, P.FMT_FEEDBACK.size, 2)
    bits_per_s, frames_per_s, load = traffic(spec, file, g, cycle_bits, sum(k for _, _, k in frames), len(axes))
    warnings = gain_warnings(spec, axes, lambda i: "" if single else f"axes.{i}.")
    return Resolved(
        spec=spec, file=str(file), runs_on=runs_on, T_ns=g.T_ns, n_ticks=g.n_ticks, host_ns=g.host_ns,
        bit_ns=g.bit_ns, hb_ns=g.hb_ns, axes=axes, bus_bits_per_s_worst=bits_per_s, bus_load_worst=load,
        frames_per_s=frames_per_s, warnings=warnings,
    )
