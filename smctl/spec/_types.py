"""Walking the specs' type annotations: the alternatives of an annotation and whether one is a section
(a pydantic model). Used by the sweep paths (:mod:`smctl.spec.sweep`), the reference
(:mod:`smctl.spec.schema`) and "did you mean" (:mod:`smctl.spec.experiment`)."""

from __future__ import annotations

import types
import typing

from pydantic import BaseModel


def members(ann, containers: bool = False) -> list:
    """The alternatives of an annotation: Annotated, Optional and Union unwrapped, None left out;
    ``containers``: also through the items of a list or tuple."""
    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return members(typing.get_args(ann)[0], containers)
    if origin is typing.Union or isinstance(ann, types.UnionType) or (containers and origin in (list, tuple)):
        return [m for a in typing.get_args(ann) if a is not type(None) and a is not Ellipsis
                for m in members(a, containers)]
    return [ann]


def is_model(a) -> bool:
    """Whether an annotation is a section (a pydantic model class)."""
    return isinstance(a, type) and issubclass(a, BaseModel)
