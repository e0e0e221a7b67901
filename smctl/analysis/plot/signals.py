"""The ``--signals`` figure of `smctl plot`: one panel per ``/topic.field`` against time."""

from __future__ import annotations

from typing import List

from smctl.analysis.plot._common import pyplot
from smctl.analysis.run import Run, available_signals, parse_signal, read_columns
from smctl.errors import UserError
from smctl.runlog.contract import is_workspace, unit_of


def _label(topic: str, fld: str, workspace: bool = False) -> str:
    u = unit_of(topic, fld, workspace)
    return f"{fld} ({u})" if u and u != "-" else fld


def figure(r: Run, names: List[str]):
    parsed = [parse_signal(s) for s in names]
    topics = r.log.topics()
    missing = []
    for topic, fld in parsed:
        first = r.first(topic) if topic in topics else None
        if first is None or not isinstance(first.get(fld), (int, float)):
            missing.append(f"{topic}.{fld}")
    if missing:
        existing = available_signals(r)
        raise UserError(r.path, "--signals", f"no such signal in the log: {', '.join(missing)}; "
                        f"signals that exist: {', '.join(existing) or '(none)'} (and the fields of the "
                        f"other topics, as /topic.field)")
    wanted = {}
    for topic, fld in parsed:
        flds = wanted.setdefault(topic, ["t"] if isinstance((r.first(topic) or {}).get("t"), (int, float)) else [])
        if fld not in flds:
            flds.append(fld)
    cols = read_columns(r.log, wanted)
    n = len(parsed)
    plt = pyplot()
    fig, axs = plt.subplots(n, 1, figsize=(12, max(3.0, 2.4 * n + 1.0)), dpi=110, sharex=True, squeeze=False)
    for ax, (topic, fld) in zip(axs[:, 0], parsed):
        c = cols[topic]
        t = c.time_s(r.t0_ns)
        flag = isinstance((c.first or {}).get(fld), bool)  # a flag: 0/1 steps
        ax.plot(t, c.col(fld), lw=1.3, label=f"{topic}.{fld}", drawstyle="steps-post" if flag else "default")
        if flag:
            ax.set_yticks([0, 1], ["false", "true"])
        ax.set_ylabel(_label(topic, fld, is_workspace(r.meta)))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axs[-1, 0].set_xlabel("experiment time t (s)")
    return fig
