"""JSON Schemas of the run log's channels, following Foxglove's conventions so Foxglove opens and plots them.

Every channel is ``message_encoding="json"`` with a ``jsonschema`` schema. ``/events`` uses Foxglove's own
``foxglove.Log`` schema verbatim (so its Log panel shows it); the other schemas are ours, named
``rigctl.<Thing>``. Record channels (``/rig/state``, ``/control/<name>``, ``/sim/truth``) take their field list
from the first record, so the runner can add fields without touching this module.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

TOPIC_FRAMES = "/can/frames"
TOPIC_STATE = "/rig/state"
TOPIC_TRUTH = "/sim/truth"
TOPIC_EVENTS = "/events"
CONTROL_PREFIX = "/control/"

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

_TIME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}

FOXGLOVE_LOG_SCHEMA: dict[str, Any] = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME_SCHEMA, "description": "Timestamp of log message"},
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0, "description": "Unknown log level"},
                {"title": "DEBUG", "const": 1, "description": "Debug log level"},
                {"title": "INFO", "const": 2, "description": "Info log level"},
                {"title": "WARNING", "const": 3, "description": "Warning log level"},
                {"title": "ERROR", "const": 4, "description": "Error log level"},
                {"title": "FATAL", "const": 5, "description": "Fatal log level"},
            ],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
}

LOG_LEVELS: dict[str, int] = {
    "unknown": 0,
    "debug": 1,
    "info": 2,
    "warning": 3,
    "warn": 3,
    "error": 4,
    "fatal": 5,
}
"""Level names accepted by ``RunLog.event`` (case-insensitive) and their ``foxglove.LogLevel`` values."""
LEVEL_NAMES: dict[int, str] = {0: "UNKNOWN", 1: "DEBUG", 2: "INFO", 3: "WARNING", 4: "ERROR", 5: "FATAL"}

CAN_FRAME_SCHEMA: dict[str, Any] = {
    "title": "rigctl.CanFrame",
    "description": "One CAN frame as sent or received on the rig's bus, raw (decode with drivers/rig.dbc)",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME_SCHEMA, "description": "Bus timestamp (python-can Message.timestamp) as time"},
        "bus_timestamp_s": {"type": "number", "description": "python-can Message.timestamp, seconds"},
        "id": {"type": "integer", "minimum": 0, "description": "Arbitration ID"},
        "extended": {"type": "boolean", "description": "29-bit (extended) identifier"},
        "dlc": {"type": "integer", "minimum": 0, "maximum": 64, "description": "Data length code"},
        "data": {
            "type": "array",
            "items": {"type": "integer", "minimum": 0, "maximum": 255},
            "description": "Payload bytes as integers (plottable in Foxglove as data[0], data[1], ...)",
        },
        "direction": {
            "type": "string",
            "enum": ["rx", "tx"],
            "description": "rx: received, tx: sent by rigctl",
        },
        "error_frame": {"type": "boolean", "description": "python-can is_error_frame"},
        "remote_frame": {"type": "boolean", "description": "python-can is_remote_frame"},
    },
    "required": ["id", "extended", "dlc", "data", "direction", "bus_timestamp_s"],
}


NUMBER: list[str] = ["number", "null"]
"""Numbers may be null: the writer writes NaN and ±inf (not valid JSON) as null."""


def json_type(value: object) -> str | list[str]:
    """The JSON Schema type of one record value (bool before int: bool is an int in Python).

    None (a quantity not known yet, e.g. ``brake_t_s`` before the brake) counts as a number that may be null.
    """
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if value is None or isinstance(value, int | float) or hasattr(value, "__float__"):
        return NUMBER  # numpy scalars and anything float-like are written as numbers
    return "string"


def record_schema(title: str, description: str, first: Mapping[str, object]) -> dict[str, Any]:
    """A flat-record schema whose properties are the first record's keys with their JSON types.

    ``additionalProperties`` stays open: a field that first appears later is still valid (and read back).
    """
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {key: {"type": json_type(val)} for key, val in first.items()},
    }


STATE_TITLE = "rigctl.RigState"
STATE_DESCRIPTION = "The rig's state as estimated in one control cycle (SI units; phase as a string)"
TRUTH_TITLE = "rigctl.SimTruth"
TRUTH_DESCRIPTION = "Ground truth of the simulated plant at one control cycle (never on the bus)"
CONTROL_TITLE = "rigctl.Control"
CONTROL_DESCRIPTION = "A controller's internals in one control cycle"
