"""Exact on-wire bit length of classic CAN 2.0 frames (ISO 11898-1, no CAN FD).

The simulated bus uses this module to decide how long each frame occupies the
wire: a frame takes ``frame_bit_length(...)`` bit times, and that count
includes the bit-stuffing the frame's actual contents cause.

What is modelled
----------------
* Data frames and remote frames, standard (11-bit ID, CAN 2.0A) and extended
  (29-bit ID, CAN 2.0B) formats.
* The exact bit sequence from SOF to the end of the 15-bit CRC sequence:
  standard ``SOF, ID(11), RTR, IDE, r0, DLC(4), data, CRC(15)``; extended
  ``SOF, ID-A(11), SRR, IDE, ID-B(18), RTR, r1, r0, DLC(4), data, CRC(15)``.
  Dominant is 0, recessive is 1. SRR and the extended IDE are recessive; RTR
  is recessive for remote frames; r0/r1 are sent dominant.
* The CRC-15 (polynomial 0x4599, initial value 0) worked out over SOF through
  the last data bit, before stuffing.
* Bit stuffing of SOF through the CRC sequence: a complementary bit goes in
  after every five identical consecutive bits, and stuff bits count toward the
  next run. A stuff bit after the last CRC bit is counted too.
* The fixed-form tail, which is never stuffed: CRC delimiter (1), ACK slot (1),
  ACK delimiter (1), end of frame (7), plus the 3-bit intermission (IFS)
  before the next frame can start.

What is not modelled
--------------------
* Error frames, overload frames, error passive "suspend transmission" time,
  and retransmissions. The bus is assumed error-free.
* Bus idle time beyond the 3-bit intermission, arbitration loss (that is the
  scheduler's job, not this module's), and anything at the physical layer
  (propagation delay, sampling point, oscillator tolerance).
* CAN FD (no FDF/BRS/ESI bits, no stuff count, no CRC-17/21).
"""

from __future__ import annotations

from functools import lru_cache, reduce
from operator import getitem, xor

__all__ = [
    "IFS_BITS",
    "crc15",
    "unstuffed_bits",
    "stuff",
    "frame_bit_length",
    "worst_case_bits",
]

#: Intermission (interframe space) between frames, in bits.
IFS_BITS = 3

#: CRC delimiter + ACK slot + ACK delimiter + EOF: fixed-form, never stuffed.
_TAIL_BITS = 1 + 1 + 1 + 7

_CRC15_POLY = 0x4599  # x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1 (x^15 implicit)
_CRC15_MASK = 0x7FFF

_MAX_STD_ID = 0x7FF
_MAX_EXT_ID = 0x1FFFFFFF


def crc15(bits) -> int:
    """CAN CRC-15 of a sequence of 0/1 ints (polynomial 0x4599, init 0, no final XOR).

    This is the shift-register algorithm from ISO 11898-1 / the Bosch CAN 2.0
    spec, so the bits go in first to last (MSB-first when feeding bytes).
    """
    crc = 0
    for b in bits:
        if b ^ (crc >> 14):
            crc = ((crc << 1) & _CRC15_MASK) ^ _CRC15_POLY
        else:
            crc = (crc << 1) & _CRC15_MASK
    return crc


def _int_bits(value: int, width: int) -> list[int]:
    """``value`` as ``width`` bits, MSB first."""
    return [(value >> i) & 1 for i in range(width - 1, -1, -1)]


def unstuffed_bits(
    can_id: int,
    data: bytes,
    is_extended: bool = False,
    is_remote: bool = False,
    dlc: int | None = None,
) -> list[int]:
    """Bits from SOF to the end of the CRC sequence, before stuffing.

    ``dlc`` defaults to ``len(data)``. A remote frame carries no data bits
    whatever ``data`` holds, so for a remote frame ``data`` (or ``dlc``) only
    sets the DLC field. A data frame may give a DLC of 9..15 with 8 data bytes
    (classic CAN reads those as 8 bytes); otherwise ``dlc`` must equal
    ``len(data)``.
    """
    data = bytes(data)
    n = len(data)
    if dlc is None:
        dlc = n
    if not 0 <= dlc <= 15:
        raise ValueError(f"DLC must be 0..15, got {dlc}")
    if not is_remote:
        if n > 8:
            raise ValueError(f"classic CAN carries at most 8 data bytes, got {n}")
        if dlc != n and not (n == 8 and dlc > 8):
            raise ValueError(f"DLC {dlc} does not match {n} data bytes")
    if is_extended:
        if not 0 <= can_id <= _MAX_EXT_ID:
            raise ValueError(f"extended CAN ID out of range: {can_id:#x}")
        bits = [0]                                   # SOF
        bits += _int_bits(can_id >> 18, 11)          # ID-A (base ID, ID28..ID18)
        bits.append(1)                               # SRR (recessive)
        bits.append(1)                               # IDE (recessive: extended)
        bits += _int_bits(can_id & 0x3FFFF, 18)      # ID-B (ID17..ID0)
        bits.append(1 if is_remote else 0)           # RTR
        bits.append(0)                               # r1
        bits.append(0)                               # r0
    else:
        if not 0 <= can_id <= _MAX_STD_ID:
            raise ValueError(f"standard CAN ID out of range: {can_id:#x}")
        bits = [0]                                   # SOF
        bits += _int_bits(can_id, 11)                # ID
        bits.append(1 if is_remote else 0)           # RTR
        bits.append(0)                               # IDE (dominant: standard)
        bits.append(0)                               # r0
    bits += _int_bits(dlc, 4)                        # DLC
    if not is_remote and n:
        bits += _int_bits(int.from_bytes(data, "big"), 8 * n)
    bits += _int_bits(crc15(bits), 15)               # CRC sequence
    return bits


