"""The control laws of the drive, integer-only: one instance, one init, one step (CMSIS style).

Scaling and overflow behaviour
------------------------------
Inputs: position error ``e`` in position units (2**-24 rev, int32, clipped to ``ERR_MAX`` by the
caller), measured current in iref LSB (Q16 A). Error taps ``A0..A3`` are int32 with ``A_SHIFT``
fractional bits, current taps ``C0..C2`` int32 with ``C_SHIFT`` (>= A_SHIFT) fractional bits.
The current products are accumulated in 64 bits, rounded (half up) to A_SHIFT fractional bits, added
to the error products in a 64-bit accumulator whose headroom the parameter compiler proves
(``Compiled.headroom_bits``); the sum is rounded (half up) to an integer LSB, then saturated to
``+-I_MAX``: never wrapped.

What is stored, and why: the law keeps the exact integer errors ``e(k-1..k-3)`` and currents
``x(k-1..k-2)`` (inputs, not derived values, so nothing is truncated and fed back) and, for
``base: previous``, the previous output as it was applied after saturation, which gives anti-windup (docs/paper.md,
section 4, "Saturation") and no drift from truncation (the CMSIS q15 PID flaw is feeding back a truncated
internal value; here the fed-back value is the applied output itself).

Sigma, for reporting and for the sign law, is ``S0 e + S1 e1 + S2 e2 + SI (x0 - x1)`` in
position units per second with ``SIG_Q`` fractional bits (int64).
"""

from .fixedpoint import acc_round_sat, sat, shr_round
from .registers import (
    BASE_PREVIOUS, LAW_EQ42, LAW_SIGN, R_A0, R_A1, R_A2, R_A3, R_A_SHIFT, R_BASE, R_C0, R_C1, R_C2, R_C_SHIFT,
    R_F_SIGN, R_I_MAX, R_LAW, R_S0, R_S1, R_S2, R_SI,
)


class LawState:
    """Law instance: coefficients (set atomically by :meth:`init`) and state."""

    __slots__ = (
        "law", "base", "a0", "a1", "a2", "a3", "a_shift", "c0", "c1", "c2", "c_shift", "s0", "s1", "s2",
        "si", "i_max", "f_sign", "e1", "e2", "e3", "x1", "x2", "iref", "sigma", "clipped", "started",
    )

    def __init__(self):
        self.init({})

    def init(self, reg):
        """Take coefficients from a register set (index -> int, registers.py) and reset the state."""
        g = reg.get
        self.law = g(R_LAW, 0)
        self.base = g(R_BASE, 0)
        self.a0, self.a1, self.a2, self.a3 = g(R_A0, 0), g(R_A1, 0), g(R_A2, 0), g(R_A3, 0)
        self.a_shift = g(R_A_SHIFT, 0)
        self.c0, self.c1, self.c2 = g(R_C0, 0), g(R_C1, 0), g(R_C2, 0)
        self.c_shift = g(R_C_SHIFT, 0)
        self.s0, self.s1, self.s2, self.si = g(R_S0, 0), g(R_S1, 0), g(R_S2, 0), g(R_SI, 0)
        self.i_max = g(R_I_MAX, 0)
        self.f_sign = g(R_F_SIGN, 0)
        self.reset()

    def reset(self):
        self.e1 = self.e2 = self.e3 = 0
        self.x1 = self.x2 = 0
        self.iref = 0
        self.sigma = 0
        self.clipped = 0
        self.started = 0

    def step(self, e0, i_meas):
        """One control step: error ``e0`` (position units), measured current (Q16 A) -> iref (Q16 A).

        ``x0``, the current of the last interval, is the measured current (base: measured) or the
        previous output (base: previous). At the first step after a reset the histories are set
        to the present samples (bumpless start: no derivative kick from before the law ran).
        """
        x0 = self.iref if self.base == BASE_PREVIOUS else i_meas
        if not self.started:
            self.e1 = self.e2 = self.e3 = e0
            self.x1 = self.x2 = x0
            self.started = 1
        e1 = self.e1
        e2 = self.e2
        x1 = self.x1
        self.sigma = self.s0 * e0 + self.s1 * e1 + self.s2 * e2 + self.si * (x0 - x1)
        law = self.law
        if law == LAW_EQ42:
            acc_i = self.c0 * x0 + self.c1 * x1 + self.c2 * self.x2
            acc = (self.a0 * e0 + self.a1 * e1 + self.a2 * e2 + self.a3 * self.e3
                   + shr_round(acc_i, self.c_shift - self.a_shift))
            iref, clipped = acc_round_sat(acc, self.a_shift, -self.i_max, self.i_max)
        elif law == LAW_SIGN:
            sigma = self.sigma
            if sigma > 0:
                iref = self.f_sign
            elif sigma < 0:
                iref = -self.f_sign
            else:
                iref = 0
            clipped = 1 if (iref > self.i_max or iref < -self.i_max) else 0
            iref = sat(iref, -self.i_max, self.i_max)
        else:
            iref = 0
            clipped = 0
        self.e3 = e2
        self.e2 = e1
        self.e1 = e0
        self.x2 = x1
        self.x1 = x0
        self.iref = iref
        self.clipped = clipped
        return iref
