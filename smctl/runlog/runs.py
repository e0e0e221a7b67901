"""Run directories: finding them, the newest one (``latest``), and what their summary.json says.

A run directory holds ``run.mcap`` (and ``summary.json`` once the run has finished):
``results/<spec>/<UTC time>/`` by default (:func:`smctl.experiment.new_run_dir`), a sweep's points
one level further down (``results/<sweep>/<UTC time>/point_NNN/``), or any ``--out``.

``latest`` stands for the newest run wherever a RUN is taken (:func:`resolve_run`, applied by
:func:`smctl.runlog.mcap.reader.open_run`, so by every command that reads a run): ``latest`` alone is
the newest under ``results/`` (of the current directory, where `smctl run` puts them),
``DIR/latest`` the newest under ``DIR`` (``results/fig1c_eq42/latest``). An existing path named
``latest`` is taken as it is. A run's time is the UTC time its directory is named after (when it
started), else the time its ``run.mcap`` was last written; "newest" is by that time.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import pathlib
import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from smctl.errors import UserError
from smctl.runlog.contract import RUN_FILE_NAME, SUMMARY_FILE_NAME
from smctl.runlog.mcap.errors import RunLogError

RESULTS = pathlib.Path("results")
LATEST = "latest"
SWEEP_FILE = "sweep.yaml"  # what a sweep's directory holds (smctl.sweep.run), beside its point_NNN/ runs
MAX_DEPTH = 3  # results/<spec>/<time>/, and a sweep's results/<sweep>/<time>/point_NNN/
_STAMP = re.compile(r"^(\d{8}T\d{6}\.\d{6})Z(?:-\d+)?$")  # new_run_dir's names (a clash gets -1, -2 ...)

#: the few metrics `smctl runs` shows per controller kind (names of smctl.metrics' registry)
HEADLINE = {"joint": ("late_error_max", "control_hf_rms", "fixed_float_max_lsb"),
            "workspace": ("force_error_settled", "control_tv_per_s", "fixed_float_max_lsb")}


def is_run_dir(path) -> bool:
    """A directory holding a run's log (``run.mcap``)."""
    return (pathlib.Path(path) / RUN_FILE_NAME).is_file()


def check_out(out, option: str = "--out") -> None:
    """A ``--out`` that a new run (or sweep) may go to: a new directory, an empty one, or a directory of
    runs (the run gets a fresh subdirectory there). A file, an existing run (its ``run.mcap``) or a
    sweep's directory (its ``sweep.yaml``) is a UserError naming ``option``, before anything is written:
    a new run nested inside an earlier one would hide in it."""
    if out is None:
        return
    p = pathlib.Path(out)
    if p.name == LATEST:
        raise UserError(None, option, f"expected a directory not named latest, got {p}: `latest` names the newest "
                                      f"run wherever a RUN is taken, and a directory of that name would hide it")
    if p.exists() and not p.is_dir():
        raise UserError(None, option, f"expected a directory (new, empty, or holding runs), got {p}: it is a file")
    for name, what in ((RUN_FILE_NAME, "a run"), (SWEEP_FILE, "a sweep")):
        if (p / name).is_file():
            raise UserError(None, option, f"expected a new directory or a directory of runs, got {p}: it is {what} "
                                          f"(it holds {name}), and a new run is never written inside another; "
                                          f"give a new directory, or its parent {p.parent} to put the run beside it")


def run_dirs(base=RESULTS) -> List[pathlib.Path]:
    """The run directories under ``base`` (``base`` itself included), down to :data:`MAX_DEPTH` levels."""
    base = pathlib.Path(base)
    found = []

    def walk(d, depth):
        if is_run_dir(d):
            found.append(d)
            return
        if depth == MAX_DEPTH:
            return
        try:
            subs = sorted(p for p in d.iterdir() if p.is_dir())
        except OSError:
            return
        for p in subs:
            walk(p, depth + 1)

    if base.is_dir():
        walk(base, 0)
    return found


def started(run_dir) -> _dt.datetime:
    """When a run started: the UTC time in its directory's name, else when its log was last written."""
    p = pathlib.Path(run_dir)
    m = _STAMP.match(p.name)
    if m:
        return _dt.datetime.strptime(m.group(1), "%Y%m%dT%H%M%S.%f").replace(tzinfo=_dt.timezone.utc)
    return _dt.datetime.fromtimestamp(os.stat(p / RUN_FILE_NAME).st_mtime, _dt.timezone.utc)


