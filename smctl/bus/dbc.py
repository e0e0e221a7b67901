"""The DBC file shipped in the package, and fast decoding of logged frames with it."""

from __future__ import annotations

import functools
import importlib.resources
import struct

import cantools
from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion

DBC_NAME = "smctl.dbc"


def dbc_text() -> str:
    return importlib.resources.files("smctl.bus").joinpath("data", DBC_NAME).read_text()


@functools.lru_cache(maxsize=1)
def load_dbc():
    """The cantools database of the drive protocol (cached)."""
    return cantools.database.load_string(dbc_text(), database_format="dbc")


# struct codes of byte-aligned little-endian integers: (length in bits, signed) -> code
_INT_CODES = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h",
              (32, False): "I", (32, True): "i", (64, False): "Q", (64, True): "q"}


def fast_decoder(message, with_id=False):
    """``f(data) -> {signal: physical value}`` equal to ``message.decode(data, decode_choices=False)``
    (same values, same types, same key order) for a data length of at least ``message.length``,
    or, with ``with_id``, ``{"id": message.frame_id, **that}`` (a log record's body in one dict);
    built with ``struct`` from the signal definitions; ``None`` if the message is not of the plain
    kind this handles: no container, no multiplexing, every signal a byte-aligned little-endian
    8/16/32/64-bit integer with an identity or linear conversion (no float signals, no choices),
    signals not overlapping and inside the message length.

    cantools computes a linear signal as ``raw * scale + offset`` with the conversion's own
    ``scale`` and ``offset``, an identity signal as ``raw``; so does this, with the same objects.
    Shorter data is the caller's business (cantools raises; :class:`Decoder` reports it as
    unknown).
    """
    if getattr(message, "is_container", False):
        return None
    codecs = getattr(message, "_codecs", None)
    if codecs is None or codecs.get("multiplexers"):
        return None
    signals = list(codecs["signals"])  # cantools' decode order (and its dict's key order)
    length = message.length
    fields = []  # (byte offset, struct code, signal index)
    consts = {}
    exprs = []
    for i, s in enumerate(signals):
        code = _INT_CODES.get((s.length, bool(s.is_signed)))
        conv = s.conversion
        if (code is None or s.byte_order != "little_endian" or s.start % 8 or s.is_multiplexer
                or s.multiplexer_ids is not None or conv.is_float or getattr(conv, "choices", None)):
            return None
        if s.start // 8 + s.length // 8 > length:
            return None
        fields.append((s.start // 8, code, s.length // 8, i))
        consts[f"K{i}"] = s.name
        if type(conv) is IdentityConversion:
            exprs.append(f"K{i}: v[{i}]")
        elif type(conv) in (LinearIntegerConversion, LinearConversion):
            consts[f"S{i}"] = conv.scale
            consts[f"O{i}"] = conv.offset
            exprs.append(f"K{i}: v[{i}] * S{i} + O{i}")
        else:
            return None
    # one struct over the whole payload, fields in byte order with pad bytes between
    fmt = ["<"]
    pos = 0
    order = []
    for off, code, size, i in sorted(fields):
        if off < pos:
            return None  # overlapping signals
        if off > pos:
            fmt.append(f"{off - pos}x")
        fmt.append(code)
        pos = off + size
        order.append(i)
    if length > pos:
        fmt.append(f"{length - pos}x")
    st = struct.Struct("".join(fmt))
    # unpack gives the fields in byte order; v[i] must be signal i's raw value
    if order != sorted(order):
        perm = ", ".join(f"r[{order.index(i)}]" for i in range(len(signals)))
        unpack_src = f"r = unpack(data, 0)\n    v = ({perm},)"
    else:
        unpack_src = "v = unpack(data, 0)"
    if with_id:
        if any(s.name == "id" for s in signals):
            return None
        exprs.insert(0, "'id': FRAME_ID")
    src = f"def decode(data):\n    {unpack_src}\n    return {{{', '.join(exprs)}}}\n"
    ns = dict(consts, unpack=st.unpack_from, FRAME_ID=message.frame_id)
    exec(src, ns)  # noqa: S102 - code built from the DBC's signal layout, names passed as constants
    return ns["decode"]


class Decoder:
    """Decode frames with the DBC, memoised on (id, data): cyclic frames repeat their payloads.

    Plain messages (see :func:`fast_decoder`) are decoded with ``struct``; anything else goes
    through cantools. Either way the result equals cantools' ``decode(data, decode_choices=False)``.
    """

    def __init__(self, db=None, cache_size=4096):
        self.db = db or load_dbc()
        self._by_id = {m.frame_id: m for m in self.db.messages}
        self._fast = {}
        for m in self.db.messages:
            f = fast_decoder(m)
            if f is not None:
                self._fast[m.frame_id] = (m.name, m.length, f)
        self._cache = {}
        self._cache_size = cache_size

    def message_name(self, can_id):
        m = self._by_id.get(can_id)
        return m.name if m is not None else None

    def decode(self, can_id, data):
        """(message name, {signal: physical value}) or (None, None) for an unknown ID.

        With ``cache_size=0`` nothing is memoised (for a caller with a cache of its own).
        """
        key = (can_id, data)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        fast = self._fast.get(can_id)
        if fast is not None:
            name, length, f = fast
            if len(data) < length:  # cantools: "Wrong data size"; reported as unknown
                return None, None
            out = (name, f(data))
        else:
            m = self._by_id.get(can_id)
            if m is None:
                return None, None
            try:
                signals = m.decode(data, decode_choices=False)
            except Exception:  # a frame the DBC cannot decode (wrong length): reported as unknown
                return None, None
            out = (m.name, {k: (float(v) if not isinstance(v, int) else v) for k, v in signals.items()})
        if self._cache_size:
            if len(self._cache) >= self._cache_size:
                self._cache.clear()
            self._cache[key] = out
        return out
