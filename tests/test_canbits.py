"""Tests for smctl.bus.bits (classic CAN 2.0 frame bit lengths).

Expected values come from published facts (CRC catalogue check value,
the Davis et al. 2007 worst-case bound), from hand-worked bit strings
written out below from the ISO 11898-1 frame layout, or from the
string-based reference routines in this file, which are written
differently from the module's list/int code: CRC by polynomial long
division, stuffing by regex search.
"""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings, strategies as st

from smctl.bus.bits import (
    IFS_BITS,
    crc15,
    frame_bit_length,
    stuff,
    unstuffed_bits,
    worst_case_bits,
)

try:  # crccheck is a cantools dependency; older releases may lack the class
    from crccheck.crc import Crc15Can
except ImportError:  # pragma: no cover - depends on the environment
    Crc15Can = None


# --------------------------------------------------------------------------
# Independent reference implementations (strings of '0'/'1')
# --------------------------------------------------------------------------

# x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1, written with the x^15 term.
_GEN = "1100010110011001"
assert len(_GEN) == 16


def ref_crc15(s: str) -> str:
    """CRC-15 as the remainder of s(x) * x^15 divided by the generator (GF(2))."""
    work = list(s + "0" * 15)
    for i in range(len(s)):
        if work[i] == "1":
            for j, g in enumerate(_GEN):
                work[i + j] = "1" if work[i + j] != g else "0"
    return "".join(work[-15:])


_RUN5 = re.compile(r"0{5}|1{5}")


def ref_stuff(s: str) -> str:
    """Find the first run of five identical bits, emit it, then put the
    complementary stuff bit at the head of what is left so it counts toward
    the next run."""
    out = []
    rest = s
    while True:
        m = _RUN5.search(rest)
        if m is None:
            out.append(rest)
            return "".join(out)
        out.append(rest[: m.end()])
        rest = ("1" if m.group()[0] == "0" else "0") + rest[m.end():]


def ref_destuff(s: str) -> str:
    """Remove the bit that follows every five identical bits (stuff bits count)."""
    out = []
    i = 0
    run_char, run = "", 0
    while i < len(s):
        c = s[i]
        out.append(c)
        run = run + 1 if c == run_char else 1
        run_char = c
        i += 1
        if run == 5 and i < len(s):
            assert s[i] != c, "stuff bit is not complementary"
            run_char, run = s[i], 1
            i += 1
    return "".join(out)


def bits_str(bits) -> str:
    return "".join(str(b) for b in bits)


def str_bits(s: str) -> list[int]:
    return [int(c) for c in s]


def ref_byte_bits(data: bytes) -> str:
    return "".join(format(b, "08b") for b in data)


def ref_frame(fields: list[str]) -> str:
    """Header/data fields (SOF .. last data bit) followed by their CRC-15."""
    head = "".join(fields)
    return head + ref_crc15(head)


def ref_total(unstuffed: str) -> int:
    # stuffed SOF..CRC, then CRC delimiter, ACK slot, ACK delimiter, 7 EOF, 3 IFS
    return len(ref_stuff(unstuffed)) + 1 + 1 + 1 + 7 + 3


def ref_unstuffed(can_id: int, data: bytes, ext: bool, remote: bool, dlc: int) -> str:
    """Frame from the layout, with format() doing the binary conversion."""
    if ext:
        fields = [
            "0",
            format(can_id >> 18, "011b"),
            "1",  # SRR
            "1",  # IDE
            format(can_id & 0x3FFFF, "018b"),
            "1" if remote else "0",
            "0",  # r1
            "0",  # r0
        ]
    else:
        fields = ["0", format(can_id, "011b"), "1" if remote else "0", "0", "0"]
    fields.append(format(dlc, "04b"))
    if not remote:
        fields.append(ref_byte_bits(data))
    return ref_frame(fields)


# --------------------------------------------------------------------------
# The reference routines themselves, against hand-worked facts
# --------------------------------------------------------------------------


def test_reference_routines_sanity():
    assert ref_crc15("") == "0" * 15
    assert ref_crc15("1") == format(0x4599, "015b")
    assert ref_stuff("0" * 10) == "00000" "1" "00000" "1"
    assert ref_destuff("00000" "1" "00000" "1") == "0" * 10


# --------------------------------------------------------------------------
# CRC-15
# --------------------------------------------------------------------------

CHECK_INPUT = b"123456789"


