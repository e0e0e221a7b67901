"""The interface between the run loop and a controller kind (joint space, work space, ...).

The loop (:mod:`smctl.sim.loop`) knows a controller only through these members; everything else of
a kind (its firmware nodes, HALs, float shadow, record, log channels) is its own.

Built as ``Kind(res, io, plant, firmware)``: the resolved spec, the run's :class:`~smctl.sim.runio.RunIO`
(bus and log: register the kind's log channels here), the plant (:mod:`smctl.plants`) and the
firmware backend (:mod:`smctl.sim.firmware`), which makes the firmware nodes.
"""

from __future__ import annotations

from typing import Protocol


class Host(Protocol):
    """The host node of a kind (:mod:`smctl.sim.host`): configures the nodes, runs the host cycle."""

    heartbeats: int

    def configure(self, t_ns: int) -> None:
        """Queue the start-up frames (parameters, commit, first setpoints, run) at ``t_ns``."""

    def sync(self, t_ns: int) -> None:
        """Queue the cycle's SYNC."""

    def send_setpoints(self, t_ns: int, t_ref_s: float) -> None:
        """Queue the cycle's setpoints, sampled at experiment time ``t_ref_s``."""

    def on_frame(self, can_id: int, data: bytes, t_ns: int) -> None:
        """A frame the host received."""


class Controller(Protocol):
    kind: str  # the controller kind's name (smctl.spec.experiment.controller_kind)
    n_axes: int  # axis topics /axis0 .. /axis<n-1>
    host: Host
    plant: object  # the plant it was built with (smctl.plants)

    def on_frame(self, can_id: int, data: bytes, t_ns: int) -> None:
        """A frame the firmware side of the bus received (every node of the kind sees it)."""

    def set_now(self, t_ns: int) -> None:
        """The time the nodes' HALs send frames at (bus events between ticks)."""

    def metadata(self) -> dict:
        """The kind's keys of the ``smctl.run`` metadata (``law``, ...)."""

    def configured_message(self, t0: int) -> str:
        """The ``/events`` text once the nodes are configured."""

    def tick(self, t_ns: int, t: float, logged: bool) -> list:
        """One control tick at log time ``t_ns`` (experiment time ``t`` s): the firmware nodes, the
        float shadow on the same samples, the record, and (``logged``) the axis messages. Returns the
        actuator commands that drive the plant over the next period (one per joint)."""

    def diverged(self) -> bool:
        """The plant's state has left every plausible range (the run stops as failed)."""

    def ticks_done(self) -> int:
        """Ticks recorded so far (where an interrupted run stopped)."""

    def flush(self, T: float) -> None:
        """Hand the record of the ticks since the last flush to the metrics, cut to the ticks complete in
        every column (the loop calls it every 65536 ticks with Ctrl-C held, and at the end: memory stays
        bounded however long the run)."""

    def metrics(self) -> tuple:
        """``(first, last)`` dicts of the kind's metrics: before and after the run's common ones."""

    def close(self) -> None:
        """Release what the metrics hold (temporary files); the loop calls it however the run ends."""

    def node_counters(self) -> dict:
        """``drive_rx_bad``, ``drive_status`` of the firmware nodes."""
