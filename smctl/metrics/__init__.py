"""Every metric a run reports, named once: the registry that summaries, assertions and sweeps use.

A run's metrics are those of its controller kind (:mod:`smctl.metrics.joint` for one drive per
joint, :mod:`smctl.metrics.workspace` for the work-space controller; their docstrings give the
exact definitions), plus the run's own (:data:`RUN`: frames, bus load, node counters), which every
kind has. A sweep adds the Lyapunov metrics of :mod:`smctl.metrics.lyapunov` computed from a
point's log. The spec's assertions name a metric and a bound; :data:`ASSERTIONS` says which, and
:func:`evaluate` is the one evaluator of all of them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str  # SI unit ("" for counts and flags)
    text: str  # what it is, in a few words (the kind's module has the definition)


JOINT = (
    Metric("ticks", "", "control ticks recorded"),
    Metric("late_error_max", "rad", "max |x1ref - x1| for t >= metrics.late_start"),
    Metric("steady_state_error", "rad", "|mean error| in the same window"),
    Metric("reached", "", "|sigma| fell within metrics.reach_band"),
    Metric("reaching_time", "s", "first t with |sigma| <= metrics.reach_band"),
    Metric("sigma_rms_after_reaching", "rad/s", "RMS of sigma from the reaching time on"),
    Metric("overshoot", "%", "step overshoot beyond the final value"),
    Metric("control_tv_per_s", "A/s", "total variation of the control per second, sliding phase"),
    Metric("control_hf_rms", "A", "RMS of the control above metrics.hf_cutoff, sliding phase"),
    Metric("fixed_float_max_diff", "A", "max |iref_fixed - iref_float|"),
    Metric("fixed_float_max_lsb", "LSB", "the same in iref LSB"),
    Metric("fixed_float_max_at", "s", "where it occurs"),
    Metric("settled", "", "the loop settled (no sustained saturation, a late error that shrinks)"),
    Metric("settle_problem", "", "why it did not settle (text), or none"),
    Metric("late_saturated_share", "", "share of late ticks with the control at the current limit (laws 42, 17)"),
    Metric("late_error_ratio", "", "late_error_max over the reference's size (step, amplitude)"),
    Metric("late_envelope_ratio", "", "largest |e| in the late window's second half over its first half"),
)

WORKSPACE = (
    Metric("ticks", "", "control ticks recorded"),
    Metric("force_overshoot", "%", "largest F - F_ref after a contact onset, of F_ref (worst direction)"),
    Metric("force_error_settled", "N", "|F - F_ref| once the force branch has settled"),
    Metric("mass_change_force_dev", "N", "|F - F_ref| in the 0.5 s after a mass change"),
    Metric("wall_step_force_dev", "N", "|F - F_ref| in the 0.5 s after the other direction's wall steps"),
    Metric("position_overshoot", "m", "tip ahead of its reference while tracking"),
    Metric("branch_switches", "", "switches between the tracking and force branches"),
    Metric("branch_episodes", "", "the same with switches < 50 ms apart counted once"),
    Metric("control_tv_settled", "A/s", "joint current total variation while the force is settled"),
    Metric("control_tv_per_s", "A/s", "total variation of each joint current per second"),
    Metric("fixed_float_max_diff", "A", "max |iref_fixed - iref_float| (worst joint)"),
    Metric("fixed_float_max_lsb", "LSB", "the same in iref LSB"),
    Metric("impedance_residual", "N", "|F - D (x - x_ref)| at rest, impedance directions"),
    Metric("settled", "", "no joint current at the current limit on more than 20 % of the late ticks"),
    Metric("settle_problem", "", "why it did not settle (text), or none"),
    Metric("late_saturated_share", "", "the larger joint's share of late ticks at the current limit"),
)

#: per work-space direction (``metrics["directions"][i]``), besides the scalars above
WORKSPACE_DIRECTION = WORKSPACE[1:-4] + (
    Metric("late_saturated_share", "", "share of late ticks with this joint's current at the limit"),
    Metric("settled", "", "this joint's current at the limit on at most metrics.settle_saturation of the late ticks"),
    Metric("contacts", "", "contact onsets"),
    Metric("force_max", "N", "largest contact force pushing out of the wall"),
    Metric("fixed_float_max_at", "s", "where the joint's largest |fixed - float| occurs"),
    Metric("impedance_force", "N", "world force at rest (impedance directions)"),
    Metric("impedance_displacement", "m", "x - x_ref at rest (impedance directions)"),
    Metric("impedance_residual", "N", "|F - D (x - x_ref)| (impedance directions)"),
)

RUN = (
    Metric("frames", "", "CAN frames on the bus"),
    Metric("frames_during_run", "", "of them after the configuration phase"),
    Metric("bus_load_percent", "%", "measured bus load during the experiment"),
    Metric("heartbeats_received", "", "heartbeats the host received"),
    Metric("drive_rx_bad", "", "frames the firmware nodes counted as bad"),
)

LYAPUNOV = (
    Metric("v_start", "(rad/s)^2", "v = sigma^2/2 at the start of the Lyapunov window"),
    Metric("v_end_ratio", "", "largest v over the window's last fraction / v_start"),
    Metric("v_climb", "", "largest rise of v above an earlier value / v_start"),
)

KINDS = {"joint": JOINT, "workspace": WORKSPACE}

#: assertion field of the spec -> (metric, check): "max" value <= limit, "min" value >= limit,
#: "equals" bool(value) == limit; per controller kind (the spec's ``assertions`` / ``axes[i].assertions``
#: for joints, ``workspace.assertions`` for the work-space controller)
ASSERTIONS = {
    "joint": {
        "late_error_max": ("late_error_max", "max"),
        "steady_state_error_max": ("steady_state_error", "max"),
        "reached": ("reached", "equals"),
        "reaching_time_max": ("reaching_time", "max"),
        "sigma_rms_after_reaching_max": ("sigma_rms_after_reaching", "max"),
        "sigma_rms_after_reaching_min": ("sigma_rms_after_reaching", "min"),
        "overshoot_max": ("overshoot", "max"),
        "control_tv_per_s_max": ("control_tv_per_s", "max"),
        "control_tv_per_s_min": ("control_tv_per_s", "min"),
        "control_hf_rms_max": ("control_hf_rms", "max"),
        "control_hf_rms_min": ("control_hf_rms", "min"),
        "fixed_float_max_lsb": ("fixed_float_max_lsb", "max"),
        "bus_load_max": ("bus_load_percent", "max"),
        "settled": ("settled", "equals"),
    },
    "workspace": {
        "force_overshoot_max": ("force_overshoot", "max"),
        "force_error_settled_max": ("force_error_settled", "max"),
        "mass_change_force_dev_max": ("mass_change_force_dev", "max"),
        "wall_step_force_dev_max": ("wall_step_force_dev", "max"),
        "position_overshoot_max": ("position_overshoot", "max"),
        "branch_switches_max": ("branch_switches", "max"),
        "branch_episodes_max": ("branch_episodes", "max"),
        "control_tv_settled_max": ("control_tv_settled", "max"),
        "control_tv_per_s_max": ("control_tv_per_s", "max"),
        "fixed_float_max_lsb": ("fixed_float_max_lsb", "max"),
        "bus_load_max": ("bus_load_percent", "max"),
        "impedance_residual_max": ("impedance_residual", "max"),
        "settled": ("settled", "equals"),
    },
}


def names(kind: str) -> tuple:
    """The scalar metric names of a run of this controller kind (its own, then the run's)."""
    return tuple(dict.fromkeys(m.name for m in KINDS[kind] + RUN))


def lyapunov_names() -> tuple:
    return tuple(m.name for m in LYAPUNOV)


def all_names() -> tuple:
    """Every scalar metric of any kind, and the Lyapunov metrics of a sweep."""
    return tuple(dict.fromkeys(n for kind in KINDS for n in names(kind))) + lyapunov_names()


def unit(name: str) -> str:
    for group in (*KINDS.values(), WORKSPACE_DIRECTION, RUN, LYAPUNOV):
        for m in group:
            if m.name == name:
                return m.unit
    raise KeyError(name)


def evaluate(assertions, metrics: dict, kind: str) -> list:
    """``[{name, metric, limit, value, ok}, ...]`` for every assertion set in ``assertions`` (a spec
    assertions model, or a dict of field -> limit); a metric that is missing or None fails."""
    table = ASSERTIONS[kind]
    given = assertions if isinstance(assertions, dict) else assertions.model_dump()
    results = []
    for name, limit in given.items():
        if limit is None:
            continue
        metric, check = table[name]
        value = metrics.get(metric)
        if check == "equals":
            ok = bool(value) == bool(limit)
        elif value is None:
            ok = False
        elif check == "max":
            ok = value <= limit
        else:
            ok = value >= limit
        results.append({"name": name, "metric": metric, "limit": limit, "value": value, "ok": ok})
    return results
