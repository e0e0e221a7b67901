"""Draws docs/architecture.png, the parts of smctl and the data flow: ``python docs/architecture_diagram.py``."""

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = pathlib.Path(__file__).with_name("architecture.png")

STAGE = "#eef3fb"
PART = "#ffffff"
DATA = "#fff4dc"
EDGE = "#41608f"


def box(ax, x, y, w, h, title, body="", color=PART, size=9, bold=True):
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08", fc=color, ec=EDGE, lw=1.1))
    ax.text(x + w / 2, y + h - 0.17, title, ha="center", va="top", fontsize=size,
            fontweight="bold" if bold else "normal", family="DejaVu Sans")
    if body:
        ax.text(x + w / 2, y + h - 0.45, body, ha="center", va="top", fontsize=size - 1.5, family="DejaVu Sans",
                linespacing=1.25, color="#222222")


def arrow(ax, a, b, text="", rad=0.0, color="#333333", where="right"):
    ax.add_patch(FancyArrowPatch(a, b, arrowstyle="-|>", mutation_scale=12, lw=1.2, color=color,
                                 connectionstyle=f"arc3,rad={rad}"))
    if text:
        mx, my = (a[0] + b[0]) / 2, (a[1] + b[1]) / 2
        if where == "above":
            ax.text(mx, my + 0.07, text, fontsize=7.5, color="#444444", ha="center", va="bottom")
        elif where == "below":
            ax.text(mx, my - 0.07, text, fontsize=7.5, color="#444444", ha="center", va="top")
        else:
            ax.text(mx + 0.08, my, text, fontsize=7.5, color="#444444", va="center")


def main():
    fig, ax = plt.subplots(figsize=(13, 11.2))
    ax.set_xlim(0, 13)
    ax.set_ylim(0, 11.2)
    ax.axis("off")
    ax.text(6.5, 11.05, "smctl: parts and data flow (imports go down the stages only; tests/test_layers.py)",
            ha="center", va="top", fontsize=12, fontweight="bold")

    # inputs
    box(ax, 0.3, 9.65, 2.6, 0.9, "experiments/*.yaml", "the experiment spec", DATA)
    # spec
    box(ax, 3.6, 9.65, 3.0, 0.9, "smctl.spec", "pydantic models, SI units;\nunknown keys are errors -> Spec")
    # resolve
    box(ax, 7.3, 9.45, 5.4, 1.3, "smctl.resolve", "timing grid (integer ns), CAN traffic and cycle fit;\n"
        "per controller kind: joint / workspace, with\nfirmware_model.params (parameter compiler) -> Resolved")
    arrow(ax, (2.9, 10.1), (3.6, 10.1))
    arrow(ax, (6.6, 10.1), (7.3, 10.1))
    ax.text(6.95, 9.45, "bad input: UserError,\nexit 2, nothing written", fontsize=7.5, color="#a03030", ha="center", va="top")

    # sim
    ax.add_patch(FancyBboxPatch((0.3, 4.75), 12.4, 4.3, boxstyle="round,pad=0.02,rounding_size=0.1", fc=STAGE,
                                ec=EDGE, lw=1.4))
    ax.text(0.5, 8.95, "smctl.sim.loop.run: one tick loop for every run", fontsize=10, fontweight="bold", va="top")
    ax.text(0.5, 8.65, "each tick: bus events and host cycle (event pump), the controller's tick, plant.advance; "
            "sim.fastpath: the same loop for one joint, chosen automatically, tested byte-equal",
            fontsize=8, va="top")
    box(ax, 0.6, 5.05, 2.9, 3.2, "plant (smctl.plants)", "by plant.kind:\nsecond_order (eq. 21)\narm (n links, walls,\n"
        "mass changes)\n\nq, qd, cur; advance(t, dt, u)\nwith the command held (ZOH)")
    box(ax, 4.2, 5.05, 4.2, 3.2, "controller kind (sim.controllers)", "joint: a drive per joint\n"
        "workspace: one node for the tip (eq. 48)\n\nfirmware nodes (firmware_model, integer\n"
        "only) behind a HAL (sim.hal: quantised\nencoder, ADC, force sensor), made by a\n"
        "backend (sim.firmware: python, ...);\nfloat shadow (smctl.shadow) on the same\nsamples; host (sim.host); record")
    box(ax, 9.1, 6.7, 3.3, 1.55, "timed CAN bus (smctl.bus)", "python-can buses (virtual);\narbitration, exact bit times;\n"
        "DBC (cantools)")
    box(ax, 9.1, 5.05, 3.3, 1.4, "metrics (smctl.metrics)", "online, chunk by chunk;\none registry of names;\n"
        "one assertion evaluator")
    arrow(ax, (4.2, 6.9), (3.5, 6.9), "u", where="above")
    arrow(ax, (3.5, 6.2), (4.2, 6.2), "q, qd, i", where="above")
    arrow(ax, (8.4, 7.6), (9.1, 7.6), "frames", where="above")
    arrow(ax, (9.1, 7.1), (8.4, 7.1))
    arrow(ax, (8.4, 5.6), (9.1, 5.6), "record", where="above")
    arrow(ax, (10.0, 9.45), (10.0, 8.98), "Resolved")

    # runlog
    box(ax, 1.0, 3.05, 7.1, 1.35, "smctl.runlog", "contract.py: topics, keys, units, LSBs, metadata (defined once);\n"
        "frames.py (CAN topics), logger.py (McapLogger), writer_process.py\n"
        "(the log encoded by a second process), mcap/ (writer, reader)")
    box(ax, 8.6, 3.05, 4.1, 1.35, "results/<spec>/<UTC time>/", "run.mcap (crash-tolerant)\nsummary.json, plot.png",
        DATA)
    arrow(ax, (4.1, 4.75), (4.1, 4.4), "frames, axis messages")
    arrow(ax, (8.1, 3.7), (8.6, 3.7))
    arrow(ax, (10.7, 4.75), (10.7, 4.4), "metrics")

    # experiment, analysis, sweep, cli
    box(ax, 0.3, 1.55, 3.9, 1.1, "smctl.experiment", "prepare (spec + resolve), execute:\nrun dir, summary, assertions")
    box(ax, 4.6, 1.55, 4.3, 1.1, "smctl.analysis", "run.py (reader), compare (fixed vs float,\nrun vs run), "
        "can_traffic, plot/")
    box(ax, 9.3, 1.55, 3.4, 1.1, "smctl.sweep", "each point through smctl.experiment,\non a process pool or dask; sweep.csv")
    arrow(ax, (10.0, 3.05), (7.4, 2.65), "reads run.mcap", rad=0.1)
    arrow(ax, (0.6, 2.65), (0.6, 4.75), color="#7a7a7a")
    ax.text(0.68, 3.7, "runs", fontsize=7.5, color="#444444", va="center", rotation=90)
    box(ax, 0.3, 0.15, 12.4, 1.0, "smctl.cli (typer): parse, call, render, exit code", "run, validate, can list|dump|stats|export, "
        "compare, plot, sweep; one user_errors() handler: UserError -> 'error: file: field: expected ...', exit 2",
        size=9)
    for x in (2.2, 6.7, 11.0):
        arrow(ax, (x, 1.15), (x, 1.55), color="#7a7a7a")
    fig.savefig(OUT, dpi=110, bbox_inches="tight")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
