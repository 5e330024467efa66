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
from dpctl.log.reader import LogData
from dpctl.log.schemas import FLIP_FIELDS, MODE_FIELDS, STATE_FIELDS
from dpctl.modes import APPROACH, HOLD_HEADING, NUMBERS, transition
from dpctl.verdict import CriterionResult, Verdict, evaluate

TWO_PI = 2.0 * math.pi
#: how many |psi| values the kernel keeps for the sigma=3 median: dpctl.simulate.HEADING_BUFFER
#: (repeated so that reading a log does not import numba; a test checks they agree)
HEADING_BUFFER = 100_000
#: relative tolerance for "equal to float precision" (sums of many increments)
REL_TOL = 1e-9

EXACT, BOUND, UPPER, APPROX, UNAVAILABLE = "exact", "bound", "upper", "approx", "unavailable"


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


class _View:
    """A log's rows by column name, and what several metric groups share."""

    def __init__(self, log: LogData):
        self.log = log
        self.scenario = log.scenario
        S = log.samples
        self.t = self.state("t")
        self.pos = self.state("pos_err")
        self.t_last = float(self.t[-1])
        t_end = self.scenario.simulation.duration_s
        # a run that reached the horizon logs its final instant; a diverged one stops short
        self.diverged = self.t_last < t_end - 1e-9 * max(1.0, t_end)
        self.sigma0 = int(self.state("sigma")[0])
        self.sampled = getattr(self.scenario.controller, "sample_rate_hz", None) is not None
        x, y = self.flip("x"), self.flip("y")
        self.flip_pos = np.sqrt(x * x + y * y)
        self.n_samples = len(S)
        # filled by _entry: first entry time and |r| there (NaN: never entered)
        self.t_entry: float | None = None
        self.eps0 = math.nan

    def state(self, name: str) -> np.ndarray:
        return self.log.samples[:, STATE_FIELDS.index(name)]

    def mode(self, name: str) -> np.ndarray:
        return self.log.modes[:, MODE_FIELDS.index(name)]

    def flip(self, name: str) -> np.ndarray:
        return self.log.flips[:, FLIP_FIELDS.index(name)]


Group = tuple[dict[str, Any], dict[str, str]]


def _status(v: _View) -> Group:
    """t_stop_s, diverged, status."""
    if v.diverged:
        st = v.log.stored_metrics.get("status")
        status, kind = (st if st not in (None, "ok") else "stopped before the horizon",
                        UNAVAILABLE)
    else:
        status, kind = "ok", EXACT
    return ({"t_stop_s": v.t_last, "diverged": v.diverged, "status": status},
            {"t_stop_s": BOUND if v.diverged else EXACT, "diverged": EXACT, "status": kind})


def _entry(v: _View) -> Group:
    """t_entry_s and eps_after_entry_m (sets v.t_entry, v.eps0)."""
    r0 = v.scenario.controller.r0_m
    if v.sigma0 != APPROACH:  # started inside the ball
        v.t_entry, v.eps0, kind = 0.0, float(v.pos[0]), EXACT
    elif not v.sampled:
        # continuous control: the first switch out of sigma=1 (located exactly)
        out = np.flatnonzero(v.mode("from") == APPROACH)
        if len(out):
            v.t_entry, v.eps0 = float(v.mode("t")[out[0]]), float(v.mode("pos_err")[out[0]])
        kind = EXACT
    else:
        # sampled control: the first point with |r| <= r0, interpolated in |r|^2 inside its
        # step as the kernel does (exact when the log holds every step)
        x, y = v.state("x"), v.state("y")
        p2 = x * x + y * y
        inside = np.flatnonzero(p2 <= r0 * r0)
        v.eps0 = r0
        if len(inside):
            i = int(inside[0])
            t_new = float(v.t[i])
            if i == 0:
                v.t_entry = t_new
            else:
                p_old, p_new, t_old = float(p2[i - 1]), float(p2[i]), float(v.t[i - 1])
                frac = (p_old - r0 * r0) / (p_old - p_new) if p_old > p_new else 1.0
                v.t_entry = t_old + frac * (t_new - t_old)
        kind = BOUND if v.t_entry is None else APPROX
    eps = None
    if v.t_entry is not None:
        cands = [v.eps0]
        for pos, t in ((v.pos, v.t), (v.mode("pos_err"), v.mode("t")),
                       (v.flip_pos, v.flip("t"))):
            after = pos[t >= v.t_entry]
            if after.size:
                cands.append(float(after.max()))
        eps = max(cands)
    return ({"t_entry_s": v.t_entry, "eps_after_entry_m": eps},
            {"t_entry_s": kind, "eps_after_entry_m": BOUND})


