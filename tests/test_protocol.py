"""The firmware's ``struct`` packing (firmware_model/protocol.py) and the shipped DBC agree.

For every axis and every message: frame id, length, sender, the byte layout of every field
(offset, width, signedness, little-endian), raw integers both ways (struct.pack -> cantools
decode, cantools encode -> struct.unpack) and the physical scaling that the protocol docstring
defines. The expected scales are computed here from the docstring's words, not taken from
``params.py``.
"""

from __future__ import annotations

import math
import re
import struct

import pytest
from hypothesis import given, settings, strategies as st

from firmware_model import protocol as P
from smctl.bus.dbc import Decoder, load_dbc

AXES = (0, 1, 2)

# struct format char -> (size in bytes, signed)
_INT_CODES = {"b": (1, True), "B": (1, False), "h": (2, True), "H": (2, False),
              "i": (4, True), "I": (4, False), "q": (8, True), "Q": (8, False)}


def struct_fields(fmt: struct.Struct):
    """[(byte offset, size, signed)] of the integer fields of a packed little-endian struct.

    Parsed from the format string by hand (pad bytes 'x' skipped, repeat counts honoured), and
    cross-checked against ``struct.calcsize`` of the prefix so that the parser cannot drift.
    """
    f = fmt.format
    assert f[0] == "<", f"expected a packed little-endian struct, got {f!r}"
    out = []
    offset = 0
    for count, code in re.findall(r"(\d*)([a-zA-Z?])", f[1:]):
        n = int(count) if count else 1
        for _ in range(n):
            if code == "x":
                offset += 1
                continue
            size, signed = _INT_CODES[code]
            out.append((offset, size, signed))
            offset += size
    assert offset == fmt.size
    return out


def node_name(axis, sender):
    return "HOST" if sender == "host" else f"DRIVE{axis}"


def expected_messages():
    """(dbc name, frame id, struct, sender node, receiver node) for every firmware message."""
    out = [("Sync", P.SYNC_ID, struct.Struct("<"), "HOST", None)]
    for axis in AXES:
        node_id = P.FIRST_NODE_ID + axis
        for stem, (cmd, fmt, sender) in P.MESSAGES.items():
            rx = "drive" if sender == "host" else "host"
            out.append((f"Axis{axis}_{stem}", P.can_id(node_id, cmd), fmt,
                        node_name(axis, sender), node_name(axis, rx)))
    # the two-axis work-space controller's frames, on axis 0's node only
    for stem, (cmd, fmt, sender) in P.WS_MESSAGES.items():
        rx = "drive" if sender == "host" else "host"
        out.append((f"Axis0_{stem}", P.can_id(P.FIRST_NODE_ID, cmd), fmt, node_name(0, sender), node_name(0, rx)))
    return out


EXPECTED = expected_messages()
IDS = [e[0] for e in EXPECTED]


@pytest.fixture(scope="module")
def db():
    return load_dbc()


def signals_in_order(msg):
    return sorted(msg.signals, key=lambda s: s.start)


# --------------------------------------------------------------------------------- coverage
def test_every_dbc_message_has_a_firmware_struct_and_vice_versa(db):
    dbc_names = {m.name for m in db.messages}
    fw_names = set(IDS)
    assert dbc_names - fw_names == set(), "DBC messages without a firmware struct"
    assert fw_names - dbc_names == set(), "firmware messages missing from the DBC"
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids)), "duplicate frame ids in the DBC"


def test_firmware_ids_are_11_bit_and_unique():
    ids = [e[1] for e in EXPECTED]
    assert len(ids) == len(set(ids))
    assert all(0 <= i < 1 << 11 for i in ids)
    for axis in AXES:
        for cmd, _, _ in P.MESSAGES.values():
            assert P.split_id(P.can_id(P.FIRST_NODE_ID + axis, cmd)) == (P.FIRST_NODE_ID + axis, cmd)
    assert P.SYNC_ID == 0x080


# --------------------------------------------------------------------------------- layout
@pytest.mark.parametrize("name,frame_id,fmt,sender,receiver", EXPECTED, ids=IDS)
def test_frame_id_length_sender_layout(db, name, frame_id, fmt, sender, receiver):
    msg = db.get_message_by_name(name)
    assert msg.frame_id == frame_id
    assert not msg.is_extended_frame
    assert msg.length == fmt.size
    assert msg.senders == [sender]
    sigs = signals_in_order(msg)
    fields = struct_fields(fmt)
    assert len(sigs) == len(fields), f"{name}: {[s.name for s in sigs]} vs struct {fmt.format}"
    for sig, (offset, size, signed) in zip(sigs, fields):
        assert sig.byte_order == "little_endian", sig.name
        assert sig.start == 8 * offset, sig.name
        assert sig.length == 8 * size, sig.name
        assert sig.is_signed == signed, sig.name
        assert not sig.is_multiplexer and sig.multiplexer_ids is None, sig.name
        if receiver is not None:
            assert sig.receivers == [receiver], sig.name


