"""Controller kinds: what runs on the firmware side of a run and how it is observed.

One module per kind, each with a class implementing :class:`smctl.sim.controllers.base.Controller`.
The kind of a spec is :func:`smctl.spec.experiment.controller_kind` (``workspace`` when the spec has a
``workspace`` section, else ``joint``). Adding a kind: its spec section, its resolution
(:mod:`smctl.resolve`), its metrics (:mod:`smctl.metrics`) and a module here, each registered by
the kind's name (docs/architecture.md walks through it).
"""

from __future__ import annotations

import importlib

#: controller kind -> (module, class)
KINDS = {
    "joint": ("smctl.sim.controllers.joint", "JointController"),
    "workspace": ("smctl.sim.controllers.workspace", "WorkspaceController"),
}


def controller_class(kind):
    module, name = KINDS[kind]
    return getattr(importlib.import_module(module), name)


def build(res, io, plant, firmware):
    """The controller of a resolved spec, on the run's bus and log."""
    from smctl.spec.experiment import controller_kind

    return controller_class(controller_kind(res.spec))(res, io, plant, firmware)
