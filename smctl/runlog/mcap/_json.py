"""JSON for the log: the only code touching CPython's private JSON accelerators and orjson.

Dependency internals used here, each with a public fallback chosen once, at import:

* ``json.encoder.c_make_encoder`` (private): one C encoder built once, instead of the new
  ``JSONEncoder`` and new C encoder that ``json.dumps(obj, separators=(",", ":"))`` builds per
  call (about half the cost of encoding a small message).  It is used only if it exists and
  reproduces ``json.dumps`` on a probe; otherwise :data:`encode_json` is a cached public
  ``JSONEncoder(separators=(",", ":"))``, i.e. exactly ``json.dumps(..., separators=(",", ":"))``.
  (The C encoder is built without circular-reference bookkeeping: a self-referencing message
  raises ``RecursionError`` instead of ``ValueError``.)
* ``json.scanner.c_make_scanner`` (private): the reader scans a payload's UTF-8 text directly,
  skipping ``json.loads``' encoding detection and whitespace regexes (half the decode cost);
  any payload it does not take verbatim goes through ``json.loads``.  Used only if it exists
  and reads a probe as ``json.loads`` does; otherwise :func:`iter_loads` is ``json.loads``.
* orjson (optional): :func:`encode_json_fast` uses ``orjson.dumps`` where it gives the same
  values; without orjson, or if orjson reads back differently on a probe or fails otherwise
  than by ``TypeError``, every message goes to :data:`encode_json`.

``format.PUBLIC_ONLY`` (environment ``SMCTL_RUNLOG_PUBLIC_API=1``) picks every fallback.
:data:`IMPLEMENTATION` says what was picked.  The builders (:func:`internal_encoder`,
:func:`public_encoder`, :func:`internal_orjson`, :func:`internal_scanner`,
:func:`make_encode_fast`, :func:`make_iter_loads`) let a test build both paths.
"""

from __future__ import annotations

import json
import math
from json.decoder import JSONDecoder
from json.encoder import JSONEncoder
from typing import Any, Callable, Dict, Optional

from smctl.runlog.mcap.format import PUBLIC_ONLY

__all__ = ["encode_json", "encode_json_fast", "orjson_dumps", "iter_loads", "json_default", "IMPLEMENTATION"]


def json_default(obj: Any) -> Any:
    """Fallback for the JSON encoder: numpy scalars/arrays become Python values."""
    tolist = getattr(obj, "tolist", None)
    if tolist is not None:
        return tolist()
    raise TypeError(f"Object of type {obj.__class__.__name__} is not JSON serializable")


#: what the probes compare: every JSON type, escapes, non-ASCII text, NaN, exponents, nesting
PROBE = {"a": [1, 2.5, -3e-9, None, True, False, "é\n\"x\\", 2**70], "b": {"c": float("nan"), "d": -0.0},
         "e": [], "f": {}, "g": [float("inf"), -float("inf"), 1e16, 5e-324, "日本"], "h": "null"}
#: the probe for orjson: what orjson must give the same values for (or reject with TypeError)
PROBE_FAST = ({"a": [1, 2.5, -3e-9, True, False, "é\n\"x\\", "日本"], "d": -0.0, "e": [], "f": {}, "g": 1e16},
              {"t": 5e-324, "u": 1.7976931348623157e308, "v": -2**63, "w": 2**64 - 1},
              {"big": 2**70}, {1: 2.5})


def _dumps_reference(obj) -> str:
    return json.dumps(obj, separators=(",", ":"))


def public_encoder() -> Callable[[Any], str]:
    """``f(obj) -> str``, ``json.dumps(obj, separators=(",", ":"))`` (with numpy values as lists/
    numbers), from the public API: one cached ``JSONEncoder``."""
    return JSONEncoder(separators=(",", ":"), default=json_default).encode


def internal_encoder() -> Optional[Callable[[Any], str]]:
    """``f(obj) -> str`` on ``json.encoder.c_make_encoder``, or None if it is missing or does not
    reproduce ``json.dumps(obj, separators=(",", ":"))`` on :data:`PROBE`."""
    try:
        from json.encoder import c_make_encoder, encode_basestring_ascii

        if c_make_encoder is None or encode_basestring_ascii is None:
            return None
        c_enc = c_make_encoder(
            None, json_default, encode_basestring_ascii, None, ":", ",", False, False, True
        )
        join = "".join

        def fast_encode(obj: Any) -> str:
            return join(c_enc(obj, 0))

        if fast_encode(PROBE) != _dumps_reference(PROBE):
            return None
        return fast_encode
    except Exception:  # noqa: BLE001 (a changed signature, an exotic interpreter)
        return None