def _newest_first(dirs) -> List[pathlib.Path]:
    return sorted(dirs, key=lambda d: (started(d), str(d)), reverse=True)


def resolve_run(arg) -> pathlib.Path:
    """RUN as given, or for ``latest`` / ``DIR/latest`` (a path that does not exist) the newest run
    directory under ``results/`` / ``DIR``; :class:`RunLogError` if there is none."""
    p = pathlib.Path(arg)
    if p.name != LATEST or p.exists():
        return p
    base = RESULTS if p.parent == pathlib.Path(".") else p.parent
    dirs = run_dirs(base)
    if not dirs:
        raise RunLogError(f"{arg}: expected a run directory (one holding {RUN_FILE_NAME}) under {base}/ to take "
                          f"the newest of; there is none")
    return _newest_first(dirs)[0]


@dataclass
class RunEntry:
    """One run as `smctl runs` lists it (from its directory and summary.json)."""

    dir: pathlib.Path
    spec: str
    started: _dt.datetime
    status: str  # ok, assertion failed, failed, interrupted, no summary (killed, or still running), unreadable summary
    controller: Optional[str] = None  # which law drove the plant: fixed or float
    law: Optional[str] = None
    kind: str = "joint"  # the controller kind (workspace for a work-space run)
    assertions: Optional[Tuple[int, int]] = None  # (held, checked)
    metrics: Dict[str, object] = field(default_factory=dict)  # the kind's HEADLINE metrics (the worst axis's)
    metrics_axis: Dict[str, str] = field(default_factory=dict)  # of a run of several axes: whose each one is

    def to_dict(self) -> dict:
        return {"dir": str(self.dir), "spec": self.spec, "time": self.started.strftime("%Y-%m-%dT%H:%M:%S.%fZ"),
                "status": self.status, "controller": self.controller, "law": self.law, "kind": self.kind,
                "assertions": list(self.assertions) if self.assertions is not None else None,
                "metrics": {k: None if isinstance(v, float) and not math.isfinite(v) else v
                            for k, v in self.metrics.items()},  # (JSON has no NaN)
                "metrics_axis": dict(self.metrics_axis)}


def _entry(d: pathlib.Path) -> RunEntry:
    guess = d.parent.name if _STAMP.match(d.name) else d.name  # results/<spec>/<time>
    try:
        summary = json.loads((d / SUMMARY_FILE_NAME).read_text())
        if not isinstance(summary, dict):
            raise ValueError
    except FileNotFoundError:
        return RunEntry(d, guess, started(d), "no summary")
    except (OSError, ValueError):
        return RunEntry(d, guess, started(d), "unreadable summary")
    checked = [a for a in summary.get("assertions") or [] if isinstance(a, dict)]
    held = sum(bool(a.get("ok")) for a in checked)
    status = str(summary.get("status", "?"))
    if status == "ok" and held < len(checked):
        status = "assertion failed"
    law = summary.get("law")
    kind = "workspace" if law == "workspace" else "joint"
    m = summary.get("metrics") or {}
    heads, where = _headline(m, kind)
    return RunEntry(d, str(summary.get("spec") or guess), started(d), status, summary.get("controller"), law, kind,
                    (held, len(checked)), heads, where)


def _headline(m: dict, kind: str):
    """The kind's HEADLINE metrics of a summary's ``metrics``: for a run of several joints (``axes``) the
    largest over them and which joint it is (``joint 2``); else the run's own."""
    axes = m.get("axes")
    if kind != "joint" or not isinstance(axes, list) or len(axes) < 2 or not all(isinstance(a, dict) for a in axes):
        return {k: m[k] for k in HEADLINE[kind] if k in m}, {}
    heads, where = {}, {}
    for k in HEADLINE[kind]:
        vals = [(a[k], i) for i, a in enumerate(axes) if isinstance(a.get(k), (int, float)) and a[k] == a[k]]
        if vals:
            v, i = max(vals)
            heads[k], where[k] = v, f"joint {i + 1}"
        elif any(k in a for a in axes):
            heads[k] = axes[0].get(k)
    return heads, where


def list_runs(base=RESULTS, spec: Optional[str] = None) -> List[RunEntry]:
    """Every run under ``base``, newest first; only those of spec ``spec`` if given."""
    runs = [_entry(d) for d in _newest_first(run_dirs(base))]
    return [r for r in runs if spec is None or r.spec == spec]
