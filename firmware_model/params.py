"""Parameter compiler: float design gains -> the drive's integer registers.

This is what a host does before flashing or sending parameters over CAN; it is the only place
where floats meet the firmware, and it is kept apart from the runtime code (the integer check
exempts modules named ``params*``).

Law (42) with the ``T^-1`` erratum is law (20) with ``B2 = G Bi``:

    u(k) = sat[ x(k) + K1 sigma(k) - K0 sigma(k-1) ],  K1 = (1 + T d) / (G Bi T),  K0 = 1 / (G Bi T)

where ``x(k)`` is the current of the last interval: the measured current (``base: measured``,
as printed) or the previous output (``base: previous``). sigma = C e + de/dt needs the error's
derivative, which the paper leaves to "very simple estimation techniques". Two are offered:

* ``difference``: de/dt ~ (e(k) - e(k-1)) / T. Then the law is the three-tap filter of
  docs/paper.md (section 6): a0 = K1 (C + 1/T), a1 = -(K1/T + K0 (C + 1/T)), a2 = K0/T.
  It is exact for the *average* velocity of the last interval, which lags the sample instant by
  T/2: with C = 100, d = 800, T = 1 ms (Fig. 1c) this loop is unstable (eigenvalue modulus 1.12).
* ``zoh``: the velocity at the sample instant of a double integrator driven by a held current,
  de/dt(k) ~ (3 e(k) - 4 e(k-1) + e(k-2)) / (2T) - (T G Bi / 4) (x(k) - x(k-1)), exact when the
  load is constant over two periods. It gives the closed-loop eigenvalues of an exact velocity
  sample (0.10 +- 0.21j and 1 - C T for Fig. 1c).

Either way the runtime is one finite impulse response on the error and current histories:

    u(k) = sat[ sum_j a_j e(k-j) (j = 0..3) + sum_j c_j x(k-j) (j = 0..2) ]

The error taps are in iref LSB (2**-16 A) per position unit (2**-24 rev), scaled by
``2**A_SHIFT``, A_SHIFT the largest shift for which every tap fits an int32; the current taps are
dimensionless, scaled by ``2**C_SHIFT`` (30), and rounded so that they sum to exactly 1 (so a
constant current passes through without a quantisation offset). The firmware multiplies int32
taps by int32 samples into a 64-bit accumulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .registers import (
    BASE_MEASURED,
    BASE_PREVIOUS,
    DERIV_DIFFERENCE,
    DERIV_ZOH,
    INDEX,
    IREF_Q,
    LAW_EQ42,
    LAW_OFF,
    LAW_SIGN,
    POS_BITS_PER_REV,
)

INT32_MAX = (1 << 31) - 1
ACC_BITS = 64
C_SHIFT = 30
MAX_SIG_Q = 16

IREF_LSB = 2.0**-IREF_Q  # A
POS_LSB = 2.0 * math.pi / 2**POS_BITS_PER_REV  # rad
CAN_CURRENT_LSB = 2.0**-10  # A, int16 on the wire
CAN_POS_LSB = POS_LSB  # rad, int32 on the wire
CAN_CURRENT_MAX = 32767 * CAN_CURRENT_LSB


class CompileError(ValueError):
    """A design that the integer formats cannot carry. ``field`` names the spec field."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


@dataclass
class Design:
    """Float design of one axis's law, in SI units."""

    law: str  # "off" | "sign" | "eq42"
    T: float  # s
    C: float = 0.0  # 1/s
    d: float = 0.0  # 1/s
    gain: float = 1.0  # nominal G*Bi, (m/s^2 or rad/s^2) per A
    F: float = 0.0  # A, sign-law amplitude
    base: str = "measured"
    derivative: str = "difference"  # "difference" | "zoh"
    current_limit: float = 20.0  # A
    encoder_bits: int = 23
    adc_bits: int = 12
    adc_range: float = 40.0  # +-A full scale
    err_max: float = 0.5  # rad, clip of the position error before the MAC
    heartbeat_period: float = 0.1  # s
    watchdog: float = 0.0  # s, 0 = off
    telemetry_divider: int = 1


@dataclass
class Compiled:
    values: dict[int, int]  # register index -> int32
    formats: dict[str, str]  # human-readable Q formats
    lsb: dict[str, float]  # SI value of one LSB of every raw logged quantity
    headroom_bits: float  # free bits of the 64-bit accumulator at the worst case
    coef_error_lsb: float  # bound of the tap quantisation error on iref, in iref LSB
    taps_si: dict[str, float] = field(default_factory=dict)  # a0, a1, a2 in A/rad
    index: dict[str, int] | None = None  # register map (default: the drive's INDEX)

    def named(self) -> dict[str, int]:
        names = {v: k for k, v in (self.index or INDEX).items()}
        return {names[i]: v for i, v in sorted(self.values.items())}


