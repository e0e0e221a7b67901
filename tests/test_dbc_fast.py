"""The struct-based fast decoder of smctl.dbc against cantools' own decode.

Expected values come from ``cantools`` (``Message.decode(data, decode_choices=False)``) on the
same database: the fast decoder must give the same signal names in the same order, the same
values and the same Python types (int stays int, float stays float), for every message of the
shipped DBC, for random payloads, extreme payloads and payloads longer than the message. Shorter
payloads are reported as unknown, as cantools rejects them. A few hand-made DBCs check that the
fast path is used only where it applies and that everything else falls back to cantools.
"""

from __future__ import annotations

import math
import random

import cantools
import pytest
from hypothesis import given, settings, strategies as st

from smctl.bus.dbc import Decoder, fast_decoder, load_dbc

DB = load_dbc()
MESSAGES = list(DB.messages)


def cantools_decode(m, data):
    """What Decoder returned before the fast path: cantools, floats as float."""
    signals = m.decode(data, decode_choices=False)
    return {k: (float(v) if not isinstance(v, int) else v) for k, v in signals.items()}


def same(a: dict, b: dict) -> bool:
    """Same keys in the same order, same values of the same type (bit-identical floats)."""
    if list(a) != list(b):
        return False
    for k in a:
        x, y = a[k], b[k]
        if type(x) is not type(y):
            return False
        if isinstance(x, float):
            if math.copysign(1.0, x) != math.copysign(1.0, y) or not (x == y or (x != x and y != y)):
                return False
        elif x != y:
            return False
    return True


def payloads(m, rnd, n=300):
    L = m.length
    out = [bytes(L), b"\xff" * L, b"\x80" * L, b"\x7f" * L, bytes(range(L)), bytes(range(255, 255 - L, -1))]
    for _ in range(n):
        out.append(bytes(rnd.randrange(256) for _ in range(L)))
    # longer payloads: cantools trims the excess
    out.append(bytes(rnd.randrange(256) for _ in range(L + 1)))
    out.append(b"\x55" * (L + 3))
    return out


def test_every_shipped_message_takes_the_fast_path():
    dec = Decoder()
    missing = [m.name for m in MESSAGES if fast_decoder(m) is None]
    assert missing == []
    assert set(dec._fast) == {m.frame_id for m in MESSAGES}


@pytest.mark.parametrize("m", MESSAGES, ids=[m.name for m in MESSAGES])
def test_fast_decoder_equals_cantools(m):
    rnd = random.Random(m.frame_id)
    f = fast_decoder(m)
    for data in payloads(m, rnd):
        assert same(f(data), cantools_decode(m, data)), (m.name, data.hex())


@pytest.mark.parametrize("m", MESSAGES, ids=[m.name for m in MESSAGES])
def test_decoder_equals_cantools_and_rejects_short_frames(m):
    dec = Decoder(DB, cache_size=16)  # small cache: hits, misses and clears
    rnd = random.Random(1000 + m.frame_id)
    datas = payloads(m, rnd, n=100)
    for data in datas + datas[:20]:
        name, signals = dec.decode(m.frame_id, data)
        assert name == m.name
        assert same(signals, cantools_decode(m, data))
    for n in range(m.length):
        data = bytes(rnd.randrange(256) for _ in range(n))
        with pytest.raises(Exception):
            m.decode(data, decode_choices=False)
        assert dec.decode(m.frame_id, data) == (None, None)


def test_unknown_id():
    dec = Decoder()
    known = {m.frame_id for m in MESSAGES}
    unknown = next(i for i in range(0x7FF) if i not in known)
    assert dec.decode(unknown, b"\x00" * 8) == (None, None)
    assert dec.message_name(unknown) is None
    assert dec.message_name(MESSAGES[1].frame_id) == MESSAGES[1].name


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(MESSAGES), st.data())
def test_fast_decoder_equals_cantools_hypothesis(m, data):
    payload = data.draw(st.binary(min_size=m.length, max_size=8 if m.length <= 8 else m.length))
    assert same(fast_decoder(m)(payload), cantools_decode(m, payload))


# --------------------------------------------------------------------------- other layouts

CUSTOM = '''VERSION ""

BU_: A B

BO_ 256 Plain: 8 A
 SG_ Hi : 48|16@1- (0.5,-3) [0|0] "" B
 SG_ Lo : 0|8@1+ (2,1) [0|0] "" B
 SG_ Mid : 16|32@1- (1e-3,0.25) [0|0] "" B

BO_ 257 Wide: 8 A
 SG_ Big : 0|64@1- (1,0) [0|0] "" B

BO_ 258 BigEndian: 8 A
 SG_ X : 7|16@0+ (1,0) [0|0] "" B

BO_ 259 Unaligned: 8 A
 SG_ Y : 3|12@1+ (1,0) [0|0] "" B

BO_ 260 WithChoices: 2 A
 SG_ Mode : 0|8@1+ (1,0) [0|0] "" B
 SG_ Level : 8|8@1+ (1,0) [0|0] "" B

BO_ 261 Muxed: 8 A
 SG_ Mux M : 0|8@1+ (1,0) [0|0] "" B
 SG_ A m0 : 8|16@1+ (1,0) [0|0] "" B
 SG_ Bx m1 : 8|16@1- (0.1,0) [0|0] "" B

BO_ 262 Float: 8 A
 SG_ F : 0|32@1- (1,0) [0|0] "" B

BO_ 263 Empty: 0 A

VAL_ 260 Mode 0 "Off" 1 "On" ;
SIG_VALTYPE_ 262 F : 1;
'''


def test_fast_path_only_where_it_applies_and_fallback_equals_cantools():
    db = cantools.database.load_string(CUSTOM, database_format="dbc")
    fast = {m.name: fast_decoder(m) is not None for m in db.messages}
    assert fast == {"Plain": True, "Wide": True, "BigEndian": False, "Unaligned": False, "WithChoices": False,
                    "Muxed": False, "Float": False, "Empty": True}
    dec = Decoder(db)
    rnd = random.Random(7)
    for m in db.messages:
        for _ in range(200):
            data = bytes(rnd.randrange(256) for _ in range(m.length))
            if m.name == "Muxed":
                data = bytes([rnd.randrange(2)]) + data[1:]
            name, signals = dec.decode(m.frame_id, data)
            assert name == m.name
            assert same(signals, cantools_decode(m, data)), (m.name, data.hex())
