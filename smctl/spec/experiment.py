"""Experiment spec: the YAML schema (pydantic), SI units named in every field's description.

Unknown keys are errors everywhere. :func:`load_spec` turns every problem (YAML syntax, unknown
key, wrong type, impossible value) into a :class:`~smctl.errors.UserError` that names the file,
the field and what was expected.
"""

from __future__ import annotations

import pathlib
from typing import Annotated, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from smctl.errors import UserError
from smctl.spec._types import is_model, members


class _Strict(BaseModel):
    # unknown keys are errors; so are NaN and infinities (".nan", ".inf" in YAML): no field means them
    model_config = ConfigDict(extra="forbid", frozen=False, allow_inf_nan=False)


class LoadSpec(_Strict):
    kind: Literal["paper_fig1", "constant"] = Field(
        "paper_fig1",
        description="load current iL(t): 'paper_fig1' is i0 for t < t_switch, then i0 + amplitude*sin(omega*t) "
        "(eq. 21); 'constant' is i0",
    )
    i0: float = Field(5.0, description="A, constant part of the load current")
    amplitude: float = Field(5.0, description="A, amplitude of the sinusoidal part after t_switch")
    omega: float = Field(25.84, description="rad/s, angular frequency of the sinusoidal part")
    t_switch: float = Field(0.2, ge=0, description="s, time at which the sinusoidal part starts")


class PlantSpec(_Strict):
    kind: Literal["second_order"] = Field(
        "second_order", description="'second_order': d2x1/dt2 = gain*(u - iL(t)), eq. (21)"
    )
    gain: float = Field(4.0, gt=0, description="rad/s^2 per A, the plant's true gain B2")
    load: LoadSpec = Field(default_factory=LoadSpec)
    initial_position: float = Field(0.0, description="rad, x1 at t = 0")
    initial_velocity: float = Field(0.0, description="rad/s, x2 at t = 0")
    integration_step: float = Field(
        1.0e-4,
        gt=0,
        description="s, largest RK4 sub-step between control ticks (the command is held, zero-order hold)",
    )


class LinkSpec(_Strict):
    length: float = Field(gt=0, description="m, link length (the point mass sits at its end)")
    mass: float = Field(gt=0, description="kg, point mass at the link's end")


class MassChangeSpec(_Strict):
    time: float = Field(ge=0, description="s, when the mass changes")
    link: int = Field(ge=0, description="index of the link (0 = first)")
    mass: float = Field(gt=0, description="kg, the new point mass")


class WallSpec(_Strict):
    direction: Literal["x", "y"] = Field(description="work-space direction the wall acts in")
    side: Literal[1, -1] = Field(
        description="+1: the wall stops motion in +direction (tip below/left of it); -1: it stops motion in "
        "-direction (a floor: tip above/right of it)"
    )
    position: float = Field(description="m, wall position at t = 0")
    rate: float = Field(0.0, description="m/s, wall velocity (e.g. xa = 0.4 + 0.1 t)")
    steps: list[tuple[float, float]] = Field(
        default_factory=list, description="[[time s, position m], ...]: the wall jumps to position at time"
    )
    stiffness: float = Field(10000.0, gt=0, description="H of eq. (45), N/m^1.5")
    damping: float = Field(0.1, ge=0, description="k of eq. (45), s/m")


class ArmPlantSpec(_Strict):
    kind: Literal["arm"] = Field(description="'arm': n-link arm in the vertical plane, point masses, gravity -y")
    links: list[LinkSpec] = Field(min_length=1, max_length=3, description="links from the base outwards")
    rotor_inertia: list[float] = Field(description="kg m^2 per joint, direct-drive rotor inertia")
    torque_constant: list[float] = Field(description="N m/A per joint, KT (Te = KT iq)")
    gravity: float = Field(9.81, ge=0, description="m/s^2, along -y")
    initial_position: list[float] = Field(description="rad per joint: q1 from the horizontal, q2.. relative")
    initial_velocity: Optional[list[float]] = Field(None, description="rad/s per joint (default 0)")
    integration_step: float = Field(2.5e-4, gt=0, description="s, largest RK4 sub-step between control ticks")
    mass_changes: list[MassChangeSpec] = Field(default_factory=list, description="scheduled point-mass changes")
    walls: list[WallSpec] = Field(default_factory=list, description="contact walls, eq. (45)")