def _errors(v: _View) -> Group:
    """final_error_m, max_error_m, rms_error_m, min_error_m."""
    # a stopped run's final state (at the stop) is not among the logged samples: the last
    # logged one stands in for it
    m: dict[str, Any] = {"final_error_m": float(v.pos[-1])}
    kinds = {"final_error_m": APPROX if v.diverged else EXACT, "max_error_m": BOUND,
             "min_error_m": UPPER}
    m["max_error_m"] = max(float(a.max()) for a in (v.pos, v.mode("pos_err"), v.flip_pos)
                           if a.size)
    m["rms_error_m"], kinds["rms_error_m"] = _rms_after_entry(v)
    # min |r| over the grid points (all samples at full rate) and the first-entry instant
    closest = [float(v.pos.min())]
    if v.t_entry is not None:
        closest.append(v.eps0)  # r0 for a sampled-control entry
    m["min_error_m"] = min(closest)
    return m, kinds


def _rms_after_entry(v: _View) -> tuple[float | None, str]:
    """RMS of |r| over the samples at or after the first entry, summed in time order as the
    kernel sums its grid points: exact at full rate, an estimate from a decimated log."""
    if v.t_entry is None:
        return None, EXACT
    x, y = v.state("x"), v.state("y")
    after = (x * x + y * y)[v.t >= v.t_entry]
    if not after.size:
        return None, APPROX
    return math.sqrt(float(np.cumsum(after)[-1]) / after.size), APPROX


def _switching(v: _View) -> Group:
    """switches, transitions, min_dwell_s, time_in_mode_s: from the mode events."""
    t, frm, to = v.mode("t"), v.mode("from"), v.mode("to")
    trans: dict[str, int] = {}
    for a in NUMBERS:
        for b in NUMBERS:
            n = int(np.sum((frm == a) & (to == b)))
            if a != b and n > 0:
                trans[transition(a, b)] = n
    dwell = None
    for k in range(1, len(t)):
        d = float(t[k]) - float(t[k - 1])
        if dwell is None or d < dwell:
            dwell = d
    tim = dict.fromkeys(NUMBERS, 0.0)
    prev, sig = 0.0, v.sigma0
    for tk, new in zip(t, to, strict=True):
        tim[sig] += float(tk) - prev
        prev, sig = float(tk), int(new)
    tim[sig] += max(v.t_last - prev, 0.0)  # a stopped run may switch after its last sample
    m = {"switches": len(t), "transitions": trans, "min_dwell_s": dwell,
         "time_in_mode_s": {str(k): x for k, x in tim.items()}}
    kinds = dict.fromkeys(m, EXACT)
    if v.diverged:  # the time after the last logged instant up to the stop is not in the log
        kinds["time_in_mode_s"] = BOUND
    return m, kinds


def _heading(v: _View) -> Group:
    """Heading at the end of sigma=3 intervals, their counts, sgn flips, heading wraps."""
    # |wrap(psi)| at every switch leaving sigma=3, and at the end if the run ends in sigma=3
    head = [abs(wrap(float(p))) for p in v.mode("psi")[v.mode("from") == HOLD_HEADING]]
    ends_in_3 = int(v.state("sigma")[-1]) == HOLD_HEADING and not v.diverged
    if ends_in_3:
        head.append(abs(wrap(float(v.state("psi")[-1]))))
    total = len(head)
    head = head[:HEADING_BUFFER]
    m: dict[str, Any] = {
        "heading_end_sigma3_median_rad": float(np.median(head)) if head else None,
        "heading_end_sigma3_max_rad": float(np.max(head)) if head else None,
        "sigma3_intervals": len(head), "sigma3_intervals_total": total,
        "sgn_flips": len(v.log.flips),
    }
    kinds = dict.fromkeys(m, EXACT)
    # heading-error wraps are jumps the log does not record (none in sampled control)
    m["heading_wraps"] = 0 if v.sampled else None
    kinds["heading_wraps"] = EXACT if v.sampled else UNAVAILABLE
    return m, kinds


