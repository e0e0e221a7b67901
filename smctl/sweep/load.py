"""A sweep file read, validated and expanded into points, every point validated as an experiment.

The sweep file's schema, its spec paths and expressions are :mod:`smctl.spec.sweep`; this module
expands them into :class:`Point` s and checks each one through :func:`smctl.experiment.prepare_data`
(the full experiment checks), before anything runs or is written. Metric names come from the
registry :mod:`smctl.metrics` for the base experiment's controller kind. See docs/sweeps.md.
"""

from __future__ import annotations

import itertools
import pathlib
from dataclasses import dataclass

import yaml
from pydantic import ValidationError

from smctl import metrics as M
from smctl.errors import UserError
from smctl.spec.experiment import Spec, read_yaml_file, validation_error
from smctl.spec.sweep import (
    _FUNCS,
    SweepFile,
    _values,
    check_path,
    compile_expr,
    eval_expr,
    plain_copy,
    set_path,
)


@dataclass
class Point:
    index: int
    values: dict  # swept name -> value (parameters, factors, then derived paths)
    data: dict  # the full experiment spec of this point
    seed: int
    label: str  # names the point in messages


@dataclass
class Sweep:
    file: str
    path: pathlib.Path
    text: str
    spec: SweepFile
    name: str
    base_path: pathlib.Path
    seed: int
    points: list
    columns: list  # swept names (CSV columns)
    metrics: list  # collected metric names (CSV columns)
    swept: list  # parameter paths and factor names (the inputs that vary)
    depends: dict  # derived path -> set of swept names it depends on (transitively)
    needs_v: bool
    needs_trace: bool

    def point_dir_name(self, index: int) -> str:
        width = max(3, len(str(len(self.points) - 1)))
        return f"point_{index:0{width}d}"


def point_seed(sweep_seed: int, index: int) -> int:
    """Seed of point ``index``: numpy's SeedSequence of (sweep seed, index), first 32-bit word."""
    import numpy as np

    return int(np.random.SeedSequence([int(sweep_seed) & 0xFFFFFFFFFFFFFFFF, index]).generate_state(1)[0])


def _fmt_values(values: dict) -> str:
    def f(v):
        return f"{v:.6g}" if isinstance(v, float) else repr(v)

    return ", ".join(f"{k} = {f(v)}" for k, v in values.items())


