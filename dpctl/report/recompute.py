"""Metrics and verdict recomputed from a log's samples and events, beside the stored ones.

The kernel computes its metrics on every integration step (grid points and located event
points). A log holds the state at every `log_every`-th grid point plus every mode switch and sgn
flip with its position, heading and |r|. From those this module recomputes each metric the way
the kernel does, and says how far the log can take it:

- exact: follows from the events and the last sample alone, whatever the log rate (entry time,
  switches, transitions, dwell, time in each mode, heading at the end of sigma=3, flips, final
  error).
- upper: a minimum over points, of which the log holds only some: an upper bound, equal to
  the kernel's value when the log is full-rate (closest approach).
- bound: a maximum over points, of which the log holds only some: a lower bound, equal to the
  kernel's value when the log is full-rate (eps after entry, max error, peak torques: the mode
  and flip records carry the torques just after each jump) unless the maximum falls on an
  instant the log does not hold (a heading-wrap or current-breakpoint jump).
- sampled: values the log can only bound, even at full rate.
- unavailable: not in the log at all (heading wraps, RK4 step count).

`recheck(log)` compares all of this with what the run stored and re-judges the criteria with
`dpctl.verdict.evaluate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from dpctl import criteria as C
from dpctl.core import layout as L
from dpctl.log.reader import FLIP_FIELDS, MODE_FIELDS, LogData
from dpctl.modes import APPROACH, HOLD_HEADING, NUMBERS, transition
from dpctl.verdict import CriterionResult, Verdict, evaluate

TWO_PI = 2.0 * math.pi
#: how many |psi| values the kernel keeps for the sigma=3 median: dpctl.simulate.HEADING_BUFFER
#: (repeated so that reading a log does not import numba; a test checks they agree)
HEADING_BUFFER = 100_000
#: relative tolerance for "equal to float precision" (sums of many increments)
REL_TOL = 1e-9

EXACT, BOUND, UPPER, SAMPLED, APPROX, UNAVAILABLE = (
    "exact", "bound", "upper", "sampled", "approx", "unavailable")


def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi), the kernel's formula to the bit."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


@dataclass
class MetricCheck:
    """One metric: stored at run time, recomputed from the log, and whether they agree."""

    name: str
    stored: Any
    recomputed: Any
    kind: str  # exact, bound, sampled, unavailable
    status: str  # equal, close, lower, upper, approx, mismatch, n/a
    note: str = ""


@dataclass
class CriterionCheck:
    """One criterion: the stored result beside the recomputed one."""

    name: str
    stored_passed: bool | None
    stored_value: float | None
    passed: bool
    value: float | None
    limit: float | None
    status: str  # agree, limited, unconfirmed, mismatch, new, missing
    message: str
    margin: float | None = None  # recomputed, in the criterion's unit
    margin_normalised: float | None = None
    stored_margin: float | None = None


@dataclass
class Recheck:
    """What a log says about its run, recomputed."""

    log: LogData
    metrics: dict[str, Any]
    kinds: dict[str, str]
    verdict: Verdict
    metric_checks: list[MetricCheck]
    criterion_checks: list[CriterionCheck]
    notes: list[str] = field(default_factory=list)

    @property
    def scenario(self) -> Any:
        return self.log.scenario

    @property
    def mismatches(self) -> list[str]:
        return ([f"metric {m.name}" for m in self.metric_checks if m.status == "mismatch"]
                + [f"criterion {c.name}" for c in self.criterion_checks
                   if c.status in ("mismatch", "missing", "new")])

    @property
    def agrees(self) -> bool:
        """Every criterion recomputed to the stored result and no metric contradicts the run."""
        return not self.mismatches and all(
            c.status in ("agree", "limited") for c in self.criterion_checks)

    @property
    def passed(self) -> bool:
        """The recomputed verdict passed and nothing disagrees with the stored run."""
        return self.verdict.passed and not self.mismatches

    @property
    def stored_passed(self) -> bool:
        return bool(self.log.stored_verdict.get("passed"))


def _rms_after_entry(S: np.ndarray, t_entry: float | None) -> tuple[float | None, str]:
    """RMS of |r| over the samples at or after the first entry, summed in time order as the
    kernel sums its grid points: exact at full rate, an estimate from a decimated log."""
    if t_entry is None:
        return None, EXACT
    x, y = S[:, L.L_X], S[:, L.L_Y]
    after = (x * x + y * y)[S[:, L.L_T] >= t_entry]
    if not after.size:
        return None, APPROX
    return math.sqrt(float(np.cumsum(after)[-1]) / after.size), APPROX


def recompute_metrics(log: LogData) -> tuple[dict[str, Any], dict[str, str]]:
    """Metrics (the keys of `dpctl.simulate.metrics_from_vector`) from a log; and their kinds."""
    s = log.scenario
    S = log.samples
    modes = log.modes
    flips = log.flips
    stored = log.stored_metrics
    kinds: dict[str, str] = {}
    m: dict[str, Any] = {}

    t_end = s.simulation.duration_s
    t_last = float(S[-1, L.L_T])
    # a run that reached the horizon logs its final instant; a diverged one stops short of it
    diverged = t_last < t_end - 1e-9 * max(1.0, t_end)
    m["t_stop_s"] = t_last
    kinds["t_stop_s"] = BOUND if diverged else EXACT
    m["diverged"] = diverged
    kinds["diverged"] = EXACT
    if diverged:
        st = stored.get("status")
        m["status"] = st if st not in (None, "ok") else "stopped before the horizon"
        kinds["status"] = UNAVAILABLE
    else:
        m["status"] = "ok"
        kinds["status"] = EXACT

    pos = S[:, L.L_POS_ERR]
    flip_pos = np.sqrt(flips[:, 4] * flips[:, 4] + flips[:, 5] * flips[:, 5]) if len(flips) \
        else np.zeros(0)

    sigma0 = int(S[0, L.L_SIGMA])
    r0 = s.controller.r0_m
    sampled = getattr(s.controller, "sample_rate_hz", None) is not None
    t_entry: float | None
    if sigma0 != APPROACH:  # started inside the ball
        t_entry, eps0 = 0.0, float(pos[0])
        kinds["t_entry_s"] = EXACT
    elif not sampled:
        # continuous control: the first switch out of sigma=1 (located exactly)
        out_of_1 = modes[modes[:, 1] == APPROACH] if len(modes) else modes
        t_entry = float(out_of_1[0, 0]) if len(out_of_1) else None
        eps0 = float(out_of_1[0, 7]) if len(out_of_1) else math.nan
        kinds["t_entry_s"] = EXACT
    else:
        # sampled control: the first point with |r| <= r0, interpolated in |r|^2 inside its
        # step as the kernel does (exact when the log holds every step)
        x, y = S[:, L.L_X], S[:, L.L_Y]
        p2 = x * x + y * y
        inside = np.flatnonzero(p2 <= r0 * r0)
        t_entry, eps0 = None, r0
        if len(inside):
            i = int(inside[0])
            t_new = float(S[i, L.L_T])
            if i == 0:
                t_entry = t_new
            else:
                p_old, p_new, t_old = float(p2[i - 1]), float(p2[i]), float(S[i - 1, L.L_T])
                frac = (p_old - r0 * r0) / (p_old - p_new) if p_old > p_new else 1.0
                t_entry = t_old + frac * (t_new - t_old)
        kinds["t_entry_s"] = BOUND if t_entry is None else APPROX
    m["t_entry_s"] = t_entry
    if t_entry is None:
        m["eps_after_entry_m"] = None
    else:
        cands = [eps0]
        after = pos[S[:, L.L_T] >= t_entry]
        if after.size:
            cands.append(float(after.max()))
        if len(modes):
            ev = modes[modes[:, 0] >= t_entry, 7]
            if ev.size:
                cands.append(float(ev.max()))
        if len(flips):
            fp = flip_pos[flips[:, 0] >= t_entry]
            if fp.size:
                cands.append(float(fp.max()))
        m["eps_after_entry_m"] = max(cands)
    kinds["eps_after_entry_m"] = BOUND
    # a stopped run's final state (at the stop) is not among the logged samples: the last
    # logged one stands in for it
    m["final_error_m"] = float(pos[-1])
    kinds["final_error_m"] = APPROX if diverged else EXACT
    allpos = [float(pos.max())]
    if len(modes):
        allpos.append(float(modes[:, 7].max()))
    if flip_pos.size:
        allpos.append(float(flip_pos.max()))
    m["max_error_m"] = max(allpos)
    kinds["max_error_m"] = BOUND
    m["rms_error_m"], kinds["rms_error_m"] = _rms_after_entry(S, t_entry)
    # min |r| over the grid points (all samples at full rate) and the first-entry instant
    closest = [float(pos.min())]
    if t_entry is not None:
        closest.append(eps0)  # r0 for a sampled-control entry
    m["min_error_m"] = min(closest)
    kinds["min_error_m"] = UPPER

    # switches, transitions, dwell, time in mode: from the mode events
    m["switches"] = int(len(modes))
    trans: dict[str, int] = {}
    for a in NUMBERS:
        for b in NUMBERS:
            n = int(np.sum((modes[:, 1] == a) & (modes[:, 2] == b))) if len(modes) else 0
            if a != b and n > 0:
                trans[transition(a, b)] = n
    m["transitions"] = trans
    dwell = None
    for k in range(1, len(modes)):
        d = float(modes[k, 0]) - float(modes[k - 1, 0])
        if dwell is None or d < dwell:
            dwell = d
    m["min_dwell_s"] = dwell
    tim = dict.fromkeys(NUMBERS, 0.0)
    prev, sig = 0.0, sigma0
    for ev in modes:
        tim[sig] += float(ev[0]) - prev
        prev, sig = float(ev[0]), int(ev[2])
    tim[sig] += max(t_last - prev, 0.0)  # a stopped run may switch after its last sample
    m["time_in_mode_s"] = {str(k): v for k, v in tim.items()}
    for k in ("switches", "transitions", "min_dwell_s", "time_in_mode_s"):
        kinds[k] = EXACT
    if diverged:  # the time after the last logged instant up to the stop is not in the log
        kinds["time_in_mode_s"] = BOUND

    # |wrap(psi)| at every switch leaving sigma=3, and at the end if the run ends in sigma=3
    head = [abs(wrap(float(p))) for p in modes[modes[:, 1] == HOLD_HEADING, 6]] if len(
        modes) else []
    final_sigma = int(S[-1, L.L_SIGMA])
    if final_sigma == HOLD_HEADING and not diverged:
        head.append(abs(wrap(float(S[-1, L.L_PSI]))))
    head = head[:HEADING_BUFFER]
    m["heading_end_sigma3_median_rad"] = float(np.median(head)) if head else None
    m["heading_end_sigma3_max_rad"] = float(np.max(head)) if head else None
    m["sigma3_intervals"] = len(head)
    left_3 = int(np.sum(modes[:, 1] == HOLD_HEADING)) if len(modes) else 0
    m["sigma3_intervals_total"] = left_3 + int(final_sigma == HOLD_HEADING and not diverged)
    m["sgn_flips"] = int(len(flips))
    for k in ("heading_end_sigma3_median_rad", "heading_end_sigma3_max_rad",
              "sigma3_intervals", "sigma3_intervals_total", "sgn_flips"):
        kinds[k] = EXACT
    # heading-error wraps are jumps the log does not record (none in sampled control)
    m["heading_wraps"] = 0 if sampled else None
    kinds["heading_wraps"] = EXACT if sampled else UNAVAILABLE

    # peaks: the kernel takes them at every step and just after each jump; the samples hold
    # the former (all of them at full rate), the mode and flip records the latter
    peaks = {"peak_tau_u": "tau_u", "peak_tau_r": "tau_r", "peak_tau_u_cmd": "tau_u_cmd",
             "peak_tau_r_cmd": "tau_r_cmd"}
    for key, col in peaks.items():
        vals = [float(np.abs(S[:, L.LOG_FIELDS.index(col)]).max())]
        for arr, fields in ((modes, MODE_FIELDS), (flips, FLIP_FIELDS)):
            if len(arr):
                vals.append(float(np.abs(arr[:, fields.index(col)]).max()))
        m[key] = max(vals)
        kinds[key] = BOUND
    m["max_current_speed_mps"] = float(np.abs(S[:, L.L_CUR_SPEED]).max())
    kinds["max_current_speed_mps"] = BOUND
    ctrl = log.scenario.controller
    m["current_exceeds_vmax"] = bool(not ctrl.knows_current and ctrl.vmax_mps is not None
                                     and m["max_current_speed_mps"] > ctrl.vmax_mps * (1 + 1e-12))
    kinds["current_exceeds_vmax"] = APPROX
    # time with the applied torque differing from the commanded one, from the samples
    t = S[:, L.L_T]
    for key, a, b in (("saturated_fraction_u", "tau_u", "tau_u_cmd"),
                      ("saturated_fraction_r", "tau_r", "tau_r_cmd")):
        if b in L.LOG_FIELDS and len(S) > 1 and t_last > 0:
            differs = S[:-1, L.LOG_FIELDS.index(a)] != S[:-1, L.LOG_FIELDS.index(b)]
            m[key] = float(np.sum(np.diff(t)[differs])) / t_last
            kinds[key] = APPROX
    if sampled:
        ts = 1.0 / s.controller.sample_rate_hz
        m["control_samples"] = int(math.ceil(t_last / ts - 1e-9))
        kinds["control_samples"] = APPROX
    else:
        m["control_samples"] = 0
        kinds["control_samples"] = EXACT

    # events: each logged jump instant counts once; unlocated ones away from a current
    # breakpoint were applied by the Zeno guard
    from dpctl.pack import current_schedule

    breaks = set(float(t) for t in current_schedule(s)[0][1:])
    times_loc: set[float] = set()
    times_cap: set[float] = set()
    for arr, col in ((modes, 8), (flips, 6)):
        for row in arr:
            t = float(row[0])
            if row[col] > 0.5:
                times_loc.add(t)
            elif t not in breaks:
                times_cap.add(t)
    if sampled:  # sampled control jumps only at sample instants: nothing to locate or cap
        m["events_located"], m["events_capped"] = 0, 0
        kinds["events_located"] = kinds["events_capped"] = EXACT
    else:
        m["events_located"] = len(times_loc)
        m["events_capped"] = len(times_cap)
        kinds["events_located"] = kinds["events_capped"] = BOUND
    m["steps"] = None
    kinds["steps"] = UNAVAILABLE
    return m, kinds


def _nan_none(v: Any) -> Any:
    """NaN as None: the writer stores a NaN metric as null."""
    return None if isinstance(v, float) and math.isnan(v) else v


def _same(a: Any, b: Any, rel: float = 0.0) -> bool:
    a, b = _nan_none(a), _nan_none(b)
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k], rel) for k in a)
    if isinstance(a, bool | str) or isinstance(b, bool | str):
        return a == b
    fa, fb = float(a), float(b)
    if fa == fb:
        return True
    return rel > 0 and math.isclose(fa, fb, rel_tol=rel, abs_tol=rel * 1e-3)


def _check_metric(name: str, stored: Any, rec: Any, kind: str, full: bool,
                  switches_short: bool) -> MetricCheck:
    if rec is None and kind == UNAVAILABLE:
        return MetricCheck(name, stored, rec, kind, "n/a", "not in the log")
    if _same(stored, rec):
        return MetricCheck(name, stored, rec, kind, "equal")
    if kind == EXACT and _same(stored, rec, REL_TOL):
        return MetricCheck(name, stored, rec, kind, "close", "equal to float rounding")
    if switches_short and name in EVENT_METRICS:
        return MetricCheck(name, stored, rec, kind, "lower",
                           "the log holds only part of the events (event buffer full)")
    if kind == APPROX and stored is not None and rec is not None:
        return MetricCheck(name, stored, rec, kind, "approx",
                           "interpolated between logged samples; exact only at full rate")
    if kind == UPPER and stored is not None and rec is not None and (
            float(rec) >= float(stored) * (1 - REL_TOL)):
        return MetricCheck(name, stored, rec, kind, "upper",
                           "the minimum falls on an instant the log does not hold" if full
                           else "an upper bound from the logged samples and events")
    if kind in (BOUND, SAMPLED) and stored is not None and rec is not None:
        try:
            if isinstance(rec, dict) and isinstance(stored, dict):
                lower = rec.keys() == stored.keys() and all(
                    float(rec[k]) <= float(stored[k]) * (1 + REL_TOL) + 1e-12 for k in rec)
            else:
                lower = float(rec) <= float(stored) * (1 + REL_TOL) + 1e-300
        except (TypeError, ValueError):
            lower = False
        if lower:
            if kind == SAMPLED:
                why = ("the kernel also evaluates it just after each jump, at the jump's "
                       "instant, which the log does not hold")
            elif full:
                why = "the maximum falls on an instant the log does not hold"
            else:
                why = "a lower bound from the logged samples and events"
            return MetricCheck(name, stored, rec, kind, "lower", why)
    return MetricCheck(name, stored, rec, kind, "mismatch",
                       "the log contradicts the stored value")


EVENT_METRICS = ("switches", "transitions", "min_dwell_s", "time_in_mode_s",
                 "heading_end_sigma3_median_rad", "heading_end_sigma3_max_rad",
                 "sigma3_intervals", "sigma3_intervals_total", "sgn_flips", "events_located",
                 "events_capped")


def _stored_criteria(log: LogData) -> dict[str, dict[str, Any]]:
    return {c["name"]: c for c in log.stored_verdict.get("criteria", [])}


def _unconfirmed_margin(c: CriterionResult, stored: dict[str, Any]) -> dict[str, float]:
    """The margin of a criterion failed because the log cannot settle it: the smaller of the
    recomputed and the stored one, and never positive."""
    margin, norm = c.margin, c.margin_normalised
    sm, sn = stored.get("margin"), stored.get("margin_normalised")
    if sm is not None and sn is not None and sn < norm:
        margin, norm = float(sm), float(sn)
    return {"margin": min(margin, 0.0), "margin_normalised": min(norm, 0.0)}


def recheck(log: LogData) -> Recheck:
    """Recompute metrics and verdict from a log and compare them with the stored run."""
    metrics, kinds = recompute_metrics(log)
    stored_m = log.stored_metrics
    short = len(log.modes) < int(stored_m.get("switches") or 0)
    checks = [_check_metric(k, stored_m.get(k), metrics.get(k), kinds.get(k, EXACT),
                            log.full_rate, short)
              for k in metrics]
    for k, v in stored_m.items():  # metrics of a newer kernel this module does not know
        if k not in metrics:
            metrics[k] = None
            kinds[k] = UNAVAILABLE
            checks.append(MetricCheck(k, v, None, UNAVAILABLE, "n/a",
                                      "not recomputed from the log"))
    by_name = {c.name: c for c in checks}
    raw = evaluate(log.scenario, metrics)

    stored_c = _stored_criteria(log)
    ccs: list[CriterionCheck] = []
    criteria: list[CriterionResult] = []
    for c in raw.criteria:
        sc = stored_c.get(c.name)
        mc = by_name.get(C.get(c.name).metric)
        limited = mc is not None and mc.status in ("lower", "upper", "approx")
        if sc is None:
            status, crit = "new", c
        elif bool(sc["passed"]) == c.passed and _same(sc.get("value"), c.value, REL_TOL):
            status, crit = "agree", c
        elif bool(sc["passed"]) == c.passed and limited:
            status, crit = "limited", c
        elif limited and (mc.status == "approx" or (c.passed and not sc["passed"])):
            status = "unconfirmed"
            what = {"lower": "a lower bound", "upper": "an upper bound"}.get(
                mc.status, "an interpolation")
            crit = replace(c, passed=False, **_unconfirmed_margin(c, sc), message=(
                f"{c.message}; from the log alone ({what}) it {'passes' if c.passed else 'fails'}"
                f", but the run measured {sc.get('value')!r} and "
                f"{'passed' if sc['passed'] else 'failed'}: the log cannot settle it"))
        else:
            status, crit = "mismatch", c
        criteria.append(crit)
        ccs.append(CriterionCheck(
            c.name, None if sc is None else bool(sc["passed"]),
            None if sc is None else sc.get("value"), crit.passed, crit.value, crit.limit,
            status, crit.message, crit.margin, crit.margin_normalised,
            None if sc is None else sc.get("margin")))
    for name, sc in stored_c.items():
        if name not in {c.name for c in raw.criteria}:
            ccs.append(CriterionCheck(name, bool(sc["passed"]), sc.get("value"), False, None,
                                      sc.get("limit"), "missing",
                                      "stored at run time but not judged from the log"))
    verdict = Verdict(passed=all(c.passed for c in criteria), criteria=criteria,
                      notes=raw.notes)

    notes: list[str] = []
    sampled = getattr(log.scenario.controller, "sample_rate_hz", None) is not None
    if log.full_rate:
        notes.append("full-rate log (every integration step): metrics recomputed exactly")
    else:
        entry = ("the entry time is interpolated between samples" if sampled
                 else "the entry time is exact")
        notes.append(f"decimated log ({log.log_rate_hz:g} Hz, every {log.log_every_steps} "
                     f"steps of {log.dt_s:g} s): eps after entry, max error and peak torques "
                     f"are lower bounds from the samples; {entry}, and switches, dwell and "
                     "heading come exactly from the logged events. Set simulation.log_rate_hz "
                     "to 1/dt_s for a log that reproduces every metric")
    if short:
        notes.append(f"the log holds {len(log.modes)} of {stored_m.get('switches')} mode "
                     "switches (the event buffer was full): event metrics are partial")
    if stored_m.get("heading_wraps"):
        notes.append(f"{stored_m['heading_wraps']} heading-error wraps happened at instants the "
                     "log does not hold")
    return Recheck(log, metrics, kinds, verdict, checks, ccs, notes)


def check_log(path: Any) -> Recheck:
    """Read a log and recheck it (raises InputError for a bad file)."""
    from dpctl.log.reader import read_log

    return recheck(read_log(path))
