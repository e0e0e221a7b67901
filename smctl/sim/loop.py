"""One run: the tick loop every kind of run goes through.

:func:`run` assembles a run from its parts: the timed python-can bus and the log
(:class:`~smctl.sim.runio.RunIO`), the plant (:mod:`smctl.plants`, by ``plant.kind``), the
controller kind (:mod:`smctl.sim.controllers`: its firmware nodes behind their HALs, made by a
firmware backend, :mod:`smctl.sim.firmware`; its float shadow; its host) and the event pump. It
configures the firmware over CAN, then steps :func:`ticks` (or the fast path of
:mod:`smctl.sim.fastpath` where it applies), and at the end writes the metrics.

Simulated time is integer nanoseconds. The firmware's control ticks are the fastest events and are
iterated directly; the sparse events (bus completions, host cycles) are processed by the event pump
before each tick. Time origin: the host configures the firmware from sim time 0 (parameters, commit,
first setpoint, run); the plant is held at rest meanwhile. The experiment's t = 0 is the completion
of the first SYNC, t0, aligned to the host-cycle grid; the control grid is t0 + k T. Every logged
message has ``log_time`` = sim ns since the run start and a field ``t`` = experiment time in s.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

from smctl.runlog import contract as L
from smctl import _progress
from smctl._signals import sigint_held, sigint_ignored
from smctl.sim import controllers, fastpath
from smctl.sim.firmware import backend
from smctl.plants import make_plant
from smctl.sim.runio import BusUnavailable, EventPump, RunIO  # noqa: F401  (BusUnavailable: raised by run)


@dataclass
class RunResult:
    status: str  # "ok" | "interrupted" | "failed"
    metrics: dict
    stopped_at: float | None = None  # experiment time where the run stopped, s
    message: str = ""
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)


def run(res, mcap_path, spec_text: str, progress: bool | None = None, writer: str = "auto",
        firmware: str = "python", start_time=None) -> RunResult:
    """Run a resolved spec, writing the MCAP log to ``mcap_path``.

    ``start_time``: the wall-clock time of log time 0 (an aware datetime or ISO 8601 text), recorded
    as metadata ``smctl.run`` -> ``start_time`` and added to the frames' times by the exports; the
    spec's ``log.start_time`` if it has one, else this, else now. It is the log's only input besides
    the spec and its seed: the same three give the same file, byte for byte.

    ``writer``: where the log is encoded (:func:`smctl.runlog.writer_process.open_log`: "auto",
    "process" or "inline"; the file is the same either way); ``firmware``: the firmware backend
    (:mod:`smctl.sim.firmware`). The log is finished however the run ends (an exception included).
    Raises :class:`~smctl.sim.runio.BusUnavailable` if the spec's CAN interface cannot be opened
    (nothing is written then).
    """
    wall0 = time.perf_counter()
    fw = backend(firmware)
    io = RunIO(res.spec, mcap_path, writer)
    parts = []  # the controller, once built (closed however the run ends: its metrics' temporary files)
    try:
        return _run(res, io, spec_text, progress, wall0, fw, parts, start_time)
    finally:
        try:
            for ctl in parts:
                ctl.close()
        finally:
            io.close()


def ticks(ctl, pump, n, T_ns, T, t0, decim, prog, event):
    """Step ``n`` control ticks: events, the controller's tick, the plant. (status, stop_k, message)."""
    plant = ctl.plant
    tick = ctl.tick
    run_until = pump.run_until
    scheduled = plant.scheduled_events()
    for k in range(n):
        t_ns = t0 + k * T_ns
        run_until(t_ns)
        t = k * T
        while scheduled and scheduled[0][0] <= t + 1e-12:  # (the plant applies them in this tick's advance)
            event(t_ns, 2, scheduled.pop(0)[1])
        us = tick(t_ns, t, k % decim == 0)
        if k & 0x3FFF == 0:
            prog.update(k)
            if k and not k & 0xFFFF:  # the record of the last 65536 ticks goes to the metrics (bounded memory)
                with sigint_held():  # (a Ctrl-C in the middle would feed a chunk twice, or lose it)
                    ctl.flush(T)
            if ctl.diverged():
                return "failed", k, f"diverged at t = {t:.6f} s (q = {plant.q!r})"
        plant.advance(t, T, us)
    pump.drain(t0 + n * T_ns)
    return "ok", n, ""


def _run(res, io, spec_text, progress, wall0, fw, parts, start_time=None) -> RunResult:
    spec = res.spec
    log, bus, event = io.log, io.bus, io.event
    plant = make_plant(spec)
    ctl = controllers.build(res, io, plant, fw)
    parts.append(ctl)
    host = ctl.host
    bus.attach("drive", ctl.on_frame)
    bus.attach("host", host.on_frame)

    # ---- configuration phase (plant held at rest)
    host.configure(0)
    cfg_end = io.configure(ctl.set_now)
    t0, phase_ns = io.cycle_timing(res, cfg_end)
    meta = io.base_metadata(res, spec, spec_text, t0, phase_ns, ctl.n_axes, start_time)
    meta.update(ctl.metadata())
    log.metadata(L.RUN_METADATA, meta)
    event(0, 2, ctl.configured_message(t0))

    # ---- the ticks
    T_ns, n = res.T_ns, res.n_ticks
    T = T_ns / 1e9
    pump = EventPump(bus, host, t0, phase_ns, res.host_ns, ctl.set_now)
    busy0, frames0 = bus.busy_ns, io.frames
    # the run's progress in ticks (smctl._progress: a bar where the command line draws one, for a run
    # expected to take a few seconds; progress=False: never); ticks_done tells it how far the run is
    # between the loop's own reports, which come every 16384 ticks only
    prog = _progress.task(f"simulating {spec.name}", 0 if progress is False else n, "ticks", ctl.ticks_done)
    loop = fastpath.select(ctl) or ticks
    status, stop_k, message = "ok", n, ""
    try:
        status, stop_k, message = loop(ctl, pump, n, T_ns, T, t0, spec.log.decimation, prog, event)
    except KeyboardInterrupt:
        status = "interrupted"
        stop_k = ctl.ticks_done()
        message = f"interrupted at t = {stop_k * T:.6f} s"
    finally:
        prog.close()
        if message:
            event(t0 + stop_k * T_ns, 4 if status == "failed" else 3, message)
        bus.shutdown()

    with sigint_ignored():  # the run is complete: a Ctrl-C now would only lose its end
        ctl.flush(T)
        m, tail = ctl.metrics()
        span = max(1, stop_k * T_ns)
        m["frames"] = io.frames
        m["frames_during_run"] = io.frames - frames0
        m["bus_load_percent"] = 100.0 * (bus.busy_ns - busy0) / span
        m["heartbeats_received"] = host.heartbeats
        m.update(ctl.node_counters())
        m.update(tail)
        log.metadata(L.RESULT_METADATA, {"status": status, "message": message, "metrics": json.dumps(m)})
        log.close()
    return RunResult(status=status, metrics=m, stopped_at=stop_k * T if status != "ok" else None,
                     message=message, wall_s=time.perf_counter() - wall0)
