"""The run's timing grid and its CAN traffic, checked the same way for every controller kind.

Times are whole nanoseconds; the bus must carry the worst-case traffic (Davis et al. stuffing) on
average, and the heaviest host cycle must fit in one host period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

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


#: the standard CAN bitrates (CiA 301), the ones bus advice offers
STANDARD_BITRATES = (10_000, 20_000, 50_000, 125_000, 250_000, 500_000, 800_000, 1_000_000)


def _s(value_ns) -> str:
    """ns as the seconds a spec field takes (0.00119)."""
    return f"{value_ns / NS:g}"


def _but(notes) -> str:
    """What does not help, after the changes that do."""
    return f"; whereas {' and '.join(notes)}" if notes else ""


def check_cycle(spec, file, host_ns, bit_ns, n_nodes, setpoint_bytes, setpoints_per_node, tlm_bytes, tlm_frames):
    """The heaviest host cycle must fit in one host period: SYNC, every node's setpoints, the
    telemetry of the nodes answering that SYNC (staggered: ceil(n / divider) of them) and one
    heartbeat (staggered too). Otherwise a setpoint can miss the next SYNC and a reference step is
    skipped, which the law's difference turns into a kick.

    The error states the changes that fit, each alone: the shortest host period (whole µs), the
    lowest standard bitrate, and the smallest telemetry divider where a larger one helps at all (with
    one drive it does not: every SYNC it answers carries all its telemetry). Each offered change also
    keeps the average load within the bus (estimated here from the same frames; :func:`traffic` checks
    the exact figure)."""
    div = spec.can.telemetry_divider
    hb_bits = worst_case_bits(P.FMT_HEARTBEAT.size)
    fixed_bits = worst_case_bits(0) + n_nodes * setpoints_per_node * worst_case_bits(setpoint_bytes)
    tlm_bits = tlm_frames * worst_case_bits(tlm_bytes)

    def heaviest(k):
        return fixed_bits + -(-n_nodes // k) * tlm_bits + hb_bits

    hb_per_s = Fraction(n_nodes * hb_bits * NS, ns(spec.can.heartbeat_period, file, "can.heartbeat_period"))

    def average(k):  # bits per host cycle, on average
        return Fraction(fixed_bits) + Fraction(n_nodes * tlm_bits, k)

    def load_fits(bitrate, host, k):  # average bits per second within the bitrate
        return average(k) * NS / host + hb_per_s <= bitrate

    bits = heaviest(div)
    if bits * bit_ns <= host_ns:
        return
    fixes, notes = [], []
    # the divider: the smallest larger one that fits, if any does (beyond n_nodes nothing changes)
    ks = [k for k in range(div + 1, max(div, n_nodes) + 1) if heaviest(k) * bit_ns <= host_ns
          and load_fits(spec.can.bitrate, host_ns, k)]
    if ks:
        fixes.append(("can.telemetry_divider", f"can.telemetry_divider: {ks[0]} (the cycle then needs "
                                               f"{heaviest(ks[0])} bits)"))
    elif heaviest(max(div, n_nodes)) == bits:
        why = ("one drive answers every SYNC it is due on with all its telemetry" if n_nodes == 1
               else "one drive already answers each SYNC")
        notes.append(f"can.telemetry_divider does not help ({why})")
    else:
        notes.append(f"can.telemetry_divider does not help enough (at {n_nodes}, one drive per SYNC, the cycle "
                     f"still needs {heaviest(n_nodes)} bits)")
    # the host period: the heaviest cycle's time, in whole microseconds (longer if the load needs it)
    if hb_per_s < spec.can.bitrate:
        need = max(Fraction(bits * bit_ns), average(div) * NS / (spec.can.bitrate - hb_per_s))
        fixes.append(("can.host_period", f"can.host_period: {_s(math.ceil(need / 1000) * 1000)} (or longer)"))
    else:
        notes.append(f"a longer can.host_period does not help (the heartbeats alone need "
                     f"{float(hb_per_s) / 1000:.1f} kbit/s)")
    # the bitrate: the lowest standard one at which the cycle fits
    rates = [b for b in STANDARD_BITRATES if b > spec.can.bitrate and NS % b == 0
             and bits * (NS // b) <= host_ns and load_fits(b, host_ns, div)]
    if rates:
        fixes.append(("can.bitrate", f"can.bitrate: {rates[0]} (or higher)"))
    else:
        notes.append(f"no standard bitrate (can.bitrate up to {STANDARD_BITRATES[-1] // 1000} kbit/s) fits "
                     f"{bits} bits in {host_ns / 1e6:g} ms")
    field = fixes[0][0] if fixes else "can.host_period"
    offer = ("; ".join(text for _f, text in fixes) if fixes else "none of can.host_period, can.bitrate, "
             "can.telemetry_divider alone")
    raise UserError(
        file, field,
        f"expected the heaviest host cycle to fit in one host period: it needs {bits} bits "
        f"({bits * bit_ns / 1e6:.3f} ms at {spec.can.bitrate / 1000:g} kbit/s, worst-case stuffing) but the host "
        f"period is {host_ns / 1e6:g} ms. Changes that fit, each alone: {offer}"
        + _but(notes))


def traffic(spec, file, g: Grid, cycle_bits, frames_per_cycle, n_heartbeats):
    """(worst-case bits/s, frames/s, load as a fraction of the bitrate) of ``cycle_bits`` (worst-case
    bits per host cycle, on average) plus the heartbeats; UserError if the bus cannot carry it.

    The error states the changes that fit, each alone: the lowest standard bitrate, the shortest
    heartbeat period (a whole number of control periods: the drive counts it in ticks) and the
    shortest host period (whole µs), or why one cannot help (the heartbeats alone, or the host cycles
    alone, overload the bus)."""
    hb_bits = worst_case_bits(P.FMT_HEARTBEAT.size)
    cycle_frac = Fraction(cycle_bits).limit_denominator(10**6)  # (an average: a fraction of a bit)
    cycle_part = cycle_frac * NS / g.host_ns  # bits/s
    hb_part = Fraction(n_heartbeats * hb_bits * NS, g.hb_ns)
    bits_per_s = cycle_bits * NS / g.host_ns + n_heartbeats * hb_bits * NS / g.hb_ns
    frames_per_s = frames_per_cycle * NS / g.host_ns + n_heartbeats * NS / g.hb_ns
    load = bits_per_s / spec.can.bitrate
    if load > 1.0:
        rate = spec.can.bitrate
        fixes, notes = [], []
        rates = [b for b in STANDARD_BITRATES if b > rate and NS % b == 0 and cycle_part + hb_part <= b]
        if rates:
            fixes.append(f"can.bitrate: {rates[0]} (or higher)")
        else:
            notes.append(f"no standard bitrate (can.bitrate up to {STANDARD_BITRATES[-1] // 1000} kbit/s) carries it")
        if cycle_part < rate:
            hb_ns = math.ceil(Fraction(n_heartbeats * hb_bits * NS) / (rate - cycle_part) / g.T_ns) * g.T_ns
            fixes.append(f"can.heartbeat_period: {_s(hb_ns)} (or longer)")
        else:
            notes.append(f"a longer can.heartbeat_period does not help (the host cycles alone need "
                         f"{float(cycle_part) / 1000:.1f} kbit/s)")
        if hb_part < rate:
            host = math.ceil(cycle_frac * NS / (rate - hb_part) / 1000) * 1000
            fixes.append(f"can.host_period: {_s(host)} (or longer)")
        else:
            notes.append(f"a longer can.host_period does not help (the heartbeats alone need "
                         f"{float(hb_part) / 1000:.1f} kbit/s)")
        raise UserError(
            file, "can.bitrate",
            f"expected a bus that carries this traffic: it needs {bits_per_s / 1000:.1f} kbit/s worst case "
            f"({cycle_bits:.0f} bits per {spec.can.host_period * 1e3:g} ms host cycle plus heartbeats), the bus carries "
            f"{rate / 1000:g} kbit/s ({100 * load:.0f} %). Changes that fit, each alone: "
            f"{'; '.join(fixes) if fixes else 'none of can.bitrate, can.heartbeat_period, can.host_period'}"
            + _but(notes))
    return bits_per_s, frames_per_s, load
