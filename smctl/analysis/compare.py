"""What `smctl compare` computes: fixed-point firmware vs its float shadow in one run, or two runs against each other.

Two comparisons, both on the MCAP log contract (docs/mcap-layout.md):

* :func:`shadow_compare` (``smctl compare RUN``): inside one run, every numeric signal logged by
  both ``/axisN/fixed`` and ``/axisN/float`` (matched by log time): max and RMS of the difference
  in physical units and in LSB of the firmware's raw quantity (``iref`` -> ``lsb.iref_raw`` ...),
  the time of the maximum, and the bits of error (log2 of the max LSB difference, 0 below 1 LSB).
  With ``controller.base: measured`` the current reference must agree within ``tolerance_lsb``;
  with ``base: previous`` the drift is reported and not judged.
* :func:`compare_runs` (``smctl compare RUN_A RUN_B``): closed-loop comparison of two runs in the
  manner of Simulink's Simulation Data Inspector: signals are ``/topic.field`` paths aligned on
  experiment time (B linearly interpolated onto A's times, over the time span both cover); a
  signal is within tolerance when ``|a - b| <= max(abs_tol, rel_tol*|a|)`` at every aligned point,
  where a time tolerance widens that band by how much A changes within ``+-time_tol``
  (the band is the envelope of ``a +- tol`` over the window, as SDI draws it). Each signal's
  ``abs_tol``, ``rel_tol``, ``time_tol`` may come from a tolerance file (``--tolerances``,
  :mod:`smctl.analysis.tolerances`: the first pattern that matches), the others' from the command line;
  every :class:`SignalResult` says which applied (``tolerance_rule``).

Both read the log through :mod:`smctl.analysis.run` and return report objects with ``to_dict()``
(the ``--json`` document); the tables are drawn by :mod:`smctl.cli.render`. Bad input raises
:class:`~smctl.errors.UserError` (exit 2).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from smctl.analysis.run import (
    Run,
    available_signals,
    is_number,
    load_run,
    numeric_fields,
    parse_signal,
    read_columns,
    split_signals,
)
from smctl.errors import UserError
from smctl.runlog.contract import AXIS_TOPIC, RESULT_METADATA, SHADOW_LSB, is_workspace, unit_of
from smctl.runlog.mcap.reader import RunLogError
from smctl.runlog.contract import axis_topic

__all__ = [
    "ShadowReport",
    "ShadowSignal",
    "RunsReport",
    "SignalResult",
    "shadow_compare",
    "compare_runs",
    "num_text",
]


def _finite_max(x: np.ndarray) -> Tuple[float, int]:
    """(max, index) treating NaN as the largest (so a NaN difference is reported)."""
    if not len(x):
        return math.nan, -1
    nan = np.isnan(x)
    if nan.any():
        k = int(np.argmax(nan))
        return math.nan, k
    k = int(np.argmax(x))
    return float(x[k]), k


def _num(v):
    """JSON-safe float: NaN/inf become None."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def num_text(v, digits=4) -> str:
    """``v`` in ``digits`` significant digits for reports: ``-`` for None, ``nan``, ``0``."""
    if v is None:
        return "-"
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if v == 0:
        return "0"
    return f"{v:.{digits}g}"


# --------------------------------------------------------------------------- shadow comparison


@dataclass
class ShadowSignal:
    axis: int
    signal: str  # field name, e.g. "iref"
    unit: str
    samples: int
    max_abs: Optional[float]  # physical units
    rms: Optional[float]
    max_at: Optional[float]  # experiment time, s
    lsb_field: Optional[str]  # e.g. "iref_raw"
    lsb: Optional[float]  # SI value of one LSB
    max_lsb: Optional[float]
    rms_lsb: Optional[float]
    bits: Optional[float]  # log2(max_lsb), 0 below 1 LSB
    # the run's own comparison at every tick (its smctl.result metrics; the log may hold every Nth):
    # the current reference only, None where the log has no result
    tick_max_abs: Optional[float] = None
    tick_max_lsb: Optional[float] = None
    tick_max_at: Optional[float] = None