def sigma_taps(T: float, C: float, gain: float, derivative: str) -> tuple[list[float], float]:
    """sigma(k) = sum_j s_j e(k-j) + s_i (x(k) - x(k-1)): ([s0, s1, s2] in 1/s, s_i in rad/s per A)."""
    if derivative == "zoh":
        return [C + 1.5 / T, -2.0 / T, 0.5 / T], -T * gain / 4.0
    return [C + 1.0 / T, -1.0 / T, 0.0], 0.0


def taps(T: float, C: float, d: float, gain: float, derivative: str = "difference"):
    """Error taps a0..a3 (A per rad) and current taps c0..c2 (dimensionless) of law (20)/(42)."""
    k1 = (1.0 + T * d) / (gain * T)
    k0 = 1.0 / (gain * T)
    s, si = sigma_taps(T, C, gain, derivative)
    a = [k1 * s[0], k1 * s[1] - k0 * s[0], k1 * s[2] - k0 * s[1], -k0 * s[2]]
    c = [1.0 + k1 * si, -k1 * si - k0 * si, k0 * si]
    return a, c


def _largest_shift(values: list[float], limit: int, max_shift: int) -> int | None:
    """Largest s in [0, max_shift] with |round(v * 2**s)| <= limit for all v, or None."""
    for s in range(max_shift, -1, -1):
        if all(abs(round(v * 2**s)) <= limit for v in values):
            return s
    return None