def load_sweep(path, controller=None) -> Sweep:
    """Read, validate and expand a sweep file, validating every point. Raises UserError; writes nothing."""
    path = pathlib.Path(path)
    file = str(path)
    text, raw = read_yaml_file(path, "sweep")
    if not isinstance(raw, dict):
        raise UserError(path, None, f"expected a YAML mapping of sweep fields, got {type(raw).__name__}")
    try:
        sw = SweepFile.model_validate(raw)
    except ValidationError as exc:
        raise validation_error(exc, path, SweepFile) from None
    if controller is not None:
        sw.controller = controller

    # ---- base experiment
    base_path = (path.parent / sw.base).resolve() if not pathlib.Path(sw.base).is_absolute() else pathlib.Path(sw.base)
    try:
        base = yaml.safe_load(base_path.read_text())
    except FileNotFoundError:
        raise UserError(path, "base", f"expected an experiment spec file (relative to the sweep file); {base_path} does not exist") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise UserError(path, "base", f"cannot read the base experiment {base_path}: {exc.__class__.__name__}") from None
    if not isinstance(base, dict):
        raise UserError(path, "base", f"expected {base_path} to be a YAML mapping of spec fields")
    base = plain_copy(base)
    seed = sw.seed if sw.seed is not None else int(base.get("seed", 0) or 0)
    name = sw.name or path.stem

    # ---- paths and names
    if not sw.parameters and not sw.factors:
        raise UserError(path, "parameters", "expected at least one swept parameter (or factor)")
    if sw.mode == "random" and sw.samples is None:
        raise UserError(path, "samples", "expected the number of Monte-Carlo points (samples: N) for mode: random")
    if sw.mode != "random" and sw.samples is not None:
        raise UserError(path, "samples", f"expected no samples in mode {sw.mode} (give samples per random parameter)")
    overrides = [(check_path(p, path, f"overrides.{p}"), v) for p, v in sw.overrides.items()]
    if "seed" in sw.overrides:
        raise UserError(path, "overrides.seed", "point seeds derive from the sweep's seed: expected seed: at the top "
                                                "of the sweep file (or seed as a swept parameter)")
    param_keys = {p: check_path(p, path, f"parameters.{p}") for p in sw.parameters}
    top = set(Spec.model_fields)
    for f in sw.factors:
        if not f.isidentifier() or f in _FUNCS or f in top:
            raise UserError(path, f"factors.{f}",
                            "expected a plain name (an identifier that is neither a spec field nor a function) for a factor")
    derived = {}
    for p, e in sw.derived.items():
        keys = check_path(p, path, f"derived.{p}")
        if p in sw.parameters:
            raise UserError(path, f"derived.{p}", "expected a path that is not also a swept parameter")
        derived[p] = (keys, compile_expr(e, sw.factors, path, f"derived.{p}"))

    # ---- metrics and assertion names: those of the base experiment's controller kind (the registry)
    kind = "workspace" if "workspace" in base else "joint"
    METRICS = M.names(kind) + (M.lyapunov_names() if kind == "joint" else ())
    metrics = []
    for i, m in enumerate(sw.metrics):
        if m not in METRICS:
            raise UserError(path, f"metrics[{i}]", f"unknown metric {m!r}; expected one of {', '.join(METRICS)}")
        if m not in metrics:
            metrics.append(m)
    a = sw.assertions
    swept_names = list(sw.parameters) + list(sw.factors)
    known_paths = set(swept_names) | set(derived)
    wanted = []
    mono = []
    if a.reaching_time_decreasing_in:
        mono.append(("reaching_time", a.reaching_time_decreasing_in, "decreasing", "assertions.reaching_time_decreasing_in"))
    mono += [(m, p, "decreasing", f"assertions.decreasing_in.{m}") for m, p in a.decreasing_in.items()]
    mono += [(m, p, "increasing", f"assertions.increasing_in.{m}") for m, p in a.increasing_in.items()]
    for m, p, _, where in mono:
        if m not in METRICS:
            raise UserError(path, where, f"unknown metric {m!r}; expected one of {', '.join(METRICS)}")
        if p not in known_paths:
            raise UserError(path, where, f"expected a swept parameter, factor or derived path ({', '.join(sorted(known_paths))}), got {p!r}")
        wanted.append(m)
    for kind in ("max", "min"):
        for m in getattr(a, kind):
            if m not in METRICS:
                raise UserError(path, f"assertions.{kind}.{m}", f"unknown metric {m!r}; expected one of {', '.join(METRICS)}")
            wanted.append(m)
    if a.v_end_ratio_max is not None:
        wanted.append("v_end_ratio")
    if a.v_climb_max is not None:
        wanted.append("v_climb")
    for i, m in enumerate(sw.plots.histogram):
        if m not in METRICS:
            raise UserError(path, f"plots.histogram[{i}]", f"unknown metric {m!r}; expected one of {', '.join(METRICS)}")
        wanted.append(m)
    for m in wanted:  # collected even if metrics: does not list it
        if m not in metrics:
            metrics.append(m)

    # ---- values and expansion
    lists = {}
    for p in sw.parameters:
        lists[p] = _values(sw.parameters[p], sw, seed, p, path, f"parameters.{p}")
    for f in sw.factors:
        lists[f] = _values(sw.factors[f], sw, seed, f, path, f"factors.{f}")
    if sw.mode == "grid":
        combos = [dict(zip(swept_names, c)) for c in itertools.product(*(lists[n] for n in swept_names))]
    else:
        lengths = {n: len(lists[n]) for n in swept_names}
        n0 = sw.samples if sw.mode == "random" else lengths[swept_names[0]]
        like = "the sweep's samples" if sw.mode == "random" else f"as many as {swept_names[0]}"
        for n in swept_names:
            if lengths[n] != n0:
                section = "parameters" if n in sw.parameters else "factors"
                raise UserError(path, f"{section}.{n}", f"expected {n0} values in mode {sw.mode} ({like}), got {lengths[n]}")
        combos = [{n: lists[n][i] for n in swept_names} for i in range(n0)]
    if len(combos) > 100_000:
        raise UserError(path, "parameters", f"expected at most 100000 points, got {len(combos)}")

    # dependencies of derived paths on swept names (transitively, in declaration order)
    depends = {}
    for p, (_, expr) in derived.items():
        deps = set()
        for n in expr.names:
            if n in sw.factors or n in sw.parameters:
                deps.add(n)
            if n in depends:
                deps |= depends[n]
        depends[p] = deps

    needs_v = any(m in M.lyapunov_names() for m in metrics)
    overlay = sw.plots.overlay if sw.plots.overlay is not None else sw.mode != "random"
    sweep = Sweep(file=file, path=path, text=text, spec=sw, name=name, base_path=base_path, seed=seed, points=[],
                  columns=swept_names + list(derived), metrics=metrics, swept=swept_names, depends=depends,
                  needs_v=needs_v, needs_trace=overlay)

    # ---- every point as a full experiment spec, validated now
    from smctl.experiment import prepare_data  # (the experiment checks, run on every point)

    base_overridden = plain_copy(base)
    def put(d, keys, v, where):
        try:
            set_path(d, keys, v)
        except KeyError as exc:
            raise UserError(path, where, f"expected list index {exc.args[0]} of {'.'.join(keys)} to exist in the base "
                                         f"experiment {base_path.name}") from None

    for keys, v in overrides:
        put(base_overridden, keys, v, "overrides." + ".".join(keys))
    for i, combo in enumerate(combos):
        data = plain_copy(base_overridden)
        values = dict(combo)
        for p in sw.parameters:
            put(data, param_keys[p], combo[p], f"parameters.{p}")
        factors = {f: combo[f] for f in sw.factors}
        dname = sweep.point_dir_name(i)
        for p, (keys, expr) in derived.items():
            v = eval_expr(expr, factors, data, path, f"{dname} ({_fmt_values(values)}): derived.{p}")
            put(data, keys, v, f"derived.{p}")
            values[p] = v
        pseed = combo["seed"] if "seed" in combo else point_seed(seed, i)
        data["seed"] = pseed
        data["name"] = f"{name}.{dname}"
        label = f"{file}#{dname}"
        try:
            spec, _text, res = prepare_data(data, label, sw.controller)
        except UserError as exc:
            raise UserError(path, f"{dname} ({_fmt_values(values)}): {exc.field or '(spec)'}", exc.message) from None
        lw = sw.lyapunov
        if needs_v:
            end = lw.end if lw.end is not None else spec.duration
            if not lw.start < end <= spec.duration:
                raise UserError(path, f"{dname} ({_fmt_values(values)}): lyapunov.end",
                                f"expected lyapunov.start < lyapunov.end <= duration ({spec.duration} s), got "
                                f"start {lw.start}, end {end}")
        sweep.points.append(Point(index=i, values=values, data=data, seed=pseed, label=label))
    return sweep
