"""JSON schemas of the MCAP topics (contract: docs/mcap-layout.md)."""

_num = {"type": "number"}
_int = {"type": "integer"}

TIME = {
    "type": "object",
    "properties": {"sec": _int, "nsec": _int},
    "required": ["sec", "nsec"],
}

CAN_FRAME = {
    "title": "smctl.CanFrame",
    "description": "A classic CAN frame at its completion time on the bus",
    "type": "object",
    "properties": {
        "timestamp": TIME,
        "id": _int,
        "is_extended": {"type": "boolean"},
        "is_remote": {"type": "boolean"},
        "is_error": {"type": "boolean"},
        "dlc": _int,
        "data": {"type": "array", "items": _int},
        "sender": {"type": "string"},
        "bits": {**_int, "description": "bus time of the frame in bits (stuffing, CRC, EOF, intermission)"},
        "wait_ns": {**_int, "description": "time the frame waited for the bus (arbitration, busy bus)"},
    },
    "required": ["timestamp", "id", "dlc", "data", "sender"],
}


def decoded_schema(message):
    props = {"timestamp": TIME, "id": _int}
    for s in message.signals:
        props[s.name] = {"type": "number", "description": f"{s.comment or ''} [{s.unit or '-'}]".strip()}
    return {"title": f"smctl.can.{message.name}", "type": "object", "properties": props}


PLANT = {
    "title": "smctl.PlantState",
    "description": "Plant truth at a control tick (SI units): for Fig. 1, position is x1, velocity x2, current u",
    "type": "object",
    "properties": {
        "t": {**_num, "description": "experiment time, s"},
        "position": {**_num, "description": "rad"},
        "velocity": {**_num, "description": "rad/s"},
        "current": {**_num, "description": "A, actuator current (= applied current reference)"},
        "load_current": {**_num, "description": "A, iL(t)"},
        "reference": {**_num, "description": "rad, position reference latched by the drive"},
        "sigma": {**_num, "description": "rad/s, sigma from the true states"},
    },
}

LAW_FIXED = {
    "title": "smctl.LawFixed",
    "description": "Firmware (fixed-point) law at a control tick; SI values and the raw integers",
    "type": "object",
    "properties": {
        "t": {**_num, "description": "experiment time, s"},
        "error": {**_num, "description": "rad, position error e = ref - measured"},
        "sigma": {**_num, "description": "rad/s"},
        "iref": {**_num, "description": "A, current reference"},
        "saturated": {"type": "boolean"},
        "error_raw": {**_int, "description": "position units (LSB in metadata lsb.error_raw)"},
        "sigma_raw": {**_int, "description": "LSB in metadata lsb.sigma_raw"},
        "iref_raw": {**_int, "description": "Q16 A (LSB in metadata lsb.iref_raw)"},
        "encoder": {**_int, "description": "encoder counts"},
        "current_adc": {**_int, "description": "ADC counts"},
    },
}

LAW_FLOAT = {
    "title": "smctl.LawFloat",
    "description": "Float reference law on the same samples; same field names as the fixed law",
    "type": "object",
    "properties": {
        "t": {**_num, "description": "experiment time, s"},
        "error": {**_num, "description": "rad"},
        "sigma": {**_num, "description": "rad/s"},
        "iref": {**_num, "description": "A"},
        "saturated": {"type": "boolean"},
    },
}

FOXGLOVE_LOG = {
    "title": "foxglove.Log",
    "type": "object",
    "properties": {
        "timestamp": TIME,
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}