def _same(a, b) -> bool:
    """Same JSON values: same types, floats bit for bit (NaN for NaN), same key order."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a == b and math.copysign(1, a) == math.copysign(1, b) or (a != a and b != b)
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _no_orjson(obj):
    raise TypeError("orjson is not used")


def internal_orjson() -> Optional[Callable[[Any], bytes]]:
    """``orjson.dumps``, or None if orjson is missing or, on :data:`PROBE_FAST`, gives other
    values than ``json.dumps`` or fails otherwise than with ``TypeError``."""
    try:
        from orjson import dumps
    except ImportError:
        return None
    try:
        for obj in PROBE_FAST:
            try:
                out = dumps(obj)
            except TypeError:
                continue
            if not _same(json.loads(out), json.loads(_dumps_reference(obj))):
                return None
    except Exception:  # noqa: BLE001
        return None
    return dumps


def make_encode_fast(dumps: Callable[[Any], bytes], encode: Callable[[Any], str]) -> Callable[[Any], bytes]:
    """:func:`encode_json_fast` over ``dumps`` (orjson's, or one that always raises TypeError)
    and the standard ``encode``."""

    def encode_json_fast(obj: Any) -> bytes:
        """Compact JSON of ``obj`` as bytes, with the same values as :data:`encode_json` gives.

        orjson where it applies, otherwise :data:`encode_json`. orjson writes every float as its
        shortest round-trip form (the digits of ``repr``, possibly positioned differently:
        ``1e-7`` for ``1e-07``), so a reader gets back the same float; but it writes NaN and
        infinities as ``null``, so any output containing ``null`` (a None, a non-finite float, or
        the text in a string) is made again by the standard encoder, which writes
        ``NaN``/``Infinity`` as before. Anything orjson rejects (non-str keys, ints beyond 64 bits,
        numpy scalars) goes to the standard encoder too. Not byte-identical to ``json.dumps``
        (floats, non-ASCII text), value-identical.
        """
        try:
            out = dumps(obj)
        except TypeError:
            pass
        else:
            if b"null" not in out:
                return out
        return encode(obj).encode()

    return encode_json_fast


def internal_scanner():
    """``scan(text, index) -> (object, end)`` from ``json.scanner.c_make_scanner``, or None if it
    is missing or reads :data:`PROBE` otherwise than ``json.loads``."""
    try:
        from json.scanner import c_make_scanner

        if c_make_scanner is None:
            return None
        scan = c_make_scanner(JSONDecoder())
        text = _dumps_reference(PROBE)
        obj, end = scan(text, 0)
        if end != len(text) or not _same(obj, json.loads(text)):
            return None
        return scan
    except Exception:  # noqa: BLE001
        return None


def make_iter_loads(scan):
    """:func:`iter_loads` over ``scan`` (:func:`internal_scanner`'s) or, for None, ``json.loads``."""
    loads = json.loads
    if scan is None:

        def iter_loads(items):
            """``(a, b, json.loads(payload))`` for each ``(a, b, payload)`` of ``items``."""
            for a, b, payload in items:
                yield a, b, loads(payload)

        return iter_loads

    def iter_loads(items):
        """``(a, b, json.loads(payload))`` for each ``(a, b, payload)`` of ``items``."""
        for a, b, payload in items:
            try:
                text = payload.decode()
                obj, end = scan(text, 0)
                if end != len(text):
                    obj = loads(payload)
            except (StopIteration, ValueError):  # (and what json.loads raises for it, raised again)
                obj = loads(payload)
            yield a, b, obj

    return iter_loads


def _pick(internal, public, name_internal, name_public):
    value = None if PUBLIC_ONLY else internal()
    if value is None:
        return public, name_public
    return value, name_internal


IMPLEMENTATION: Dict[str, str] = {}

#: ``f(obj) -> str``: ``json.dumps(obj, separators=(",", ":"))``
encode_json, IMPLEMENTATION["encode_json"] = _pick(internal_encoder, public_encoder(),
                                                   "json.encoder.c_make_encoder", "json.JSONEncoder")
#: ``orjson.dumps`` if it is used, else a function that raises ``TypeError``
orjson_dumps, IMPLEMENTATION["orjson"] = _pick(internal_orjson, _no_orjson, "orjson.dumps", "none")
encode_json_fast = make_encode_fast(orjson_dumps, encode_json)
_scan, IMPLEMENTATION["iter_loads"] = _pick(internal_scanner, None, "json.scanner.c_make_scanner", "json.loads")
iter_loads = make_iter_loads(_scan)