def compile_design(ds: Design) -> Compiled:
    """Compile a float design into integer registers; raise CompileError if it does not fit."""
    if not 1 <= ds.encoder_bits <= POS_BITS_PER_REV:
        raise CompileError(
            "sensors.encoder_bits",
            f"expected 1..{POS_BITS_PER_REV} bits per revolution (position unit is 2**-24 rev), got {ds.encoder_bits}",
        )
    if ds.current_limit >= ds.adc_range:
        raise CompileError(
            "actuator.current_limit",
            f"expected a limit below the current ADC range {ds.adc_range} A, got {ds.current_limit} A",
        )
    if ds.current_limit > CAN_CURRENT_MAX:
        raise CompileError(
            "actuator.current_limit",
            f"expected at most {CAN_CURRENT_MAX:.3f} A (the CAN current signal is int16 at 2**-10 A), got {ds.current_limit} A",
        )
    law = {"off": LAW_OFF, "sign": LAW_SIGN, "eq42": LAW_EQ42}[ds.law]
    base = {"measured": BASE_MEASURED, "previous": BASE_PREVIOUS}[ds.base]
    adc_lsb = 2.0 * ds.adc_range / 2**ds.adc_bits
    adc_gain = adc_lsb / IREF_LSB
    if abs(adc_gain - round(adc_gain)) > 1e-9 * max(1.0, adc_gain) or round(adc_gain) < 1:
        raise CompileError(
            "sensors.current_adc_range",
            f"expected 2*range/2**bits to be a whole number of 2**-16 A (e.g. 40 A with 12 bits), got LSB {adc_lsb} A",
        )
    i_max = round(ds.current_limit / IREF_LSB)
    f_sign = round(ds.F / IREF_LSB)
    if f_sign > INT32_MAX:
        raise CompileError("controller.F", f"expected |F| < {INT32_MAX * IREF_LSB:.0f} A, got {ds.F}")
    err_max = min(round(ds.err_max / POS_LSB), (1 << 30))

    # sigma = sum s_j e(k-j) + s_i (x(k) - x(k-1)), position units per second, Q SIG_Q
    s_si, si_si = sigma_taps(ds.T, ds.C, ds.gain, ds.derivative)
    si_units = si_si * IREF_LSB / POS_LSB  # position units/s per iref LSB
    sig_q = _largest_shift(s_si + [si_units], INT32_MAX, MAX_SIG_Q)
    if sig_q is None:
        raise CompileError(
            "controller.T",
            f"expected C and 1/T to fit an int32 (T >= {2 / INT32_MAX:.3g} s); got T={ds.T}, C={ds.C}",
        )
    s_int = [round(v * 2**sig_q) for v in s_si]
    si_int = round(si_units * 2**sig_q)

    a_shift = 0
    c_shift = C_SHIFT
    a_int = [0, 0, 0, 0]
    c_int = [0, 0, 0]
    a_si = [0.0] * 4
    c_si = [0.0] * 3
    headroom = float(ACC_BITS - 1)
    coef_err = 0.0
    if law == LAW_EQ42:
        a_si, c_si = taps(ds.T, ds.C, ds.d, ds.gain, ds.derivative)
        a_lsb = [a * POS_LSB / IREF_LSB for a in a_si]  # iref LSB per position unit
        shift = _largest_shift(a_lsb, INT32_MAX, c_shift)
        if shift is None:
            worst = max(abs(a) for a in a_lsb)
            raise CompileError(
                "controller.d",
                f"expected error taps that fit an int32 (|a| <= 2**31 LSB per position unit); the largest is {worst:.3g}"
                f" LSB/unit (T={ds.T}, C={ds.C}, d={ds.d}, gain={ds.gain})",
            )
        a_shift = shift
        a_int = [round(a * 2**shift) for a in a_lsb]
        c_int = [round(c * 2**c_shift) for c in c_si]
        c_int[1] = (1 << c_shift) - c_int[0] - c_int[2]  # sum exactly 1
        if max(abs(c) for c in c_int) > INT32_MAX:
            raise CompileError("controller.d", f"expected current taps below 2 in magnitude, got {c_si} (T*d too large)")
        base_max = round(ds.adc_range / IREF_LSB)
        acc_max = sum(abs(a) for a in a_int) * err_max + (sum(abs(c) for c in c_int) * base_max >> (c_shift - a_shift))
        headroom = (ACC_BITS - 1) - math.log2(max(acc_max, 1))
        if headroom < 1.0:
            raise CompileError(
                "controller.err_max",
                f"expected the 64-bit accumulator to keep at least 1 bit of headroom; worst case needs "
                f"{math.log2(acc_max) + 1:.1f} bits (lower err_max or the gains)",
            )
        # |sum (a_int/2**s - a_lsb) e| <= 0.5 * 2**-s * 4 * err_max, the current taps' error, and 0.5 LSB rounding
        coef_err = 0.5 * 4 * err_max / 2**shift + 0.5 * 3 * base_max / 2**c_shift + 0.5
    hb_ticks = max(1, round(ds.heartbeat_period / ds.T))
    wdg_ticks = round(ds.watchdog / ds.T) if ds.watchdog > 0 else 0
    v = {
        "LAW": law,
        "BASE": base,
        "DERIV": DERIV_ZOH if ds.derivative == "zoh" else DERIV_DIFFERENCE,
        "A0": a_int[0],
        "A1": a_int[1],
        "A2": a_int[2],
        "A3": a_int[3],
        "A_SHIFT": a_shift,
        "C0": c_int[0],
        "C1": c_int[1],
        "C2": c_int[2],
        "C_SHIFT": c_shift,
        "S0": s_int[0],
        "S1": s_int[1],
        "S2": s_int[2],
        "SI": si_int,
        "SIG_Q": sig_q,
        "I_MAX": i_max,
        "F_SIGN": f_sign,
        "ENC_SHIFT": POS_BITS_PER_REV - ds.encoder_bits,
        "ADC_GAIN": round(adc_gain),
        "ADC_OFFSET": 1 << (ds.adc_bits - 1),
        "ERR_MAX": err_max,
        "HB_TICKS": hb_ticks,
        "WDG_TICKS": wdg_ticks,
        "TLM_DIV": max(1, ds.telemetry_divider),
    }
    for name, value in v.items():
        if abs(value) > INT32_MAX:
            raise CompileError("controller", f"register {name} = {value} does not fit an int32")
    formats = {
        "position": "int32, 2**-24 rev per LSB",
        "encoder": f"{ds.encoder_bits} bits per revolution, counts << {POS_BITS_PER_REV - ds.encoder_bits}",
        "iref": f"int32 Q{IREF_Q} A (LSB 2**-{IREF_Q} A), saturated to +-{ds.current_limit} A",
        "error_taps": f"int32 with {a_shift} fractional bits, iref LSB per position unit; 64-bit accumulator",
        "current_taps": f"int32 with {c_shift} fractional bits (dimensionless), summing to exactly 1",
        "sigma": f"int64, position units per second with {sig_q} fractional bits",
        "current_adc": f"{ds.adc_bits}-bit ADC, +-{ds.adc_range} A, offset {1 << (ds.adc_bits - 1)}",
    }
    lsb = {
        "position_raw": POS_LSB,
        "error_raw": POS_LSB,
        "iref_raw": IREF_LSB,
        "sigma_raw": POS_LSB / 2**sig_q,
        "current_adc": adc_lsb,
        "encoder_count": 2.0 * math.pi / 2**ds.encoder_bits,
        "can_position": CAN_POS_LSB,
        "can_current": CAN_CURRENT_LSB,
    }
    return Compiled(
        values={INDEX[k]: val for k, val in v.items()},
        formats=formats,
        lsb=lsb,
        headroom_bits=headroom,
        coef_error_lsb=coef_err,
        taps_si={"a0": a_si[0], "a1": a_si[1], "a2": a_si[2], "a3": a_si[3],
                 "c0": c_si[0], "c1": c_si[1], "c2": c_si[2]},
    )