@dataclass
class ShadowReport:
    run: str
    path: str
    spec_name: str
    law: str
    base: Optional[str]
    tolerance_lsb: float
    enforced: bool  # True: base measured, the current reference is judged
    within: bool  # exit 0 (always True when not enforced)
    note: str
    truncated: bool
    warnings: List[str]
    signals: List[ShadowSignal]
    decimation: int = 1  # the log holds every Nth tick's messages

    @property
    def exit_code(self) -> int:
        return 0 if self.within else 1

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mode"] = "shadow"
        d["exit_code"] = self.exit_code
        for s in d["signals"]:
            for k in ("max_abs", "rms", "max_at", "lsb", "max_lsb", "rms_lsb", "bits", "tick_max_abs", "tick_max_lsb",
                      "tick_max_at"):
                s[k] = _num(s[k])
        return d




def _shadow_axes(topics: Iterable[str]) -> List[int]:
    fixed, flt = set(), set()
    for t in topics:
        m = AXIS_TOPIC.match(t)
        if m and m.group(2) == "fixed":
            fixed.add(int(m.group(1)))
        elif m and m.group(2) == "float":
            flt.add(int(m.group(1)))
    return sorted(fixed & flt)


def _match_by_time(lt_a: np.ndarray, lt_b: np.ndarray):
    """Index arrays (ia, ib) pairing messages with equal log times (first of duplicates)."""
    if len(lt_a) == len(lt_b) and np.array_equal(lt_a, lt_b) and (len(lt_a) < 2 or np.all(lt_a[1:] > lt_a[:-1])):
        idx = np.arange(len(lt_a))
        return idx, idx
    _common, ia, ib = np.intersect1d(lt_a, lt_b, assume_unique=False, return_indices=True)
    return ia, ib


