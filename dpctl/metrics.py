"""The metrics of a run, each defined once: name, unit, meaning, type, kernel slot, log recompute.

Everything that names a metric (named results, units, flat columns, log checks, the recompute
from a log, a sweep's maps) reads `METRICS`. Adding a metric is one `Metric` entry here, its
slot in `dpctl/core/layout.py` and its computation in `dpctl/core/kernel.py`;
`tests/test_registry.py` checks that every reader follows this table.

Kinds (the value's type in `Trajectory.metrics`, and what a log's stored value must be):

- ``"float_or_none"``: a float in SI units, None where undefined (the kernel's NaN);
- ``"float"``: a float, always defined;
- ``"count"``: a whole number >= 0 (an int);
- ``"flag"``: a bool;
- ``"label"``: a str;
- ``"per_mode"``: a dict mode number (as a str: ``"1"``) -> float, one key per mode of
  `dpctl.modes.MODES`;
- ``"per_transition"``: a dict ``"a->b"`` -> int, only the switches that occurred.

Exactness of the recompute from a log (`Metric.log`; the recompute may give a weaker kind
for a particular run, e.g. a run that stopped early):

- ``exact``: follows from the events and the last sample alone, whatever the log rate;
- ``upper``: a minimum over points of which the log holds only some: an upper bound, equal
  to the kernel's value when the log is full-rate;
- ``bound``: a maximum over points of which the log holds only some: a lower bound, equal to
  the kernel's value at full rate unless the maximum falls on an instant the log does not hold;
- ``approx``: interpolated or estimated from the samples; exact only at full rate;
- ``unavailable``: not in the log at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final, Literal

from dpctl.core import layout as L
from dpctl.modes import NUMBERS, TRANSITIONS, transition

Kind = Literal["float_or_none", "float", "count", "flag", "label", "per_mode",
               "per_transition"]
Exactness = Literal["exact", "bound", "upper", "approx", "unavailable"]
EXACT: Final = "exact"
BOUND: Final = "bound"
UPPER: Final = "upper"
APPROX: Final = "approx"
UNAVAILABLE: Final = "unavailable"
EXACTNESS: tuple[str, ...] = (EXACT, BOUND, UPPER, APPROX, UNAVAILABLE)


@dataclass(frozen=True)
class Metric:
    """One metric of a run.

    Parameters
    ----------
    name
        Its key in `Trajectory.metrics`, `--json`, the log's ``dpctl.metrics`` and a sweep's
        columns; ends with its unit's suffix (``_s``, ``_m``, ``_rad``, ``_mps``) where it has
        one.
    unit
        Its unit ('' for counts, flags and labels; '1' for fractions).
    description
        What it measures, in a few words.
    kind
        The value's type (see the module docstring).
    slot
        Its slot in the kernel's metrics vector (`dpctl.core.layout` ``M_*``; the first slot
        of the table for ``per_mode`` and ``per_transition``); None with `from_vector`.
    log
        How exactly a log gives it back (see the module docstring).
    log_how
        How `dpctl report` recomputes it from a log, in a few words.
    mappable
        A sweep's heatmap and line plot can show it (`dpctl.sweep.models.MAP_METRICS`).
    from_events
        Recomputed from the log's events, so partial when the event buffer was full.
    from_vector
        Reads it from a metrics vector, where the kind's rule does not fit (derived metrics).
    peak_of
        The logged signal whose largest |value| it is (over the samples, and the mode and
        flip records where they carry the signal): its recompute from a log.
    """

    name: str
    unit: str
    description: str
    kind: Kind
    slot: int | None
    log: Exactness
    log_how: str
    mappable: bool = False
    from_events: bool = False
    from_vector: Callable[[Any], Any] | None = None
    peak_of: str | None = None

    def read(self, m: Any) -> Any:
        """Its value in the metrics vector `m` (NaN: None for ``float_or_none``)."""
        if self.from_vector is not None:
            return self.from_vector(m)
        assert self.slot is not None, self.name
        i = self.slot
        if self.kind == "per_mode":
            return {str(s): float(m[i + k]) for k, s in enumerate(NUMBERS)}
        if self.kind == "per_transition":
            n = len(NUMBERS)  # the kernel's table is n x n, row-major in mode order
            cells = ((transition(a, b), int(m[i + n * ka + kb]))
                     for ka, a in enumerate(NUMBERS) for kb, b in enumerate(NUMBERS) if a != b)
            return {k: c for k, c in cells if c > 0}
        v = float(m[i])
        if self.kind == "float_or_none":
            return None if math.isnan(v) else v
        return {"count": int, "flag": bool}.get(self.kind, float)(v)

    def flat(self, value: Any) -> Iterator[tuple[str, Any]]:
        """Its flat columns and their values: one, or one per mode (``time_in_mode_s_1``) or
        per transition (``transitions_1_2``, 0 when it did not occur)."""
        if self.kind == "per_mode":
            yield from ((f"{self.name}_{s}", value.get(str(s), 0.0)) for s in NUMBERS)
        elif self.kind == "per_transition":
            yield from ((f"{self.name}_{t.replace('->', '_')}", int(value.get(t, 0)))
                        for t in TRANSITIONS)
        else:
            yield self.name, value


def _status(m: Any) -> str:
    return L.STATUS_NAMES[int(m[L.M_STATUS])]


def _diverged(m: Any) -> bool:
    return int(m[L.M_STATUS]) != L.STATUS_OK


_PEAK = "the largest |value| over the samples and the mode and flip records (which carry the " \
        "torques just after each jump)"

METRICS: tuple[Metric, ...] = (
    Metric("t_entry_s", "s", "first entry into the ball B(0, r0); None if never",
           "float_or_none", L.M_T_ENTRY, EXACT,
           "the first switch out of the approach mode (continuous control); interpolated in "
           "|r|^2 between samples (sampled control: approx)", mappable=True),
    Metric("eps_after_entry_m", "m", "largest position error after the first entry",
           "float_or_none", L.M_EPS_AFTER_ENTRY, BOUND,
           "the largest |r| after the entry over the samples, mode and flip records",
           mappable=True),
    Metric("final_error_m", "m", "position error at the end", "float_or_none",
           L.M_FINAL_ERROR, EXACT, "|r| of the last sample (approx for a run that stopped)",
           mappable=True),
    Metric("max_error_m", "m", "largest position error", "float_or_none", L.M_MAX_POS_ERR,
           BOUND, "the largest |r| over the samples, mode and flip records", mappable=True),
    Metric("rms_error_m", "m", "root mean square position error after the first entry",
           "float_or_none", L.M_RMS_ERROR, APPROX,
           "the RMS of |r| over the samples at or after the entry, summed in time order"),
    Metric("min_error_m", "m", "smallest position error (grid points, t = 0 and the first "
           "entry)", "float_or_none", L.M_MIN_ERROR, UPPER,
           "the smallest |r| over the samples and the entry instant"),
    Metric("switches", "", "number of mode switches", "count", L.M_SWITCHES, EXACT,
           "the mode records", mappable=True, from_events=True),
    Metric("transitions", "", "number of switches per transition 'a->b' (only those that "
           "occur)", "per_transition", L.M_TRANSITIONS, EXACT, "the mode records",
           from_events=True),
    Metric("min_dwell_s", "s", "shortest time between two switches; None if fewer than two",
           "float_or_none", L.M_MIN_DWELL, EXACT, "the mode records", from_events=True),
    Metric("time_in_mode_s", "s", "time spent in each mode (keys: the mode numbers)",
           "per_mode", L.M_TIME_IN_MODE, EXACT,
           "the mode records and the last sample (bound for a run that stopped)",
           from_events=True),
    Metric("heading_end_sigma3_median_rad", "rad", "median |heading| at the end of "
           "sigma=3 intervals", "float_or_none", L.M_HEADING_END3_MEDIAN, EXACT,
           "the mode records leaving sigma=3 and the last sample", from_events=True),
    Metric("heading_end_sigma3_max_rad", "rad", "largest |heading| at the end of sigma=3 "
           "intervals", "float_or_none", L.M_HEADING_END3_MAX, EXACT,
           "the mode records leaving sigma=3 and the last sample", from_events=True),
    Metric("sigma3_intervals", "", "number of sigma=3 intervals the heading statistics cover",
           "count", L.M_HEADING_END3_COUNT, EXACT, "the mode records", from_events=True),
    Metric("sigma3_intervals_total", "", "number of sigma=3 intervals, all of them", "count",
           L.M_SIGMA3_TOTAL, EXACT, "the mode records", from_events=True),
    Metric("sgn_flips", "", "number of gamma1 sgn flips", "count", L.M_SGN_FLIPS, EXACT,
           "the flip records", from_events=True),
    Metric("heading_wraps", "", "number of heading wraps", "count", L.M_HEADING_WRAPS,
           UNAVAILABLE, "not in the log (none in sampled control: exact)"),
    Metric("peak_tau_u", "N", "largest applied |tau_u|", "float", L.M_PEAK_TAU_U, BOUND,
           _PEAK, peak_of="tau_u"),
    Metric("peak_tau_r", "N m", "largest applied |tau_r|", "float", L.M_PEAK_TAU_R, BOUND,
           _PEAK, peak_of="tau_r"),
    Metric("events_located", "", "jumps whose time was located on the switching surface",
           "count", L.M_EVENTS_LOCATED, BOUND,
           "the located mode and flip records, one per instant (sampled control: exact)",
           from_events=True),
    Metric("events_capped", "", "jumps applied at a step end by the Zeno guard", "count",
           L.M_EVENTS_CAPPED, BOUND, "the unlocated records away from a current breakpoint "
           "(sampled control: exact)", from_events=True),
    Metric("max_current_speed_mps", "m/s", "largest true current speed", "float",
           L.M_MAX_CURRENT_SPEED, BOUND, "the largest current speed over the samples",
           peak_of="current_speed"),
    Metric("current_exceeds_vmax", "", "an unknown-current controller met a current above "
           "its vmax", "flag", L.M_CURRENT_ABOVE_BOUND, APPROX,
           "the largest logged current speed against the scenario's vmax"),
    Metric("peak_tau_u_cmd", "N", "largest commanded |tau_u|", "float", L.M_PEAK_TAU_U_CMD,
           BOUND, _PEAK, peak_of="tau_u_cmd"),
    Metric("peak_tau_r_cmd", "N m", "largest commanded |tau_r|", "float", L.M_PEAK_TAU_R_CMD,
           BOUND, _PEAK, peak_of="tau_r_cmd"),
    Metric("saturated_fraction_u", "1", "fraction of time the applied tau_u differs from the "
           "command", "float", L.M_SAT_FRACTION_U, APPROX,
           "the time between samples whose applied and commanded tau_u differ"),
    Metric("saturated_fraction_r", "1", "fraction of time the applied tau_r differs from the "
           "command", "float", L.M_SAT_FRACTION_R, APPROX,
           "the time between samples whose applied and commanded tau_r differ"),
    Metric("control_samples", "", "number of control samples (sampled control)", "count",
           L.M_CONTROL_SAMPLES, EXACT,
           "0 in continuous control; the horizon over the sample period (approx) in sampled"),
    Metric("steps", "", "integration steps", "count", L.M_STEPS, UNAVAILABLE, "not in the log"),
    Metric("t_stop_s", "s", "time the run stopped", "float", L.M_T_STOP, EXACT,
           "the last sample (bound for a run that stopped before the horizon)"),
    Metric("status", "", "ok, non-finite state, or left the sanity radius", "label", None,
           EXACT, "ok when the last sample is at the horizon; the stored status otherwise "
           "(unavailable)", from_vector=_status),
    Metric("diverged", "", "the run stopped early (status is not ok)", "flag", None, EXACT,
           "the last sample is before the horizon", from_vector=_diverged),
)

BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}
NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)


def get(name: str) -> Metric:
    """The metric of this name; KeyError naming the table if there is none."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise KeyError(f"metric {name!r} is not defined in dpctl.metrics.METRICS "
                       f"(known: {', '.join(NAMES)}); add a Metric entry there") from None


def of_kind(*kinds: str) -> tuple[str, ...]:
    """The names of the metrics of these kinds, in table order."""
    return tuple(m.name for m in METRICS if m.kind in kinds)


def flat_units() -> dict[str, str]:
    """Unit of every flat metric column (`dpctl.trajectory.flat_metrics`), in table order."""
    return {c: m.unit for m in METRICS for c, _ in m.flat({})}


def from_vector(m: Any) -> dict[str, Any]:
    """Every metric of the table, read from the kernel's metrics vector `m`."""
    return {metric.name: metric.read(m) for metric in METRICS}