class SensorSpec(_Strict):
    encoder_bits: int = Field(
        23, ge=1, le=24, description="bits per revolution of the absolute encoder (23: 7.49e-7 rad per count)"
    )
    current_adc_bits: int = Field(12, ge=8, le=16, description="bits of the phase-current ADC")
    current_adc_range: float = Field(40.0, gt=0, description="A, the ADC measures -range..+range")
    current_noise_rms: float = Field(0.0, ge=0, description="A, Gaussian noise on the measured current (seeded)")


class ActuatorSpec(_Strict):
    current_limit: float = Field(20.0, gt=0, description="A, saturation of the current reference (u in [-limit, limit])")


class ReferenceSpec(_Strict):
    kind: Literal["step", "cosine", "sine", "hold", "ramp"] = Field(
        "step",
        description="'step': offset, then offset + position from time on; 'cosine': offset + amplitude*cos(2 pi "
        "frequency (t - time)) from time on (offset + amplitude before); 'sine': offset + amplitude*sin(...) "
        "from time on (offset before); 'hold': offset; 'ramp': from offset at time, moving at rate until "
        "offset + position",
    )
    rate: float = Field(0.1, gt=0, description="rad/s (or m/s), speed of the ramp")
    position: float = Field(0.01, description="rad (or m in work space), step height")
    time: float = Field(0.0, ge=0, description="s, start of the step or of the periodic reference")
    offset: float = Field(0.0, description="rad (or m), value before the step / centre of the periodic reference")
    amplitude: float = Field(0.0, description="rad (or m), amplitude of the periodic reference")
    frequency: float = Field(1.0, gt=0, description="Hz, frequency of the periodic reference")


class ControllerSpec(_Strict):
    law: Literal["sign", "eq17", "eq42"] = Field(
        description="'sign': eq. (5) u = F sign(sigma); 'eq17': eq. (17), exact dsigma/dt (float only); "
        "'eq42': eq. (42) with T^-1, i.e. eq. (20) with B2 = G*Bi"
    )
    runs_on: Literal["fixed", "float"] = Field(
        "fixed", description="which law drives the plant: the firmware's fixed-point law or the float reference"
    )
    T: float = Field(gt=0, description="s, sampling interval of the law (whole number of ns)")
    C: float = Field(100.0, gt=0, description="1/s, slope of the manifold sigma = C e + de/dt")
    d: Optional[float] = Field(None, description="1/s, Lyapunov decay d11 (eq17, eq42); needs |1 - T d| < 1")
    F: float = Field(20.0, gt=0, description="A, amplitude of the sign law")
    base: Literal["measured", "previous"] = Field(
        "measured",
        description="eq42: add the increment to the measured current of the previous sample ('measured', as printed) "
        "or to the previous output ('previous')",
    )
    derivative: Literal["difference", "zoh"] = Field(
        "difference",
        description="estimate of de/dt in sigma: 'difference' (e(k) - e(k-1))/T; 'zoh' the sample-instant velocity "
        "of a double integrator under a held current (firmware_model/params.py)",
    )
    nominal_gain: Optional[float] = Field(
        None, gt=0, description="rad/s^2 per A, the G*Bi the law is designed with (default: the plant's gain)"
    )
    err_max: float = Field(0.5, gt=0, description="rad, clip of the position error before the multiply-accumulate")
    watchdog: float = Field(0.0, ge=0, description="s, setpoint watchdog of the drive (0: off)")


class CanSpec(_Strict):
    interface: str = Field("virtual", description="python-can interface name")
    channel: Optional[str] = Field(None, description="python-can channel (default: a private virtual channel per run)")
    bitrate: int = Field(1_000_000, gt=0, description="bit/s; one bit must last a whole number of ns")
    host_period: float = Field(1.0e-3, gt=0, description="s, host cycle: SYNC + setpoint, drive answers on SYNC")
    node_id: int = Field(5, ge=5, le=7, description="CAN node id of axis 0 (IDs node_id << 5 | cmd; the DBC defines nodes 5-7)")
    heartbeat_period: float = Field(0.1, gt=0, description="s, drive heartbeat period")
    telemetry_divider: int = Field(1, ge=1, description="drives answer every Nth SYNC with Feedback and CtrlState")

    @field_validator("interface")
    @classmethod
    def _known_interface(cls, v):
        return check_interface(v)