def shadow_compare(run, tolerance_lsb: float = 1.0) -> ShadowReport:
    """Compare the firmware law with its float shadow inside one run (see the module docstring)."""
    if not (isinstance(tolerance_lsb, (int, float)) and math.isfinite(tolerance_lsb) and tolerance_lsb >= 0):
        raise UserError(None, "--tolerance-lsb", f"expected a number >= 0, got {tolerance_lsb!r}")
    r = run if isinstance(run, Run) else load_run(run)
    topics = r.log.topics()
    axes = _shadow_axes(topics)
    if not axes:
        law = r.meta.get("law", "?")
        raise UserError(
            r.path, axis_topic(0, "fixed"),
            f"no /axisN/fixed and /axisN/float topics to compare (law {law!r}, firmware law "
            f"{r.meta.get('firmware_law', '?')!r}; a float-only law logs no /axisN/fixed)",
        )
    want_float = ("error", "sigma", "iref")
    wanted: Dict[str, Optional[Sequence[str]]] = {}
    firsts = {}
    for a in axes:
        for kind in ("fixed", "float"):
            topic = axis_topic(a, kind)
            firsts[topic] = r.first(topic)
    for a in axes:
        ffix, fflo = firsts[axis_topic(a, "fixed")], firsts[axis_topic(a, "float")]
        common = [k for k in numeric_fields(ffix) if k != "t" and k in set(numeric_fields(fflo))]
        # the usual three first, in the contract's order, then any other common field
        common = [k for k in want_float if k in common] + [k for k in common if k not in want_float]
        wanted[axis_topic(a, "fixed")] = (["t"] if ffix and "t" in ffix else []) + common
        wanted[axis_topic(a, "float")] = common
    cols = read_columns(r.log, wanted)
    spec_d = r.spec if isinstance(r.spec, dict) else {}
    ctrl = spec_d.get("controller") or {}
    if not ctrl and spec_d.get("workspace"):
        ctrl = spec_d["workspace"].get("controller") or {}
    elif not ctrl and spec_d.get("axes"):
        ctrl = (spec_d["axes"][0] or {}).get("controller") or {}
    base = ctrl.get("base")
    law = str(r.meta.get("firmware_law") or ctrl.get("law") or r.meta.get("law") or "?")
    signals: List[ShadowSignal] = []
    for a in axes:
        cf, cl = cols[axis_topic(a, "fixed")], cols[axis_topic(a, "float")]
        ia, ib = _match_by_time(cf.lt, cl.lt)
        times = cf.time_s(r.t0_ns)[ia] if len(cf) else np.empty(0)
        for sig in wanted[axis_topic(a, "float")]:
            d = np.abs(cf.col(sig)[ia] - cl.col(sig)[ib])
            n = len(d)
            lsb_field = SHADOW_LSB.get(sig, f"{sig}_raw")
            lsb = r.lsb.get(lsb_field)
            lsb = float(lsb) if is_number(lsb) and lsb > 0 else None
            if lsb is None:
                lsb_field = None
            if n:
                mx, k = _finite_max(d)
                rms = float(np.sqrt(np.mean(d * d)))
                at = float(times[k])
            else:
                mx = rms = at = None
            max_lsb = mx / lsb if (lsb and mx is not None) else None
            rms_lsb = rms / lsb if (lsb and rms is not None) else None
            bits = None
            if max_lsb is not None:
                bits = math.log2(max_lsb) if max_lsb >= 1 else 0.0
            signals.append(ShadowSignal(a, sig, unit_of(axis_topic(a, "fixed"), sig, is_workspace(r.meta)), n, mx, rms, at,
                                        lsb_field, lsb,
                                        max_lsb, rms_lsb, bits))
    per_tick = _per_tick(r)
    for s in signals:
        if s.signal == "iref" and s.axis < len(per_tick) and per_tick[s.axis]:
            m = per_tick[s.axis]
            s.tick_max_abs, s.tick_max_lsb, s.tick_max_at = (m.get("fixed_float_max_diff"), m.get("fixed_float_max_lsb"),
                                                            m.get("fixed_float_max_at"))
    decimation = int((spec_d.get("log") or {}).get("decimation") or 1)
    warnings = r.warnings()
    # the 1-LSB contract holds for law (42) with base: measured; a sign law's output jumps by 2F
    # wherever the two sigmas straddle zero, which is reported, not judged
    enforced = base == "measured" and law == "eq42"
    within = True
    irefs = [s for s in signals if s.signal == "iref"]
    if enforced:
        if not irefs or any(s.samples == 0 for s in irefs):
            raise UserError(r.path, axis_topic(0, "fixed") + ".iref",
                            "no matched fixed/float samples of the current reference to compare")
        if any(s.lsb is None for s in irefs):
            raise UserError(r.path, "metadata smctl.run.lsb", "has no iref_raw: cannot express the difference in LSB")
        worst = max(irefs, key=lambda s: math.inf if _judged(s) is None or math.isnan(_judged(s)) else _judged(s))
        bad = [s for s in irefs if _judged(s) is None or not (_judged(s) <= tolerance_lsb)]
        within = not bad
        verdict = "within" if within else "OUT of"
        note = (f"base: measured: current reference {verdict} tolerance: max {num_text(_judged(worst))} LSB "
                f"(axis {worst.axis}, t = {num_text(_judged_at(worst))} s{_where(worst)}) vs {num_text(tolerance_lsb)} LSB")
    else:
        worst = max(irefs, key=lambda s: _judged(s) or 0.0) if irefs else None
        drift = (f"max {num_text(_judged(worst))} LSB at t = {num_text(_judged_at(worst))} s{_where(worst)}"
                 if worst else "nothing to report")
        why = ("the fixed-point law integrates its own previous output, so the shadow may drift"
               if base != "measured" else f"law {law}: no LSB bound applies")
        note = f"base: {base or 'unknown'}: {why}; difference reported, not judged ({drift})"
    return ShadowReport(
        run=r.arg, path=str(r.path), spec_name=r.name, law=law, base=base, tolerance_lsb=float(tolerance_lsb),
        enforced=enforced, within=within, note=note, truncated=bool(r.log.truncated), warnings=warnings,
        signals=signals, decimation=decimation,
    )


def _per_tick(r: Run) -> list:
    """Per axis, the run's own fixed/float comparison at every tick (its ``smctl.result`` metrics):
    ``axes[i]`` of several joints, ``directions[i]`` of the work space, the top level of one joint."""
    try:
        raw = r.log.metadata().get(RESULT_METADATA, {}).get("metrics")
        m = json.loads(raw) if raw else {}
    except (RunLogError, ValueError):
        return []
    if not isinstance(m, dict):
        return []
    per = m.get("axes") or m.get("directions") or [m]
    return [x if isinstance(x, dict) else {} for x in per]


def _judged(s):
    """The difference the verdict uses: every tick's where the run recorded it, else the logged samples'."""
    return s.tick_max_lsb if s.tick_max_lsb is not None else s.max_lsb


