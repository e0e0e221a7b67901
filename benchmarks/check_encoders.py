"""Check that smctl.runlog.mcaplog.encode_json_fast gives the same values as the logger's JSON encoder.

    python benchmarks/check_encoders.py

The runner encodes its float-heavy messages (/axisN/plant, /axisN/fixed, /axisN/float and the
/can/decoded bodies) with ``encode_json_fast`` (orjson, falling back to the standard encoder).
The bytes may differ from ``json.dumps(..., separators=(",", ":"))`` (``1e-7`` for ``1e-07``,
non-ASCII text unescaped); the values must not. This script encodes a few hundred thousand
random messages (floats from random bit patterns: subnormals, -0.0, NaN, infinities; ints up to
and beyond 64 bits; booleans, None, strings with non-ASCII text and "null" in them, nested
lists, numpy scalars) both ways and compares what ``json.loads`` reads back: same types, same
floats bit for bit, NaN where there was NaN. Exit status 0 if all agree.
"""

from __future__ import annotations

import json
import math
import pathlib
import random
import struct
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from _common import ROOT  # noqa: E402,F401

import numpy as np  # noqa: E402

from smctl.runlog.mcaplog import _encode_json, _orjson_dumps, encode_json_fast  # noqa: E402


def same(a, b):
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def value(rnd):
    r = rnd.random()
    if r < 0.45:
        return struct.unpack("<d", rnd.getrandbits(64).to_bytes(8, "little"))[0]
    if r < 0.6:
        return rnd.uniform(-1, 1) * 10 ** rnd.uniform(-12, 8)
    if r < 0.65:
        return rnd.choice([0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1e16, 1e-5, 123456789.0])
    if r < 0.75:
        return rnd.choice([rnd.randrange(-2**31, 2**31), rnd.randrange(-2**63, 2**64), 2**70, -2**65])
    if r < 0.8:
        return rnd.choice([True, False, None])
    if r < 0.87:
        return rnd.choice(["", "drive", "säge", "null", "a\"b\\c\n", "日本"])
    if r < 0.93:
        return [value(rnd) for _ in range(rnd.randrange(4))]
    return rnd.choice([np.float64(rnd.random()), np.int64(rnd.randrange(1000)), np.float32(0.5)])


def main():
    rnd = random.Random(11)
    n = bad = fast = 0
    for i in range(200_000):
        msg = {f"k{j}": value(rnd) for j in range(rnd.randrange(1, 9))}
        ref = json.loads(_encode_json(msg))
        out = encode_json_fast(msg)
        got = json.loads(out)
        n += 1
        try:
            fast += _orjson_dumps(msg) == out
        except TypeError:
            pass
        if not same(ref, got):
            bad += 1
            if bad <= 5:
                print("DIFFERENT:", msg, out)
    print(f"{n - bad} of {n} messages read back with the same values ({fast} of them encoded by orjson)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
