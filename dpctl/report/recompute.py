"""Metrics and verdict recomputed from a log's samples and events, beside the stored ones.

A log (`dpctl.log.data.LogData`, a `Trajectory`) holds every `log_every`-th grid point and every
mode switch and sgn flip. From those each metric of the registry (`dpctl.metrics.METRICS`, in
its order) is recomputed the way the kernel does, with the registry's exactness kind or a weaker
one a particular run forces (a run stopped early, sampled control); a metric without a recompute
here is ``unavailable``. `recheck(log)` compares this with what the run stored and re-judges the
criteria with `dpctl.verdict.evaluate`."""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property, partial
from typing import Any, NamedTuple

import numpy as np

from dpctl import criteria as C
from dpctl import metrics as MX
from dpctl.log.data import LogData
from dpctl.metrics import APPROX, BOUND, EXACT, UNAVAILABLE, UPPER
from dpctl.modes import APPROACH, HOLD_HEADING, NUMBERS, transition
from dpctl.trajectory import TIMINGS
from dpctl.units import EVENTS
from dpctl.verdict import CriterionResult, Verdict, evaluate

#: how many |psi| values the kernel keeps for the sigma=3 median: dpctl.simulate.HEADING_BUFFER
#: (repeated so that reading a log does not import numba; a test checks they agree)
HEADING_BUFFER = 100_000
#: relative tolerance for "equal to float precision" (sums of many increments)
REL_TOL = 1e-9


def wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi), the kernel's formula to the bit (it multiplies by
    1/(2 pi) rather than dividing by 2 pi: the two can differ by an ulp at a boundary)."""
    return a - math.tau * math.floor((a + math.pi) * _INV_TAU)


_INV_TAU = 1.0 / math.tau


@dataclass
class MetricCheck:
    """One metric: stored at run time, recomputed from the log, and whether they agree."""

    name: str
    stored: Any
    recomputed: Any
    kind: str  # exact, bound, upper, approx, unavailable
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


class Kinded(NamedTuple):
    """A recomputed value with the exactness this run gives it (instead of the registry's)."""

    value: Any
    kind: str


#: metric name -> its recompute from a `_View`; a registry metric missing here is ``unavailable``
RECOMPUTE: dict[str, Callable[[_View], Any]] = {}


def recomputes(*names: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register the decorated method as the recompute of these registry metrics (a method with
    a `name` parameter gets the metric's name)."""
    def register(fn: Callable[..., Any]) -> Callable[..., Any]:
        for name in names:
            MX.get(name)  # a name the registry does not know fails at import
            takes_name = "name" in inspect.signature(fn).parameters
            RECOMPUTE[name] = partial(fn, name=name) if takes_name else fn
        return fn
    return register


class _View:
    """A log by column name, what several metrics share, and each metric's recompute."""

    def __init__(self, log: LogData):
        self.log = log
        self.scenario = log.scenario
        self.t, self.pos = log["t"], log["pos_err"]
        self.t_last = float(self.t[-1])
        t_end = self.scenario.simulation.duration_s
        # a run that reached the horizon logs its final instant; a diverged one stops short
        self.diverged = self.t_last < t_end - 1e-9 * max(1.0, t_end)
        self.sigma0 = int(log["sigma"][0])
        self.sampled = getattr(self.scenario.controller, "sample_rate_hz", None) is not None
        self.modes, self.flips = log.mode_switches, log.sign_flips
        # the kernel's |r| at a flip (not in the record)
        self.flip_pos = np.sqrt(self.flip("x") ** 2 + self.flip("y") ** 2)
        self.t_entry, self.eps0, self.entry_kind = self._entry()

    def mode(self, name: str) -> np.ndarray:
        return self.log.event_column(name, self.modes)

    def flip(self, name: str) -> np.ndarray:
        return self.log.event_column(name, self.flips)

    def _entry(self) -> tuple[float | None, float, str]:
        """First entry time, |r| there (NaN: never entered) and how exact the time is."""
        r0 = self.scenario.controller.r0_m
        if self.sigma0 != APPROACH:  # started inside the ball
            return 0.0, float(self.pos[0]), EXACT
        if not self.sampled:  # continuous control: the first switch out of sigma=1, located
            out = np.flatnonzero(self.mode("from") == APPROACH)
            if len(out):
                return float(self.mode("t")[out[0]]), float(self.mode("pos_err")[out[0]]), EXACT
            return None, math.nan, EXACT
        # sampled control: the first point with |r| <= r0, interpolated in |r|^2 inside its
        # step as the kernel does (exact when the log holds every step)
        p2 = self.log["x"] ** 2 + self.log["y"] ** 2
        inside = np.flatnonzero(p2 <= r0 * r0)
        if not len(inside):
            return None, r0, BOUND
        i = int(inside[0])
        if i == 0:
            return float(self.t[0]), r0, APPROX
        p_old, p_new, t_old = float(p2[i - 1]), float(p2[i]), float(self.t[i - 1])
        frac = (p_old - r0 * r0) / (p_old - p_new) if p_old > p_new else 1.0
        return t_old + frac * (float(self.t[i]) - t_old), r0, APPROX

    def largest(self, name: str, arrays: tuple[np.ndarray, ...],
                start: float = -math.inf) -> float | None:
        """The kernel's running max() of the values and `start`, NaN skipped (NaN when nothing
        is left). A null in the log was NaN or +-inf at run time (both are stored as null), so
        a null stored value is consistent with it: None."""
        if self.log.stored_metrics.get(name) is None and any(np.isnan(a).any() for a in arrays):
            return None
        best = max([start, *(float(np.max(a, initial=-math.inf, where=~np.isnan(a)))
                             for a in arrays)])
        return math.nan if best == -math.inf else best

    @recomputes(*(m.name for m in MX.METRICS if m.peak_of))
    def peak(self, name: str) -> float | None:
        """The largest |value| of the registry's `peak_of` signal, from 0: the samples (all
        of them at full rate) and the mode and flip records (just after each jump)."""
        col = MX.get(name).peak_of
        assert col is not None
        rows = (self.log[col], *((self.mode(col), self.flip(col)) if col in EVENTS else ()))
        return self.largest(name, tuple(np.abs(a) for a in rows), 0.0)

    @recomputes("t_stop_s")
    def t_stop(self) -> Kinded:
        return Kinded(self.t_last, BOUND if self.diverged else EXACT)

    @recomputes("diverged")
    def stopped_early(self) -> bool:
        return self.diverged

    @recomputes("status")
    def status(self) -> Any:
        st = self.log.stored_metrics.get("status")
        return Kinded(st if st not in (None, "ok") else "stopped before the horizon",
                      UNAVAILABLE) if self.diverged else "ok"

    @recomputes("t_entry_s")
    def entry(self) -> Kinded:
        return Kinded(self.t_entry, self.entry_kind)

    @recomputes("eps_after_entry_m")
    def eps(self) -> float | None:
        if self.t_entry is None:
            return None
        return self.largest("eps_after_entry_m", tuple(p[t >= self.t_entry] for p, t in (
            (self.pos, self.t), (self.mode("pos_err"), self.mode("t")),
            (self.flip_pos, self.flip("t")))), self.eps0)

    @recomputes("final_error_m")
    def final_error(self) -> Kinded:
        # a stopped run's final state is not among the logged samples: the last one stands in
        return Kinded(float(self.pos[-1]), APPROX if self.diverged else EXACT)

    @recomputes("max_error_m")
    def max_error(self) -> float | None:
        return self.largest("max_error_m", (self.pos, self.mode("pos_err"), self.flip_pos))

    @recomputes("rms_error_m")
    def rms_error(self) -> Kinded:
        """RMS of |r| over the samples at or after the entry, summed in time order as the
        kernel sums its grid points."""
        if self.t_entry is None:
            return Kinded(None, EXACT)
        after = (self.log["x"] ** 2 + self.log["y"] ** 2)[self.t >= self.t_entry]
        if not after.size:
            return Kinded(None, APPROX)
        return Kinded(math.sqrt(float(np.cumsum(after)[-1]) / after.size), APPROX)

    @recomputes("min_error_m")
    def min_error(self) -> float:
        # the grid points (all samples at full rate) and the entry instant (r0 when sampled)
        return min([float(self.pos.min()), *([] if self.t_entry is None else [self.eps0])])

    @recomputes("switches")
    def switches(self) -> int:
        return len(self.modes)

    @recomputes("sgn_flips")
    def sgn_flips(self) -> int:
        return len(self.flips)

    @recomputes("transitions")
    def transitions(self) -> dict[str, int]:
        frm, to = self.mode("from"), self.mode("to")
        counts = ((transition(a, b), int(np.sum((frm == a) & (to == b))))
                  for a in NUMBERS for b in NUMBERS if a != b)
        return {k: n for k, n in counts if n > 0}

    @recomputes("min_dwell_s")
    def min_dwell(self) -> float | None:
        t = self.mode("t")
        return float(np.diff(t).min()) if len(t) > 1 else None

    @recomputes("time_in_mode_s")
    def time_in_mode(self) -> Kinded:
        tim = dict.fromkeys(NUMBERS, 0.0)
        prev, sig = 0.0, self.sigma0
        for tk, new in zip(self.mode("t"), self.mode("to"), strict=True):
            tim[sig] += float(tk) - prev
            prev, sig = float(tk), int(new)
        tim[sig] += max(self.t_last - prev, 0.0)  # a stopped run may switch after its last sample
        # the time after the last logged instant up to the stop is not in the log
        return Kinded({str(k): x for k, x in tim.items()}, BOUND if self.diverged else EXACT)

    @cached_property
    def heading_ends(self) -> list[float]:
        """|wrap(psi)| at every switch leaving sigma=3, and at the end if the run ends in it."""
        head = [abs(wrap(float(p))) for p in self.mode("psi")[self.mode("from") == HOLD_HEADING]]
        if int(self.log["sigma"][-1]) == HOLD_HEADING and not self.diverged:
            head.append(abs(wrap(float(self.log["psi"][-1]))))
        return head

    @recomputes("heading_end_sigma3_median_rad", "heading_end_sigma3_max_rad",
                "sigma3_intervals", "sigma3_intervals_total")
    def heading(self, name: str) -> Any:
        head = self.heading_ends[:HEADING_BUFFER]  # the kernel's buffer
        if name.startswith("sigma3_intervals"):
            return len(self.heading_ends if name.endswith("_total") else head)
        stat = np.median if name.endswith("median_rad") else np.max
        return float(stat(head)) if head else None

    @recomputes("heading_wraps")
    def heading_wraps(self) -> Kinded:
        # heading-error wraps are jumps the log does not record (none in sampled control)
        return Kinded(0, EXACT) if self.sampled else Kinded(None, UNAVAILABLE)

    @recomputes("current_exceeds_vmax")
    def current_exceeds(self) -> bool:
        ctrl = self.scenario.controller
        speed = self.peak("max_current_speed_mps")
        return bool(not ctrl.knows_current and ctrl.vmax_mps is not None and speed is not None
                    and speed > ctrl.vmax_mps * (1 + 1e-12))

    @recomputes("saturated_fraction_u", "saturated_fraction_r")
    def saturated(self, name: str) -> Any:
        """Time with the applied torque differing from the commanded one, from the samples."""
        if not (len(self.t) > 1 and self.t_last > 0):
            return Kinded(None, UNAVAILABLE)
        applied = "tau_u" if name.endswith("_u") else "tau_r"
        differs = self.log[applied][:-1] != self.log[applied + "_cmd"][:-1]
        return float(np.sum(np.diff(self.t)[differs])) / self.t_last

    @recomputes("control_samples")
    def control_samples(self) -> Any:
        rate = self.scenario.controller.sample_rate_hz
        return 0 if rate is None else Kinded(int(math.ceil(self.t_last / (1.0 / rate) - 1e-9)),
                                             APPROX)

    @recomputes("events_located", "events_capped")
    def jumps(self, name: str) -> Kinded:
        """Instants of located jumps, and of unlocated ones away from a current breakpoint
        (applied by the Zeno guard); each instant counts once."""
        if self.sampled:  # sampled control jumps only at sample instants: nothing to locate
            return Kinded(0, EXACT)
        from dpctl.pack import current_schedule

        breaks = {float(t) for t in current_schedule(self.scenario)[0][1:]}
        times = set()
        for tk, how in zip(self.log.event_column("t"), self.log.event_column("located"),
                           strict=True):
            located = TIMINGS[int(how)] == "located"
            if located == (name == "events_located") and (located or float(tk) not in breaks):
                times.add(float(tk))
        return Kinded(len(times), BOUND)


def recompute_metrics(log: LogData) -> tuple[dict[str, Any], dict[str, str]]:
    """Every registry metric from a log, in the registry's order; and how exact each is."""
    v = _View(log)
    m: dict[str, Any] = {}
    kinds: dict[str, str] = {}
    for metric in MX.METRICS:
        fn = RECOMPUTE.get(metric.name)
        got = fn(v) if fn is not None else Kinded(None, UNAVAILABLE)
        m[metric.name], kinds[metric.name] = got if isinstance(got, Kinded) else (got,
                                                                                   metric.log)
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
    return fa == fb or (rel > 0 and math.isclose(fa, fb, rel_tol=rel, abs_tol=rel * 1e-3))


def _metric_status(name: str, stored: Any, rec: Any, kind: str, full: bool,
                   switches_short: bool) -> tuple[str, str]:
    """(status, note) of a recomputed metric against the stored one."""
    both = stored is not None and rec is not None
    where = "falls on an instant the log does not hold" if full else None
    if rec is None and kind == UNAVAILABLE:
        return "n/a", "not in the log"
    if _same(stored, rec):
        return "equal", ""
    if kind == EXACT and _same(stored, rec, REL_TOL):
        return "close", "equal to float rounding"
    if switches_short and MX.get(name).from_events:
        return "lower", "the log holds only part of the events (event buffer full)"
    if kind == APPROX and both:
        return "approx", "interpolated between logged samples; exact only at full rate"
    if kind == UPPER and both and float(rec) >= float(stored) * (1 - REL_TOL):
        return "upper", (f"the minimum {where}" if where
                         else "an upper bound from the logged samples and events")
    if kind == BOUND and both and _at_most(rec, stored):
        return "lower", (f"the maximum {where}" if where
                         else "a lower bound from the logged samples and events")
    return "mismatch", "the log contradicts the stored value"


def _at_most(rec: Any, stored: Any) -> bool:
    """rec <= stored to float precision (key by key for mappings)."""
    try:
        if isinstance(rec, dict) and isinstance(stored, dict):
            return rec.keys() == stored.keys() and all(
                float(rec[k]) <= float(stored[k]) * (1 + REL_TOL) + 1e-12 for k in rec)
        return float(rec) <= float(stored) * (1 + REL_TOL) + 1e-300
    except (TypeError, ValueError):
        return False


def _unconfirmed_margin(c: CriterionResult, stored: dict[str, Any]) -> tuple[float, float]:
    """The margin of a criterion failed because the log cannot settle it: the smaller of the
    recomputed and the stored one, and never positive."""
    margin, norm = c.margin, c.margin_normalised
    sm, sn = stored.get("margin"), stored.get("margin_normalised")
    if sm is not None and sn is not None and sn < norm:
        margin, norm = float(sm), float(sn)
    return min(margin, 0.0), min(norm, 0.0)


def _criterion_checks(raw: Verdict, stored_c: dict[str, dict[str, Any]],
                      by_name: dict[str, MetricCheck]
                      ) -> tuple[list[CriterionResult], list[CriterionCheck]]:
    """Each recomputed criterion beside the stored one (failed where the log cannot settle a
    result the run disagrees with), and the stored criteria not judged from the log."""
    ccs: list[CriterionCheck] = []
    criteria: list[CriterionResult] = []
    for c in raw.criteria:
        sc = stored_c.get(c.name)
        mc = by_name.get(C.get(c.name).metric)
        mstatus = None if mc is None else mc.status
        limited = mstatus in ("lower", "upper", "approx")
        crit = c
        if sc is None:
            status = "new"
        elif bool(sc["passed"]) == c.passed and _same(sc.get("value"), c.value, REL_TOL):
            status = "agree"
        elif bool(sc["passed"]) == c.passed and limited:
            status = "limited"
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
            status = "mismatch"
        criteria.append(crit)
        sc = sc or {}
        ccs.append(CriterionCheck(
            c.name, None if not sc else bool(sc["passed"]), sc.get("value"), crit.passed,
            crit.value, crit.limit, status, crit.message, crit.margin, crit.margin_normalised,
            sc.get("margin")))
    judged = {c.name for c in raw.criteria}
    ccs += [CriterionCheck(name, bool(sc["passed"]), sc.get("value"), False, None,
                           sc.get("limit"), "missing",
                           "stored at run time but not judged from the log")
            for name, sc in stored_c.items() if name not in judged]
    return criteria, ccs


def _notes(log: LogData, short: bool) -> list[str]:
    """What the log's rate and contents mean for the recompute."""
    stored_m = log.stored_metrics
    if log.full_rate:
        notes = ["full-rate log (every integration step): metrics recomputed exactly"]
    else:
        sampled = getattr(log.scenario.controller, "sample_rate_hz", None) is not None
        entry = ("the entry time is interpolated between samples" if sampled
                 else "the entry time is exact")
        notes = [f"decimated log ({log.log_rate_hz:g} Hz, every {log.log_every_steps} "
                 f"steps of {log.dt_s:g} s): eps after entry, max error and peak torques "
                 f"are lower bounds from the samples; {entry}, and switches, dwell and "
                 "heading come exactly from the logged events. Set simulation.log_rate_hz "
                 "to 1/dt_s for a log that reproduces every metric"]
    if short:
        notes.append(f"the log holds {len(log.modes)} of {stored_m.get('switches')} mode "
                     "switches (the event buffer was full): event metrics are partial")
    if stored_m.get("heading_wraps"):
        notes.append(f"{stored_m['heading_wraps']} heading-error wraps happened at instants the "
                     "log does not hold")
    return notes


def recheck(log: LogData) -> Recheck:
    """Recompute metrics and verdict from a log and compare them with the stored run."""
    metrics, kinds = recompute_metrics(log)
    stored_m = log.stored_metrics
    short = len(log.modes) < int(stored_m.get("switches") or 0)
    checks = [MetricCheck(k, stored_m.get(k), metrics[k], kinds[k], *_metric_status(
        k, stored_m.get(k), metrics[k], kinds[k], log.full_rate, short)) for k in metrics]
    for k, v in stored_m.items():  # metrics of a newer kernel this module does not know
        if k not in metrics:
            metrics[k], kinds[k] = None, UNAVAILABLE
            checks.append(MetricCheck(k, v, None, UNAVAILABLE, "n/a",
                                      "not recomputed from the log"))
    raw = evaluate(log.scenario, metrics)
    criteria, ccs = _criterion_checks(
        raw, {c["name"]: c for c in log.stored_verdict.get("criteria", [])},
        {c.name: c for c in checks})
    verdict = Verdict(passed=all(c.passed for c in criteria), criteria=criteria,
                      notes=raw.notes)
    return Recheck(log, metrics, kinds, verdict, checks, ccs, _notes(log, short))


def check_log(path: Any) -> Recheck:
    """Read a log and recheck it (raises InputError for a bad file)."""
    from dpctl.log.reader import read_log

    return recheck(read_log(path))