# --------------------------------------------------------------------------------- raw values
def _field_strategy(size, signed):
    bits = 8 * size
    if signed:
        return st.integers(-(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    return st.integers(0, (1 << bits) - 1)


_DATA_MESSAGES = [e for e in EXPECTED if e[2].size > 0]


@pytest.mark.parametrize("name,frame_id,fmt,sender,receiver", _DATA_MESSAGES,
                         ids=[e[0] for e in _DATA_MESSAGES])
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_raw_round_trip(db, name, frame_id, fmt, sender, receiver, data):
    msg = db.get_message_by_name(name)
    fields = struct_fields(fmt)
    values = tuple(data.draw(_field_strategy(size, signed)) for _, size, signed in fields)
    names = [s.name for s in signals_in_order(msg)]

    # firmware pack -> DBC decode
    raw = fmt.pack(*values)
    decoded = db.decode_message(frame_id, raw, scaling=False, decode_choices=False)
    assert decoded == dict(zip(names, values))
    assert all(isinstance(v, int) for v in decoded.values())

    # DBC encode -> firmware unpack (and the bytes are identical, pad bytes zero)
    encoded = db.encode_message(frame_id, dict(zip(names, values)), scaling=False)
    assert fmt.unpack(encoded) == values
    assert bytes(encoded) == raw


def test_sync_is_empty(db):
    msg = db.get_message_by_name("Sync")
    assert msg.signals == []
    assert db.decode_message(P.SYNC_ID, b"", scaling=False) == {}
    assert db.encode_message(P.SYNC_ID, {}) == b""


# --------------------------------------------------------------------------------- scaling
def _docstring_scales():
    """Physical LSBs derived from the definitions in protocol.py's docstring."""
    doc = P.__doc__
    m_pos = re.search(r"\* position: int(\d+), 2\*\*-(\d+) revolution per bit", doc)
    m_vel = re.search(r"\* velocity and sigma: int(\d+), 2\*\*-(\d+) revolution per second per bit", doc)
    m_cur = re.search(r"\* current: int(\d+), 2\*\*-(\d+) A per bit", doc)
    assert m_pos and m_vel and m_cur, "protocol docstring no longer states the wire units"
    rev = 2.0 * math.pi  # rad per revolution
    return {
        "position": (int(m_pos.group(1)), rev / 2 ** int(m_pos.group(2)), "rad"),
        "velocity": (int(m_vel.group(1)), rev / 2 ** int(m_vel.group(2)), "rad/s"),
        "current": (int(m_cur.group(1)), 2.0 ** -int(m_cur.group(2)), "A"),
    }


SCALED = {
    # (stem, signal) -> docstring quantity
    ("Feedback", "Position"): "position",
    ("Feedback", "Iq"): "current",
    ("Feedback", "Iref"): "current",
    ("CtrlState", "Sigma"): "velocity",
    ("Setpoint", "Position"): "position",
    ("Setpoint", "Velocity"): "velocity",
}


def test_docstring_scales_are_the_documented_numbers():
    s = _docstring_scales()
    assert s["position"][1] == 2 * math.pi / 2**24
    assert s["velocity"][1] == 2 * math.pi / 2**24
    assert s["current"][1] == 2.0**-10
    # the docstring's own rounded figures
    assert math.isclose(s["position"][1], 3.745e-7, rel_tol=1e-3)
    assert math.isclose(s["current"][1] * 1e3, 0.977, rel_tol=1e-3)
    assert math.isclose(32767 * s["current"][1], 32.0, rel_tol=1e-3)


@pytest.mark.parametrize("axis", AXES)
def test_physical_scaling_matches_docstring(db, axis):
    scales = _docstring_scales()
    for stem in P.MESSAGES:
        msg = db.get_message_by_name(f"Axis{axis}_{stem}")
        for sig in msg.signals:
            key = SCALED.get((stem, sig.name))
            if key is None:  # a raw integer signal
                assert (sig.scale, sig.offset, sig.unit or "") == (1, 0, ""), f"{msg.name}.{sig.name}"
                lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
                hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
                assert (sig.minimum, sig.maximum) == (lo, hi), f"{msg.name}.{sig.name}"
                continue
            bits, lsb, unit = scales[key]
            where = f"{msg.name}.{sig.name}"
            assert sig.length == bits and sig.is_signed, where
            assert math.isclose(sig.scale, lsb, rel_tol=1e-15), (where, sig.scale, lsb)
            assert sig.offset == 0, where
            assert sig.unit == unit, where
            # declared range is the full integer range, in physical units
            assert math.isclose(sig.minimum, -(1 << (bits - 1)) * lsb, rel_tol=1e-9), where
            assert math.isclose(sig.maximum, ((1 << (bits - 1)) - 1) * lsb, rel_tol=1e-9), where


@settings(max_examples=50, deadline=None)
@given(axis=st.sampled_from(AXES), pos=st.integers(-(1 << 31), (1 << 31) - 1),
       iq=st.integers(-(1 << 15), (1 << 15) - 1), iref=st.integers(-(1 << 15), (1 << 15) - 1))
def test_physical_decode_of_feedback(db, axis, pos, iq, iref):
    """The host's Decoder turns firmware raw values into SI units with the docstring's LSBs."""
    scales = _docstring_scales()
    frame_id = P.can_id(P.FIRST_NODE_ID + axis, P.CMD_FEEDBACK)
    name, phys = Decoder(db).decode(frame_id, P.FMT_FEEDBACK.pack(pos, iq, iref))
    assert name == f"Axis{axis}_Feedback"
    assert math.isclose(phys["Position"], pos * scales["position"][1], rel_tol=1e-12, abs_tol=1e-15)
    assert phys["Iq"] == iq * 2.0**-10  # exact: a power of two
    assert phys["Iref"] == iref * 2.0**-10