def _judged_at(s):
    return s.tick_max_at if s.tick_max_lsb is not None else s.max_at


def _where(s):
    return ", every tick" if s.tick_max_lsb is not None else ", logged samples"


# --------------------------------------------------------------------------- two runs


@dataclass
class SignalResult:
    signal: str  # /topic.field
    unit: str
    points: int  # aligned points compared (A's samples inside B's time span)
    samples_a: int
    samples_b: int
    max_abs: Optional[float]
    max_at: Optional[float]  # experiment time of the max, s
    a_at: Optional[float]  # A's value there
    b_at: Optional[float]  # B (interpolated) there
    tolerance_at: Optional[float]  # tolerance at the max point (widened by time_tol)
    out_points: int  # aligned points out of tolerance
    first_out_at: Optional[float]
    worst_excess: Optional[float]  # max of |diff| - tolerance over the out points
    within: bool
    note: str = ""
    # the tolerances applied to this signal and where they come from (--tolerances FILE)
    abs_tol: float = 0.0
    rel_tol: float = 0.0
    time_tol: float = 0.0
    tolerance_rule: str = "default"  # the FILE's pattern that matched, or "default" (--abs-tol/--rel-tol/--time-tol)


@dataclass
class RunsReport:
    run_a: str
    run_b: str
    path_a: str
    path_b: str
    abs_tol: float
    rel_tol: float
    time_tol: float
    time_base: Dict[str, str]  # topic -> "t" or "log_time"
    within: bool
    warnings: List[str]
    signals: List[SignalResult] = field(default_factory=list)
    tolerances: Optional[str] = None  # the --tolerances FILE
    rules: List[dict] = field(default_factory=list)  # its patterns in order: pattern, abs, rel, time, signals

    @property
    def exit_code(self) -> int:
        return 0 if self.within else 1

    def to_dict(self) -> dict:
        d = asdict(self)
        d["mode"] = "runs"
        d["exit_code"] = self.exit_code
        for s in d["signals"]:
            for k in ("max_abs", "max_at", "a_at", "b_at", "tolerance_at", "first_out_at", "worst_excess"):
                s[k] = _num(s[k])
        return d


def _range_extreme(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, fn) -> np.ndarray:
    """``fn``-reduce (np.maximum / np.minimum) of ``v[lo[i]..hi[i]]`` (inclusive) for every i.

    Sparse table, one level at a time: O(n log L) time, O(n) memory.
    """
    n = len(v)
    length = hi - lo + 1
    k = np.floor(np.log2(np.maximum(length, 1))).astype(np.int64)
    # guard against float log2 rounding at exact powers of two
    k = np.where((1 << (k + 1)) <= length, k + 1, k)
    k = np.where((1 << k) > length, k - 1, k)
    res = np.empty(len(lo))
    level = v
    kmax = int(k.max()) if len(k) else 0
    for j in range(kmax + 1):
        sel = np.nonzero(k == j)[0]
        if len(sel):
            w = 1 << j
            res[sel] = fn(level[lo[sel]], level[hi[sel] - w + 1])
        if j < kmax:
            w = 1 << j
            level = fn(level[: n - 2 * w + 1], level[w: n - w + 1])
    return res


def _band(t: np.ndarray, a: np.ndarray, tol: np.ndarray, time_tol: float):
    """Lower and upper edges of the tolerance band around baseline ``a`` at its times ``t``.

    Without a time tolerance: a -+ tol. With one, the envelope of a -+ tol over
    [t - time_tol, t + time_tol] (samples inside, plus the interpolated window edges).
    """
    up = a + tol
    dn = a - tol
    if time_tol <= 0 or len(t) < 2:
        return dn, up
    lo = np.searchsorted(t, t - time_tol, side="left")
    hi = np.searchsorted(t, t + time_tol, side="right") - 1
    idx = np.arange(len(t))
    lo = np.minimum(lo, idx)
    hi = np.maximum(hi, idx)
    up_w = _range_extreme(up, lo, hi, np.maximum)
    dn_w = _range_extreme(dn, lo, hi, np.minimum)
    for edge in (t - time_tol, t + time_tol):
        up_w = np.maximum(up_w, np.interp(edge, t, up))
        dn_w = np.minimum(dn_w, np.interp(edge, t, dn))
    return dn_w, up_w