def stuff(bits) -> list[int]:
    """Insert a complementary stuff bit after every 5 identical consecutive bits.

    The stuff bit counts toward the next run (ISO 11898-1), so after
    ``0 0 0 0 0`` comes a stuff ``1``, and four more ``1`` bits after it
    trigger another stuff ``0``.
    """
    out: list[int] = []
    prev = -1
    run = 0
    for b in bits:
        out.append(b)
        if b == prev:
            run += 1
        else:
            prev = b
            run = 1
        if run == 5:
            prev = 1 - b
            out.append(prev)
            run = 1
    return out


def _crc15_tables() -> tuple:
    """``T[p][b]``: CRC-15 (register from 0) of the byte ``b`` followed by ``p`` zero bytes.

    The CRC with init 0 is linear over GF(2): the CRC of a byte string is the XOR of its
    bytes' contributions, and a byte's contribution depends only on its value and on how
    many bytes follow it. ``T[0]`` is the classic byte-at-a-time table.
    """
    t0 = []
    for i in range(256):
        crc = i << 7
        for _ in range(8):
            if crc & 0x4000:
                crc = ((crc << 1) & _CRC15_MASK) ^ _CRC15_POLY
            else:
                crc = (crc << 1) & _CRC15_MASK
        t0.append(crc)
    tables = [tuple(t0)]
    for _ in range(1, 16):  # one more zero byte: shift the register by 8 bits
        tables.append(tuple(((c << 8) & _CRC15_MASK) ^ t0[(c >> 7) & 0xFF] for c in tables[-1]))
    return tuple(tables)


def _stuff_table() -> tuple:
    """Bit-stuffing state machine, one byte (MSB first) per step.

    State ``s = 4 * v + (c - 1)``: the last bit on the wire (stuff bits included) is ``v``
    and the run of identical bits ending there has length ``c`` (1..4; a run reaching 5 gets
    a stuff bit, which starts a run of 1 of the complement, exactly as :func:`stuff`).
    Entry ``(s << 8) | byte`` is ``(s' << 11) | stuffed``: the state after the byte, shifted so
    that ``entry >> 3`` is the next row's index base, and the stuff bits the byte caused.
    """
    table = []
    for s in range(8):
        for byte in range(256):
            v, c = s >> 2, (s & 3) + 1
            n = 0
            for i in range(7, -1, -1):
                b = (byte >> i) & 1
                if b == v:
                    c += 1
                else:
                    v, c = b, 1
                if c == 5:
                    n += 1
                    v, c = 1 - v, 1
            table.append(((4 * v + c - 1) << 11) | n)
    return tuple(table)


_CRC15_POS = _crc15_tables()
#: for an n-byte string, the tables of its bytes in order (the first byte has n - 1 after it)
_CRC15_ORDER = tuple(tuple(_CRC15_POS[n - 1 - i] for i in range(n)) for n in range(16))
_STUFF_TABLE = _stuff_table()


