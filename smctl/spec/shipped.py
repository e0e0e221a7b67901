"""The experiments that come with smctl, and copies of them to edit.

They are the repository's top-level ``experiments/`` folder, installed as the package data of
``smctl.experiments`` (``smctl/experiments`` is a symbolic link to that folder, a namespace package
that pyproject.toml's package discovery finds and whose ``*.yaml`` and ``*.schema.json`` it ships),
so that a ``pip install`` has them as a checkout does: :func:`folder` finds them either way
(tests/test_packaging.py builds and installs a wheel). Beside the specs lie their JSON
Schemas (``spec.schema.json``, ``sweep.schema.json``, written by :mod:`smctl.spec.schema`), which
every spec names on its first line for editors (``# yaml-language-server: $schema=...``).

:func:`shipped` lists them (name, experiment or sweep, description); :func:`init` writes a copy,
never over an existing file.
"""

from __future__ import annotations

import difflib
import importlib.util
import pathlib
from dataclasses import dataclass, field
from typing import List

import yaml

from smctl.errors import UserError

PACKAGE = "smctl.experiments"
DEFAULT = "fig1c_eq42"  # what `smctl init` copies unless told otherwise
SCHEMA_FILES = {"experiment": "spec.schema.json", "sweep": "sweep.schema.json"}
SCHEMA_LINE = "# yaml-language-server: $schema="  # the first line of every spec, for editors


def folder() -> pathlib.Path:
    """The folder of the shipped experiments: the installed package data of ``smctl.experiments``, or
    in a source checkout that has no install mapping it, the repository's ``experiments/``."""
    spec = importlib.util.find_spec(PACKAGE)
    for where in (spec.submodule_search_locations or []) if spec is not None else []:
        p = pathlib.Path(where)
        if (p / SCHEMA_FILES["experiment"]).is_file():
            return p.resolve()  # (in a checkout: experiments/, not the link to it)
    return pathlib.Path(__file__).resolve().parents[2] / "experiments"


def is_sweep_data(data) -> bool:
    """A sweep spec: a mapping with ``base:`` and no ``duration:`` (else an experiment spec)."""
    return isinstance(data, dict) and "base" in data and "duration" not in data


@dataclass(frozen=True)
class Shipped:
    name: str  # the file's stem: fig1c_eq42
    kind: str  # "experiment" or "sweep"
    description: str
    path: pathlib.Path
    base: str = ""  # a sweep's base experiment (a file name beside it)


def names() -> List[str]:
    """The names of the shipped specs (their files' stems), without reading them (shell completion)."""
    return [p.stem for p in sorted(folder().glob("*.yaml"))]


def _read(p: pathlib.Path) -> Shipped:
    data = yaml.safe_load(p.read_text()) or {}
    kind = "sweep" if is_sweep_data(data) else "experiment"
    return Shipped(p.stem, kind, str(data.get("description", "")), p,
                   str(data.get("base", "")) if kind == "sweep" else "")


def shipped() -> List[Shipped]:
    """Every shipped spec, by name."""
    return [_read(p) for p in sorted(folder().glob("*.yaml"))]


def find(name: str, option: str = "--from") -> Shipped:
    """The shipped spec called ``name`` (with or without ``.yaml``); UserError naming ``option`` otherwise."""
    known = names()
    key = name[:-5] if name.endswith(".yaml") else name
    if key in known:
        return _read(folder() / f"{key}.yaml")
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise UserError(None, option, f"expected the name of a shipped spec ({', '.join(known)}), got {name!r}{hint}")


def schema_path(kind: str) -> pathlib.Path:
    """The JSON Schema of a spec of ``kind`` ("experiment" or "sweep") where smctl is installed."""
    return folder() / SCHEMA_FILES[kind]


def with_schema_line(text: str, kind: str) -> str:
    """``text`` with its first line naming the installed schema of ``kind`` by its absolute path (the
    shipped files name the one beside them, which a copy elsewhere does not have)."""
    line = f"{SCHEMA_LINE}{schema_path(kind).resolve()}\n"
    if text.startswith(SCHEMA_LINE):
        return line + text.split("\n", 1)[1] if "\n" in text else line
    return line + text


@dataclass
class Copied:
    """What :func:`init` did: the files it wrote, and files it needed but found there (left as they are)."""

    source: Shipped
    written: List[pathlib.Path] = field(default_factory=list)
    kept: List[pathlib.Path] = field(default_factory=list)


def _target(name: str) -> pathlib.Path:
    p = pathlib.Path(name)
    if p.suffix not in (".yaml", ".yml"):
        p = p.with_name(p.name + ".yaml")
    return p


def _exists(path: pathlib.Path) -> UserError:
    return UserError(path, None, "expected a new file name: this file exists and smctl init never overwrites a file")


def _write_new(path: pathlib.Path, text: str) -> None:
    """Write a new file; UserError if it exists (never overwritten, even by a race: mode "x")."""
    try:
        with open(path, "x") as f:
            f.write(text)
    except FileExistsError:
        raise _exists(path) from None


def init(name: str, source: str = DEFAULT) -> Copied:
    """Copy the shipped spec ``source`` to ``name`` (``.yaml`` added unless it has a YAML suffix), its
    first line naming the installed schema. A sweep's base experiment is copied beside it too unless a
    file of that name is there already (then the sweep uses that one). Nothing is overwritten; a
    UserError (nothing written) for an existing ``name``, a missing folder or an unknown ``source``."""
    src = find(source)
    target = _target(name)
    if not target.parent.is_dir():
        raise UserError(target, None, f"expected an existing folder to write into: {target.parent} is not one")
    if target.exists() or target.is_symlink():
        raise _exists(target)
    base_src = base_target = None
    if src.kind == "sweep":
        base_src = find(pathlib.Path(src.base).stem, "base")
        base_target = target.parent / pathlib.Path(src.base).name
    done = Copied(src)
    _write_new(target, with_schema_line(src.path.read_text(), src.kind))
    done.written.append(target)
    if base_target is not None:
        if base_target.exists():
            done.kept.append(base_target)
        else:
            _write_new(base_target, with_schema_line(base_src.path.read_text(), base_src.kind))
            done.written.append(base_target)
    return done