def test_crc15_catalogue_check_value():
    # CRC-15/CAN in the CRC catalogue: width=15 poly=0x4599 init=0 refin=false
    # refout=false xorout=0 check=0x059e
    bits = str_bits(ref_byte_bits(CHECK_INPUT))
    assert crc15(bits) == 0x059E
    assert int(ref_crc15(bits_str(bits)), 2) == 0x059E


def test_crc15_empty_and_single_bit():
    assert crc15([]) == 0
    assert crc15([0] * 40) == 0
    assert crc15([1]) == 0x4599


@pytest.mark.skipif(Crc15Can is None, reason="crccheck.crc.Crc15Can not available")
def test_crccheck_class_check_value():
    assert Crc15Can.calc(CHECK_INPUT) == 0x059E


@pytest.mark.skipif(Crc15Can is None, reason="crccheck.crc.Crc15Can not available")
@settings(max_examples=150, deadline=None)
@given(st.binary(min_size=0, max_size=16))
def test_crc15_matches_crccheck(data):
    assert crc15(str_bits(ref_byte_bits(data))) == Crc15Can.calc(data)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.integers(0, 1), max_size=120))
def test_crc15_matches_long_division(bits):
    assert crc15(bits) == int(ref_crc15(bits_str(bits)), 2)


# --------------------------------------------------------------------------
# Bit stuffing: hand-worked examples
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "raw, stuffed",
    [
        ("", ""),
        ("0000", "0000"),                                # run of 4: nothing
        ("00000", "00000" "1"),                          # run of exactly 5
        ("11111", "11111" "0"),
        ("000000", "00000" "1" "0"),                     # run of 6
        ("0000000000", "00000" "1" "00000" "1"),         # run of 10
        ("00000" "1111", "00000" "1" "1111" "0"),        # stuff bit starts the next run
        ("00000" "11111", "00000" "1" "1111" "0" "1"),
        ("11111" "00000", "11111" "0" "0000" "1" "0"),
        ("00000" "0111", "00000" "1" "0111"),            # stuff 1 then a new 0 run
        ("0101010101", "0101010101"),
        ("0000" "1" "0000", "0000" "1" "0000"),
        # worst case: 5, then every 4 -> (13 - 1) // 4 = 3 stuff bits
        ("00000" "1111" "0000", "00000" "1" "1111" "0" "0000" "1"),
    ],
)
def test_stuff_hand_worked(raw, stuffed):
    assert bits_str(stuff(str_bits(raw))) == stuffed
    assert ref_stuff(raw) == stuffed
    assert ref_destuff(stuffed) == raw


def run_lists():
    """Bit sequences built from runs, so long runs actually occur."""
    return st.lists(
        st.tuples(st.integers(0, 1), st.integers(1, 12)), max_size=25
    ).map(lambda runs: [b for b, n in runs for _ in range(n)])


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.lists(st.integers(0, 1), max_size=150), run_lists()))
def test_stuff_matches_reference(bits):
    out = stuff(bits)
    s = bits_str(out)
    assert s == ref_stuff(bits_str(bits))
    assert "000000" not in s and "111111" not in s
    assert ref_destuff(s) == bits_str(bits)


@pytest.mark.parametrize("n_bytes", range(9))
@pytest.mark.parametrize("g", [34, 54])
def test_stuff_count_of_worst_pattern_equals_davis_term(g, n_bytes):
    # The pattern 00000 1111 0000 1111 ... forces a stuff bit after bit 5 and
    # every 4 bits after that, the worst case counted by floor((L - 1)/4).
    length = g + 8 * n_bytes
    pattern = ("00000" + "11110000" * 20)[:length]
    assert len(stuff(str_bits(pattern))) - length == (length - 1) // 4


# --------------------------------------------------------------------------
# Whole frames worked out by hand from the layout
# --------------------------------------------------------------------------


def test_frame_id0_dlc0_by_hand():
    unstuffed = (
        "0"                  # SOF
        "00000000000"        # ID 0x000
        "0"                  # RTR (data frame)
        "0"                  # IDE (standard)
        "0"                  # r0
        "0000"               # DLC 0
        "000000000000000"    # CRC of 19 zeros with init 0 is 0
    )
    assert len(unstuffed) == 34
    assert ref_crc15(unstuffed[:19]) == "0" * 15
    # 34 zeros: a stuff 1 after every 5 zeros, 6 of them, 4 zeros left over.
    stuffed = "000001" * 6 + "0000"
    assert ref_stuff(unstuffed) == stuffed
    assert bits_str(unstuffed_bits(0x000, b"")) == unstuffed
    assert bits_str(stuff(unstuffed_bits(0x000, b""))) == stuffed
    assert frame_bit_length(0x000, b"") == 40 + 1 + 1 + 1 + 7 + 3 == 53


