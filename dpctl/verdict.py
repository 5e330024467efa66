"""Pass/fail criteria of eps-practical stability, judged on a run's metrics.

Metrics come from every integration step (see `dpctl.simulate.metrics_from_vector`); this module
only compares them with the scenario's limits, so the same verdict follows from a single run, a
sweep row or a log.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from dpctl import criteria
from dpctl.criteria import Criterion
from dpctl.scenario.models import Scenario


@dataclass(frozen=True)
class CriterionResult:
    """One criterion: measured value against its limit, and by how much it holds.

    `margin` is signed, in the criterion's unit (positive passes), `margin_normalised` is the
    margin divided by the limit; see `dpctl.criteria` for the margins of missing values.
    """

    name: str
    passed: bool
    value: float | None
    limit: float | None
    message: str
    margin: float
    margin_normalised: float


@dataclass
class Verdict:
    """All criteria of one run, plus notes on why the paper's guarantees may not apply.

    Attributes
    ----------
    passed : bool
        True when every criterion passed.
    criteria : list of CriterionResult
    notes : list of str
    """

    passed: bool
    criteria: list[CriterionResult]
    notes: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[str]:
        return [c.name for c in self.criteria if not c.passed]

    @property
    def margin(self) -> float:
        """The run's margin: the smallest normalised margin of its criteria (> 0 passes)."""
        return min((c.margin_normalised for c in self.criteria), default=math.inf)

    @property
    def tightest(self) -> str | None:
        """The criterion whose normalised margin is the run's margin."""
        if not self.criteria:
            return None
        return min(self.criteria, key=lambda c: c.margin_normalised).name

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "margin": self.margin,
            "criteria": [asdict(c) for c in self.criteria],
            "notes": list(self.notes),
        }


def guarantee_notes(scenario: Scenario, metrics: dict[str, Any]) -> list[str]:
    """Reasons the paper's theorems do not cover this run (the verdict says so, not a crash)."""
    notes = []
    c = scenario.controller
    g = c.gains
    if g.k3 <= 1:
        notes.append(f"k3 = {g.k3} <= 1: gamma2/gamma3 cannot overcome the current; the paper's "
                     "guarantees are void (expect a stall or chattering at the ball's edge)")
    bad = [n for n in ("k1", "k2", "k4", "k5", "ku", "kr") if getattr(g, n) <= 0]
    if bad:
        notes.append(f"gains {', '.join(bad)} <= 0: outside the paper's constraints")
    if not c.knows_current and c.vmax_mps is not None:
        peak = metrics.get("max_current_speed_mps") or 0.0
        if metrics.get("current_exceeds_vmax") or peak > c.vmax_mps * (1 + 1e-12):
            notes.append(f"the current ({peak:.4g} m/s) exceeds the controller's bound vmax_mps "
                         f"= {c.vmax_mps:g}: the guarantees are void (a stall near |r| = "
                         "(Vc - Vn) / k1 is expected)")
    if metrics.get("events_capped", 0):
        notes.append(f"{metrics['events_capped']} jumps exceeded the Zeno guard "
                     "(simulation.max_events_per_s) and were applied at step ends: the run "
                     "chatters, and its outcome depends on the integrator")
    kept, total = metrics.get("sigma3_intervals"), metrics.get("sigma3_intervals_total")
    if isinstance(kept, int) and isinstance(total, int) and total > kept:
        notes.append(f"sigma3_intervals is capped: the heading median and max use the first "
                     f"{kept} of {total} sigma=3 intervals")
    return notes


class _Ctx(dict[str, Any]):
    """Template values: the given ones, then the run's metrics (a missing number prints nan)."""

    def __init__(self, metrics: dict[str, Any], **given: Any):
        super().__init__(given)
        self.metrics = metrics

    def __missing__(self, key: str) -> Any:
        v = self.metrics.get(key)
        return math.nan if v is None else v


def _message(c: Criterion, scenario: Scenario, metrics: dict[str, Any], value: float | None,
             limit: float, passed: bool) -> str:
    if value is None:
        template = c.message_none
    elif not passed and c.message_failed is not None:
        template = c.message_failed
    else:
        template = c.message
    return template.format_map(_Ctx(metrics, value=value, limit=limit, unit=c.unit,
                                    r0_m=scenario.controller.r0_m))


def _margin(c: Criterion, scenario: Scenario, metrics: dict[str, Any], value: float | None,
            limit: float, passed: bool) -> float:
    """Signed margin in the criterion's unit; positive iff passed (see dpctl.criteria)."""
    if c.margin_of is not None:
        m = c.margin_of(scenario, metrics)
    elif value is not None:
        m = c.raw_margin(value, limit)
    elif c.after_entry and metrics.get("t_entry_s") is None:
        m = limit * criteria.normalised(criteria.entry_margin_s(scenario, metrics),
                                        float(scenario.enter_within_s))
    elif c.none_passes and c.relation == "lower":
        m = c.raw_margin(float(scenario.simulation.duration_s), limit)
    else:
        m = -limit
    if passed:
        return max(m, 0.0) if math.isfinite(m) else abs(limit)
    if m < 0 and math.isfinite(m):
        return m
    if metrics.get("diverged"):
        return limit * criteria.normalised(criteria.finite_margin_s(scenario, metrics),
                                           float(scenario.simulation.duration_s))
    return -abs(limit) if limit != 0 else -1.0


def judge(c: Criterion, scenario: Scenario, metrics: dict[str, Any]) -> CriterionResult | None:
    """One criterion on one run's metrics.

    Parameters
    ----------
    c
        The criterion (an entry of `dpctl.criteria.CRITERIA`).
    scenario
        The scenario that sets its limit.
    metrics
        The run's named metrics (`dpctl.simulate.metrics_from_vector`, or recomputed from a log).

    Returns
    -------
    CriterionResult or None
        The result with its margins; None when the scenario does not check this criterion.
    """
    limit = c.limit(scenario)
    if limit is None:
        return None
    value = c.value(metrics)
    if c.holds_of is not None:
        passed = c.holds_of(metrics)
    elif value is None:
        passed = c.none_passes
    else:
        passed = c.holds(value, limit)
    if c.requires_finite and metrics["diverged"]:
        passed = False
    margin = _margin(c, scenario, metrics, value, limit, passed)
    return CriterionResult(
        c.name, passed, value, limit, _message(c, scenario, metrics, value, limit, passed),
        margin, criteria.normalised(margin, limit),
    )


def evaluate(scenario: Scenario, metrics: dict[str, Any]) -> Verdict:
    """Judge a run's metrics against the scenario's criteria (`dpctl.criteria.CRITERIA`).

    Parameters
    ----------
    scenario
        The validated scenario (its limits, r0, horizon and step).
    metrics
        The run's named metrics, from the kernel (`Trajectory.metrics`, a sweep row) or
        recomputed from a log; the same metrics give the same verdict, bit for bit.

    Returns
    -------
    Verdict
        Every criterion the scenario checks, in registry order, each with its signed and
        normalised margin; `Verdict.margin` is the smallest normalised margin (> 0 passes).
    """
    results = [r for c in criteria.CRITERIA
               if (r := judge(c, scenario, metrics)) is not None]
    return Verdict(
        passed=all(r.passed for r in results), criteria=results,
        notes=guarantee_notes(scenario, metrics),
    )
