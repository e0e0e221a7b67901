"""The DBC file shipped in the package, and fast decoding of logged frames with it."""

from __future__ import annotations

import functools
import importlib.resources

import cantools

from smctl.bus import _cantools_speedups

DBC_NAME = "smctl.dbc"


def dbc_text() -> str:
    return importlib.resources.files("smctl.bus").joinpath("data", DBC_NAME).read_text()


@functools.lru_cache(maxsize=1)
def load_dbc():
    """The cantools database of the drive protocol (cached)."""
    return cantools.database.load_string(dbc_text(), database_format="dbc")


def fast_decoder(message, with_id=False):
    """``f(data) -> {signal: physical value}`` equal to ``message.decode(data, decode_choices=False)``
    (same values, types and key order) for data of at least ``message.length`` bytes, or, with
    ``with_id``, ``{"id": message.frame_id, **that}`` (a log record's body in one dict); ``None``
    where the speed-up does not apply (see :func:`smctl.bus._cantools_speedups.struct_decoder`):
    the caller then decodes with cantools. Shorter data is the caller's business (cantools raises;
    :class:`Decoder` reports it as unknown).
    """
    return _cantools_speedups.struct_decoder(message, with_id)


class Decoder:
    """Decode frames with the DBC, memoised on (id, data): cyclic frames repeat their payloads.

    Plain messages (see :func:`fast_decoder`) are decoded with ``struct``; anything else (and
    everything with ``_cantools_speedups.ENABLED = False``) goes through cantools' public decode.
    Either way the result equals cantools' ``decode(data, decode_choices=False)``.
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