def test_frame_8_bytes_by_hand():
    # ID 0x123, data 01 23 45 67 89 AB CD EF
    data = bytes.fromhex("0123456789ABCDEF")
    fields = [
        "0",              # SOF
        "00100100011",    # ID 0x123
        "0", "0", "0",    # RTR, IDE, r0
        "1000",           # DLC 8
        "00000001", "00100011", "01000101", "01100111",
        "10001001", "10101011", "11001101", "11101111",
    ]
    assert int(fields[1], 2) == 0x123
    expected = ref_frame(fields)
    assert len(expected) == 34 + 64
    assert bits_str(unstuffed_bits(0x123, data)) == expected
    assert bits_str(stuff(unstuffed_bits(0x123, data))) == ref_stuff(expected)
    assert frame_bit_length(0x123, data) == ref_total(expected)


def test_frame_extended_by_hand():
    # ID 0x18FF50E5 (29 bits: 11000 11111111 01010000 11100101), data 11 22
    fields = [
        "0",                    # SOF
        "11000111111",          # ID-A: ID28..ID18
        "1",                    # SRR (recessive)
        "1",                    # IDE (recessive)
        "110101000011100101",   # ID-B: ID17..ID0
        "0",                    # RTR
        "0", "0",               # r1, r0
        "0010",                 # DLC 2
        "00010001", "00100010",  # 0x11 0x22
    ]
    assert int(fields[1] + fields[4], 2) == 0x18FF50E5
    data = bytes([0x11, 0x22])
    expected = ref_frame(fields)
    assert len(expected) == 54 + 16
    assert bits_str(unstuffed_bits(0x18FF50E5, data, is_extended=True)) == expected
    assert frame_bit_length(0x18FF50E5, data, is_extended=True) == ref_total(expected)


def test_frame_remote_by_hand():
    # Standard remote frame, ID 0x7FF, DLC 8, no data field.
    fields = ["0", "11111111111", "1", "0", "0", "1000"]
    expected = ref_frame(fields)
    assert len(expected) == 34
    assert bits_str(unstuffed_bits(0x7FF, b"", is_remote=True, dlc=8)) == expected
    assert bits_str(unstuffed_bits(0x7FF, bytes(8), is_remote=True)) == expected
    assert frame_bit_length(0x7FF, bytes(8), is_remote=True) == ref_total(expected)
    # The header stuffed by hand: 0 11111 [0] 11111 [0] 1 1 0 0 1000
    prefix = "".join(fields)
    assert bits_str(stuff(str_bits(prefix))) == "0" "11111" "0" "11111" "0" "11" "00" "1000"
    # Stuffing works left to right, so the stuffed header is a prefix of the whole frame.
    assert bits_str(stuff(unstuffed_bits(0x7FF, bytes(8), is_remote=True))).startswith(
        "0" "11111" "0" "11111" "0" "11" "00" "1000"
    )


def test_frame_remote_extended_by_hand():
    # Extended remote frame, ID 0x00000001, DLC 0.
    fields = ["0", "00000000000", "1", "1", "000000000000000001", "1", "0", "0", "0000"]
    expected = ref_frame(fields)
    assert bits_str(unstuffed_bits(0x1, b"", is_extended=True, is_remote=True)) == expected
    assert frame_bit_length(0x1, b"", is_extended=True, is_remote=True) == ref_total(expected)


def test_sync_frame_0x080_by_hand():
    fields = ["0", "00010000000", "0", "0", "0", "0000"]
    assert int(fields[1], 2) == 0x080
    expected = ref_frame(fields)
    assert bits_str(unstuffed_bits(0x080, b"")) == expected
    assert frame_bit_length(0x080, b"") == ref_total(expected)


def test_all_zero_8_byte_frames():
    for can_id in (0x000, 0x029):
        fields = ["0", format(can_id, "011b"), "0", "0", "0", "1000", "0" * 64]
        expected = ref_frame(fields)
        assert bits_str(unstuffed_bits(can_id, bytes(8))) == expected
        assert frame_bit_length(can_id, bytes(8)) == ref_total(expected)
        assert frame_bit_length(can_id, bytes(8)) <= worst_case_bits(8)


