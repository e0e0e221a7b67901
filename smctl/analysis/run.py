"""Reading a run log for the analyses (compare, plot): the run and its metadata, topics as columns.

A RUN is a run directory or its ``run.mcap`` (docs/mcap-layout.md). :func:`load_run` opens it and
decodes the ``smctl.run`` metadata (``lsb``, ``spec_resolved``, ``t0_ns``); :func:`read_columns`
reads the wanted fields of several topics in one pass as numpy columns. Signals are named
``/topic.field`` (:func:`parse_signal`, :func:`split_signals`, :func:`available_signals`).
Bad input raises :class:`~smctl.errors.UserError`.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from operator import itemgetter
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from smctl.errors import UserError
from smctl.runlog.contract import AXIS_TOPIC, RUN_METADATA
from smctl.runlog.mcap.reader import RunLog, RunLogError, open_run

__all__ = [
    "Run",
    "load_run",
    "Columns",
    "read_columns",
    "is_number",
    "numeric_fields",
    "parse_signal",
    "split_signals",
    "available_signals",
]


@dataclass
class Run:
    """An opened run log with its ``smctl.run`` metadata decoded."""

    arg: str  # as given by the user
    log: RunLog
    meta: dict  # smctl.run, values as stored (strings)
    lsb: dict
    spec: dict  # spec_resolved
    t0_ns: int

    @property
    def path(self) -> pathlib.Path:
        return self.log.path

    @property
    def name(self) -> str:
        return str(self.spec.get("name") or self.log.path.parent.name)

    def first(self, topic: str) -> Optional[dict]:
        """First message of ``topic`` (None if the topic has none), cached."""
        cache = self.__dict__.setdefault("_first", {})
        if topic not in cache:
            cache[topic] = _first_message(self.log, topic)
        return cache[topic]

    def warnings(self) -> List[str]:
        if not self.log.truncated:
            return []
        why = self.log.truncation_reason or "no valid footer"
        return [f"{self.log.path}: the log is cut short ({why}); using the messages that are there"]


def _json_field(meta: dict, key: str, path, default):
    raw = meta.get(key)
    if raw is None:
        return default
    try:
        return json.loads(raw)
    except ValueError:
        raise UserError(path, f"metadata smctl.run.{key}", f"is not valid JSON: {raw[:60]!r}") from None


def load_run(run) -> Run:
    """Open RUN (a run directory or its ``run.mcap``); raises :class:`UserError` if it can't be read."""
    try:
        log = open_run(run)
        md = log.metadata()
    except RunLogError as exc:
        raise UserError(None, None, str(exc)) from None
    meta = md.get(RUN_METADATA, {})
    lsb = _json_field(meta, "lsb", log.path, {}) or {}
    spec = _json_field(meta, "spec_resolved", log.path, {}) or {}
    try:
        t0_ns = int(meta.get("t0_ns", "0"))
    except ValueError:
        raise UserError(log.path, "metadata smctl.run.t0_ns",
                        f"expected an integer, got {meta.get('t0_ns')!r}") from None
    return Run(str(run), log, meta, lsb, spec, t0_ns)


def is_number(v) -> bool:
    """An int or float that is not a bool (a message value that is a signal)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Columns:
    """Messages of one topic as numpy columns: ``lt`` (log time, int64 ns) and ``col(name)``."""

    __slots__ = ("topic", "lt", "fields", "_rows", "_cols", "first")

    def __init__(self, topic, lt, rows, fields, first):
        self.topic = topic
        self.lt = lt
        self.fields = fields  # tuple of field names gathered in _rows
        self._rows = rows  # list of tuples (itemgetter output) or None
        self._cols: Dict[str, np.ndarray] = {}
        self.first = first  # first message (dict) or None

    def __len__(self):
        return len(self.lt)

    def col(self, name: str) -> np.ndarray:
        c = self._cols.get(name)
        if c is None:
            if not self._rows:
                c = np.empty(0)
            elif len(self.fields) == 1:
                c = np.array(self._rows, dtype=float)
            else:
                j = self.fields.index(name)
                c = np.fromiter(map(itemgetter(j), self._rows), float, len(self._rows))
            self._cols[name] = c
        return c

    def time_s(self, t0_ns: int) -> np.ndarray:
        """Experiment time in s: the ``t`` field when logged, else (log_time - t0) / 1e9."""
        if "t" in self.fields:
            return self.col("t")
        return (self.lt - t0_ns) / 1e9


class _Acc:
    """Accumulates one topic's messages: log times, and rows of the wanted fields."""

    __slots__ = ("topic", "fields", "lts", "buf", "rows", "first", "get")

    def __init__(self, topic, fields):
        self.topic = topic
        self.fields = None if fields is None else tuple(dict.fromkeys(fields))
        self.lts: List[int] = []
        self.buf: List[bytes] = []  # payloads not decoded yet
        self.rows: list = []
        self.first = None
        self.get = None

    def flush(self, log: RunLog) -> None:
        buf = self.buf
        if not buf:
            return
        self.buf = []
        # one json.loads over the batch as a JSON array: the C parser does all the work
        try:
            objs = json.loads(b"[" + b",".join(buf) + b"]")
            if len(objs) != len(buf):  # a payload that is not one JSON value
                raise ValueError
        except ValueError:
            objs = []
            for i, payload in enumerate(buf):
                try:
                    objs.append(json.loads(payload))
                except ValueError as exc:
                    n = len(self.lts) - len(buf) + i
                    raise UserError(log.path, self.topic,
                                    f"message at log time {self.lts[n]} ns is not JSON: {exc}") from None
        if self.first is None:
            self.first = objs[0] if isinstance(objs[0], dict) else {}
            if self.fields is None:
                self.fields = tuple(k for k, v in self.first.items() if isinstance(v, (int, float)))
            if self.fields:
                self.get = itemgetter(*self.fields)
        if not self.fields:
            return
        try:
            rows = list(map(self.get, objs))
        except (KeyError, TypeError):  # a message without some field: NaN there
            rows = [self.get(m) if isinstance(m, dict) and all(f in m for f in self.fields) else
                    tuple(m.get(f, math.nan) if isinstance(m, dict) else math.nan for f in self.fields)
                    for m in objs]
            if len(self.fields) == 1:
                rows = [r[0] if isinstance(r, tuple) else r for r in rows]
        self.rows.extend(rows)


