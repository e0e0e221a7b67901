"""Metrics computed chunk by chunk (bounded memory) equal the metrics of the whole record at once.

The whole-record results are computed here with numpy over the full arrays, independently of the
accumulators' carry logic (windows, runs, pairs across a chunk's start); the accumulators are fed the
same record cut at random points.
"""

import random

import numpy as np
import pytest

from smctl.experiment import prepare
from smctl.metrics.joint import JointMetrics, hf_rms
from smctl.metrics.workspace import REC_KEYS, WsMetrics
from smctl.runlog.contract import IREF_LSB

from conftest import EXPERIMENTS


def _close(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _close(a[k], b[k])
    elif isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _close(x, y)
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-300), (a, b)
    else:
        assert a == b


def _cuts(n, rng, k=6):
    return [0] + sorted(rng.sample(range(1, n), k)) + [n]


def _joint_reference(spec, ax, t, x1, xr, sigma, u, fx, fl):
    """The definitions of smctl.metrics.joint over whole arrays."""
    m = spec.metrics
    T = ax.controller.T
    e = xr - x1
    late = t >= m.late_start
    inside = np.nonzero(np.abs(sigma) <= m.reach_band)[0]
    k = int(inside[0])
    uw = u[k:]
    d = np.abs(fx - fl)
    j = int(np.argmax(d))
    step = ax.reference.position
    after = t >= ax.reference.time
    ae = np.abs(e[late])
    mid = 0.5 * (m.late_start + spec.duration)
    share = float(np.mean(np.abs(u[late]) >= spec.actuator.current_limit))
    ratio = float(np.max(ae)) / abs(step)
    env = float(np.max(ae[t[late] >= mid])) / float(np.max(ae[t[late] < mid]))
    settled = not (share > m.settle_saturation or (ratio > m.settle_error and env > 0.5))
    return {"ticks": len(t), "late_error_max": float(np.max(np.abs(e[late]))),
            "settled": settled, "late_saturated_share": share, "late_error_ratio": ratio, "late_envelope_ratio": env,
            "steady_state_error": float(abs(np.mean(e[late]))), "reached": True, "reaching_time": float(t[k]),
            "sigma_rms_after_reaching": float(np.sqrt(np.mean(sigma[k:] ** 2))),
            "overshoot": float(100 * max(0.0, float(np.max((x1[after] - xr[after]) * np.sign(step)))) / abs(step)),
            "control_tv_per_s": float(np.sum(np.abs(np.diff(uw))) / (len(uw) * T)),
            "control_hf_rms": hf_rms(uw, T, m.hf_cutoff),
            "fixed_float_max_diff": float(d[j]), "fixed_float_max_lsb": float(d[j] / IREF_LSB),
            "fixed_float_max_at": float(t[j])}


def test_joint_metrics_in_chunks_equal_the_whole_record():
    spec, _text, _res = prepare(EXPERIMENTS / "fig1c_eq42.yaml")
    ax = spec.axes[0]
    rng = random.Random(5)
    n = 4000
    T = ax.controller.T
    t = np.arange(n) * T
    x1 = 0.01 * (1 - np.exp(-t / 0.02)) + 1e-6 * np.sin(t * 900)
    xr = np.full(n, 0.01)
    sigma = 100 * (xr - x1) - np.gradient(x1, T)
    u = np.cumsum(np.array([rng.gauss(0, 0.3) for _ in range(n)]))
    fx = u + np.array([rng.gauss(0, 1e-5) for _ in range(n)])
    want = _joint_reference(spec, ax, t, x1, xr, sigma, u, fx, u)
    for seed in range(4):
        acc = JointMetrics(spec, ax, IREF_LSB)
        cuts = _cuts(n, random.Random(seed))
        for a, b in zip(cuts, cuts[1:]):
            acc.feed(t[a:b], x1[a:b], xr[a:b], sigma[a:b], u[a:b], fx[a:b], u[a:b])
        got = acc.result()
        assert got.pop("settle_problem") is None
        _close(got, want)
        acc.close()


def test_work_space_metrics_in_chunks_equal_the_whole_record(monkeypatch, tmp_path):
    """The record of a real Fig. 4 run (contacts, branch switches, the mass change), captured, then
    fed whole and in random chunks."""
    from smctl.sim import loop

    fed = []
    real_feed = WsMetrics.feed
    monkeypatch.setattr(WsMetrics, "feed", lambda self, cols: (fed.append(cols), real_feed(self, cols)))
    for name in ("fig4_compliance", "impedance"):
        fed.clear()
        spec, text, res = prepare(EXPERIMENTS / f"{name}.yaml")
        result = loop.run(res, tmp_path / f"{name}.mcap", text, progress=False, writer="inline")
        rec = {k: np.concatenate([c[k] for c in fed]) for k in REC_KEYS}
        whole = WsMetrics(spec)
        real_feed(whole, rec)
        want = whole.result()
        _close({k: v for k, v in result.metrics.items() if k in want}, want)
        n = len(rec["t"])
        for seed in range(3):
            acc = WsMetrics(spec)
            cuts = _cuts(n, random.Random(seed), k=12)
            for a, b in zip(cuts, cuts[1:]):
                real_feed(acc, {k: v[a:b] for k, v in rec.items()})
            _close(acc.result(), want)
            acc.close()
        if name == "fig4_compliance":  # the carried windows were exercised
            assert want["directions"][0]["contacts"] + want["directions"][1]["contacts"] > 0
            assert want["branch_switches"] > 0 and want["force_error_settled"] is not None
        else:
            assert want["impedance_residual"] is not None


def test_a_long_window_is_taken_in_segments_with_the_same_meaning():
    """Up to HF_SEGMENT samples the spectrum of the whole window; beyond, segments averaged: for a tone
    above the cut-off both give its RMS, a/sqrt(2); a tone below it gives ~0."""
    from smctl.metrics.joint import hf_rms_segments

    T = 1e-3
    for n in (5000, 20011):  # (20011: a prime length, as a window often is)
        k = np.arange(n)
        hi = 3.0 * np.sin(2 * np.pi * 210.0 * k * T) + 0.4
        lo = 3.0 * np.sin(2 * np.pi * 5.0 * k * T)
        whole = hf_rms_segments(lambda a, c: hi[a:a + c], n, T, 50.0)
        assert whole == hf_rms(hi, T, 50.0)  # one segment: exactly the whole window
        seg = hf_rms_segments(lambda a, c: hi[a:a + c], n, T, 50.0, segment=1024)
        assert seg == pytest.approx(3.0 / np.sqrt(2), rel=2e-3) and whole == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
        assert hf_rms_segments(lambda a, c: lo[a:a + c], n, T, 50.0, segment=1024) < 0.05
