"""typer's help screens without the two imports they never use here (about 0.1 s of CPU).

typer draws help and usage errors with ``typer.rich_utils``, which imports ``rich.markdown``
(markdown-it-py, pygments) and ``rich.traceback`` (pygments) at module level: about 0.1 s of CPU,
a third of `smctl --help`. smctl's help uses neither: its markup mode is rich, not markdown, and
pretty exceptions are off. :func:`import_rich_help` imports ``typer.rich_utils`` with stand-ins for
those two names, each importing the real one on first use; the stand-in modules are taken out of
``sys.modules`` at once, so a later ``import rich.markdown`` gets the real module. The help text is
the same byte for byte (tests/test_startup.py compares it with typer's own import).
"""

from __future__ import annotations

import importlib
import sys
import types

#: module -> the one name typer.rich_utils takes from it
_DEFERRED = {"rich.markdown": "Markdown", "rich.traceback": "Traceback"}


def _stand_in(module: str, name: str) -> type:
    """A class standing for ``module.name``: calling it or reading an attribute of it imports the
    real class and hands over to it (a class, so that ``Markdown | Text`` annotations still work)."""

    def real():
        return getattr(importlib.import_module(module), name)

    class OnFirstUse(type):
        def __call__(cls, *args, **kwargs):
            return real()(*args, **kwargs)

        def __getattr__(cls, attr):
            return getattr(real(), attr)

    return OnFirstUse(name, (), {"__module__": module, "__doc__": f"stand-in for {module}.{name}"})


def import_rich_help() -> None:
    """Import ``typer.rich_utils`` without ``rich.markdown`` and ``rich.traceback`` (see above)."""
    if "typer.rich_utils" in sys.modules:
        return
    stand_ins = {}
    for module, name in _DEFERRED.items():
        if module not in sys.modules:
            m = types.ModuleType(module)
            setattr(m, name, _stand_in(module, name))
            stand_ins[module] = m
    sys.modules.update(stand_ins)
    try:
        import typer.rich_utils  # noqa: F401
    finally:
        for module, m in stand_ins.items():
            if sys.modules.get(module) is m:
                del sys.modules[module]