def _check_tol(name: str, v) -> float:
    if v is None:
        return 0.0
    if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
        raise UserError(None, name, f"expected a number >= 0, got {v!r}")
    return float(v)


def compare_runs(run_a, run_b, signals: Optional[Iterable[str]] = None, abs_tol: float = 0.0,
                 rel_tol: float = 0.0, time_tol: float = 0.0, tolerances=None) -> RunsReport:
    """Compare two runs signal by signal (see the module docstring); B is aligned onto A.

    ``tolerances``: a tolerance file (:mod:`smctl.analysis.tolerances`), or its rules: the first pattern
    matching a signal gives its tolerances; ``abs_tol``, ``rel_tol``, ``time_tol`` are those of the others."""
    from smctl.analysis.tolerances import Tolerance, load_tolerances, tolerance_for

    abs_tol = _check_tol("--abs-tol", abs_tol)
    rel_tol = _check_tol("--rel-tol", rel_tol)
    time_tol = _check_tol("--time-tol", time_tol)
    tol_file = None
    if tolerances is None:
        rules = []
    elif isinstance(tolerances, (list, tuple)):
        rules = list(tolerances)
    else:
        tol_file = str(tolerances)
        rules = load_tolerances(tolerances)  # before the runs are read
    default = Tolerance(abs_tol, rel_tol, time_tol)
    names = split_signals(signals)
    parsed = [parse_signal(s) for s in names] if names else None
    ra = run_a if isinstance(run_a, Run) else load_run(run_a)
    rb = run_b if isinstance(run_b, Run) else load_run(run_b)
    if parsed is None:
        selected = [parse_signal(s) for s in available_signals(ra, rb)]
        if not selected:
            raise UserError(None, "RUN_A RUN_B",
                            f"{ra.path} and {rb.path} have no /axisN/plant|fixed|float signal in common")
    else:
        ta, tb = ra.log.topics(), rb.log.topics()
        fields_of: Dict[str, List[str]] = {}
        missing = []
        for topic, fld in parsed:
            if topic not in ta or topic not in tb:
                missing.append(f"{topic}.{fld}")
                continue
            if topic not in fields_of:
                fa = ra.first(topic) or {}
                fb = rb.first(topic) or {}
                fields_of[topic] = [k for k, v in fa.items() if isinstance(v, (int, float))
                                    and isinstance(fb.get(k), (int, float))]
            if fld not in fields_of[topic]:
                missing.append(f"{topic}.{fld}")
        if missing:
            existing = available_signals(ra, rb)
            extra = sorted({t for t, _f in parsed if t in ta and t in tb and not AXIS_TOPIC.match(t)})
            if extra:
                existing += available_signals(ra, rb, topics=extra)
            others = sorted((set(ta) & set(tb)) - {t for t in ta if AXIS_TOPIC.match(t)} - set(extra))
            more = f" (other topics in both, name their fields as /topic.field: {', '.join(others)})" if others else ""
            raise UserError(
                None, "--signals",
                f"no such signal in both runs: {', '.join(missing)}; signals that exist: "
                f"{', '.join(existing) or '(none)'}{more}",
            )
        selected = parsed
    need: Dict[str, List[str]] = {}
    for topic, fld in selected:
        if topic not in need:
            fa, fb = ra.first(topic) or {}, rb.first(topic) or {}
            # the message's experiment time when both log it, else log_time
            need[topic] = ["t"] if is_number(fa.get("t")) and is_number(fb.get("t")) else []
        if fld not in need[topic]:
            need[topic].append(fld)
    ca = read_columns(ra.log, need)
    cb = read_columns(rb.log, need)
    time_base = {}
    results = []
    for topic, fld in selected:
        xa, xb = ca[topic], cb[topic]
        use_t = "t" in need[topic]
        time_base[topic] = "t" if use_t else "log_time"
        tA = xa.col("t") if use_t else (xa.lt - ra.t0_ns) / 1e9
        tB = xb.col("t") if use_t else (xb.lt - rb.t0_ns) / 1e9
        a = xa.col(fld)
        b = xb.col(fld)
        name = f"{topic}.{fld}"
        tol = tolerance_for(name, rules, default)
        res = _compare_signal(name, unit_of(topic, fld, is_workspace(ra.meta)), tA, a, tB, b, tol.abs, tol.rel,
                              tol.time)
        res.abs_tol, res.rel_tol, res.time_tol, res.tolerance_rule = tol.abs, tol.rel, tol.time, tol.rule
        results.append(res)
    warnings = ra.warnings() + ([] if rb.log.path == ra.log.path else rb.warnings())
    used = [[s.signal for s in results if s.tolerance_rule == r.pattern] for r in rules]
    every = None
    for i, (r, names_r) in enumerate(zip(rules, used)):
        if names_r:
            continue
        # a pattern that applies to nothing: shadowed by earlier ones, or a name that is not there (a typo);
        # one that matches only signals left out by --signals is fine
        shadowed = [q.pattern for q in rules[:i] if any(q.matches(s.signal) and r.matches(s.signal)
                                                        for s in results)]
        if shadowed:
            why = f"the compared signals it matches are matched first by {', '.join(map(repr, shadowed))}"
        else:
            every = available_signals(ra, rb) if every is None else every
            if any(r.matches(n) for n in every):
                continue
            why = ("it matches no signal of both runs; names are /topic.field, e.g. "
                   f"{every[0] if every else '/axis0/plant.position'}")
        warnings.append(f"{tol_file or 'tolerances'}: {r.pattern}: applied to no signal ({why})")
    return RunsReport(
        run_a=ra.arg, run_b=rb.arg, path_a=str(ra.path), path_b=str(rb.path), abs_tol=abs_tol, rel_tol=rel_tol,
        time_tol=time_tol, time_base=time_base, within=all(s.within for s in results), warnings=warnings,
        signals=results, tolerances=tol_file,
        rules=[{"pattern": r.pattern, "abs": r.abs, "rel": r.rel, "time": r.time, "signals": n}
               for r, n in zip(rules, used)],
    )