def test_all_standard_ids_dlc0_and_remote_match_reference():
    for can_id in range(0x800):
        ref = ref_unstuffed(can_id, b"", False, False, 0)
        assert frame_bit_length(can_id, b"") == ref_total(ref)
    for dlc in range(9):
        for can_id in (0x000, 0x155, 0x2AA, 0x7FF):
            ref = ref_unstuffed(can_id, b"", False, True, dlc)
            assert frame_bit_length(can_id, bytes(dlc), is_remote=True) == ref_total(ref)


def test_near_worst_case_frames():
    # Heavily stuffed frames found by a hill-climbing search over ID and data;
    # the expected length is the reference count, and each lies within a few
    # bits of the Davis et al. bound (which real frames cannot quite reach,
    # as the CRC and fixed control bits break the 5-then-4 pattern).
    cases = [
        (0x41E, bytes.fromhex("1ff84009fc1e00fb"), False),
        (0x1FFF0000, bytes.fromhex("200787bff7c3ebea"), True),
    ]
    for can_id, data, ext in cases:
        ref = ref_unstuffed(can_id, data, ext, False, len(data))
        n = frame_bit_length(can_id, data, is_extended=ext)
        assert n == ref_total(ref)
        bound = worst_case_bits(len(data), ext)
        assert bound - 10 <= n <= bound


# --------------------------------------------------------------------------
# Properties over random frames
# --------------------------------------------------------------------------

frames = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.binary(max_size=8), st.just(False), st.booleans()),
    st.tuples(st.integers(0, 0x1FFFFFFF), st.binary(max_size=8), st.just(True), st.booleans()),
)


@settings(max_examples=300, deadline=None)
@given(frames)
def test_frame_properties(frame):
    can_id, data, ext, remote = frame
    bits = unstuffed_bits(can_id, data, ext, remote)
    n_data = 0 if remote else len(data)
    assert len(bits) == (54 if ext else 34) + 8 * n_data
    stuffed = bits_str(stuff(bits))
    assert "000000" not in stuffed and "111111" not in stuffed
    n = frame_bit_length(can_id, data, ext, remote)
    assert len(bits) + 13 <= n <= worst_case_bits(n_data, ext)
    ref = ref_unstuffed(can_id, data, ext, remote, len(data))
    assert bits_str(bits) == ref
    assert n == ref_total(ref)


# --------------------------------------------------------------------------
# Worst-case formula, API details
# --------------------------------------------------------------------------


def test_worst_case_bits_published_values():
    # Davis, Burns, Bril, Lukkien (2007): 8n + 47 + floor((34 + 8n - 1)/4) for
    # standard IDs, 8n + 67 + floor((54 + 8n - 1)/4) for extended; 8 bytes give
    # the well-known 135 and 160 bit times.
    assert worst_case_bits(8) == 64 + 47 + 96 // 4 == 135
    assert worst_case_bits(8, is_extended=True) == 64 + 67 + 116 // 4 == 160
    assert worst_case_bits(0) == 47 + 33 // 4 == 55
    assert worst_case_bits(0, is_extended=True) == 67 + 53 // 4 == 80
    for n in range(9):
        assert worst_case_bits(n) == 8 * n + 47 + (34 + 8 * n - 1) // 4
        assert worst_case_bits(n, True) == 8 * n + 67 + (54 + 8 * n - 1) // 4


def test_ifs_and_argument_handling():
    assert IFS_BITS == 3
    data = bytes([1, 2, 3])
    assert frame_bit_length(0x10, bytearray(data)) == frame_bit_length(0x10, data)
    assert frame_bit_length(0x10, [1, 2, 3]) == frame_bit_length(0x10, data)
    before = frame_bit_length.cache_info().hits
    frame_bit_length(0x10, data)
    assert frame_bit_length.cache_info().hits == before + 1
    # classic CAN: DLC 9..15 with 8 bytes is allowed and changes the DLC field
    assert unstuffed_bits(0x10, bytes(8), dlc=15)[15:19] == [1, 1, 1, 1]
    with pytest.raises(ValueError):
        unstuffed_bits(0x800, b"")
    with pytest.raises(ValueError):
        unstuffed_bits(0x20000000, b"", is_extended=True)
    with pytest.raises(ValueError):
        unstuffed_bits(0x10, bytes(9))
    with pytest.raises(ValueError):
        unstuffed_bits(0x10, bytes(2), dlc=3)
    with pytest.raises(ValueError):
        worst_case_bits(9)