def check_interface(name):
    """``name`` if python-can knows an interface of that name; else ValueError saying which it knows.

    The in-process ``virtual`` bus (the default) is one of python-can's own, checked without importing
    python-can: with asammdf installed, ``import can`` also imports asammdf, pandas and numpy (0.7 s)."""
    if name == "virtual":
        return name
    from can.interfaces import VALID_INTERFACES

    if name not in VALID_INTERFACES:
        raise ValueError(f"expected a python-can interface ({', '.join(sorted(VALID_INTERFACES))}), got {name!r}")
    return name


class LogSpec(_Strict):
    decimation: int = Field(1, ge=1, description="log the axis signals every Nth control tick")
    chunk_size: int = Field(65536, ge=1024, description="bytes, MCAP chunk size (a crash loses at most one chunk)")
    decode: bool = Field(True, description="also log every frame decoded with the DBC on /can/decoded/<Message>")
    start_time: Optional[str] = Field(
        None, description="UTC wall-clock time of log time 0, ISO 8601 with a time zone (2024-05-01T12:00:00Z): "
        "fixes the absolute time of exported frames (metadata smctl.run start_time); default: when the run starts")

    @field_validator("start_time", mode="before")
    @classmethod
    def _iso_start(cls, v):
        return None if v is None else start_time_text(v)