def _compare_signal(name, unit, tA, a, tB, b, abs_tol, rel_tol, time_tol) -> SignalResult:
    nA, nB = len(a), len(b)
    empty = SignalResult(name, unit, 0, nA, nB, None, None, None, None, None, 0, None, None, False)
    if nA == 0 or nB == 0:
        empty.note = "no samples in " + ("A" if nA == 0 else "B")
        return empty
    if nB > 1 and np.any(tB[1:] < tB[:-1]):  # np.interp needs increasing times
        order = np.argsort(tB, kind="stable")
        tB, b = tB[order], b[order]
    if nA > 1 and np.any(tA[1:] < tA[:-1]):
        order = np.argsort(tA, kind="stable")
        tA, a = tA[order], a[order]
    inside = (tA >= tB[0]) & (tA <= tB[-1])
    if not inside.all():
        ti, ai = tA[inside], a[inside]
    else:
        ti, ai = tA, a
    if len(ti) == 0:
        empty.note = "the runs cover disjoint time spans"
        return empty
    bi = np.interp(ti, tB, b)
    d = np.abs(ai - bi)
    tol = np.maximum(abs_tol, rel_tol * np.abs(ai)) if rel_tol > 0 else np.full(len(ai), abs_tol)
    if time_tol > 0:
        # band from A over its whole record, evaluated at the aligned points
        dn_all, up_all = _band(tA, a, np.maximum(abs_tol, rel_tol * np.abs(a)), time_tol)
        dn, up = (dn_all[inside], up_all[inside]) if not inside.all() else (dn_all, up_all)
        ok = (bi >= dn) & (bi <= up)
        eff = np.where(bi >= ai, up - ai, ai - dn)
    else:
        ok = d <= tol
        eff = tol
    mx, k = _finite_max(d)
    out = np.nonzero(~ok)[0]
    excess = float(np.max(np.where(np.isnan(d[out]), np.inf, d[out] - eff[out]))) if len(out) else None
    note = ""
    if len(ti) < nA:
        note = f"{nA - len(ti)} of A's samples lie outside B's time span and are not compared"
    return SignalResult(
        name, unit, int(len(ti)), nA, nB, mx, float(ti[k]), float(ai[k]), float(bi[k]), float(eff[k]),
        int(len(out)), float(ti[out[0]]) if len(out) else None, excess, len(out) == 0, note,
    )
