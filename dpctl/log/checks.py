"""Checks of a decoded log before the report trusts it: logs can lie.

A log's CRCs only say that its bytes are the ones its writer wrote; someone may have edited
the content and recomputed them. So before `dpctl report` recomputes anything:

- `check_log_file(path)`: the file is a regular file of a sane size (no FIFO, no device),
  checked without blocking and before it is read.
- `validate_log(log)`: every field the report reads has the right type, is finite where it
  must be and lies in its range (a bad log: InputError, exit 2).
- `consistency_checks(log)`: the samples agree with the attached scenario (duration, dt, log
  rate, current); each is a `Disagreement`, which the report shows as a mismatch (exit 1).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dpctl import metrics as _MX
from dpctl.errors import InputError, Problem
from dpctl.log.schemas import (
    FLIP_FIELDS,
    FLIP_WHICH,
    MODE_FIELDS,
    REGION_NAMES,
    STATE_COLUMN,
    STATE_FIELDS,
    STATUS_NAMES,
)
from dpctl.modes import NUMBERS
from dpctl.pack import current_schedule, log_every
from dpctl.scenario.files import open_regular

#: a log larger than this is refused before it is read (bytes)
MAX_LOG_BYTES = 2 * 2**30
#: relative tolerance of time comparisons (times are sums of many steps)
TIME_RTOL = 1e-9

#: stored metrics that are counts (whole numbers >= 0), numbers or null, true or false: their
#: kinds in the metric registry (`dpctl.metrics`)
COUNT_METRICS = _MX.of_kind("count")
NUMBER_METRICS = _MX.of_kind("float_or_none", "float")
FLAG_METRICS = _MX.of_kind("flag")


#: columns of a state row, by name (`dpctl.log.schemas.STATE_FIELDS`)
COL_CUR_DIR, COL_CUR_SPEED, COL_POS_ERR, COL_SIGMA, COL_T, COL_X, COL_Y = (
    STATE_COLUMN[f]
    for f in ("current_direction", "current_speed", "pos_err", "sigma", "t", "x", "y"))


def _bad(path: Any, message: str) -> InputError:
    return InputError([Problem(str(path), 1, 1, "", message)])


def check_log_file(path: Path, max_bytes: int = MAX_LOG_BYTES) -> None:
    """A log must be a regular file of at most max_bytes (checked without blocking on a FIFO
    and before anything is read); InputError naming it otherwise."""
    os.close(open_regular(Path(path), max_bytes, "dpctl log", "an MCAP log"))


# -- types, finiteness, ranges ---------------------------------------------------------------

def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_array(path: Any, what: str, arr: np.ndarray, fields: tuple[str, ...],
                 t_max: float, codes: dict[str, set[float]]) -> None:
    if len(arr) == 0:
        return
    t = arr[:, 0]
    if not np.all(np.isfinite(t)):
        raise _bad(path, f"corrupted: a {what} record has a non-finite time")
    if t.min() < 0 or t.max() > t_max:
        bad = float(t.min() if t.min() < 0 else t.max())
        raise _bad(path, f"corrupted: a {what} record at t = {bad:.6g} s lies outside the run "
                         f"(0 to {t_max:.6g} s)")
    for name, allowed in codes.items():
        col = arr[:, fields.index(name)]
        ok = np.isin(col, sorted(allowed))
        if not ok.all():
            bad = col[~ok][0]
            raise _bad(path, f"corrupted: a {what} record has {name} = {float(bad)!r}; expected "
                             "one of "
                             f"{', '.join(f'{v:g}' for v in sorted(allowed))}")


def validate_log(log: Any) -> None:
    """Every field the report reads from `log` (a `dpctl.log.reader.LogData`): types,
    finiteness, ranges. Raises InputError (a bad log) on the first that is wrong."""
    path = log.path
    _check_info(log)
    S = log.samples
    if S.ndim != 2 or S.shape[1] != len(STATE_FIELDS) or len(S) == 0:
        raise _bad(path, "corrupted: no usable /dpctl/state samples")
    t = S[:, COL_T]
    if not np.all(np.isfinite(t)):
        raise _bad(path, "corrupted: a /dpctl/state sample has a non-finite time")
    if t[0] < 0 or (len(t) > 1 and np.any(np.diff(t) <= 0)):
        raise _bad(path, "corrupted: /dpctl/state sample times are not increasing from 0")
    sigma = S[:, COL_SIGMA]
    if not np.all(np.isin(sigma, NUMBERS)):
        raise _bad(path, "corrupted: a /dpctl/state sample has a mode sigma outside "
                         f"{', '.join(map(str, NUMBERS))}")
    t_last = float(t[-1])
    span = t_last * (1 + TIME_RTOL) + 1e-12
    if stopped(log.stored_metrics):  # it stopped between two logged samples, at its last event
        span += int(log.info["log_every_steps"]) * float(log.info["dt_s"])
    sigmas = {float(n) for n in NUMBERS}
    modes3 = {"from": sigmas, "to": sigmas,
              "region": {float(i) for i in range(len(REGION_NAMES))}, "located": {0.0, 1.0}}
    _check_array(path, "/dpctl/mode", log.modes, MODE_FIELDS, span, modes3)
    if len(log.modes) and np.any(log.modes[:, 1] == log.modes[:, 2]):
        raise _bad(path, "corrupted: a /dpctl/mode record switches a mode to itself")
    flips = {"which": {float(k) for k in FLIP_WHICH},
             "located": {0.0, 1.0}}
    _check_array(path, "/dpctl/flip", log.flips, FLIP_FIELDS, span, flips)
    _check_metrics(path, log.stored_metrics)
    _check_verdict(path, log.stored_verdict)


def stopped(metrics: Any) -> bool:
    """True when the stored metrics say the run stopped before its horizon."""
    return isinstance(metrics, dict) and (metrics.get("status") not in (None, "ok")
                                          or bool(metrics.get("diverged")))


def _check_info(log: Any) -> None:
    path, info = log.path, log.info
    try:
        dt = float(info.get("dt_s", "nan"))
        every = int(info.get("log_every_steps", "x"))
    except (TypeError, ValueError):
        raise _bad(path, "corrupted: metadata dpctl.dt_s or dpctl.log_every_steps is not a "
                         "number") from None
    if not (math.isfinite(dt) and dt > 0):
        raise _bad(path, f"corrupted: metadata dpctl.dt_s = {dt!r} is not a positive number")
    if not 1 <= every <= 10**12:
        raise _bad(path, f"corrupted: metadata dpctl.log_every_steps = {every} is out of range")


#: the stored metrics of each kind, what their values must pass, and what they are then
_METRIC_KINDS: tuple[tuple[tuple[str, ...], Callable[[Any], bool], str], ...] = (
    (COUNT_METRICS, lambda v: _is_num(v) and math.isfinite(v) and 0 <= v < 2**63
     and v == int(v), "a count"),
    (NUMBER_METRICS, lambda v: _is_num(v) and math.isfinite(v), "a finite number or null"),
    (FLAG_METRICS, lambda v: isinstance(v, bool), "true/false"),
)


def _check_metrics(path: Any, m: Any) -> None:
    if not isinstance(m, dict):
        raise _bad(path, "corrupted: the stored metrics are not a mapping")
    for names, valid, what in _METRIC_KINDS:
        for k in names:
            v = m.get(k)
            if v is not None and not valid(v):
                raise _bad(path, f"corrupted: stored metric {k} = {_short(v)} is not {what}")
    for k in ("transitions", "time_in_mode_s"):
        v = m.get(k)
        if v is None:
            continue
        if not isinstance(v, dict) or not all(
                isinstance(a, str) and len(a) < 8 and _is_num(b) and math.isfinite(b) and b >= 0
                for a, b in v.items()):
            raise _bad(path, f"corrupted: stored metric {k} is not a mapping of numbers")
    st = m.get("status")
    if st is not None and st not in STATUS_NAMES:
        raise _bad(path, f"corrupted: stored metric status = {_short(st)} is unknown")
    for k, v in m.items():  # metrics of a newer kernel: plain values only
        if isinstance(v, dict | list) and k not in ("transitions", "time_in_mode_s"):
            raise _bad(path, f"corrupted: stored metric {_short(k)} is a {type(v).__name__}")


def _check_verdict(path: Any, v: Any) -> None:
    if not isinstance(v, dict) or not isinstance(v.get("passed"), bool):
        raise _bad(path, "corrupted: the stored verdict has no true/false 'passed'")
    crit = v.get("criteria", [])
    if not isinstance(crit, list):
        raise _bad(path, f"corrupted: the stored verdict's criteria = {_short(crit)} is not a "
                         "list")
    for c in crit:
        if not (isinstance(c, dict) and isinstance(c.get("name"), str)
                and isinstance(c.get("passed"), bool)):
            raise _bad(path, "corrupted: a stored criterion lacks a name or a true/false "
                             "'passed'")
        for k in ("value", "limit"):
            x = c.get(k)
            if x is not None and not _is_num(x):
                raise _bad(path, f"corrupted: stored criterion {_short(c['name'])}.{k} = "
                                 f"{_short(x)} is not a number")
    for k in ("notes", "failed"):
        x = v.get(k, [])
        if not isinstance(x, list) or not all(isinstance(n, str) for n in x):
            raise _bad(path, f"corrupted: the stored verdict's {k} is not a list of text")


def _short(v: Any, width: int = 24) -> str:
    text = repr(v)
    return text if len(text) <= width else text[:width - 3] + "..."


# -- the samples against the attached scenario ------------------------------------------------

@dataclass(frozen=True)
class Disagreement:
    """A way the samples contradict the attached scenario: what the scenario implies, what
    the log holds, and why it matters (the report shows it as a mismatch)."""

    name: str
    expected: Any
    found: Any
    note: str


def consistency_checks(log: Any) -> list[Disagreement]:
    """The samples against the attached scenario: one Disagreement each, none when they
    agree."""
    out: list[Disagreement] = []
    s = log.scenario
    sim = s.simulation

    def bad(name: str, stored: Any, found: Any, note: str) -> None:
        out.append(Disagreement(name, stored, found, note))

    dt_log = float(log.info.get("dt_s"))
    if not math.isclose(dt_log, sim.dt_s, rel_tol=TIME_RTOL):
        bad("log.dt_s", sim.dt_s, dt_log, "the log's dt_s differs from the attached scenario's")
    every = log_every(sim)
    every_log = int(log.info.get("log_every_steps"))
    t = log.samples[:, COL_T]
    if every_log != every and len(t) > 1:
        bad("log.log_every_steps", every, every_log,
            "the log's decimation differs from the attached scenario's log_rate_hz")
    if not math.isclose(float(t[0]), 0.0, abs_tol=1e-12):
        bad("log.t_start_s", 0.0, float(t[0]), "the samples do not start at t = 0")
    step = every * sim.dt_s
    if len(t) > 2:
        gaps = np.diff(t[:-1])  # the last sample may be a stop or the horizon
        if not np.allclose(gaps, step, rtol=1e-6, atol=1e-9 * max(1.0, float(t[-1]))):
            worst = float(gaps[np.argmax(np.abs(gaps - step))])
            bad("log.sample_spacing_s", step, worst,
                "the samples are not spaced by log_every_steps * dt_s of the attached scenario")
    t_last, t_end = float(t[-1]), sim.duration_s
    tol = TIME_RTOL * max(1.0, t_end) + 1e-12
    if t_last > t_end + tol:
        bad("log.duration_s", t_end, t_last,
            f"the samples run to {t_last:.6g} s, past the attached scenario's duration_s")
    elif t_last < t_end - max(tol, 1.0001 * step) and not stopped(log.stored_metrics):
        bad("log.duration_s", t_end, t_last, f"the samples end at {t_last:.6g} s, short of "
            "duration_s, yet the stored run reached the horizon")
    elif stopped(log.stored_metrics) and t_last >= t_end - tol:
        bad("log.duration_s", t_end, t_last, "the stored run stopped early, yet the samples "
            "reach the horizon")
    mismatch = _current_mismatch(log)
    if mismatch is not None:
        bad("log.current", *mismatch)
    for what, arr, (ix, iy, ip) in (
            ("samples", log.samples, (COL_X, COL_Y, COL_POS_ERR)),
            ("mode records", log.modes, (4, 5, 7))):
        found = _pos_err_mismatch(arr, ix, iy, ip)
        if found is not None:
            bad(f"log.pos_err ({what})", *found)
    return out


def _pos_err_mismatch(arr: np.ndarray, ix: int, iy: int, ip: int
                      ) -> tuple[float, float, str] | None:
    """pos_err is |r| = sqrt(x^2 + y^2) of the same record: an edited one disagrees."""
    if len(arr) == 0:
        return None
    x, y, p = arr[:, ix], arr[:, iy], arr[:, ip]
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(p)
    want = np.hypot(x[ok], y[ok])
    off = np.abs(p[ok] - want) > 1e-9 * np.maximum(1.0, want)
    if not off.any():
        return None
    i = int(np.flatnonzero(off)[0])
    return (float(want[i]), float(p[ok][i]),
            "a record's pos_err is not sqrt(x^2 + y^2) of its own position")


def _current_mismatch(log: Any) -> tuple[Any, Any, str] | None:
    """The logged current speed and direction against the attached scenario's current."""
    S = log.samples
    ok = np.isfinite(S[:, COL_X]) & np.isfinite(S[:, COL_Y])  # rows of a non-finite run
    t = S[ok, COL_T]
    if len(t) == 0:
        return None
    ct, cv, cb, linear = current_schedule(log.scenario)
    if linear:
        speed = np.interp(t, ct, cv)
        direction = np.interp(t, ct, cb)
    else:
        idx = np.clip(np.searchsorted(ct, t, side="right") - 1, 0, len(ct) - 1)
        speed, direction = cv[idx], cb[idx]
    got_v, got_b = S[ok, COL_CUR_SPEED], S[ok, COL_CUR_DIR]
    # a sample on a breakpoint may carry either side's value: judge the others
    near = np.zeros(len(t), dtype=bool)
    if len(ct) > 1:
        j = np.clip(np.searchsorted(ct, t), 0, len(ct) - 1)
        step = log.scenario.simulation.dt_s
        near = (np.abs(ct[j] - t) <= step) | (np.abs(ct[np.maximum(j - 1, 0)] - t) <= step)
    dv = np.abs(got_v - speed) > 1e-9 * np.maximum(1.0, np.abs(speed))
    db = np.abs(np.angle(np.exp(1j * (got_b - direction)))) > 1e-9
    wrong = (dv | db) & ~near
    if not wrong.any():
        return None
    i = int(np.flatnonzero(wrong)[0])
    return (f"{speed[i]:.6g} m/s at {math.degrees(direction[i]):.6g} deg",
            f"{got_v[i]:.6g} m/s at {math.degrees(got_b[i]):.6g} deg",
            f"the logged current at t = {t[i]:.6g} s differs from the attached scenario's")