# ---------------------------------------------------------------- work-space controller


@dataclass
class WsDesign:
    """Float design of the two-axis work-space controller (Fig. 4), SI units."""

    T: float
    lengths: tuple  # m
    C: tuple  # 1/s per direction
    d: tuple  # 1/s, tracking manifold decay per direction
    d_force: tuple  # 1/s, force manifold decay per direction
    h1: tuple  # N per m/s^2, nominal gain of the contact force on the acceleration (k F_ref)
    walls: tuple  # inward signs (+1, -1, 0)
    modes: tuple  # protocol.WS_* per direction
    m_nominal: tuple  # 2x2 nominal inertia matrix, kg m^2
    kt: tuple  # N m/A per joint
    base: str = "measured"
    current_limit: float = 20.0
    encoder_bits: int = 23
    adc_bits: int = 12
    adc_range: float = 40.0
    err_max: float = 0.5  # m
    det_min: float = 1e-3  # m^2
    heartbeat_period: float = 0.1
    telemetry_divider: int = 1
    damping: tuple = (0.0, 0.0)  # N s/m, impedance K_d per direction (0: not an impedance direction)
    force_capable: tuple | None = None  # per direction: may run force/compliance (default: from modes)


def _fit_shift(values, limit=INT32_MAX, max_shift=40):
    s = _largest_shift(list(values), limit, max_shift)
    if s is None:
        raise CompileError("workspace.controller", f"expected gains that fit an int32, got {values}")
    return s