@lru_cache(maxsize=65536)
def _frame_bit_length(can_id: int, data: bytes, is_extended: bool, is_remote: bool) -> int:
    # Same bits as ``stuff(unstuffed_bits(...))``, done on integers: the frame from SOF to the
    # last data bit as one int; its CRC-15 as the XOR of per-byte contributions (the register
    # starts at 0, so the leading zero bits that pad it to whole bytes change nothing); then
    # the stuff bits counted byte by byte with a state machine.
    n = len(data)
    if n > 8 and not is_remote:
        raise ValueError(f"classic CAN carries at most 8 data bytes, got {n}")
    if n > 15:  # the DLC field of a remote frame
        raise ValueError(f"DLC must be 0..15, got {n}")
    if is_extended:
        if not 0 <= can_id <= _MAX_EXT_ID:
            raise ValueError(f"extended CAN ID out of range: {can_id:#x}")
        # SOF, ID-A(11), SRR=1, IDE=1, ID-B(18), RTR, r1, r0, DLC(4): 39 bits
        v = (((can_id >> 18) << 20 | 0x3 << 18 | (can_id & 0x3FFFF)) << 7) | n
        if is_remote:
            v |= 1 << 6
        width = 39
    else:
        if not 0 <= can_id <= _MAX_STD_ID:
            raise ValueError(f"standard CAN ID out of range: {can_id:#x}")
        # SOF, ID(11), RTR, IDE=0, r0, DLC(4): 19 bits
        v = (can_id << 7) | n
        if is_remote:
            v |= 1 << 6
        width = 19
    if n and not is_remote:
        v = (v << (8 * n)) | int.from_bytes(data, "big")
        width += 8 * n
    nb = (width + 7) >> 3
    v = (v << 15) | reduce(xor, map(getitem, _CRC15_ORDER[nb], v.to_bytes(nb, "big")))
    width += 15
    # pad to whole bytes with alternating bits ending in 1, starting from the complement of
    # the first pad bit: every pad bit starts a new run, and the state reached before SOF
    # (last bit 1, run of 1) makes SOF (0) start a run of 1, as at the start of a frame
    pad = -width & 7
    if pad:
        v |= (0x55 & ((1 << pad) - 1)) << width
        x = 0 if pad & 1 else 4 << 11
    else:
        x = 4 << 11
    stuffed = 0
    table = _STUFF_TABLE
    for b in v.to_bytes((width + pad) >> 3, "big"):
        x = table[(x >> 3) | b]
        stuffed += x & 7
    return width + stuffed + _TAIL_BITS + IFS_BITS


def _frame_bit_length_reference(can_id: int, data: bytes, is_extended: bool = False, is_remote: bool = False) -> int:
    """The definition: ``len(stuff(unstuffed_bits(...)))`` + tail + IFS (bit lists, slow)."""
    return len(stuff(unstuffed_bits(can_id, data, is_extended, is_remote))) + _TAIL_BITS + IFS_BITS


def frame_bit_length(
    can_id: int, data: bytes, is_extended: bool = False, is_remote: bool = False
) -> int:
    """Bus time of one frame in bit times, including stuffing and the 3-bit IFS.

    ``len(stuff(unstuffed_bits(...)))`` + CRC delimiter (1) + ACK slot (1) +
    ACK delimiter (1) + EOF (7) + intermission (3). For a remote frame the
    DLC is ``len(data)`` and no data bits are sent. Results are memoised on
    ``(can_id, bytes(data), is_extended, is_remote)``; ``cache_info`` and
    ``cache_clear`` are exposed as attributes of this function.
    """
    return _frame_bit_length(can_id, bytes(data), bool(is_extended), bool(is_remote))


frame_bit_length.cache_info = _frame_bit_length.cache_info  # type: ignore[attr-defined]
frame_bit_length.cache_clear = _frame_bit_length.cache_clear  # type: ignore[attr-defined]


def worst_case_bits(n_bytes: int, is_extended: bool = False) -> int:
    """Upper bound on the bus time of an ``n_bytes`` data frame, incl. the 3-bit IFS.

    From R. I. Davis, A. Burns, R. J. Bril, J. J. Lukkien, "Controller Area
    Network (CAN) schedulability analysis: Refuted, revisited and revised",
    Real-Time Systems 35(3):239-272, 2007, doi:10.1007/s11241-007-9012-7,
    section 3 (frame transmission time):

        C = (g + 8s + 13 + floor((g + 8s - 1) / 4)) * tau_bit

    with g = 34 (standard) or 54 (extended) stuffable header/CRC bits, s the
    number of data bytes, and 13 the unstuffed tail (CRC delimiter, ACK slot,
    ACK delimiter, 7-bit EOF) plus the 3-bit intermission. That is
    ``8n + 47 + floor((34 + 8n - 1)/4)`` for standard frames and
    ``8n + 67 + floor((54 + 8n - 1)/4)`` for extended ones.
    """
    if not 0 <= n_bytes <= 8:
        raise ValueError(f"classic CAN carries 0..8 data bytes, got {n_bytes}")
    g = 54 if is_extended else 34
    stuffable = g + 8 * n_bytes
    return stuffable + 13 + (stuffable - 1) // 4
