"""Imports go down the stages of the data flow only; no import cycles; firmware_model imports nothing from smctl.

Every ``import`` and ``from ... import`` in the source (module level and inside functions alike) is
read from the AST. docs/architecture.md shows the same stages.
"""

import ast
import functools
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: stage of each package (lower first); a module may import its own stage and the ones below
LAYERS = [
    ("firmware_model", "smctl.errors", "smctl._signals", "smctl._progress", "smctl"),
    ("smctl.spec", "smctl.plants", "smctl.bus.bits", "smctl.shadow", "smctl.metrics", "smctl.runlog.contract",
     "smctl.runlog.schemas"),
    ("smctl.resolve", "smctl.bus", "smctl.runlog"),
    ("smctl.sim",),
    ("smctl.analysis",),
    ("smctl.experiment",),
    ("smctl.sweep",),
    ("smctl.cli", "smctl.__main__"),
]


def _modules():
    out = {}
    for top in ("smctl", "firmware_model"):
        for p in sorted((ROOT / top).rglob("*.py")):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = p
    return out


#: entries that name one module only (the package itself), not everything below it
EXACT = {"smctl"}


def _layer(module):
    best = None
    for i, names in enumerate(LAYERS):
        for name in names:
            if module == name or (name not in EXACT and module.startswith(name + ".")):
                if best is None or len(name) > len(best[1]):
                    best = (i, name)
    assert best is not None, f"{module} belongs to no stage of LAYERS"
    return best[0]


def _imports(path, module, known):
    """The project modules ``path`` imports (a ``from pkg import name`` of a submodule counts as that)."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")
                parent = parent[:len(parent) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in known:
            names = [node.value]  # a module named in a registry, imported with importlib
        else:
            continue
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    return found


@functools.lru_cache(maxsize=1)
def _graph():
    mods = _modules()
    return mods, {m: _imports(p, m, mods) for m, p in mods.items()}


def test_imports_go_down_the_stages():
    _mods, graph = _graph()
    bad = [f"{m} (stage {_layer(m)}) imports {d} (stage {_layer(d)})"
           for m, deps in graph.items() for d in deps if _layer(d) > _layer(m)]
    assert not bad, "\n".join(bad)


def test_firmware_model_imports_nothing_from_smctl():
    _mods, graph = _graph()
    bad = [f"{m} imports {d}" for m, deps in graph.items() if m.startswith("firmware_model")
           for d in deps if d.startswith("smctl")]
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    _mods, graph = _graph()
    # a package imports its own modules (__init__ re-exports): only cycles between distinct modules
    # that are not a package and its own submodule count
    state = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if d.startswith(m + ".") or m.startswith(d + "."):
                continue
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_every_module_belongs_to_a_stage():
    mods, _graph_ = _graph()
    for m in mods:
        _layer(m)


def test_the_walk_sees_the_imports():
    """The graph is not vacuous: known edges are found, registries' module names count, and an upward
    import would be caught."""
    _mods, graph = _graph()
    assert "smctl.plants.second_order" in graph["smctl.plants"]  # (importlib, by name)
    assert "smctl.sim.controllers.workspace" in graph["smctl.sim.controllers"]
    assert "smctl.sim.controllers.joint" in graph["smctl.sim.loop"] or "smctl.sim.controllers" in graph["smctl.sim.loop"]
    assert "smctl.runlog.contract" in graph["smctl.sim.controllers.joint"]
    assert _layer("smctl.cli.run") > _layer("smctl.sim.loop") > _layer("smctl.runlog.logger") > _layer("smctl.metrics.joint")