def compile_workspace(ds: WsDesign) -> Compiled:
    """Compile the work-space design into the controller's registers (registers.WS_REGISTERS)."""
    from .registers import FORCE_LSB_BITS, LAW_WORKSPACE, WS_ACC_Q, WS_CAN_POS_Q, WS_INDEX, WS_POS_Q

    if ds.current_limit >= ds.adc_range:
        raise CompileError("actuator.current_limit", f"expected a limit below the ADC range {ds.adc_range} A")
    adc_lsb = 2.0 * ds.adc_range / 2**ds.adc_bits
    adc_gain = adc_lsb / IREF_LSB
    if abs(adc_gain - round(adc_gain)) > 1e-9 * adc_gain:
        raise CompileError("sensors.current_adc_range", f"expected 2*range/2**bits to be a whole number of 2**-16 A, got {adc_lsb}")
    T = ds.T
    fi = [(2.0 ** (WS_POS_Q - FORCE_LSB_BITS) / kd if kd else 0.0) for kd in ds.damping]
    sq = _fit_shift([*ds.C, 1.0 / T, *fi], max_shift=16)
    # da (Q16) = (K1 sp - K0 sp1) >> KQ with sp in Q32: K scaled by 2**(KQ - 16)
    k1 = [(1.0 + T * d) / T for d in ds.d]
    kq = _fit_shift([v * 2.0 ** (WS_ACC_Q - WS_POS_Q) for v in [*k1, 1.0 / T]], max_shift=40)
    kscale = 2.0 ** (kq + WS_ACC_Q - WS_POS_Q)
    # force: da (Q16 m/s^2) = (G1 sf - G0 sf1) >> GQ with sf in 2**-10 N
    capable = ds.force_capable or [m in (1, 2) for m in ds.modes]  # WS_FORCE, WS_COMPLIANCE
    force_dir = [bool(c) and w != 0 for c, w in zip(capable, ds.walls)]
    g1 = [((1.0 + T * dF) / (T * h) if (h and f) else 0.0) * 2.0 ** (WS_ACC_Q - FORCE_LSB_BITS)
          for dF, h, f in zip(ds.d_force, ds.h1, force_dir)]
    g0 = [((1.0 / (T * h)) if (h and f) else 0.0) * 2.0 ** (WS_ACC_Q - FORCE_LSB_BITS) for h, f in zip(ds.h1, force_dir)]
    gq = _fit_shift([*g1, *g0], max_shift=40)
    # B = KT^-1 M_n, joint current Q16 A per joint acceleration Q16 rad/s^2: dimension A per rad/s^2
    B = [[ds.m_nominal[r][c] / ds.kt[r] for c in range(2)] for r in range(2)]
    bq = _fit_shift([v for row in B for v in row], max_shift=40)
    for ws_lim in ds.lengths:
        if ws_lim * 2**WS_CAN_POS_Q > INT32_MAX:
            raise CompileError("plant.links", "expected link lengths below 128 m")
    v = {
        "LAW": LAW_WORKSPACE,
        "BASE": BASE_PREVIOUS if ds.base == "previous" else BASE_MEASURED,
        "MODE_X": ds.modes[0],
        "MODE_Y": ds.modes[1],
        "WALL_X": ds.walls[0],
        "WALL_Y": ds.walls[1],
        "L1": round(ds.lengths[0] * 2**WS_CAN_POS_Q),
        "L2": round(ds.lengths[1] * 2**WS_CAN_POS_Q),
        "SC_X": round(ds.C[0] * 2**sq),
        "SC_Y": round(ds.C[1] * 2**sq),
        "SF": round(2**sq / T),
        "SQ": sq,
        "K1_X": round(k1[0] * kscale),
        "K1_Y": round(k1[1] * kscale),
        "K0": round(kscale / T),
        "KQ": kq,
        "G1_X": round(g1[0] * 2**gq),
        "G1_Y": round(g1[1] * 2**gq),
        "G0_X": round(g0[0] * 2**gq),
        "G0_Y": round(g0[1] * 2**gq),
        "GQ": gq,
        "B00": round(B[0][0] * 2**bq),
        "B01": round(B[0][1] * 2**bq),
        "B10": round(B[1][0] * 2**bq),
        "B11": round(B[1][1] * 2**bq),
        "BQ": bq,
        "I_MAX": round(ds.current_limit / IREF_LSB),
        "ENC_SHIFT": POS_BITS_PER_REV - ds.encoder_bits,
        "ADC_GAIN": round(adc_gain),
        "ADC_OFFSET": 1 << (ds.adc_bits - 1),
        "HB_TICKS": max(1, round(ds.heartbeat_period / T)),
        "TLM_DIV": max(1, ds.telemetry_divider),
        "WDG_TICKS": 0,
        "DET_MIN": round(ds.det_min * 2**WS_CAN_POS_Q),
        "ERR_MAX": min(round(ds.err_max * 2**WS_CAN_POS_Q), INT32_MAX),
        "FI_X": round(fi[0] * 2**sq),
        "FI_Y": round(fi[1] * 2**sq),
    }
    for name, value in v.items():
        if abs(value) > INT32_MAX:
            raise CompileError("workspace.controller", f"register {name} = {value} does not fit an int32")
    formats = {
        "position": "joint angles int32, 2**-24 rev per LSB",
        "workspace_position": "int64 Q32 m inside the controller, int32 Q24 m on the bus and in registers",
        "trig": "Q30 from a 4096-entry table with linear interpolation",
        "sigma_position": f"int64 Q32 m/s (C, 1/T in Q{sq})",
        "acceleration": "int32 Q16 m/s^2 (work space), Q16 rad/s^2 (joints)",
        "force": "int16, 2**-10 N per LSB",
        "iref": f"int32 Q{IREF_Q} A, saturated to +-{ds.current_limit} A",
        "B": f"KT^-1 M_n in Q{bq}",
    }
    lsb = {
        "position_raw": POS_LSB,
        "iref_raw": IREF_LSB,
        "x_raw": 2.0**-WS_POS_Q,
        "error_raw": 2.0**-WS_POS_Q,
        "sigma_raw": 2.0**-WS_POS_Q,
        "force_raw": 2.0**-FORCE_LSB_BITS,
        "current_adc": adc_lsb,
        "encoder_count": 2.0 * math.pi / 2**ds.encoder_bits,
    }
    return Compiled(values={WS_INDEX[k]: val for k, val in v.items()}, formats=formats, lsb=lsb,
                    headroom_bits=0.0, coef_error_lsb=0.0, taps_si={}, index=WS_INDEX)
