"""Which figure `smctl plot` draws for a run (its layout), and the figure's title."""

from __future__ import annotations

from smctl.analysis.run import Run, load_run


def layout_of(run) -> str:
    """The default figure's layout for ``run`` (a :class:`Run`, run directory or ``run.mcap``):
    ``"fig4"`` for a work-space run (metadata ``law`` / ``firmware_law`` ``workspace``, or a
    ``workspace`` section in ``spec_resolved``), ``"fig3"`` for a joint-space arm run
    (``plant.kind: arm``, or more than one axis), ``"fig1"`` otherwise."""
    r = run if isinstance(run, Run) else load_run(run)
    spec = r.spec if isinstance(r.spec, dict) else {}
    if "workspace" in (r.meta.get("law"), r.meta.get("firmware_law")) or spec.get("workspace"):
        return "fig4"
    plant = spec.get("plant") if isinstance(spec.get("plant"), dict) else {}
    try:
        n_axes = int(r.meta.get("axes", "1"))
    except ValueError:
        n_axes = 1
    axes = spec.get("axes")
    if plant.get("kind") == "arm" or n_axes > 1 or (isinstance(axes, list) and len(axes) > 1):
        return "fig3"
    return "fig1"


def title(r: Run, layout: str = "fig1") -> str:
    law = r.meta.get("law") or (r.spec.get("controller") or {}).get("law") or "?"
    ctrl = r.meta.get("controller") or (r.spec.get("controller") or {}).get("runs_on") or "?"
    base = (r.spec.get("controller") or {}).get("base")
    axes = r.spec.get("axes") if isinstance(r.spec.get("axes"), list) else []
    if layout == "fig3" and axes:
        laws = sorted({str((a.get("controller") or {}).get("law")) for a in axes if isinstance(a, dict)})
        bases = sorted({str((a.get("controller") or {}).get("base")) for a in axes if isinstance(a, dict)
                        if (a.get("controller") or {}).get("law") == "eq42"})
        title = (f"{r.name}: {len(axes)}-joint arm, law {'/'.join(laws)} per joint on {ctrl}"
                 + (f", base: {'/'.join(bases)}" if bases else ""))
    elif layout == "fig4":
        ws = r.spec.get("workspace") if isinstance(r.spec.get("workspace"), dict) else {}
        modes = [str(d.get("mode")) for d in ws.get("directions") or [] if isinstance(d, dict)]
        if not modes and r.meta.get("directions"):
            modes = str(r.meta["directions"]).split(",")
        title = (f"{r.name}: work-space law on {ctrl}"
                 + (f" (x: {modes[0]}, y: {modes[1]})" if len(modes) == 2 else ""))
        base = (ws.get("controller") or {}).get("base") if isinstance(ws.get("controller"), dict) else None
        title += f", base: {base}" if base else ""
    else:
        title = f"{r.name}: law {law} on {ctrl}" + (f", base: {base}" if base and law == "eq42" else "")
    if r.log.truncated:
        title += "  [log cut short: partial data]"
    return title
