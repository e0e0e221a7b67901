"""What ``smctl export RUN OUT`` computes: a run's signals in a file MATLAB, pandas or asammdf reads.

The signals are the numeric (and boolean) fields of the ``/axisN/plant|fixed|float`` topics of the log
contract (:mod:`smctl.runlog.contract`; a work-space run's ``/axis0`` and ``/axis1`` are its directions x
and y), named ``axisN/<kind>.<field>`` (``axis0/plant.position``: the ``/topic.field`` of ``smctl compare``
without its leading slash), each with its SI unit from the contract. Every message's ``t`` is left out:
each file has the time instead, in seconds, from the MCAP log time:

* ``time``: log time / 1e9, the simulated seconds since the run start (the ``log_time`` of ``run.mcap``,
  and the channel time of ``smctl can export OUT.mf4``: the two MF4 files line up);
* ``t``: the experiment time, (log time - ``t0_ns``) / 1e9 (t = 0 is the first SYNC after the
  configuration, the ``t`` of every axis message).

``--signals PATTERN`` (repeatable, or comma-separated) keeps the signals whose name, or whose topic
(``axis0/plant``), matches one of the shell-style patterns (:mod:`fnmatch`: ``*`` matches any text,
``/`` and ``.`` included; a leading ``/`` is ignored): ``axis0/plant.*``, ``*.iref``, ``axis1/*``.

By OUT's suffix (:data:`smctl.analysis.export_formats.SIGNAL_FORMATS`):

============  ===========================================================================================
``.csv``      one row per log time, ``time [s]``, ``t [s]``, then ``name [unit]`` columns; floats written
              to round-trip exactly (``repr``), integers and booleans as integers, a missing sample empty
``.parquet``  (pyarrow) the same table, column names without units; each field's metadata holds
              ``unit``, ``topic``, ``field``; the schema's metadata the run's start and ``t0_ns``
``.mf4``      (asammdf) one channel group per topic, its master channel the time (log time, s), each
              channel with its unit; the header's start time the run's wall-clock start
``.mat``      (scipy) one struct per topic (``axis0_plant``: ``time``, ``t``, one field per signal and
              ``units``, a struct of the unit of each), and ``smctl`` (run, start time, ``t0_ns``)
============  ===========================================================================================

Topics logged at the same ticks share one table (CSV, parquet); where they do not, the table's times are
the union of theirs and a topic has no value (NaN; empty in CSV) at the others' times. Integers
(``iref_raw``, ``encoder`` ...) stay 64-bit integers wherever a topic has them at every time; booleans
(``saturated``) are 0/1.

The file is written to a temporary name beside OUT and renamed at the end: a failed export leaves no
file, and an existing OUT only when the user named it. Bad input raises
:class:`~smctl.errors.UserError` before anything is written.
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import os
import pathlib
import secrets
from dataclasses import asdict, dataclass, field
from typing import Dict, Iterable, List, Optional, Sequence

import numpy as np

from smctl.analysis.export_formats import SIGNAL_FORMATS, check_output_path
from smctl.analysis.run import Run, axis_topics, load_run, match_signal, read_columns, split_signals
from smctl.errors import UserError
from smctl.runlog.contract import is_workspace, unit_of

__all__ = ["SignalInfo", "SignalExport", "check_signal_path", "signal_name", "list_signals", "select_signals",
           "read_signals", "export_signals"]

TIME = "time"  # log time, s
EXP_TIME = "t"  # experiment time, s


@dataclass
class SignalInfo:
    """One exported signal."""

    name: str  # axis0/plant.position
    topic: str  # /axis0/plant
    field: str  # position
    unit: str  # rad ("" when the contract has none)
    kind: str  # "float", "int" or "bool": the JSON type of its first value


@dataclass
class SignalExport:
    """What ``export_signals`` wrote (the command's output and ``--json``)."""

    path: str
    format: str
    signals: List[str]
    topics: List[str]
    samples: int  # rows of the table (CSV, parquet), or the longest topic's samples (MF4, MAT)
    start_time: Optional[str]  # the run's wall-clock start (ISO 8601 UTC), None when the log has none
    t0_ns: int
    units: Dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# --------------------------------------------------------------------------- names and selection


def signal_name(topic: str, fld: str) -> str:
    """``/axis0/plant``, ``position`` -> ``axis0/plant.position``."""
    return f"{topic.lstrip('/')}.{fld}"


def _kind(v) -> Optional[str]:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "int"
    if isinstance(v, float):
        return "float"
    return None


def list_signals(r: Run) -> List[SignalInfo]:
    """Every signal of the run's ``/axisN/*`` topics, in the contract's order (axis, plant/fixed/float)."""
    ws = is_workspace(r.meta)
    out = []
    for topic in axis_topics(r.log.topics()):
        for fld, v in (r.first(topic) or {}).items():
            kind = _kind(v)
            if kind is None or fld == "t":
                continue
            out.append(SignalInfo(signal_name(topic, fld), topic, fld, unit_of(topic, fld, ws), kind))
    return out


def select_signals(r: Run, patterns: Optional[Iterable[str]] = None) -> List[SignalInfo]:
    """The signals ``patterns`` (``--signals``) select, all without patterns; :class:`UserError` for a
    pattern that matches none, or a run without any."""
    every = list_signals(r)
    if not every:
        raise UserError(r.path, None, "expected /axisN/plant|fixed|float topics with numeric fields to export; "
                                      "this log has none")
    pats = split_signals(patterns)
    if not pats:
        return every
    unmatched = [p for p in pats if not any(match_signal(p, s.name, s.topic) for s in every)]
    if unmatched:
        raise UserError(None, "--signals", f"expected patterns matching signals of {r.path}; "
                                           f"{', '.join(repr(p) for p in unmatched)} match none; the signals: "
                                           f"{', '.join(s.name for s in every)}")
    return [s for s in every if any(match_signal(p, s.name, s.topic) for p in pats)]


# --------------------------------------------------------------------------- checks before anything is read


def check_signal_path(out) -> str:
    """OUT's suffix, checked before the run is read (:func:`~smctl.analysis.export_formats.check_output_path`)."""
    return check_output_path(out, SIGNAL_FORMATS)


# --------------------------------------------------------------------------- reading


@dataclass
class _Topic:
    topic: str
    lt: np.ndarray  # int64 log times, ns
    columns: Dict[str, np.ndarray]  # field -> values (float64, int64 or bool)
    signals: List[SignalInfo]


def _column(cols, s: SignalInfo) -> np.ndarray:
    x = cols.col(s.field)
    if s.kind == "bool":
        if np.isnan(x).any():
            return x
        return x.astype(bool)
    if s.kind == "int":
        # exact when the JSON integers fit a float64's 53 bits, which the contract's raw values do
        if len(x) and np.isfinite(x).all() and np.all(np.abs(x) < 2.0**53) and np.all(x == np.round(x)):
            return x.astype(np.int64)
    return x


def read_signals(r: Run, signals: Sequence[SignalInfo]) -> List[_Topic]:
    """The selected signals as columns, one entry per topic in order."""
    by_topic: Dict[str, List[SignalInfo]] = {}
    for s in signals:
        by_topic.setdefault(s.topic, []).append(s)
    cols = read_columns(r.log, {t: [s.field for s in ss] for t, ss in by_topic.items()})
    out = []
    for topic, ss in by_topic.items():
        c = cols[topic]
        lt = c.lt
        data = {s.field: _column(c, s) for s in ss}
        if len(lt) > 1 and np.any(lt[1:] < lt[:-1]):  # messages out of log-time order: sort them
            order = np.argsort(lt, kind="stable")
            lt = lt[order]
            data = {k: v[order] for k, v in data.items()}
        out.append(_Topic(topic, lt, data, ss))
    return out


def _table(topics: List[_Topic]):
    """One table over all topics: (log times, [(SignalInfo, column)]); topics at other times get NaN."""
    lts = [t.lt for t in topics]
    same = all(len(x) == len(lts[0]) and np.array_equal(x, lts[0]) for x in lts[1:])
    if same:
        lt = lts[0]
        return lt, [(s, t.columns[s.field]) for t in topics for s in t.signals]
    lt = lts[0]
    for x in lts[1:]:
        lt = np.union1d(lt, x)
    cols = []
    for t in topics:
        idx = np.searchsorted(lt, t.lt)
        for s in t.signals:
            v = t.columns[s.field]
            full = np.full(len(lt), math.nan)
            full[idx] = v  # a log time logged twice in one topic: the later message
            cols.append((s, full))
    return lt, cols


def _run_start(r: Run):
    """``(start_time text, datetime)`` of the run's wall-clock start (metadata ``smctl.run`` ->
    ``start_time``, read as the CAN exports read it: :func:`smctl.runlog.can_plugin.start_of`),
    ``(None, None)`` when the log has none."""
    from smctl.runlog.can_plugin import start_of
    from smctl.runlog.contract import RUN_METADATA

    start_ns, text, _note = start_of({RUN_METADATA: r.meta})
    if text is None:
        return None, None
    return text, _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc) + _dt.timedelta(microseconds=start_ns // 1000)


def _time_base(r: Run, start_text: Optional[str]) -> str:
    start = f"run start {start_text} (UTC)" if start_text else "run start unknown"
    return (f"time = MCAP log time / 1e9 (simulated s since the run start; {start}); "
            f"t = (log time - t0_ns) / 1e9 (experiment time, t0_ns = {r.t0_ns})")


# --------------------------------------------------------------------------- writers


def _csv_cell_lists(col: np.ndarray) -> List[str]:
    if col.dtype == bool:
        return ["1" if v else "0" for v in col.tolist()]
    if col.dtype.kind in "iu":
        return list(map(str, col.tolist()))
    return ["" if v != v else repr(v) for v in col.tolist()]  # NaN: an empty cell


def _write_csv(f, r: Run, topics: List[_Topic]) -> int:
    lt, cols = _table(topics)
    head = [f"{TIME} [s]", f"{EXP_TIME} [s]"] + [f"{s.name} [{s.unit or '-'}]" for s, _c in cols]
    csv.writer(f, lineterminator="\r\n").writerow(head)
    cells = [_csv_cell_lists(lt / 1e9), _csv_cell_lists((lt - r.t0_ns) / 1e9)]
    cells += [_csv_cell_lists(c) for _s, c in cols]
    rows = zip(*cells)
    batch: List[str] = []
    for row in rows:
        batch.append(",".join(row))
        if len(batch) >= 4096:
            f.write("\r\n".join(batch) + "\r\n")
            batch.clear()
    if batch:
        f.write("\r\n".join(batch) + "\r\n")
    return len(lt)


def _write_parquet(path: str, r: Run, topics: List[_Topic], start_text, base: str) -> int:
    import pyarrow as pa
    import pyarrow.parquet as pq

    lt, cols = _table(topics)
    fields = [pa.field(TIME, pa.float64(), metadata={"unit": "s", "description": "MCAP log time / 1e9"}),
              pa.field(EXP_TIME, pa.float64(), metadata={"unit": "s", "description": "(log time - t0_ns) / 1e9"})]
    arrays = [pa.array(lt / 1e9), pa.array((lt - r.t0_ns) / 1e9)]
    for s, c in cols:
        arr = pa.array(c)
        fields.append(pa.field(s.name, arr.type, metadata={"unit": s.unit, "topic": s.topic, "field": s.field}))
        arrays.append(arr)
    meta = {"smctl.run": r.name, "smctl.start_time": start_text or "", "smctl.t0_ns": str(r.t0_ns),
            "smctl.time_base": base}
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
    pq.write_table(table, path)
    return len(lt)


def _write_mf4(path: str, r: Run, topics: List[_Topic], start, base: str) -> int:
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    try:
        if start is not None:
            mdf.header.start_time = start
        mdf.header.comment = f"smctl export of {r.name}: {base}"
        for t in topics:
            ts = t.lt / 1e9
            sigs = [Signal(samples=(t.lt - r.t0_ns) / 1e9, timestamps=ts, name=f"{t.topic.lstrip('/')}.{EXP_TIME}",
                           unit="s", comment="experiment time (log time - t0_ns) / 1e9")]
            for s in t.signals:
                v = t.columns[s.field]
                if v.dtype == bool:
                    v = v.astype(np.uint8)
                sigs.append(Signal(samples=v, timestamps=ts, name=s.name, unit=s.unit,
                                   comment=f"{s.topic}.{s.field}"))
            mdf.append(sigs, acq_name=t.topic, comment=f"{t.topic}: {base}")
        saved = mdf.save(path, overwrite=True)
        if str(saved) != path:  # asammdf names the file it saves *.mf4, which the temporary name is
            raise OSError(f"asammdf saved {saved} instead of {path}")
    finally:
        mdf.close()
    return max(len(t.lt) for t in topics)


def _mat_name(topic: str) -> str:
    return topic.strip("/").replace("/", "_")  # /axis0/plant -> axis0_plant


def _write_mat(path: str, r: Run, topics: List[_Topic], start_text, base: str) -> int:
    from scipy.io import savemat

    doc = {}
    for t in topics:
        st = {TIME: t.lt / 1e9, EXP_TIME: (t.lt - r.t0_ns) / 1e9}
        units = {TIME: "s", EXP_TIME: "s"}
        for s in t.signals:
            v = t.columns[s.field]
            st[s.field] = v.astype(np.uint8) if v.dtype == bool else v
            units[s.field] = s.unit
        st["units"] = units
        doc[_mat_name(t.topic)] = st
    doc["smctl"] = {"run": r.name, "start_time": start_text or "", "t0_ns": float(r.t0_ns), "time_base": base,
                    "topics": np.array([t.topic for t in topics], dtype=object)}
    with open(path, "wb") as f:
        savemat(f, doc, long_field_names=True, do_compression=True, oned_as="column")
    return max(len(t.lt) for t in topics)


# --------------------------------------------------------------------------- export


def export_signals(run, out, patterns: Optional[Iterable[str]] = None) -> SignalExport:
    """Write the selected signals of ``run`` (a :class:`Run`, a run directory, its ``run.mcap`` or
    ``latest``) to ``out`` in the format of its suffix (see the module docstring)."""
    out = pathlib.Path(out)
    suffix = check_signal_path(out)
    r = run if isinstance(run, Run) else load_run(run)
    signals = select_signals(r, patterns)
    topics = read_signals(r, signals)
    start_text, start = _run_start(r)
    base = _time_base(r, start_text)
    parent = out.parent if str(out.parent) else pathlib.Path(".")
    # a new temporary file beside OUT (O_EXCL: never one that is there; mode 0666 less the umask, as
    # open() makes a file), ending in the suffix (asammdf saves under the name with .mf4)
    while True:
        tmp = str(parent / f".{out.name}.{secrets.token_hex(4)}.part{suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
        except OSError as exc:
            raise UserError(out, None, f"cannot write: {exc.strerror or exc}") from None
    try:
        if suffix == ".csv":
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
                n = _write_csv(f, r, topics)
        else:
            os.close(fd)
            if suffix == ".parquet":
                n = _write_parquet(tmp, r, topics, start_text, base)
            elif suffix == ".mf4":
                n = _write_mf4(tmp, r, topics, start, base)
            else:
                n = _write_mat(tmp, r, topics, start_text, base)
        os.replace(tmp, out)
    except OSError as exc:
        _remove(tmp)
        raise UserError(out, None, f"cannot write: {exc.strerror or exc}") from None
    except BaseException:
        _remove(tmp)
        raise
    return SignalExport(path=str(out), format=SIGNAL_FORMATS[suffix], signals=[s.name for s in signals],
                        topics=[t.topic for t in topics], samples=n, start_time=start_text, t0_ns=r.t0_ns,
                        units={s.name: s.unit for s in signals})


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass
