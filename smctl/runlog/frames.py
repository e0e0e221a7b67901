"""The CAN topics of a run log: ``/can/frames`` and ``/can/decoded/<Message>``, from frames' fields.

:class:`FrameLog` lives beside the :class:`~smctl.runlog.logger.McapLogger` it writes to: in the run's
process, or in the log-writer process (:mod:`smctl.runlog.writer_process`), which then does this encoding
while the run goes on. It is given plain values (times, ids, bytes, strings), never python-can
objects, so that both places give the same bytes.
"""

from __future__ import annotations

from smctl.runlog import contract as L
from smctl.runlog import schemas
from smctl.bus.dbc import Decoder, dbc_text, fast_decoder, load_dbc
from smctl.runlog.mcap._json import encode_json as _encode_json, encode_json_fast


class FrameLog:
    """Registers the CAN channels and the DBC attachment on ``log``, then logs frames.

    ``decode``: also log each frame the DBC knows on its ``/can/decoded/<Message>`` topic.
    """

    def __init__(self, log, decode=True):
        self.log = log
        self.dec = Decoder(load_dbc(), cache_size=0) if decode else None  # frames change: no memo
        self.ch_frames = log.channel(L.FRAMES_TOPIC, L.FRAME_SCHEMA, schemas.CAN_FRAME)
        self.ch_events = log.channel(L.EVENTS_TOPIC, L.EVENT_SCHEMA, schemas.FOXGLOVE_LOG)
        self.ch_decoded = {}
        if self.dec is not None:
            for m in self.dec.db.messages:
                self.ch_decoded[m.frame_id] = log.channel(L.decoded_topic(m.name), L.DECODED_SCHEMA_PREFIX + m.name,
                                                          schemas.decoded_schema(m))
        log.attachment(L.DBC_ATTACHMENT, "text/plain", dbc_text().encode())
        self._w_frames = log.writer_for(self.ch_frames)
        self._w_pairs = {}  # decoded frame id -> pair writer (/can/frames, its /can/decoded channel)
        self._routes = {}  # (id, sender, length) -> _route

    # A standard data frame's /can/frames message is
    #   {"timestamp":{"sec":S,"nsec":N},"id":I,"is_extended":false,"is_remote":false,"is_error":false,
    #    "dlc":L,"data":[...],"sender":"...","bits":B,"wait_ns":W}
    # (all ints, booleans and a string: exactly the logger's C JSON encoder's bytes, as dicts()
    # gives), and its /can/decoded message is {"timestamp":{"sec":S,"nsec":N}, then the encoding of
    # {"id": I, signals...} (encode_json_fast: the same values) without its opening brace.
    # Everything fixed by (id, sender, length) is baked into a per-route template once.

    _DATA_JSON = tuple(b"[" + b",".join([b"%d"] * n) + b"]" for n in range(9))
    _ROUTES_MAX = 16384

    def _route(self, can_id, sender, n):
        """(template of /can/frames, body function or None, writer, memo) for frames of this id,
        sender and length: the writer is the pair writer of /can/frames and the decoded channel when
        the id has one; ``body(data)`` gives the decoded message's dict, or None for a frame the DBC
        cannot decode; the memo holds the last payload and its two encoded parts (Fig. 4: 45 % of
        the frames repeat their route's last payload: SYNC, a held setpoint, a steady force). False
        if such frames are unusual (logged from dicts)."""
        if sender.__class__ is not str or can_id.__class__ is not int or not 0 <= can_id < 1 << 29 or n > 8:
            route = False
        else:
            sender_json = _encode_json(sender).encode().replace(b"%", b"%%")
            tpl = (b'{"timestamp":{"sec":%%d,"nsec":%%d},"id":%d,"is_extended":false,"is_remote":false,'
                   b'"is_error":false,"dlc":%d,"data":%%b,"sender":%b,"bits":%%d,"wait_ns":%%d}'
                   % (can_id, n, sender_json))
            dec = self.dec
            m = dec.db.get_message_by_frame_id(can_id) if dec is not None and dec.message_name(can_id) else None
            if m is None:
                route = (tpl, None, self._w_frames, [None, None, None])
            elif any(sig.name in ("timestamp", "id") for sig in m.signals):
                route = False  # a signal shadowing a fixed field: the dict update decides
            else:
                body = fast_decoder(m, with_id=True) if n >= m.length else None
                if body is None:
                    def body(data, _cid=can_id, _decode=dec.decode):  # the Decoder's general path
                        name, signals = _decode(_cid, data)
                        if name is None:
                            return None
                        out = {"id": _cid}
                        out.update(signals)
                        return out
                w_pair = self._w_pairs.get(can_id)
                if w_pair is None:
                    w_pair = self._w_pairs[can_id] = self.log.pair_writer(self.ch_frames, self.ch_decoded[can_id])
                route = (tpl, body, w_pair, [None, None, None])
        if len(self._routes) >= self._ROUTES_MAX:  # only a stream of ever new ids or senders gets here
            self._routes.clear()
        self._routes[(can_id, sender, n)] = route
        return route

    def standard(self, t, can_id, sender, data, bits, wait_ns):
        """A standard data frame (11-bit id, not remote, not an error frame) completed at ``t`` ns."""
        n = len(data)
        route = self._routes.get((can_id, sender, n))
        if route is None:
            route = self._route(can_id, sender, n)
        if route and data.__class__ is bytes and t.__class__ is int and 0 <= t < 1 << 64:
            tpl, body_of, w, memo = route
            if data == memo[0]:
                data_json, tail = memo[1], memo[2]
            else:
                data_json = self._DATA_JSON[n] % tuple(data)
                body = None if body_of is None else body_of(data)
                tail = None if body is None else encode_json_fast(body)[1:]  # the decoded signals
                memo[0], memo[1], memo[2] = data, data_json, tail
            sec, nsec = divmod(t, 1_000_000_000)
            frame = tpl % (sec, nsec, data_json, bits, wait_ns)
            if tail is None:  # no decoded message: not in the DBC, or not decodable
                self._w_frames(t, frame)
            else:
                w(t, frame, b'{"timestamp":{"sec":%d,"nsec":%d},%b' % (sec, nsec, tail))
        else:
            self.dicts(t, can_id, False, False, False, n, data, sender, bits, wait_ns)

    def dicts(self, t, can_id, is_extended, is_remote, is_error, dlc, data, sender, bits, wait_ns):
        """Any frame: its messages built as dicts and encoded by the logger (any value types)."""
        stamp = {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000}
        self.log.log(self.ch_frames, t, {
            "timestamp": stamp, "id": can_id, "is_extended": is_extended, "is_remote": is_remote,
            "is_error": is_error, "dlc": dlc, "data": list(data), "sender": sender, "bits": bits,
            "wait_ns": wait_ns,
        })
        if self.dec is not None:
            name, signals = self.dec.decode(can_id, data)
            if name is not None:
                payload = {"timestamp": stamp, "id": can_id}
                payload.update(signals)
                self.log.log(self.ch_decoded[can_id], t, payload)

    def event(self, t_ns, level, message):
        """A ``/events`` message (``foxglove.Log``)."""
        self.log.log(self.ch_events, t_ns, {"timestamp": {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000},
                                            "level": level, "message": message, "name": "smctl", "file": "",
                                            "line": 0})
