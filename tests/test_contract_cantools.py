"""Contract of smctl.bus._cantools_speedups: the struct decoders equal cantools' public decode.

The reference is cantools' own ``Message.decode(data, decode_choices=False)``. For every message
of the packaged DBC, over random and extreme payloads (and longer ones), the decoder with the
speed-up and the one forced to the public path (``_cantools_speedups.ENABLED = False``) must give
the same signal names in the same order, the same values and the same Python types, equal to
cantools' own; so must the ``{"id": ..., signals...}`` bodies the frame log uses. The speed-up
must be in effect for the cantools versions pyproject.toml allows, and be left out when
cantools' internals are missing or compute something else. Last, a real run of
experiments/fig1c_eq42.yaml logs byte-identical payloads on every topic either way.
(tests/test_dbc_fast.py checks the struct decoders themselves on other layouts.)
"""

from __future__ import annotations

import random

import cantools
import pytest
from cantools.database.conversion import LinearConversion

from smctl.bus import _cantools_speedups
from smctl.bus.dbc import Decoder, dbc_text, fast_decoder, load_dbc

from _runlog_payloads import run_payloads
from test_dbc_fast import cantools_decode, payloads, same

MESSAGES = list(load_dbc().messages)


def fresh_db():
    """A database of its own (a test may patch its messages)."""
    return cantools.database.load_string(dbc_text(), database_format="dbc")


@pytest.fixture
def public_path(monkeypatch):
    monkeypatch.setattr(_cantools_speedups, "ENABLED", False)


def test_speedup_in_effect_for_this_cantools():
    """pyproject.toml's cantools bounds are the versions this passes on: every packaged message
    takes the struct path there (it must not have turned itself off)."""
    assert all(_cantools_speedups.struct_decoder(m) is not None for m in MESSAGES), cantools.__version__
    assert all(_cantools_speedups.struct_decoder(m, with_id=True) is not None for m in MESSAGES)


def test_switch_and_argument_force_the_public_path(public_path):
    assert all(fast_decoder(m) is None and fast_decoder(m, with_id=True) is None for m in MESSAGES)
    assert Decoder(load_dbc())._fast == {}
    assert all(_cantools_speedups.struct_decoder(m, fast=True) is not None for m in MESSAGES)


def test_switch_argument_off():
    assert all(_cantools_speedups.struct_decoder(m, fast=False) is None for m in MESSAGES)


@pytest.mark.parametrize("with_id", [False, True])
def test_both_paths_equal_cantools_on_every_packaged_message(with_id, monkeypatch):
    db = load_dbc()
    fast_dec = Decoder(db, cache_size=0)
    monkeypatch.setattr(_cantools_speedups, "ENABLED", False)
    public_dec = Decoder(db, cache_size=0)
    assert len(fast_dec._fast) == len(MESSAGES) and public_dec._fast == {}
    for m in MESSAGES:
        struct_f = _cantools_speedups.struct_decoder(m, with_id=with_id, fast=True)
        rnd = random.Random(m.frame_id * 2 + with_id)
        for data in payloads(m, rnd, n=150):
            want = cantools_decode(m, data)
            if with_id:
                want = {"id": m.frame_id, **want}
            got_fast = struct_f(data)
            assert same(got_fast, want), (m.name, data.hex())
            if not with_id:
                name_f, fast_values = fast_dec.decode(m.frame_id, data)
                name_p, public_values = public_dec.decode(m.frame_id, data)
                assert name_f == name_p == m.name
                assert same(fast_values, public_values) and same(public_values, want), (m.name, data.hex())


def test_missing_internals_give_the_public_path(monkeypatch):
    db = fresh_db()
    m = db.get_message_by_name("Axis0_Feedback")
    assert _cantools_speedups.struct_decoder(m) is not None
    monkeypatch.setattr(_cantools_speedups, "IdentityConversion", None)  # conversion classes not found
    assert _cantools_speedups.struct_decoder(m) is None
    monkeypatch.undo()
    codecs = m._codecs
    for broken in (None, {}, {"signals": codecs["signals"], "formats": codecs["formats"],
                                 "multiplexers": {"Mux": {}}}):
        monkeypatch.setattr(m, "_codecs", broken)
        assert _cantools_speedups.struct_decoder(m) is None, broken
    monkeypatch.setattr(m, "_codecs", codecs)
    assert _cantools_speedups.struct_decoder(m) is not None


def test_cantools_computing_otherwise_gives_the_public_path(monkeypatch):
    """A cantools whose linear conversion or key order differs: the probe check rejects the struct
    decoder, and the Decoder follows cantools."""
    db = fresh_db()
    linear = {m.name for m in db.messages if any(type(s.conversion) is LinearConversion for s in m.signals)}
    assert linear
    raw_to_scaled = LinearConversion.raw_to_scaled
    monkeypatch.setattr(LinearConversion, "raw_to_scaled",
                        lambda self, raw, decode_choices=True: raw_to_scaled(self, raw, decode_choices) * 2)
    assert {m.name for m in db.messages if fast_decoder(m) is None} == linear
    dec = Decoder(db)
    rnd = random.Random(3)
    for m in db.messages:
        data = bytes(rnd.randrange(256) for _ in range(m.length))
        assert same(dec.decode(m.frame_id, data)[1], cantools_decode(m, data))
    monkeypatch.undo()
    decode = cantools.database.can.Message.decode
    monkeypatch.setattr(cantools.database.can.Message, "decode",
                        lambda self, data, **kw: dict(reversed(decode(self, data, **kw).items())))
    assert {m.name for m in db.messages if fast_decoder(m) is None} == {m.name for m in db.messages
                                                                        if len(m.signals) > 1}


def test_real_run_logs_the_same_payloads_without_speedup(tmp_path, monkeypatch):
    calls = []
    decode = cantools.database.can.Message.decode
    monkeypatch.setattr(cantools.database.can.Message, "decode",
                        lambda self, *a, **kw: calls.append(1) or decode(self, *a, **kw))
    fast = run_payloads("fig1c_eq42.yaml", tmp_path / "fast")
    fast_calls, calls[:] = len(calls), []
    monkeypatch.setattr(_cantools_speedups, "ENABLED", False)
    public = run_payloads("fig1c_eq42.yaml", tmp_path / "public")
    assert fast_calls <= 2 * len(MESSAGES) and len(calls) > 1000  # the probes only; cantools for every frame
    assert len(fast["/can/frames"]) > 1000 and sum(t.startswith("/can/decoded/") for t in fast) > 5
    assert list(fast) == list(public)
    for topic in fast:
        assert fast[topic] == public[topic], topic
