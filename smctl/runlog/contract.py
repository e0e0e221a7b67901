"""The run log's contract, defined once: file name, topics, schema names, message keys, units, LSBs,
metadata names and keys (docs/mcap-layout.md says the same in prose).

The writer (``smctl.sim``, ``smctl.runlog.frames``), the readers (``smctl.runlog.mcap.reader``,
``smctl.analysis``), compare, the plots, the sweeps and the DBC generator take their names from
here. The LSBs come from the firmware's register formats (``firmware_model.registers``), so the
host's scaling of a raw integer is the firmware's by construction.
"""

from __future__ import annotations

import math
import re

from firmware_model import protocol as _P
from firmware_model.registers import (
    FORCE_LSB_BITS as _FORCE_BITS,
    IREF_Q as _IREF_Q,
    POS_BITS_PER_REV as _POS_BITS,
    WS_CAN_POS_Q as _WS_CAN_POS_Q,
    WS_POS_Q as _WS_POS_Q,
)

# --------------------------------------------------------------------------- the file

RUN_FILE_NAME = "run.mcap"  # inside a run directory, beside summary.json
SUMMARY_FILE_NAME = "summary.json"
MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

# --------------------------------------------------------------------------- topics and schema names

FRAMES_TOPIC = "/can/frames"  # every frame at its completion time (schema FRAME_SCHEMA)
DECODED_PREFIX = "/can/decoded/"  # + DBC message name: the frame decoded with the DBC
EVENTS_TOPIC = "/events"  # foxglove.Log

FRAME_SCHEMA = "smctl.CanFrame"
EVENT_SCHEMA = "foxglove.Log"
DECODED_SCHEMA_PREFIX = "smctl.can."  # + DBC message name
PLANT_SCHEMA = "smctl.PlantState"
FIXED_SCHEMA = "smctl.LawFixed"
FLOAT_SCHEMA = "smctl.LawFloat"

#: the three topics of an axis (a joint, or a work-space direction): kind -> schema name
AXIS_KINDS = {"plant": PLANT_SCHEMA, "fixed": FIXED_SCHEMA, "float": FLOAT_SCHEMA}
AXIS_TOPIC = re.compile(r"^/axis(\d+)/(plant|fixed|float)$")


def axis_topic(i: int, kind: str) -> str:
    """``/axis<i>/<kind>``, kind one of :data:`AXIS_KINDS`."""
    return f"/axis{i}/{kind}"


def decoded_topic(message_name: str) -> str:
    return DECODED_PREFIX + message_name


# --------------------------------------------------------------------------- message keys
# The keys of each axis message, in their order in the JSON (the values come from the controller
# kind's tick: smctl.sim.controllers).

# a joint (the single axis of Fig. 1, or one joint of an arm)
PLANT_KEYS = ("t", "position", "velocity", "current", "load_current", "reference", "sigma")
FIXED_KEYS = ("t", "error", "sigma", "iref", "saturated", "error_raw", "sigma_raw", "iref_raw", "encoder",
              "current_adc")
FLOAT_KEYS = ("t", "error", "sigma", "iref", "saturated")

# a work-space direction (x or y of the tip; the current is the joint's with the same index)
WS_PLANT_KEYS = ("t", "position", "velocity", "current", "load_current", "reference", "force", "joint_position",
                 "sigma")
WS_FIXED_KEYS = ("t", "error", "sigma", "iref", "saturated", "branch", "force", "error_raw", "sigma_raw", "iref_raw",
                 "force_raw", "encoder", "current_adc", "position")
WS_FLOAT_KEYS = ("t", "error", "sigma", "iref", "saturated", "branch", "force", "position")

# --------------------------------------------------------------------------- units

#: SI unit of every field of a joint axis' messages
UNITS = {
    "plant": {"t": "s", "position": "rad", "velocity": "rad/s", "current": "A", "load_current": "A",
              "reference": "rad", "sigma": "rad/s"},
    "fixed": {"t": "s", "error": "rad", "sigma": "rad/s", "iref": "A", "saturated": "-",
              "error_raw": "LSB", "sigma_raw": "LSB", "iref_raw": "LSB", "encoder": "counts",
              "current_adc": "counts"},
    "float": {"t": "s", "error": "rad", "sigma": "rad/s", "iref": "A", "saturated": "-"},
}