def _actuation(v: _View) -> Group:
    """Peak torques, current speed, saturation and control samples."""
    m: dict[str, Any] = {}
    kinds: dict[str, str] = {}
    # peaks: the kernel takes them at every step and just after each jump; the samples hold
    # the former (all of them at full rate), the mode and flip records the latter
    for col in ("tau_u", "tau_r", "tau_u_cmd", "tau_r_cmd"):
        m[f"peak_{col}"] = max(float(np.abs(a).max())
                               for a in (v.state(col), v.mode(col), v.flip(col)) if a.size)
        kinds[f"peak_{col}"] = BOUND
    m["max_current_speed_mps"] = float(np.abs(v.state("current_speed")).max())
    kinds["max_current_speed_mps"] = BOUND
    ctrl = v.scenario.controller
    m["current_exceeds_vmax"] = bool(not ctrl.knows_current and ctrl.vmax_mps is not None
                                     and m["max_current_speed_mps"] > ctrl.vmax_mps * (1 + 1e-12))
    kinds["current_exceeds_vmax"] = APPROX
    # time with the applied torque differing from the commanded one, from the samples
    if v.n_samples > 1 and v.t_last > 0:
        for key, a, b in (("saturated_fraction_u", "tau_u", "tau_u_cmd"),
                          ("saturated_fraction_r", "tau_r", "tau_r_cmd")):
            differs = v.state(a)[:-1] != v.state(b)[:-1]
            m[key] = float(np.sum(np.diff(v.t)[differs])) / v.t_last
            kinds[key] = APPROX
    rate = v.scenario.controller.sample_rate_hz
    if rate is not None:
        ts = 1.0 / rate
        m["control_samples"] = int(math.ceil(v.t_last / ts - 1e-9))
        kinds["control_samples"] = APPROX
    else:
        m["control_samples"] = 0
        kinds["control_samples"] = EXACT
    return m, kinds


def _events(v: _View) -> Group:
    """events_located, events_capped (and steps, which the log does not hold)."""
    if v.sampled:  # sampled control jumps only at sample instants: nothing to locate or cap
        return ({"events_located": 0, "events_capped": 0, "steps": None},
                {"events_located": EXACT, "events_capped": EXACT, "steps": UNAVAILABLE})
    # each logged jump instant counts once; unlocated ones away from a current breakpoint
    # were applied by the Zeno guard
    from dpctl.pack import current_schedule

    breaks = set(float(t) for t in current_schedule(v.scenario)[0][1:])
    times_loc: set[float] = set()
    times_cap: set[float] = set()
    for t, located in ((v.mode("t"), v.mode("located")), (v.flip("t"), v.flip("located"))):
        for tk, loc in zip(t, located, strict=True):
            if loc > 0.5:
                times_loc.add(float(tk))
            elif float(tk) not in breaks:
                times_cap.add(float(tk))
    return ({"events_located": len(times_loc), "events_capped": len(times_cap), "steps": None},
            {"events_located": BOUND, "events_capped": BOUND, "steps": UNAVAILABLE})


#: the metric groups, in the order of `dpctl.simulate.metrics_from_vector`'s keys they fill
#: (_entry before those that need the entry time)
GROUPS = (_status, _entry, _errors, _switching, _heading, _actuation, _events)


def recompute_metrics(log: LogData) -> tuple[dict[str, Any], dict[str, str]]:
    """Metrics (the keys of `dpctl.simulate.metrics_from_vector`) from a log; and their kinds."""
    v = _View(log)
    m: dict[str, Any] = {}
    kinds: dict[str, str] = {}
    for group in GROUPS:
        gm, gk = group(v)
        m.update(gm)
        kinds.update(gk)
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
    if kind == BOUND and stored is not None and rec is not None:
        try:
            if isinstance(rec, dict) and isinstance(stored, dict):
                lower = rec.keys() == stored.keys() and all(
                    float(rec[k]) <= float(stored[k]) * (1 + REL_TOL) + 1e-12 for k in rec)
            else:
                lower = float(rec) <= float(stored) * (1 + REL_TOL) + 1e-300
        except (TypeError, ValueError):
            lower = False
        if lower:
            if full:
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


def _unconfirmed_margin(c: CriterionResult, stored: dict[str, Any]) -> tuple[float, float]:
    """The margin of a criterion failed because the log cannot settle it: the smaller of the
    recomputed and the stored one, and never positive."""
    margin, norm = c.margin, c.margin_normalised
    sm, sn = stored.get("margin"), stored.get("margin_normalised")
    if sm is not None and sn is not None and sn < norm:
        margin, norm = float(sm), float(sn)
    return min(margin, 0.0), min(norm, 0.0)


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
        mstatus = None if mc is None else mc.status
        limited = mstatus in ("lower", "upper", "approx")
        if sc is None:
            status, crit = "new", c
        elif bool(sc["passed"]) == c.passed and _same(sc.get("value"), c.value, REL_TOL):
            status, crit = "agree", c
        elif bool(sc["passed"]) == c.passed and limited:
            status, crit = "limited", c
        elif limited and (mstatus == "approx" or (c.passed and not sc["passed"])):
            status = "unconfirmed"
            what = {"lower": "a lower bound", "upper": "an upper bound"}.get(
                str(mstatus), "an interpolation")
            margin, norm = _unconfirmed_margin(c, sc)
            crit = replace(c, passed=False, margin=margin, margin_normalised=norm, message=(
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
