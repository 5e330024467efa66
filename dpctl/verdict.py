"""Pass/fail criteria of eps-practical stability, judged on a run's metrics.

Metrics come from every integration step (see `dpctl.simulate.metrics_from_vector`); this module
only compares them with the scenario's limits, so the same verdict follows from a single run, a
sweep row or a log.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from dpctl.scenario.models import Scenario


@dataclass(frozen=True)
class CriterionResult:
    """One criterion: measured value against its limit."""

    name: str
    passed: bool
    value: float | None
    limit: float | None
    message: str


@dataclass
class Verdict:
    """All criteria of one run, plus notes on why the paper's guarantees may not apply."""

    passed: bool
    criteria: list[CriterionResult]
    notes: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[str]:
        return [c.name for c in self.criteria if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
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


def _fmt(v: float | None, unit: str) -> str:
    return "n/a" if v is None else f"{v:.4g} {unit}".strip()


def evaluate(scenario: Scenario, metrics: dict[str, Any]) -> Verdict:
    """Judge a run's metrics against the scenario's criteria."""
    crit = scenario.criteria
    results: list[CriterionResult] = []

    diverged = bool(metrics["diverged"])
    results.append(CriterionResult(
        "finite", not diverged, metrics["t_stop_s"], scenario.simulation.duration_s,
        f"diverged ({metrics['status']}) at t = {metrics['t_stop_s']:.4g} s" if diverged
        else "the run stayed finite and inside the sanity radius",
    ))

    t_entry = metrics["t_entry_s"]
    limit = scenario.enter_within_s
    ok = t_entry is not None and t_entry <= limit
    results.append(CriterionResult(
        "enter_within_s", ok, t_entry, limit,
        f"entered B(0, r0) at {_fmt(t_entry, 's')} (limit {limit:g} s)" if t_entry is not None
        else f"never entered B(0, r0 = {scenario.controller.r0_m:g} m) "
             f"(final error {metrics['final_error_m']:.4g} m)",
    ))

    eps = scenario.eps_m
    eps_run = metrics["eps_after_entry_m"]
    ok = eps_run is not None and eps_run <= eps and not diverged
    results.append(CriterionResult(
        "eps_m", ok, eps_run, eps,
        f"max |r| after entry {_fmt(eps_run, 'm')} (limit eps = {eps:g} m)" if eps_run is not None
        else "never entered, so never held inside eps",
    ))

    if crit.heading_tol_deg is not None:
        tol = math.radians(crit.heading_tol_deg)
        med = metrics["heading_end_sigma3_median_rad"]
        ok = med is not None and med <= tol
        results.append(CriterionResult(
            "heading_tol_deg", ok, None if med is None else math.degrees(med),
            crit.heading_tol_deg,
            f"median |psi| at the end of sigma=3 intervals {math.degrees(med):.4g} deg "
            f"(limit {crit.heading_tol_deg:g} deg)" if med is not None
            else "no sigma=3 interval, so the heading was never regulated",
        ))

    if crit.min_dwell_s is not None:
        dwell = metrics["min_dwell_s"]
        ok = dwell is None or dwell >= crit.min_dwell_s
        results.append(CriterionResult(
            "min_dwell_s", ok, dwell, crit.min_dwell_s,
            f"shortest dwell between switches {_fmt(dwell, 's')} (limit {crit.min_dwell_s:g} s)"
            if dwell is not None else "fewer than two switches: no dwell to judge",
        ))

    for name, key, unit in (("max_tau_u", "peak_tau_u", "N"), ("max_tau_r", "peak_tau_r", "N m")):
        lim = getattr(crit, name)
        if lim is None:
            continue
        val = metrics[key]
        results.append(CriterionResult(
            name, val <= lim, val, lim, f"peak |{key[5:]}| {val:.4g} {unit} (limit {lim:g} {unit})"
        ))

    return Verdict(
        passed=all(r.passed for r in results), criteria=results,
        notes=guarantee_notes(scenario, metrics),
    )
