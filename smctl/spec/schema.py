"""The specs' JSON Schemas and their reference, generated from the pydantic models.

``python -m smctl.spec.schema`` writes, in a checkout:

* ``experiments/spec.schema.json``: the experiment spec (:class:`smctl.spec.experiment.Spec`);
* ``experiments/sweep.schema.json``: the sweep file (:class:`smctl.spec.sweep.SweepFile`);
* ``docs/spec-reference.md``: every section and key of both, with type, bounds, default and
  description.

The schemas lie beside the shipped specs, which name them on their first line
(``# yaml-language-server: $schema=spec.schema.json``) so that an editor completes and checks them,
and they are installed with them (package data of ``smctl.experiments``); `smctl schema` prints them.
tests/test_specs_cli.py fails, naming this command, when a file differs from what it writes.
"""

from __future__ import annotations

import json
import pathlib
import sys
import typing
from typing import Dict, List, Tuple

from pydantic import BaseModel

from smctl.spec._types import is_model, members
from smctl.spec.experiment import Spec
from smctl.spec.sweep import SweepFile

DRAFT = "https://json-schema.org/draft/2020-12/schema"  # the dialect pydantic writes ($defs, prefixItems)
COMMAND = "python -m smctl.spec.schema"
MODELS = {"experiment": Spec, "sweep": SweepFile}
TITLES = {"experiment": "smctl experiment spec (smctl run, smctl validate)",
          "sweep": "smctl sweep spec (smctl sweep, smctl validate)"}
FILES = {"experiment": "experiments/spec.schema.json", "sweep": "experiments/sweep.schema.json"}
REFERENCE = "docs/spec-reference.md"


def json_schema(kind: str = "experiment") -> dict:
    """The JSON Schema (draft 2020-12) of a spec of ``kind`` ("experiment" or "sweep")."""
    doc = MODELS[kind].model_json_schema()
    doc.pop("title", None)
    return {"$schema": DRAFT, "title": TITLES[kind],
            "description": f"Generated from the pydantic models by `{COMMAND}`; unknown keys are errors.", **doc}


def schema_text(kind: str = "experiment") -> str:
    """:func:`json_schema` as the schema file holds it (and `smctl schema` prints it)."""
    return json.dumps(json_schema(kind), indent=2, ensure_ascii=False) + "\n"


# --------------------------------------------------------------------------- the reference


def _children(ann) -> List[Tuple[str, type]]:
    """(path suffix, model) of the sections an annotation leads to: a model, a list or tuple of them."""
    out = []
    for m in members(ann):
        if is_model(m):
            out.append(("", m))
        elif typing.get_origin(m) in (list, tuple):
            for a in typing.get_args(m):
                out += [("[]" + suffix, sub) for suffix, sub in _children(a) if ("[]" + suffix, sub) not in out]
    return out


def _type(ann) -> str:
    names = []
    nullable = type(None) in typing.get_args(ann) or ann is type(None)
    for m in members(ann):
        origin, args = typing.get_origin(m), typing.get_args(m)
        if is_model(m):
            names.append(f"section {m.__name__}")
        elif origin is typing.Literal:
            names.append("one of " + ", ".join(f"`{json.dumps(a)}`" for a in args))
        elif origin is list:
            names.append(f"list of {_type(args[0]) if args else 'any'}")
        elif origin is tuple:
            names.append("[" + ", ".join(_type(a) for a in args) + "]")
        elif origin is dict:
            names.append(f"mapping of {_type(args[0])} to {_type(args[1])}" if args else "mapping")
        else:
            names.append({float: "number", int: "integer", bool: "true or false", str: "text",
                          typing.Any: "any"}.get(m, getattr(m, "__name__", str(m))))
    text = " or ".join(dict.fromkeys(names)).replace(" or section ", " or ")
    return f"{text} or null" if nullable else text


def _bounds(field) -> str:
    out = []
    for c in field.metadata:
        for attr, sign in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(c, attr, None)
            if v is not None:
                out.append(f"{sign} {v:g}")
        lo, hi = getattr(c, "min_length", None), getattr(c, "max_length", None)
        if lo is not None:
            out.append(f"at least {lo}")
        if hi is not None:
            out.append(f"at most {hi}")
    return ", ".join(out)