def start_time_text(value) -> str:
    """A wall-clock time as a log records it (``2024-05-01T12:00:00.000000Z``: UTC, microseconds), from an
    aware :class:`datetime.datetime` or ISO 8601 text with a time zone; ValueError saying what was expected."""
    import datetime as dt

    d = value
    if isinstance(value, str):
        try:
            d = dt.datetime.fromisoformat(value.strip())
        except ValueError:
            d = None
    if not isinstance(d, dt.datetime) or d.utcoffset() is None or d < dt.datetime(1970, 1, 2, tzinfo=dt.timezone.utc):
        raise ValueError(f"expected an ISO 8601 date and time with a time zone, after 1970 (e.g. "
                         f"2024-05-01T12:00:00Z or 2024-05-01T14:00:00+02:00), got {value!r}")
    return d.astimezone(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


class MetricsSpec(_Strict):
    late_start: float = Field(0.3, ge=0, description="s, the late error is the largest |x1ref - x1| after this time")
    reach_band: float = Field(0.01, gt=0, description="rad/s, the manifold is reached when |sigma| first falls within this band")
    hf_cutoff: float = Field(50.0, gt=0, description="Hz, cut-off above which the control's power counts as chattering")
    settle_saturation: float = Field(
        0.2, gt=0, le=1, description="a loop has not settled if its control is at the current limit on more than this "
        "share of the late ticks (laws 42 and 17)")
    settle_error: float = Field(
        0.05, gt=0, description="... or if its late error stays above this share of the reference's size (the step, "
        "the amplitude) without shrinking")
    settle_oscillation: float = Field(
        0.005, gt=0, description="... or if its late error stays above this share of the reference's size with an "
        "envelope that does not decay (second half of the late window at least 0.8 of the first: a sustained "
        "oscillation, a limit cycle; laws 42 and 17)")


class Assertions(_Strict):
    late_error_max: Optional[float] = Field(None, description="rad, largest allowed late error")
    steady_state_error_max: Optional[float] = Field(None, description="rad, largest allowed |mean late error|")
    reached: Optional[bool] = Field(None, description="the manifold must be reached")
    reaching_time_max: Optional[float] = Field(None, description="s")
    sigma_rms_after_reaching_max: Optional[float] = Field(None, description="rad/s")
    sigma_rms_after_reaching_min: Optional[float] = Field(None, description="rad/s")
    overshoot_max: Optional[float] = Field(None, description="%, step overshoot")
    control_tv_per_s_max: Optional[float] = Field(None, description="A/s, total variation of the control per second")
    control_tv_per_s_min: Optional[float] = Field(None, description="A/s")
    control_hf_rms_max: Optional[float] = Field(None, description="A, RMS of the control above metrics.hf_cutoff")
    control_hf_rms_min: Optional[float] = Field(None, description="A")
    fixed_float_max_lsb: Optional[float] = Field(None, description="iref LSB, largest |fixed - float| current reference")
    bus_load_max: Optional[float] = Field(None, description="%, measured bus load")
    settled: Optional[bool] = Field(
        None, description="the loop must settle (the default: a run that does not settle fails), or, false, is "
        "expected not to (a chattering law)")


class WsControllerSpec(_Strict):
    runs_on: Literal["fixed", "float"] = Field("fixed", description="fixed-point controller node or float reference")
    T: float = Field(gt=0, description="s, sampling interval")
    C: tuple[float, float] = Field((20.0, 20.0), description="1/s, tracking manifold slope per direction (x, y)")
    d: tuple[float, float] = Field((100.0, 100.0), description="1/s, tracking manifold decay per direction")
    d_force: tuple[float, float] = Field((100.0, 100.0), description="1/s, force manifold decay per direction")
    contact_damping: float = Field(
        0.1, gt=0, description="s/m, k of eq. (45) the controller assumes: nominal H1 = k * force reference")
    base: Literal["measured", "previous"] = Field("measured", description="increment added to the measured current or the previous output")
    nominal_masses: Optional[list[float]] = Field(None, description="kg, point masses of the nominal model (default: the plant's at t = 0)")
    det_min: float = Field(1e-3, gt=0, description="m^2, smallest |det Jaco| used (singularity guard)")
    err_max: float = Field(0.5, gt=0, description="m, clip of the work-space error")


class WsModeChange(_Strict):
    time: float = Field(ge=0, description="s, when the host sends the new task mode (latched at the next SYNC)")
    mode: Literal["tracking", "force", "compliance", "impedance"] = Field(description="the new task of this direction")
    force: Optional[float] = Field(None, ge=0, description="N, the new force reference (default: unchanged)")


class WsDirectionSpec(_Strict):
    mode: Literal["tracking", "force", "compliance", "impedance"] = Field(description="task of this direction (eq. 48)")
    schedule: list[WsModeChange] = Field(default_factory=list, description="mode changes sent over CAN during the run")
    reference: ReferenceSpec = Field(default_factory=lambda: ReferenceSpec(kind="hold"))
    force: float = Field(0.0, ge=0, description="N, force reference (magnitude pushing into the wall)")
    wall: Literal[1, -1, 0] = Field(0, description="inward sign of this direction's wall (+1 stops +motion), 0: none")
    stiffness: float = Field(0.0, ge=0, description="N/m, target stiffness D of an impedance direction")
    damping: float = Field(0.0, ge=0, description="N s/m, target damping K of an impedance direction")
    assertions: WsAssertions = Field(default_factory=lambda: WsAssertions(),
                                     description="bounds on this direction's own metrics (x.<name>, y.<name>)")


class WsAssertions(_Strict):
    force_overshoot_max: Optional[float] = Field(None, description="%, force overshoot after each contact onset")
    force_error_settled_max: Optional[float] = Field(None, description="N, |F - F_ref| once the force branch has settled")
    mass_change_force_dev_max: Optional[float] = Field(None, description="N, |F - F_ref| in the 0.5 s after a mass change")
    wall_step_force_dev_max: Optional[float] = Field(
        None, description="N, |F - F_ref| in the 0.5 s after the other direction's wall steps (its contact is lost or made)")
    position_overshoot_max: Optional[float] = Field(None, description="m, tip ahead of its reference while tracking")
    branch_switches_max: Optional[int] = Field(None, description="switches between tracking and force per direction")
    branch_episodes_max: Optional[int] = Field(None, description="transitions between tracking and force per direction (switches < 50 ms apart count once)")
    control_tv_settled_max: Optional[float] = Field(None, description="A/s, joint current total variation while the force is settled")
    control_tv_per_s_max: Optional[float] = Field(None, description="A/s, total variation of each joint current")
    fixed_float_max_lsb: Optional[float] = Field(None, description="iref LSB, largest |fixed - float|")
    bus_load_max: Optional[float] = Field(None, description="%")
    impedance_residual_max: Optional[float] = Field(None, description="N, |F - D (x - x_ref)| at rest")
    settled: Optional[bool] = Field(
        None, description="the loop must settle (the default: a run that does not settle fails), or, false, is expected not to")


class WorkspaceSpec(_Strict):
    controller: WsControllerSpec
    directions: tuple[WsDirectionSpec, WsDirectionSpec] = Field(description="x and y")
    force_settle: float = Field(0.3, gt=0, description="s after a contact onset until the force counts as settled")
    assertions: WsAssertions = Field(default_factory=WsAssertions)


class AxisSpec(_Strict):
    controller: "ControllerSpec"
    reference: ReferenceSpec = Field(default_factory=ReferenceSpec)
    assertions: "Assertions" = Field(default_factory=lambda: Assertions())


class Spec(_Strict):
    name: Optional[str] = Field(None, description="run name (default: the file's stem)")
    description: str = Field("", description="free text")
    seed: int = Field(0, description="seed of every random number in the run")
    duration: float = Field(gt=0, description="s, simulated time of the experiment")
    plant: Annotated[Union[PlantSpec, ArmPlantSpec], Field(discriminator="kind")] = Field(default_factory=PlantSpec)
    sensors: SensorSpec = Field(default_factory=SensorSpec)
    actuator: ActuatorSpec = Field(default_factory=ActuatorSpec)
    reference: ReferenceSpec = Field(default_factory=ReferenceSpec)
    controller: Optional[ControllerSpec] = Field(None, description="the law of the single axis (plant kind second_order)")
    axes: Optional[list[AxisSpec]] = Field(None, description="one entry per joint (plant kind arm)")
    workspace: Optional[WorkspaceSpec] = Field(None, description="a two-axis work-space controller (plant kind arm, 2 links)")
    can: CanSpec = Field(default_factory=CanSpec)
    log: LogSpec = Field(default_factory=LogSpec)
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    assertions: Assertions = Field(default_factory=Assertions)


def controller_kind(spec: "Spec") -> str:
    """The controller kind of a spec: ``workspace`` (a ``workspace`` section: one work-space controller
    node), else ``joint`` (one drive per joint). Every stage dispatches on this name."""
    return "workspace" if spec.workspace is not None else "joint"


_UNION_TAGS = {"plant": ("second_order", "arm")}  # pydantic puts a tagged union's tag in the error's path


def _loc(loc) -> str:
    parts = [x for i, x in enumerate(loc) if not (i and x in _UNION_TAGS.get(loc[i - 1], ()))]
    return ".".join(str(x) for x in parts) if parts else "(top level)"


def _models_at(model, loc) -> list:
    """The models whose fields the keys at ``loc`` (a pydantic error's path, below ``model``) are: through
    sections, optional sections, lists and pairs of them, and a tagged union by its tag."""
    import typing

    current = [model]
    for key in loc:
        if isinstance(key, int):  # a list item: the same models
            continue
        step = []
        for m in current:
            f = m.model_fields.get(key) if is_model(m) else None
            if f is not None:
                step += [a for a in members(f.annotation, containers=True) if is_model(a)]
            else:  # a tag of a tagged union (plant: arm): the member with that kind
                step += [m] if getattr(m.model_fields.get("kind"), "default", None) == key or \
                    key in typing.get_args(getattr(m.model_fields.get("kind"), "annotation", None)) else []
        current = step or current
    return current


def _nearest_key(err: dict, model):
    """(the key of that section nearest an unknown key, by difflib and case aside, or None; the keys
    there are) for an ``extra_forbidden`` error below ``model``."""
    import difflib

    loc = err.get("loc") or ()
    if model is None or not loc or not isinstance(loc[-1], str):
        return None, []
    names = list(dict.fromkeys(n for m in _models_at(model, loc[:-1]) for n in m.model_fields))
    by_lower = {n.lower(): n for n in names}
    close = difflib.get_close_matches(loc[-1], names, n=1, cutoff=0.6) or \
        [by_lower[c] for c in difflib.get_close_matches(loc[-1].lower(), list(by_lower), n=1, cutoff=0.6)]
    return (close[0] if close else None), names


def _unknown_key(err: dict, model) -> str:
    """An unknown key: "did you mean ...?" (:func:`_nearest_key`), or the keys there are."""
    text = "unknown key (not in the schema)"
    close, names = _nearest_key(err, model)
    if close:
        return f"{text}; did you mean '{close}'?"
    return f"{text}; expected one of: {', '.join(names)}" if names else text


def _explain(err: dict, model=None) -> str:
    """What a pydantic error means, in the words of a spec error (after ``FILE: FIELD: ``); ``model``, the
    model validated, lets an unknown key be matched against the keys of its section."""
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        return _unknown_key(err, model)
    if kind == "missing":
        return "required field is missing"
    msg = err.get("msg", "invalid value")
    if kind == "value_error":  # a validator's own message says what was expected and what came
        return msg.removeprefix("Value error, ")
    got = err.get("input")
    if not isinstance(got, (dict, list)):
        return f"expected: {msg[0].lower() + msg[1:]}; got {got!r}"
    return f"expected: {msg[0].lower() + msg[1:]}"


def validation_error(exc: ValidationError, file, model) -> UserError:
    """A pydantic error as one UserError: the first problem, and how many more there are. An unknown key
    comes first, since a misspelt key is also a missing one: ``duratoin`` reads "unknown key; did you
    mean 'duration'?", and the missing ``duration`` it explains is not counted as another problem."""
    errs = exc.errors()
    first = next((e for e in errs if e.get("type") == "extra_forbidden"), errs[0])
    text = _explain(first, model)
    twins = set()  # the missing keys that an unknown key beside them is a misspelling of
    for e in errs:
        if e.get("type") == "extra_forbidden":
            close, _names = _nearest_key(e, model)
            if close:
                twins.add(tuple(e["loc"][:-1]) + (close,))
    rest = [e for e in errs if e is not first and not (e.get("type") == "missing" and tuple(e["loc"]) in twins)]
    more = f" (and {len(rest)} more problem(s))" if rest else ""
    return UserError(file, _loc(first["loc"]), text + more)


def parse_spec(data, file) -> Spec:
    if not isinstance(data, dict):
        raise UserError(file, None, f"expected a YAML mapping of spec fields, got {type(data).__name__}")
    try:
        spec = Spec.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, file, Spec) from None
    if spec.plant.kind != "arm":  # a one-axis plant (second_order, and any other kind but the arm)
        kind = spec.plant.kind
        if spec.workspace is not None:
            raise UserError(file, "workspace", "expected plant kind arm with 2 links for a work-space controller")
        if spec.controller is None:
            raise UserError(file, "controller", f"required field is missing (plant kind {kind} has one axis)")
        if spec.axes is not None:
            raise UserError(file, "axes", f"expected no axes list for plant kind {kind} (use controller)")
        spec.axes = [AxisSpec(controller=spec.controller, reference=spec.reference, assertions=spec.assertions)]
    else:
        n = len(spec.plant.links)
        if spec.workspace is not None:
            if spec.axes is not None:
                raise UserError(file, "axes", "expected either axes (one drive per joint) or workspace, not both")
            if n != 2:
                raise UserError(file, "plant.links", "expected 2 links for a work-space controller")
        elif spec.axes is None or len(spec.axes) != n:
            raise UserError(file, "axes", f"expected one entry per joint ({n} for {n} links), or a workspace section")
        if spec.controller is not None:
            raise UserError(file, "controller", "expected the laws under axes[i].controller for plant kind arm")
        for name in ("rotor_inertia", "torque_constant", "initial_position"):
            if len(getattr(spec.plant, name)) != n:
                raise UserError(file, f"plant.{name}", f"expected {n} values, one per joint")
        if spec.plant.initial_velocity is not None and len(spec.plant.initial_velocity) != n:
            raise UserError(file, "plant.initial_velocity", f"expected {n} values, one per joint")
        for i, mc in enumerate(spec.plant.mass_changes):
            if mc.link >= n:
                raise UserError(file, f"plant.mass_changes.{i}.link", f"expected a link index below {n}")
    return spec


def read_yaml_file(path, what="spec"):
    """(text, loaded YAML) of a file; UserError naming the file (and the line of a syntax error)."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise UserError(path, None, "no such file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise UserError(path, None, f"cannot read the {what}: {exc.__class__.__name__}") from None
    try:
        return text, yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise UserError(path, where, f"YAML syntax error: {problem}") from None


def load_spec(path) -> tuple[Spec, str]:
    """Read and validate a spec file; returns (spec, YAML text). Raises UserError."""
    path = pathlib.Path(path)
    text, data = read_yaml_file(path)
    spec = parse_spec(data, path)
    if spec.name is None:
        spec.name = path.stem
    return spec, text
