"""cantools speed-up: ``struct``-based decoders of plain DBC messages, cantools' public decode as fallback.

The only module of smctl that relies on cantools internals. What it touches (cantools 39-45):

* ``Message._codecs``: its ``"signals"`` list (the signals ``Message.decode`` decodes, in the
  order of its result's keys) and ``"multiplexers"``;
* the conversion classes of ``cantools.database.conversion`` (``IdentityConversion``,
  ``LinearIntegerConversion``, ``LinearConversion``), whose ``raw_to_scaled`` is ``raw`` and
  ``raw * scale + offset`` with the conversion's own ``scale`` and ``offset``;
* the signals' ``start``, ``length``, ``byte_order``, ``is_signed``, ``is_multiplexer``,
  ``multiplexer_ids`` and ``conversion`` (``is_float``, ``choices``).

:func:`struct_decoder` gives a decoder only if all of that is there and looks as expected, and
only after the decoder has given, for one probe payload, exactly what ``message.decode(probe,
decode_choices=False)`` gives (values, types, key order). Otherwise, or with :data:`ENABLED`
``False`` (or ``fast=False``), it gives ``None`` and the caller takes the public path,
``message.decode(data, decode_choices=False)`` (:class:`smctl.bus.dbc.Decoder`'s general path).
"""

from __future__ import annotations

import struct

try:
    from cantools.database.conversion import IdentityConversion, LinearConversion, LinearIntegerConversion
except ImportError:  # pragma: no cover - another cantools layout: the public path
    IdentityConversion = LinearConversion = LinearIntegerConversion = None

#: False: struct_decoder gives None, callers decode with cantools' public API (tests compare the two)
ENABLED = True

# struct codes of byte-aligned little-endian integers: (length in bits, signed) -> code
_INT_CODES = {(8, False): "B", (8, True): "b", (16, False): "H", (16, True): "h",
              (32, False): "I", (32, True): "i", (64, False): "Q", (64, True): "q"}


def struct_decoder(message, with_id=False, fast=None):
    """``f(data) -> {signal: physical value}`` equal to ``message.decode(data, decode_choices=False)``
    (same values, same types, same key order) for a data length of at least ``message.length``,
    or, with ``with_id``, ``{"id": message.frame_id, **that}``; ``None`` if the speed-up is off
    (``fast``: None follows :data:`ENABLED`), if cantools' internals look different, or if the
    message is not of the plain kind this handles: no container, no multiplexing, every signal a
    byte-aligned little-endian 8/16/32/64-bit integer with an identity or linear conversion (no
    float signals, no choices), signals not overlapping and inside the message length.
    """
    if not (ENABLED if fast is None else fast) or IdentityConversion is None:
        return None
    try:
        f = _build(message, with_id)
        if f is not None and not _agrees(f, message, with_id):
            return None
    except Exception:  # noqa: BLE001 - internals not as expected: the public path
        return None
    return f


def _build(message, with_id):
    if getattr(message, "is_container", False):
        return None
    codecs = getattr(message, "_codecs", None)
    if not isinstance(codecs, dict) or codecs.get("multiplexers") or "signals" not in codecs:
        return None
    signals = list(codecs["signals"])  # cantools' decode order (and its dict's key order)
    length = message.length
    fields = []  # (byte offset, struct code, size in bytes, signal index)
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


def _agrees(f, message, with_id):
    """``f`` gives what cantools' public decode gives for a probe payload (every byte distinct,
    both signs)."""
    probe = bytes((0x81 + 0x3B * i) & 0xFF for i in range(message.length))
    want = message.decode(probe, decode_choices=False)
    if with_id:
        want = {"id": message.frame_id, **want}
    got = f(probe)
    return list(got) == list(want) and all(type(got[k]) is type(want[k]) and got[k] == want[k] for k in want)