# A work-space run's axes are the tip's directions x and y: lengths in m, forces in N; sigma is the
# tracking manifold's (m/s) or, in the force branch, the force error (N).
_WS_LAW = {"error": "m", "sigma": "m/s | N", "force": "N", "position": "m", "branch": "-", "force_raw": "LSB"}
WS_UNITS = {
    "plant": {**UNITS["plant"], "position": "m", "velocity": "m/s", "reference": "m", "force": "N",
              "joint_position": "rad", "sigma": "-"},
    "fixed": {**UNITS["fixed"], **_WS_LAW},
    "float": {**UNITS["float"], **_WS_LAW},
}

#: a signal of the fixed law -> the raw field whose LSB (metadata ``lsb``) scales its difference
SHADOW_LSB = {"iref": "iref_raw", "error": "error_raw", "sigma": "sigma_raw"}

# --------------------------------------------------------------------------- raw LSBs (firmware formats)

POS_LSB = 2.0 * math.pi / 2**_POS_BITS  # rad per position unit (2**-24 rev): setpoints, errors
IREF_LSB = 2.0**-_IREF_Q  # A per current-reference LSB (Q16)
CAN_CURRENT_LSB = 2.0**-10  # A per LSB of the currents in Feedback frames
WS_LSB = 2.0**-_WS_CAN_POS_Q  # m per LSB of work-space positions on the bus and in the reference
WS_IN_LSB = 2.0**-_WS_POS_Q  # m per LSB of work-space positions inside the controller
F_LSB = 2.0**-_FORCE_BITS  # N per LSB of the force sensor and force references

# --------------------------------------------------------------------------- metadata and attachments

RUN_METADATA = "smctl.run"  # written after the configuration phase
RESULT_METADATA = "smctl.result"  # written at the end: status, message, metrics (JSON)
CAN_METADATA = "smctl.can"  # a log written by python-can through smctl's McapWriter
DBC_ATTACHMENT = "smctl.dbc"

#: keys of the ``smctl.run`` record (every value a string; JSON where noted)
RUN_KEYS = (
    "spec",  # the spec file's text
    "spec_resolved",  # JSON: the validated spec with every default
    "resolved",  # JSON: timing grid, bus load, per-axis derived quantities
    "registers",  # JSON: the firmware's integer registers by name
    "q_formats",  # JSON
    "lsb",  # JSON: the LSB of every raw quantity in the log
    "t0_ns",  # the experiment's t = 0 in log time
    "start_time",  # the run's wall-clock start, UTC, ISO 8601 (2024-05-01T12:00:00.000000Z): log time 0
    "sync_phase_ns",  # how early each host cycle opens before its tick
    "controller",  # which law drives the plant: fixed or float
    "firmware_law",
    "axes",
    "versions",  # JSON
    "law",  # the law of axis 0, or "workspace"
    "directions",  # work-space runs: the task of each direction, comma-separated
)
RESULT_KEYS = ("status", "message", "metrics")

#: the work-space task modes by name, as the protocol numbers them (WsCommand's ModeX/ModeY)
MODES = {"tracking": _P.WS_TRACKING, "force": _P.WS_FORCE, "compliance": _P.WS_COMPLIANCE,
         "impedance": _P.WS_IMPEDANCE}
MODE_NAMES = {v: k for k, v in MODES.items()}


def is_workspace(meta: dict) -> bool:
    """Whether a run's ``smctl.run`` metadata says it is a work-space run."""
    return "workspace" in (meta.get("law"), meta.get("firmware_law"))


def units_of(workspace: bool) -> dict:
    return WS_UNITS if workspace else UNITS


def unit_of(topic: str, fld: str, workspace: bool = False) -> str:
    """SI unit of ``topic.field`` by the contract ("" when unknown); ``workspace`` for a work-space run."""
    m = AXIS_TOPIC.match(topic)
    if m:
        return units_of(workspace)[m.group(2)].get(fld, "")
    return ""
