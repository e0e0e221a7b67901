"""The run's timing grid and its CAN traffic, checked the same way for every controller kind.

Times are whole nanoseconds; the bus must carry the worst-case traffic (Davis et al. stuffing) on
average, and the heaviest host cycle must fit in one host period.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_model import protocol as P

from smctl.bus.bits import worst_case_bits
from smctl.errors import UserError

NS = 1_000_000_000


def ns(value, file, name):
    """``value`` s as a positive whole number of ns; UserError naming ``name`` otherwise."""
    ns = value * NS
    r = round(ns)
    if r <= 0 or abs(ns - r) > 1e-6 * max(1.0, abs(ns)) + 1e-3:
        raise UserError(file, name, f"expected a positive whole number of nanoseconds, got {value!r} s")
    return int(r)


@dataclass
class Grid:
    T_ns: int  # control period
    n_ticks: int
    host_ns: int  # host cycle
    hb_ns: int  # heartbeat period
    bit_ns: int  # CAN bit time


def grid(spec, file, T, T_field) -> Grid:
    """The timing of a run with control period ``T`` (s, from the spec field ``T_field``)."""
    T_ns = ns(T, file, T_field)
    host_ns = ns(spec.can.host_period, file, "can.host_period")
    hb_ns = ns(spec.can.heartbeat_period, file, "can.heartbeat_period")
    dur_ns = ns(spec.duration, file, "duration")
    if dur_ns % T_ns:
        raise UserError(file, "duration", f"expected a whole number of control periods T = {T} s, got {spec.duration} s")
    if NS % spec.can.bitrate:
        raise UserError(file, "can.bitrate", f"expected a bitrate whose bit time is a whole number of ns (e.g. 125000, "
                                             f"250000, 500000, 1000000), got {spec.can.bitrate}")
    return Grid(T_ns=T_ns, n_ticks=dur_ns // T_ns, host_ns=host_ns, hb_ns=hb_ns, bit_ns=NS // spec.can.bitrate)


def check_cycle(spec, file, host_ns, bit_ns, n_nodes, setpoint_bytes, setpoints_per_node, tlm_bytes, tlm_frames):
    """The heaviest host cycle must fit in one host period: SYNC, every node's setpoints, the
    telemetry of the nodes answering that SYNC (staggered: ceil(n / divider) of them) and one
    heartbeat (staggered too). Otherwise a setpoint can miss the next SYNC and a reference step is
    skipped, which the law's difference turns into a kick."""
    div = spec.can.telemetry_divider
    answering = -(-n_nodes // div)
    bits = (worst_case_bits(0) + n_nodes * setpoints_per_node * worst_case_bits(setpoint_bytes)
            + answering * tlm_frames * worst_case_bits(tlm_bytes) + worst_case_bits(P.FMT_HEARTBEAT.size))
    if bits * bit_ns > host_ns:
        raise UserError(
            file, "can.telemetry_divider",
            f"the heaviest host cycle needs {bits} bits ({bits * bit_ns / 1e6:.3f} ms at {spec.can.bitrate / 1000:g} kbit/s, "
            f"worst-case stuffing) but the host period is {host_ns / 1e6:g} ms; expected a larger can.telemetry_divider "
            f"(now {div}), a higher can.bitrate or a longer can.host_period")


def traffic(spec, file, g: Grid, cycle_bits, frames_per_cycle, n_heartbeats):
    """(worst-case bits/s, frames/s, load as a fraction of the bitrate) of ``cycle_bits`` (worst-case
    bits per host cycle, on average) plus the heartbeats; UserError if the bus cannot carry it."""
    bits_per_s = cycle_bits * NS / g.host_ns + n_heartbeats * worst_case_bits(P.FMT_HEARTBEAT.size) * NS / g.hb_ns
    frames_per_s = frames_per_cycle * NS / g.host_ns + n_heartbeats * NS / g.hb_ns
    load = bits_per_s / spec.can.bitrate
    if load > 1.0:
        raise UserError(
            file, "can.bitrate",
            f"the bus cannot carry this traffic: it needs {bits_per_s / 1000:.1f} kbit/s worst case "
            f"({cycle_bits:.0f} bits per {spec.can.host_period * 1e3:g} ms host cycle plus heartbeats), the bus carries "
            f"{spec.can.bitrate / 1000:g} kbit/s ({100 * load:.0f} %); expected a higher can.bitrate, a longer "
            f"can.host_period or a larger can.telemetry_divider",
        )
    return bits_per_s, frames_per_s, load