def read_columns(log: RunLog, wanted: Dict[str, Optional[Sequence[str]]], batch: int = 4096) -> Dict[str, Columns]:
    """Read the topics in ``wanted`` (topic -> fields, or None for every numeric/bool field).

    One pass over the file; payloads are decoded in batches; a field missing from a message
    reads as NaN. Topics not in the log are left out of the result.
    """
    present = log.topics()
    accs = {t: _Acc(t, wanted[t]) for t in wanted if t in present}
    if accs:
        for topic, lt, payload in log.raw_messages(list(accs)):
            acc = accs[topic]
            acc.lts.append(lt)
            acc.buf.append(payload)
            if len(acc.buf) >= batch:
                acc.flush(log)
        for acc in accs.values():
            acc.flush(log)
    return {
        t: Columns(t, np.array(a.lts, dtype=np.int64), a.rows or None, a.fields or (), a.first)
        for t, a in accs.items()
    }


def numeric_fields(first: Optional[dict]) -> List[str]:
    """Names of the numeric (not bool) values of a message, in its order."""
    return [k for k, v in (first or {}).items() if is_number(v)]


def _first_message(log: RunLog, topic: str) -> Optional[dict]:
    for _t, _lt, msg in log.messages(topic):
        return msg if isinstance(msg, dict) else None
    return None


def parse_signal(name: str) -> Tuple[str, str]:
    """``/topic.field`` -> (topic, field); raises UserError."""
    s = name.strip()
    if not s.startswith("/") or "." not in s:
        raise UserError(None, "--signals", f"expected /topic.field (e.g. /axis0/plant.position), got {name!r}")
    topic, _, fld = s.rpartition(".")
    if not topic or not fld:
        raise UserError(None, "--signals", f"expected /topic.field (e.g. /axis0/plant.position), got {name!r}")
    return topic, fld


def match_signal(pattern: str, name: str, topic: str = "") -> bool:
    """Whether the shell-style ``pattern`` (:mod:`fnmatch`, case-sensitive) matches the signal ``name``
    (``/axis0/plant.position`` or ``axis0/plant.position``) or its ``topic``; a leading ``/`` is ignored
    on both sides. For `smctl export --signals` and compare's tolerance rules."""
    import fnmatch

    p = pattern.strip().lstrip("/")
    return fnmatch.fnmatchcase(name.strip().lstrip("/"), p) or (
        bool(topic) and fnmatch.fnmatchcase(topic.lstrip("/"), p))


def split_signals(signals: Optional[Iterable[str]]) -> Optional[List[str]]:
    """``--signals`` values (each possibly comma-separated) as one list without repeats, in order;
    None for no signals."""
    if signals is None:
        return None
    out = []
    for s in signals:
        out.extend(p for p in (x.strip() for x in str(s).split(",")) if p)
    return list(dict.fromkeys(out)) or None


def axis_topics(topics: Iterable[str]) -> List[str]:
    """The axis topics among ``topics`` (``/axisN/plant|fixed|float``), by axis, then plant, fixed, float."""
    def key(t):
        m = AXIS_TOPIC.match(t)
        return int(m.group(1)), ("plant", "fixed", "float").index(m.group(2))

    return sorted((t for t in topics if AXIS_TOPIC.match(t)), key=key)


def available_signals(*runs: Run, topics: Optional[Iterable[str]] = None) -> List[str]:
    """``/topic.field`` of every numeric field (not ``t``) that all ``runs`` log on ``topics``
    (default: the ``/axisN/plant|fixed|float`` topics)."""
    common = set(runs[0].log.topics())
    for r in runs[1:]:
        common &= set(r.log.topics())
    names = axis_topics(common) if topics is None else [t for t in topics if t in common]
    out = []
    for topic in names:
        fields = None
        for r in runs:
            f = numeric_fields(r.first(topic))
            fields = f if fields is None else [x for x in fields if x in set(f)]
        out.extend(f"{topic}.{f}" for f in fields or [] if f != "t")
    return out
