"""Per-signal tolerances of ``smctl compare RUN_A RUN_B --tolerances FILE``, as a data inspector keeps them.

FILE is YAML: a mapping from a signal pattern to that signal's tolerances, in the order they apply::

    # signal pattern: {abs: in the signal's unit, rel: fraction of |A|, time: s}
    "axis*/plant.position": {abs: 1.0e-6}
    "*/fixed.iref": {abs: 1.0e-3, rel: 0.01, time: 0.002}
    "*_raw": {abs: 2}
    "*": {abs: 1.0e-9}

A pattern is shell-style (:mod:`fnmatch`: ``*`` matches any text, ``/`` and ``.`` included) on the
signal's name ``/topic.field`` (``/axis0/plant.position``); a leading ``/`` is optional on either side.
The first pattern that matches a signal gives all three of its tolerances; a key left out is 0. A
signal no pattern matches takes ``--abs-tol``, ``--rel-tol``, ``--time-tol`` (default 0). Numbers may be
written as YAML reads them or as text (``1e-6``, which YAML 1.1 reads as a string).

Bad input is a :class:`~smctl.errors.UserError` naming the file and the field
(``error: tol.yaml: *.iref.abs: expected a number >= 0 ...``).
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass
from typing import List, Optional, Sequence

from smctl.errors import UserError

__all__ = ["KEYS", "Tolerance", "load_tolerances", "parse_tolerances", "tolerance_for", "DEFAULT"]

#: the keys of one entry -> what they are
KEYS = {"abs": "absolute tolerance, in the signal's unit", "rel": "relative tolerance, fraction of |A|",
        "time": "time tolerance, s"}

#: the ``rule`` of a signal no pattern matched
DEFAULT = "default"


@dataclass(frozen=True)
class Tolerance:
    """The tolerances applied to a signal, and where they come from: a rule of the file (its pattern and
    position) or the command line's default."""

    abs: float = 0.0
    rel: float = 0.0
    time: float = 0.0
    rule: str = DEFAULT  # the pattern that matched, or "default" (the command line's)
    index: Optional[int] = None  # the pattern's position in the file (0 first), None for the default

    @property
    def pattern(self) -> str:
        return self.rule

    def matches(self, name: str) -> bool:
        """Whether this rule of the file applies to signal ``name`` (the default is no rule)."""
        from smctl.analysis.run import match_signal

        return self.index is not None and match_signal(self.rule, name)


def _number(file, where: str, v) -> float:
    try:
        if isinstance(v, bool):
            raise TypeError
        x = float(v.strip() if isinstance(v, str) else v)  # (YAML 1.1 reads 1e-6 as text)
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x) or x < 0:
        raise UserError(file, where, f"expected a number >= 0 ({KEYS[where.rpartition('.')[2]]}), got {v!r}")
    return x


def parse_tolerances(doc, file="tolerances") -> List[Tolerance]:
    """The rules of a loaded YAML document (see the module docstring); :class:`UserError` otherwise."""
    if doc is None:
        raise UserError(file, None, "expected a mapping of signal pattern -> {abs, rel, time}; the file is empty")
    if not isinstance(doc, dict):
        raise UserError(file, None, f"expected a mapping of signal pattern -> {{abs, rel, time}}, got "
                                    f"{type(doc).__name__}")
    rules = []
    for i, (pattern, entry) in enumerate(doc.items()):
        if not isinstance(pattern, str) or not pattern.strip():
            raise UserError(file, str(pattern), "expected a signal pattern (text such as '/axis0/plant.position' "
                                                "or '*.iref') as the key")
        if not isinstance(entry, dict):
            raise UserError(file, pattern, f"expected a mapping with any of {', '.join(KEYS)} "
                                           f"({'; '.join(f'{k}: {v}' for k, v in KEYS.items())}), got {entry!r}")
        values = {}
        for key, v in entry.items():
            if key not in KEYS:
                raise UserError(file, f"{pattern}.{key}", f"expected one of {', '.join(KEYS)} "
                                                          f"({'; '.join(f'{k}: {v}' for k, v in KEYS.items())})")
            values[key] = _number(file, f"{pattern}.{key}", v)
        rules.append(Tolerance(values.get("abs", 0.0), values.get("rel", 0.0), values.get("time", 0.0),
                               pattern.strip(), i))
    return rules


class _Duplicate(Exception):
    pass


def _loader():
    import yaml

    class Loader(yaml.SafeLoader):
        """SafeLoader that refuses a key given twice in one mapping (PyYAML keeps the last silently)."""

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _value in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    if key in seen:
                        raise _Duplicate(key)
                    seen.add(key)
                except TypeError:  # an unhashable key: SafeLoader's own error follows
                    pass
            return super().construct_mapping(node, deep)

    return Loader


def load_tolerances(path) -> List[Tolerance]:
    """The rules of a tolerance file; :class:`UserError` naming the file for anything that is not one."""
    import yaml

    p = pathlib.Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(p, None, "expected a YAML file of tolerances; there is no such file") from None
    except IsADirectoryError:
        raise UserError(p, None, "expected a YAML file of tolerances; this is a directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(p, None, f"expected a readable UTF-8 YAML file of tolerances: {exc}") from None
    try:
        doc = yaml.load(text, Loader=_loader())
    except _Duplicate as exc:
        raise UserError(p, str(exc), "expected each pattern once (the first that matches applies); "
                                     "it is there twice") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        raise UserError(p, where, f"expected YAML: {getattr(exc, 'problem', None) or exc}") from None
    return parse_tolerances(doc, p)


def tolerance_for(name: str, rules: Sequence[Tolerance], default: Tolerance) -> Tolerance:
    """The tolerances of signal ``name`` (``/topic.field``): the first rule that matches, else ``default``."""
    return next((rule for rule in rules if rule.matches(name)), default)
