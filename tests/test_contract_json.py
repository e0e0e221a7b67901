"""Contract of smctl.runlog's JSON internals: both paths give ``json.dumps``/``json.loads``' results.

* ``encode_json`` over ``json.encoder.c_make_encoder`` and over the public ``JSONEncoder`` give,
  for random messages, exactly the string ``json.dumps(msg, separators=(",", ":"))`` gives.
* ``encode_json_fast`` with orjson and without gives bytes that ``json.loads`` reads back as the
  same values as ``json.dumps``' (without orjson: the same bytes).
* ``iter_loads`` over ``json.scanner.c_make_scanner`` and over ``json.loads`` read the same values
  (and raise the same errors) as ``json.loads``.
* Selection: the internals are used here; a missing or differently behaving internal (C encoder,
  scanner, orjson) makes its builder give None, i.e. the public path.
"""

import json
import pathlib
import random
import sys
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import _contract_cases as cases  # noqa: E402

from smctl.runlog.mcap import _json  # noqa: E402

N = 3000


def messages(seed, n=N, numpy=True):
    rnd = random.Random(seed)
    return [cases.message(rnd, numpy) for _ in range(n)]


def reference(msg) -> str:
    return json.dumps(msg, separators=(",", ":"), default=cases.numpy_default)


def test_the_internals_are_selected_here():
    assert _json.IMPLEMENTATION == {"encode_json": "json.encoder.c_make_encoder", "orjson": "orjson.dumps",
                                    "iter_loads": "json.scanner.c_make_scanner"}


def test_both_encoders_give_json_dumps_text():
    fast = _json.internal_encoder()
    public = _json.public_encoder()
    assert fast is not None
    for msg in messages(1):
        want = reference(msg)
        assert fast(msg) == want
        assert public(msg) == want
    with pytest.raises(TypeError):
        fast({"x": object()})
    with pytest.raises(TypeError):
        public({"x": object()})


def test_encode_json_fast_gives_json_dumps_values_with_and_without_orjson():
    dumps = _json.internal_orjson()
    assert dumps is not None
    with_orjson = _json.make_encode_fast(dumps, _json.internal_encoder())
    without = _json.make_encode_fast(_json._no_orjson, _json.public_encoder())
    by_orjson = 0
    for msg in messages(2):
        want = reference(msg)
        out = with_orjson(msg)
        assert cases.same(json.loads(out), json.loads(want)), (msg, out)
        assert without(msg) == want.encode()  # the public path: json.dumps' very bytes
        by_orjson += out != want.encode()
    assert by_orjson > N // 10  # orjson did write many of them (its float digits differ)


def test_both_scanners_read_what_json_loads_reads():
    fast = _json.make_iter_loads(_json.internal_scanner())
    public = _json.make_iter_loads(None)
    payloads = [reference(m).encode() for m in messages(3, numpy=False)]
    payloads += [b" {\"a\": 1} ", b'"\\u00e9"', b"[1,2]\n", "{\"ä\":\"日本\"}".encode(), b"1e400", b"-0.0",
                 '{"a":1}'.encode("utf-16")]
    items = [("t", i, p) for i, p in enumerate(payloads)]
    want = [("t", i, json.loads(p)) for i, p in enumerate(payloads)]
    for got in (list(fast(items)), list(public(items))):
        assert len(got) == len(want)
        assert all(g[:2] == w[:2] and cases.same(g[2], w[2]) for g, w in zip(got, want))
    for bad in (b"", b"{", b"[1,]", b"{} x", b"\xff\xfe\x00"):
        with pytest.raises(ValueError) as want_exc:
            json.loads(bad)
        for f in (fast, public):
            with pytest.raises(ValueError) as exc:
                list(f([("t", 0, bad)]))
            assert type(exc.value) is type(want_exc.value)


def test_missing_or_different_c_encoder_selects_the_public_encoder(monkeypatch):
    import json.encoder

    monkeypatch.setattr(json.encoder, "c_make_encoder", None)
    assert _json.internal_encoder() is None
    real = _json.JSONEncoder(separators=(",", ":")).iterencode

    def other(*args):  # an accelerator that writes spaces after separators
        return lambda obj, level: iter(json.dumps(obj))

    monkeypatch.setattr(json.encoder, "c_make_encoder", other)
    assert _json.internal_encoder() is None
    monkeypatch.setattr(json.encoder, "c_make_encoder", lambda *args: lambda obj, level: real(obj))
    assert _json.internal_encoder() is not None  # (one that gives json.dumps' text is taken)


def test_missing_or_different_scanner_selects_json_loads(monkeypatch):
    import json.scanner

    monkeypatch.setattr(json.scanner, "c_make_scanner", None)
    assert _json.internal_scanner() is None
    monkeypatch.setattr(json.scanner, "c_make_scanner", lambda ctx: lambda text, i: (0, len(text)))
    assert _json.internal_scanner() is None


def test_missing_or_different_orjson_is_not_used(monkeypatch):
    monkeypatch.setitem(sys.modules, "orjson", None)  # import orjson -> ImportError
    assert _json.internal_orjson() is None
    fake = types.ModuleType("orjson")
    fake.dumps = lambda obj: json.dumps(obj, separators=(",", ":")).replace("-0.0", "0.0").encode()
    monkeypatch.setitem(sys.modules, "orjson", fake)
    assert _json.internal_orjson() is None  # loses the sign of -0.0

    def raises(obj):
        raise ValueError("not TypeError")

    fake.dumps = raises
    assert _json.internal_orjson() is None
    fake.dumps = lambda obj: json.dumps(obj, separators=(",", ":")).encode()
    assert _json.internal_orjson() is fake.dumps
