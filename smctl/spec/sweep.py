"""Sweep spec: the YAML schema (pydantic), the expansion into points, and their validation.

A sweep names a base experiment and says which of its fields change from point to point::

    base: fig1c_eq17.yaml              # relative to the sweep file
    overrides: {controller.C: 15.0}    # applied to every point (dotted spec paths)
    factors: {k: [2, 4, 8]}            # swept names that are not spec fields
    derived: {controller.d: "k * controller.C"}
    metrics: [reaching_time, v_end_ratio]

Everything is checked by :func:`smctl.sweep.load.load_sweep` before anything runs or is written: unknown keys,
unknown spec paths, unknown metric names, expressions, and every expanded point as a full
experiment spec (:func:`smctl.experiment.prepare_data`). A problem is a :class:`~smctl.errors.UserError`
naming the file, the field (for a point: the point, its values and the spec field) and what was
expected. See docs/sweeps.md.
"""

from __future__ import annotations

import ast
import hashlib
import itertools
import math
import pathlib
import random
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, List, Literal, Optional

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from smctl.errors import UserError
from smctl.spec._types import is_model, members
from smctl.spec.experiment import Spec, _explain, _loc, read_yaml_file

_FUNCS = {"abs": abs, "min": min, "max": max, "sqrt": math.sqrt, "exp": math.exp, "log": math.log}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RangeValues(_Strict):
    start: float = Field(description="first value")
    stop: float = Field(description="last value (included)")
    num: int = Field(ge=1, description="number of values, evenly spaced (numpy.linspace)")


class RandomValues(_Strict):
    distribution: Literal["uniform", "normal"] = Field(description="'uniform' on [low, high) or 'normal'(mean, std)")
    low: Optional[float] = Field(None, description="uniform: lower bound")
    high: Optional[float] = Field(None, description="uniform: upper bound")
    mean: Optional[float] = Field(None, description="normal: mean")
    std: Optional[float] = Field(None, gt=0, description="normal: standard deviation")
    samples: Optional[int] = Field(None, ge=1, description="number of draws (mode random: the sweep's samples)")


class LyapunovSpec(_Strict):
    start: float = Field(0.0, ge=0, description="s, start of the window in which v = sigma^2/2 is assessed")
    end: Optional[float] = Field(None, gt=0, description="s, end of the window (default: the end of the run)")
    end_fraction: float = Field(
        0.1, gt=0, le=1, description="'v at the end' is the largest v over this last fraction of the window"
    )


class PlotSpec(_Strict):
    overlay: Optional[bool] = Field(
        None, description="phase.png and time.png overlaying every point (default: on unless mode is random)"
    )
    histogram: List[str] = Field(default_factory=list, description="metrics to histogram into histogram.png")


class SweepAssertions(_Strict):
    all_ok: bool = Field(True, description="every point must run ok and meet its own (spec) assertions")
    reaching_time_decreasing_in: Optional[str] = Field(
        None, description="spec path or factor: reaching_time strictly decreasing as it grows"
    )
    decreasing_in: Dict[str, str] = Field(default_factory=dict, description="metric -> path: strictly decreasing in it")
    increasing_in: Dict[str, str] = Field(default_factory=dict, description="metric -> path: strictly increasing in it")
    v_end_ratio_max: Optional[float] = Field(None, gt=0, description="every point: v at the end / v at the start")
    v_climb_max: Optional[float] = Field(None, ge=0, description="every point: largest rise of v above an earlier value, / v(start)")
    max: Dict[str, float] = Field(default_factory=dict, description="metric -> limit every point must stay at or below")
    min: Dict[str, float] = Field(default_factory=dict, description="metric -> limit every point must stay at or above")


class SweepFile(_Strict):
    name: Optional[str] = Field(None, description="sweep name (default: the file's stem)")
    description: str = Field("", description="free text")
    base: str = Field(description="path of the base experiment, relative to the sweep file")
    seed: Optional[int] = Field(None, description="sweep seed (default: the base's seed); point seeds derive from it")
    mode: Literal["grid", "zip", "random"] = Field(
        "grid", description="'grid' cartesian product, 'zip' element-wise, 'random' seeded Monte-Carlo draws"
    )
    samples: Optional[int] = Field(None, ge=1, description="mode random: number of points")
    controller: Optional[Literal["fixed", "float"]] = Field(None, description="override controller.runs_on of every point")
    overrides: Dict[str, Any] = Field(default_factory=dict, description="dotted spec path -> value, for every point")
    parameters: Dict[str, Any] = Field(default_factory=dict, description="dotted spec path -> values (list, range, random)")
    factors: Dict[str, Any] = Field(default_factory=dict, description="name -> values; usable in derived expressions")
    derived: Dict[str, Any] = Field(default_factory=dict, description="dotted spec path -> expression of factors and spec paths")
    metrics: List[str] = Field(min_length=1, description="metric names collected into sweep.csv")
    lyapunov: LyapunovSpec = Field(default_factory=LyapunovSpec)
    plots: PlotSpec = Field(default_factory=PlotSpec)
    assertions: SweepAssertions = Field(default_factory=SweepAssertions)


