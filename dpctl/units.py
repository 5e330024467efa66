"""Units and meanings of every named result: logged samples, events, metrics.

One table per kind of result, read by the Python API (`dpctl.Trajectory`, its DataFrames'
``attrs``), the log message schemas and the sweep table's Parquet field metadata. A unit is
a plain SI string (``"m"``, ``"m/s"``, ``"N m"``); ``""`` means a count, flag or label, ``"1"``
a dimensionless fraction.
"""

from __future__ import annotations

from dpctl import metrics as _MX
from dpctl.core.layout import EVENT_FIELDS, LOG_FIELDS
from dpctl.modes import MODES

#: logged signal -> (unit, meaning); the columns of `Trajectory.samples`, in order
SAMPLES: dict[str, tuple[str, str]] = {
    "t": ("s", "simulation time"),
    "x": ("m", "position x"),
    "y": ("m", "position y"),
    "psi": ("rad", "heading (not wrapped)"),
    "u_r": ("m/s", "relative surge velocity"),
    "v_r": ("m/s", "relative sway velocity"),
    "r": ("rad/s", "yaw rate"),
    "u": ("m/s", "surge velocity over ground"),
    "v": ("m/s", "sway velocity over ground"),
    "tau_u": ("N", "surge force"),
    "tau_r": ("N m", "yaw moment"),
    "u_rd": ("m/s", "desired relative surge velocity"),
    "r_d": ("rad/s", "desired yaw rate"),
    "sigma": ("", "active control law: " + ", ".join(f"{m.number} {m.name}" for m in MODES)),
    "pos_err": ("m", "position error |r|"),
    "current_speed": ("m/s", "true current speed"),
    "current_direction": ("rad", "true current direction"),
    "tau_u_cmd": ("N", "surge force commanded by the controller (before actuator limits)"),
    "tau_r_cmd": ("N m", "yaw moment commanded by the controller (before actuator limits)"),
    "x_meas": ("m", "x as the controller measured it (sampled control with sensors)"),
    "y_meas": ("m", "y as the controller measured it"),
    "psi_meas": ("rad", "heading as the controller measured it"),
}

_MODE_VALUES = "(" + ", ".join(str(m.number) for m in MODES) + ")"
#: event column -> (unit, meaning); the columns of `Trajectory.events`, in order
EVENTS: dict[str, tuple[str, str]] = {
    "t": ("s", "time of the jump"),
    "kind": ("", "0: mode switch, 1: heading sgn flip, 2: dipole sgn flip"),
    "from": ("", f"mode {_MODE_VALUES} or sgn value (-1, 1) before the jump"),
    "to": ("", f"mode {_MODE_VALUES} or sgn value (-1, 1) after the jump"),
    "region": ("", "region of the state at a mode switch: 0 A, 1 B, 2 G1, 3 G2"),
    "x": ("m", "position x at the jump"),
    "y": ("m", "position y at the jump"),
    "psi": ("rad", "heading at the jump"),
    "pos_err": ("m", "position error |r| at the jump"),
    "located": ("", "timing: 0 at a step end (Zeno guard), 1 located on the switching "
                    "surface, 2 at a control sample"),
    "tau_u": ("N", "applied surge force just after the jump"),
    "tau_r": ("N m", "applied yaw moment just after the jump"),
    "tau_u_cmd": ("N", "commanded surge force just after the jump"),
    "tau_r_cmd": ("N m", "commanded yaw moment just after the jump"),
}

assert tuple(SAMPLES) == LOG_FIELDS and tuple(EVENTS) == EVENT_FIELDS


#: unit suffix of a field or column name -> its unit (``dt_s`` is in s, ``speed_mps`` in m/s)
UNIT_SUFFIXES = {"_s": "s", "_m": "m", "_deg": "deg", "_mps": "m/s", "_hz": "Hz", "_n": "N",
                 "_nm": "N m", "_nps": "N/s", "_nmps": "N m/s", "_pct": "%", "_degps": "deg/s",
                 "_radps": "rad/s", "_rad": "rad"}


def unit_from_name(name: str) -> str | None:
    """The unit a name's suffix says (``dt_s`` -> 's', ``max_events_per_s`` -> '1/s')."""
    if name.endswith("_per_s"):
        return "1/s"
    return next((u for suffix, u in sorted(UNIT_SUFFIXES.items(), key=lambda kv: -len(kv[0]))
                 if name.endswith(suffix) and len(name) > len(suffix)), None)


def flat_metric_units() -> dict[str, str]:
    """Unit of every flat metric column (`dpctl.trajectory.flat_metrics`)."""
    return _MX.flat_units()
