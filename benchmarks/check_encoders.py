"""Check that the log's JSON encoders give the same values as ``json.dumps``, on both paths.

    python benchmarks/check_encoders.py

The runner encodes its float-heavy messages (/axisN/plant, /axisN/fixed, /axisN/float and the
/can/decoded bodies) with ``encode_json_fast`` (smctl.runlog.mcap._json: orjson, falling back to
the standard encoder), everything else with ``encode_json`` (CPython's private C encoder, or the
public ``JSONEncoder``). The bytes of ``encode_json_fast`` may differ from
``json.dumps(..., separators=(",", ":"))`` (``1e-7`` for ``1e-07``, non-ASCII text unescaped);
the values must not, and ``encode_json`` must give ``json.dumps``' very text on both paths. This
script encodes a few hundred thousand random messages (tests/_contract_cases.py's: floats from
random bit patterns, subnormals, -0.0, NaN, infinities; ints up to and beyond 64 bits; booleans,
None, strings with non-ASCII text and "null" in them, nested lists, numpy scalars) and compares
what ``json.loads`` reads back: same types, same floats bit for bit, NaN where there was NaN.
tests/test_contract_json.py runs fewer. Exit status 0 if all agree.
"""

from __future__ import annotations

import json
import pathlib
import random
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))

import _contract_cases as cases  # noqa: E402

from smctl.runlog.mcap import _json  # noqa: E402


def main():
    rnd = random.Random(11)
    fast_encode = _json.internal_encoder()
    public_encode = _json.public_encoder()
    orjson_dumps = _json.internal_orjson()
    print("selected:", _json.IMPLEMENTATION)
    n = bad = fast = 0
    for i in range(200_000):
        msg = cases.message(rnd)
        text = json.dumps(msg, separators=(",", ":"), default=cases.numpy_default)
        ref = json.loads(text)
        out = _json.encode_json_fast(msg)
        n += 1
        ok = cases.same(ref, json.loads(out)) and public_encode(msg) == text
        ok = ok and (fast_encode is None or fast_encode(msg) == text)
        try:
            fast += orjson_dumps is not None and orjson_dumps(msg) == out
        except TypeError:
            pass
        if not ok:
            bad += 1
            if bad <= 5:
                print("DIFFERENT:", msg, out)
    print(f"{n - bad} of {n} messages read back with the same values ({fast} of them encoded by orjson)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
