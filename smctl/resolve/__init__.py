"""Resolution: a validated spec checked further and turned into everything a run needs.

Every check here runs before any output exists; a problem is a :class:`~smctl.errors.UserError`
naming the file and the field. The common part (the timing grid in whole nanoseconds, the CAN
traffic and its fit on the bus) is :mod:`smctl.resolve.timing`; each controller kind resolves its
own nodes (laws, nominal models, integer registers from ``firmware_model.params``):
:mod:`smctl.resolve.joint`, :mod:`smctl.resolve.workspace`. The result is a
:class:`~smctl.resolve.resolved.Resolved`.
"""

from __future__ import annotations

import importlib

from smctl.resolve.resolved import AxisResolved, Resolved  # noqa: F401  (the result types)
from smctl.spec.experiment import Spec, controller_kind

#: controller kind -> (module, its resolve function)
KINDS = {"joint": ("smctl.resolve.joint", "resolve_joint"),
         "workspace": ("smctl.resolve.workspace", "resolve_workspace")}


def resolve(spec: Spec, file, runs_on: str | None = None) -> Resolved:
    """Check a validated spec further and compute everything a run needs (``runs_on`` overrides the
    spec's choice of the law that drives the plant)."""
    module, name = KINDS[controller_kind(spec)]
    return getattr(importlib.import_module(module), name)(spec, file, runs_on)
