"""JSON Schemas of the dpctl messages written to MCAP logs (embedded in every log file)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dpctl.core import layout as _layout
from dpctl.core.layout import EVENT_FIELDS, LOG_FIELDS
from dpctl.modes import NUMBERS
from dpctl.units import SAMPLES

#: bumped whenever a message layout changes incompatibly; readers check it
LOG_FORMAT_VERSION = 1
#: bumped whenever a stored metric's definition changes (what the kernel computes, or how a log
#: recomputes it): a log's stored metrics are compared with this dpctl's recomputation only
#: under the same version, and the reader refuses another one. Stored in the `dpctl` metadata
#: record as `metrics_version`; logs from before it was written (dpctl 0.1.0 up to 9793fda)
#: are version 1.
METRICS_VERSION = 1
LOG_PROFILE = "dpctl"

#: field -> "meaning, unit" (the table is `dpctl.units.SAMPLES`)
_UNITS = {f: f"{d}, {u}" if u else d for f, (u, d) in SAMPLES.items()}

# The messages' fields, by name, from the kernel's row layouts (dpctl.core.layout): the writer
# writes them and the reader reads them (`LogData.samples`, `.modes`, `.flips` columns) by these
# names, so neither side depends on a column number.
#: /dpctl/state: one sample row
STATE_FIELDS: tuple[str, ...] = LOG_FIELDS
#: /dpctl/mode: an event row without its kind
MODE_FIELDS: tuple[str, ...] = tuple(f for f in EVENT_FIELDS if f != "kind")
#: /dpctl/flip: an event row with its kind as `which`, without region, heading and |r|
FLIP_FIELDS: tuple[str, ...] = tuple("which" if f == "kind" else f for f in EVENT_FIELDS
                                     if f not in ("region", "psi", "pos_err"))
#: /dpctl/flip `which`, by the kernel's event kind
FLIP_WHICH = {_layout.KIND_FLIP_HEADING_SIGN: "heading", _layout.KIND_FLIP_DIPOLE_SIGN: "dipole"}
#: a kernel event row's kind: a mode switch (the others are the sgn() flips of FLIP_WHICH)
KIND_MODE = _layout.KIND_MODE
FLIP_HEADING = _layout.KIND_FLIP_HEADING_SIGN
#: an event row's `region` code -> its name
REGION_NAMES: tuple[str, ...] = _layout.REGION_NAMES
#: the values of the stored metric `status`
STATUS_NAMES: tuple[str, ...] = _layout.STATUS_NAMES
#: column of each field in a state row (`Trajectory.samples`) and in a kernel event row
STATE_COLUMN = {f: i for i, f in enumerate(STATE_FIELDS)}
EVENT_COLUMN = {f: i for i, f in enumerate(EVENT_FIELDS)}


def event_message(row: Sequence[float]) -> tuple[str, dict[str, Any]]:
    """A kernel event row (columns `EVENT_FIELDS`) as its topic and JSON message."""
    kind = int(row[EVENT_COLUMN["kind"]])
    mode = kind == _layout.KIND_MODE
    msg: dict[str, Any] = {}
    for f in MODE_FIELDS if mode else FLIP_FIELDS:
        v = row[EVENT_COLUMN["kind" if f == "which" else f]]
        if f in ("from", "to"):
            msg[f] = int(v)
        elif f == "region":
            msg[f] = _layout.REGION_NAMES[int(v)]
        elif f == "located":
            msg[f] = bool(v == _layout.TIMING_LOCATED)
        elif f == "which":
            msg[f] = FLIP_WHICH[kind]
        else:
            msg[f] = float(v)
    return ("/dpctl/mode" if mode else "/dpctl/flip"), msg


_TORQUES = {
    "tau_u": {"type": "number", "description": "applied surge force just after the jump, N"},
    "tau_r": {"type": "number", "description": "applied yaw moment just after the jump, N m"},
    "tau_u_cmd": {"type": "number", "description": "commanded surge force just after, N"},
    "tau_r_cmd": {"type": "number", "description": "commanded yaw moment just after, N m"},
}


def _message_schema(title: str, description: str, properties: dict[str, Any],
                    fields: tuple[str, ...]) -> dict[str, Any]:
    """A dpctl message's JSON Schema: these properties, every one of `fields` required, no
    other."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": description, "type": "object", "properties": properties,
            "required": list(fields), "additionalProperties": False}


def state_schema() -> dict[str, Any]:
    return _message_schema(
        "dpctl.State", "Vehicle and controller state at one log instant (flat, numeric).",
        {f: {"type": "number", "description": _UNITS[f]} for f in STATE_FIELDS}, STATE_FIELDS)


def mode_schema() -> dict[str, Any]:
    return _message_schema(
        "dpctl.ModeSwitch", "A switch of the active control law, at the exact (located) switch "
        "time.", {
            "t": {"type": "number", "description": "switch time, s"},
            "from": {"type": "integer", "enum": list(NUMBERS)},
            "to": {"type": "integer", "enum": list(NUMBERS)},
            "region": {"type": "string", "enum": list(REGION_NAMES),
                       "description": "region of the state at the switch"},
            "x": {"type": "number"}, "y": {"type": "number"}, "psi": {"type": "number"},
            "pos_err": {"type": "number", "description": "|r| at the switch, m"},
            "located": {"type": "boolean",
                        "description": "true: located on the switching surface; false: applied "
                        "at a step end (Zeno guard) or at a control sample (sampled control)"},
            **_TORQUES,
        }, MODE_FIELDS)


def flip_schema() -> dict[str, Any]:
    return _message_schema(
        "dpctl.SignFlip", "A flip of one of gamma1's sgn() factors (a jump of u_rd).", {
            "t": {"type": "number"},
            "which": {"type": "string", "enum": list(FLIP_WHICH.values()),
                      "description": "heading: sgn(r . [cos psi, sin psi]); dipole: sgn(p . r)"},
            "from": {"type": "integer", "enum": [-1, 1]},
            "to": {"type": "integer", "enum": [-1, 1]},
            "x": {"type": "number"}, "y": {"type": "number"},
            "located": {"type": "boolean"},
            **_TORQUES,
        }, FLIP_FIELDS)


#: topic -> (schema name, schema factory)
DPCTL_TOPICS = {
    "/dpctl/state": ("dpctl.State", state_schema),
    "/dpctl/mode": ("dpctl.ModeSwitch", mode_schema),
    "/dpctl/flip": ("dpctl.SignFlip", flip_schema),
}