# --------------------------------------------------------------------------- spec paths


def _step(anns, key):
    """Annotations reached from ``anns`` through ``key`` (a field name, or a list index)."""
    out = []
    for ann in anns:
        for m in members(ann):
            if is_model(m) and key in m.model_fields:
                out.append(m.model_fields[key].annotation)
            elif typing.get_origin(m) is list and key.isdigit():
                out.append(typing.get_args(m)[0] if typing.get_args(m) else typing.Any)
    return out


def check_path(path: str, file, where: str) -> list[str]:
    """Split a dotted spec path and check it names a field of the experiment schema."""
    if not isinstance(path, str) or not path:
        raise UserError(file, where, f"expected a dotted spec path such as controller.d, got {path!r}")
    keys = path.split(".")
    anns = [Spec]
    for i, k in enumerate(keys):
        nxt = _step(anns, k)
        if not nxt:
            parent = ".".join(keys[:i]) or "(top level)"
            fields = [f for a in anns for m in members(a) if is_model(m) for f in m.model_fields]
            lists = any(typing.get_origin(m) is list for a in anns for m in members(a))
            if fields:
                known = ", ".join(dict.fromkeys(fields))
                raise UserError(file, where, f"unknown spec path {path!r}: {parent} has no field {k!r} "
                                             f"(expected one of {known})")
            if lists:
                raise UserError(file, where, f"unknown spec path {path!r}: {parent} is a list, expected an index")
            raise UserError(file, where, f"unknown spec path {path!r}: {parent} is a value, not a section")
        anns = nxt
    if keys[0] == "name":
        raise UserError(file, where, "the run name is set by the sweep (<sweep>.point_NNN); expected another path")
    return keys


_MISSING = object()


def _default_at(keys):
    """The schema default of a field (when neither the base nor the sweep sets it), else None."""
    anns = [Spec]
    value = _MISSING
    for k in keys:
        if value is not _MISSING:
            if isinstance(value, dict) and k in value:
                value = value[k]
                anns = _step(anns, k)
                continue
            if isinstance(value, list) and k.isdigit() and int(k) < len(value):
                value = value[int(k)]
                anns = _step(anns, k)
                continue
            value = _MISSING
        f = next((m.model_fields[k] for a in anns for m in members(a) if is_model(m) and k in m.model_fields), None)
        if f is None:
            return None
        d = None if f.is_required() else f.get_default(call_default_factory=True)
        value = d.model_dump() if isinstance(d, BaseModel) else d
        if value is None:
            value = _MISSING
        anns = [f.annotation]
    return None if value is _MISSING else value


def get_path(data: dict, keys):
    node = data
    for k in keys:
        if isinstance(node, dict) and k in node:
            node = node[k]
        elif isinstance(node, list) and k.isdigit() and int(k) < len(node):
            node = node[int(k)]
        else:
            return _default_at(keys)
    return node


def plain_copy(obj):
    """A copy of YAML data in which no two places share an object (YAML anchors/aliases load as one
    shared dict, and copy.deepcopy keeps them shared: a point's change must touch one place only)."""
    if isinstance(obj, dict):
        return {k: plain_copy(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain_copy(v) for v in obj]
    return obj


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        if v is None:
            out.pop(k, None)
        elif isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = plain_copy(v)
    return out


def set_path(data: dict, keys, value) -> None:
    """Set a dotted path in a spec dict: a mapping merges into a mapping, None deletes (schema default).

    A list index (``axes.1.controller.d``) must exist in the base. Raises KeyError otherwise.
    """
    node = data
    for k in keys[:-1]:
        if isinstance(node, list):
            if not (k.isdigit() and int(k) < len(node)):
                raise KeyError(k)
            node = node[int(k)]
            continue
        nxt = node.get(k)
        if not isinstance(nxt, (dict, list)):
            nxt = {}
            node[k] = nxt
        node = nxt
    last = keys[-1]
    if isinstance(node, list):
        if not (last.isdigit() and int(last) < len(node)):
            raise KeyError(last)
        i = int(last)
        if isinstance(value, dict) and isinstance(node[i], dict):
            node[i] = _merge(node[i], value)
        else:
            node[i] = plain_copy(value)
        return
    if value is None:
        node.pop(last, None)
    elif isinstance(value, dict) and isinstance(node.get(last), dict):
        node[last] = _merge(node[last], value)
    else:
        node[last] = plain_copy(value)


# --------------------------------------------------------------------------- expressions


@dataclass
class Expr:
    text: str
    tree: ast.AST
    names: list  # referenced factor names and spec paths (dotted strings)


def _dotted(node):
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return None


_EXPECT_EXPR = ("expected an arithmetic expression of numbers, factor names and spec paths "
                "(+ - * / ** and abs, min, max, sqrt, exp, log), e.g. \"8 * controller.C\"")


def compile_expr(text, factors, file, where) -> Expr:
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise UserError(file, where, f"{_EXPECT_EXPR}; got {text!r}")
    src = str(text)
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError:
        raise UserError(file, where, f"{_EXPECT_EXPR}; got {src!r} (syntax error)") from None
    names = []

    def visit(n):
        if isinstance(n, ast.Expression):
            return visit(n.body)
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) and not isinstance(n.value, bool):
            return
        if isinstance(n, ast.BinOp) and isinstance(n.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)):
            visit(n.left)
            visit(n.right)
            return
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, (ast.UAdd, ast.USub)):
            return visit(n.operand)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in _FUNCS and not n.keywords:
            for a in n.args:
                visit(a)
            return
        if isinstance(n, (ast.Name, ast.Attribute)):
            name = _dotted(n)
            if name is None:
                raise UserError(file, where, f"{_EXPECT_EXPR}; got {src!r}")
            if name not in factors:
                check_path(name, file, where)
            names.append(name)
            return
        raise UserError(file, where, f"{_EXPECT_EXPR}; got {src!r} (cannot use {ast.unparse(n)!r})")

    visit(tree)
    return Expr(src, tree, names)


