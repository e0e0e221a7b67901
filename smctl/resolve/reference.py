"""The references a spec asks for must fit the setpoint frames that carry them."""

from __future__ import annotations

import math

from smctl.errors import UserError


def reference_bounds(ref):
    """(largest |position|, largest |velocity|) a reference of this spec can take (make_reference's cases)."""
    off = abs(ref.offset)
    if ref.kind in ("cosine", "sine"):
        return off + abs(ref.amplitude), abs(ref.amplitude) * 2.0 * math.pi * ref.frequency
    if ref.kind == "step":
        return max(off, abs(ref.offset + ref.position)), 0.0
    if ref.kind == "ramp":
        return max(off, abs(ref.offset + ref.position)), ref.rate
    return off, 0.0


def check_reference_range(file, field, ref, lsb, unit, velocity=True):
    """A reference the Setpoint frame's int32 signals (scale ``lsb``) cannot carry is bad input."""
    limit = (2**31 - 1) * lsb
    pos, vel = reference_bounds(ref)
    if not pos <= limit:  # (NaN too)
        raise UserError(file, field, f"expected a reference within +-{limit:.6g} {unit} (the Setpoint frame's "
                                     f"int32 at {lsb:.6g} {unit} per count), got up to {pos:g} {unit}")
    if velocity and not vel <= limit:
        raise UserError(file, field, f"expected a reference velocity within +-{limit:.6g} {unit}/s (the Setpoint "
                                     f"frame's int32), got up to {vel:g} {unit}/s")