def _default(field) -> str:
    if field.is_required():
        return "**required**"
    try:
        value = field.get_default(call_default_factory=True)
    except TypeError:  # (a factory that wants the validated data)
        return "computed"
    if isinstance(value, BaseModel):
        return "its section's defaults"
    if value is None:
        return "not set"
    return f"`{json.dumps(list(value) if isinstance(value, tuple) else value)}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _sections(root) -> List[Tuple[type, List[str]]]:
    """Every model under ``root`` with the spec paths where it is used, depth first from the top."""
    where: Dict[type, List[str]] = {}

    def walk(model, path):
        seen = model in where
        where.setdefault(model, [])
        if path not in where[model]:
            where[model].append(path)
        if seen:
            return
        for name, f in model.model_fields.items():
            for suffix, sub in _children(f.annotation):
                walk(sub, f"{path}.{name}{suffix}" if path else f"{name}{suffix}")

    walk(root, "")
    return list(where.items())


def _section(model, paths, kind) -> str:
    title = " and ".join(f"`{p}`" for p in paths) if paths != [""] else "the top level"
    kinds = model.model_fields.get("kind")
    extra = ""  # the member of a union picked by its kind (plant: second_order or arm)
    if kinds is not None and typing.get_origin(kinds.annotation) is typing.Literal \
            and len(typing.get_args(kinds.annotation)) == 1:
        extra = f" with kind `{typing.get_args(kinds.annotation)[0]}`"
    lines = [f"### {title}{extra} ({model.__name__})", ""]
    lines += ["| key | type | bounds | default | description |", "|---|---|---|---|---|"]
    for name, f in model.model_fields.items():
        lines.append(f"| `{name}` | {_cell(_type(f.annotation))} | {_cell(_bounds(f))} | {_cell(_default(f))} | "
                     f"{_cell(f.description or '')} |")
    return "\n".join(lines) + "\n"


def reference_markdown() -> str:
    """docs/spec-reference.md: every section and key of the experiment spec and of the sweep file."""
    parts = [f"""# Spec reference

<!-- Generated from the pydantic models by `{COMMAND}`: do not edit (tests/test_specs_cli.py checks it). -->

Every key of an experiment spec (`smctl run`, `smctl validate`; the models in
`smctl/spec/experiment.py`) and of a sweep file (`smctl sweep`; `smctl/spec/sweep.py`), section by
section. A description starts with the key's SI unit where it has one. Unknown keys are errors
(with the nearest key offered: "did you mean ...?"), and so are NaN and infinities.

The same models give the JSON Schemas `{FILES['experiment']}` and `{FILES['sweep']}` (`smctl
schema`, `smctl schema --sweep`), which every shipped spec names on its first line for editors with
a YAML language server (`# yaml-language-server: $schema=spec.schema.json`): they complete the keys,
show these descriptions and mark unknown keys and values out of bounds. `smctl init` writes a copy
of a shipped spec whose first line names the installed schema. Checks that involve several keys
(a stable pole, the bus timing, the Q formats) are `smctl validate`'s.

A one-axis spec gives its law under `controller` (and `reference`, `assertions` at the top level);
an arm gives one entry per joint under `axes`, or a `workspace` section for the work-space
controller. `[]` in a path is a list (or pair) of entries.
"""]
    for kind, heading in (("experiment", "## Experiment spec"), ("sweep", "## Sweep file")):
        parts.append(f"{heading}\n")
        for model, paths in _sections(MODELS[kind]):
            parts.append(_section(model, paths, kind))
    return "\n".join(parts)


def generated_files() -> Dict[str, str]:
    """Path in the repository -> the text ``python -m smctl.spec.schema`` writes there."""
    return {FILES["experiment"]: schema_text("experiment"), FILES["sweep"]: schema_text("sweep"),
            REFERENCE: reference_markdown()}


def main(argv=None) -> int:
    """Write the generated files into the checkout this module is in (or the folder given)."""
    argv = sys.argv[1:] if argv is None else argv
    root = pathlib.Path(argv[0]) if argv else pathlib.Path(__file__).resolve().parents[2]
    for rel, text in generated_files().items():
        path = root / rel
        old = path.read_text() if path.exists() else None
        if old != text:
            path.write_text(text)
            print(f"wrote {path}")
        else:
            print(f"{path} is current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