def eval_expr(expr: Expr, factors: dict, data: dict, file, where):
    def ev(n):
        if isinstance(n, ast.Expression):
            return ev(n.body)
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.BinOp):
            a, b = ev(n.left), ev(n.right)
            op = n.op
            if isinstance(op, ast.Add):
                return a + b
            if isinstance(op, ast.Sub):
                return a - b
            if isinstance(op, ast.Mult):
                return a * b
            if isinstance(op, ast.Div):
                return a / b
            return a**b
        if isinstance(n, ast.UnaryOp):
            v = ev(n.operand)
            return -v if isinstance(n.op, ast.USub) else v
        if isinstance(n, ast.Call):
            return _FUNCS[n.func.id](*[ev(a) for a in n.args])
        name = _dotted(n)
        value = factors[name] if name in factors else get_path(data, name.split("."))
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(file, where, f"expected {name} to be a number in {expr.text!r}, got {value!r}")
        return value

    try:
        value = ev(expr.tree)
    except (ZeroDivisionError, OverflowError, ValueError, TypeError) as exc:
        raise UserError(file, where, f"cannot evaluate {expr.text!r}: {exc}") from None
    if isinstance(value, complex) or not math.isfinite(value):
        raise UserError(file, where, f"expected a finite number from {expr.text!r}, got {value!r}")
    return float(value)


# --------------------------------------------------------------------------- values


def _draws(spec: RandomValues, n, seed, name):
    """``n`` seeded draws; the stream depends only on the sweep seed and the parameter's name."""
    key = hashlib.sha256(f"smctl-sweep/{seed}/{name}".encode()).digest()
    rng = random.Random(int.from_bytes(key[:8], "little"))
    if spec.distribution == "uniform":
        return [spec.low + (spec.high - spec.low) * rng.random() for _ in range(n)]
    return [rng.normalvariate(spec.mean, spec.std) for _ in range(n)]


def _values(raw, sweep: SweepFile, seed, name, file, where):
    if isinstance(raw, list):
        if not raw:
            raise UserError(file, where, "expected a non-empty list of values")
        return list(raw)
    if isinstance(raw, dict):
        cls = RandomValues if "distribution" in raw else RangeValues
        try:
            spec = cls.model_validate(raw)
        except ValidationError as exc:
            errs = exc.errors()
            e = next((x for x in errs if x.get("type") == "extra_forbidden"), errs[0])
            sub = _loc(e["loc"])
            raise UserError(file, f"{where}.{sub}" if e["loc"] else where, _explain(e, cls)) from None
        if isinstance(spec, RangeValues):
            if spec.num == 1:
                return [spec.start]
            step = (spec.stop - spec.start) / (spec.num - 1)
            return [spec.stop if i == spec.num - 1 else spec.start + i * step for i in range(spec.num)]
        if spec.distribution == "uniform":
            if spec.low is None or spec.high is None or spec.mean is not None or spec.std is not None:
                raise UserError(file, where, "expected low and high (and no mean/std) for distribution: uniform")
            if not spec.low < spec.high:
                raise UserError(file, where, f"expected low < high, got low = {spec.low}, high = {spec.high}")
        else:
            if spec.mean is None or spec.std is None or spec.low is not None or spec.high is not None:
                raise UserError(file, where, "expected mean and std (and no low/high) for distribution: normal")
        if sweep.mode == "random":
            if spec.samples is not None and spec.samples != sweep.samples:
                raise UserError(file, f"{where}.samples",
                                f"expected the sweep's samples ({sweep.samples}) or nothing in mode random, got {spec.samples}")
            n = sweep.samples
        else:
            if spec.samples is None:
                raise UserError(file, f"{where}.samples", f"expected the number of draws (samples: N) in mode {sweep.mode}")
            n = spec.samples
        return _draws(spec, n, seed, name)
    return [raw]  # a single value
