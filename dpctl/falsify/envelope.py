"""Operating envelopes: per axis value, the largest limit value for which the scenario passes.

For every axis value a coarse pre-scan of `prescan` evenly spaced limit values (lo and hi
included) comes first; the bound is bracketed between the last pass below the first fail and
that fail, then bisected until the bracket is at most `tolerance` wide. All axis values' points
of one step go to the kernel as one batch. A pass above a fail in the pre-scan is a non-monotone
bracket: it is reported (the bound is then the first failure from below, not the largest pass).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.falsify.batch import InvalidCandidateError
from dpctl.falsify.models import EnvelopeSpec, Loaded
from dpctl.falsify.search import Evaluator
from dpctl.scenario.loader import error_message, error_path
from dpctl.scenario.models import Scenario
from dpctl.sweep.expand import apply_values, axis_list

#: bisection steps at most (the tolerance is at least 1e-9 of the range: about 30 suffice)
MAX_STEPS = 64


def axis_values(spec: EnvelopeSpec) -> list[Any]:
    vals = axis_list(spec.axis)
    assert vals is not None
    return vals


def envelope_data(loaded: Loaded, a: Any, b: float, name: str) -> dict[str, Any]:
    """The scenario mapping of one envelope point (axis value a, limit value b)."""
    spec: EnvelopeSpec = loaded.spec
    data = apply_values(loaded.base_data, {spec.axis.path: a, spec.limit.path: float(b)})
    data["name"] = name
    data["description"] = f"envelope {loaded.name}: {spec.axis.path} = {a}, " \
                          f"{spec.limit.path} = {b:.12g}"
    return data


#: most axis values an envelope may have (each is a bracketing and a bisection of its own)
MAX_AXIS_VALUES = 1000


def check_envelope(loaded: Loaded) -> None:
    """At most `MAX_AXIS_VALUES` axis values, and every one with the limit at lo and at hi
    must be a valid scenario."""
    spec: EnvelopeSpec = loaded.spec
    values = axis_values(spec)
    if len(values) > MAX_AXIS_VALUES:
        line, col = loaded.smap.position(("envelope", "axis", "range"))
        raise InputError([Problem(loaded.file, line, col, "envelope.axis", (
            f"{len(values):,} axis values; an envelope takes at most {MAX_AXIS_VALUES:,} (each "
            "is searched by bisection of its own): use a larger step or fewer values"))])
    problems = []
    for a in values:
        for b in spec.limit.range:
            try:
                Scenario.model_validate(envelope_data(loaded, a, b, loaded.name))
            except ValidationError as exc:
                e = exc.errors(include_url=False)[0]
                where = error_path(e)
                sec = "axis" if where.startswith(spec.axis.path) else "limit"
                line, col = loaded.smap.position(("envelope", sec, "range") if sec == "limit"
                                                 else ("envelope", sec))
                problems.append(Problem(loaded.file, line, col, f"envelope.{sec}", (
                    f"{spec.axis.path} = {a}, {spec.limit.path} = {b:g} is not a valid "
                    f"scenario: {where}: {error_message(dict(e))}")))
                break
        if problems:
            break
    if problems:
        raise InputError(problems)


@dataclass
class Column:
    """The search along the limit at one axis value."""

    axis_value: Any
    lo: float | None = None  # largest value known to pass (below the first fail)
    hi: float | None = None  # smallest value known to fail
    status: str = "bracketed"  # bracketed | passes_everywhere | fails_at_lo
    non_monotone: bool = False
    anomalies: list[float] = field(default_factory=list)  # passes above the first fail

    def row(self, tol: float) -> dict[str, Any]:
        return {"axis_value": self.axis_value, "bound": self.lo,
                "first_fail": self.hi, "status": self.status,
                "width": None if self.lo is None or self.hi is None else self.hi - self.lo,
                "converged": self.status != "bracketed" or (
                    self.hi is not None and self.lo is not None and self.hi - self.lo <= tol),
                "non_monotone": self.non_monotone,
                "passes_above_fail": list(self.anomalies)}


@dataclass
class EnvelopeResult:
    rows: list[dict[str, Any]]
    points: list[dict[str, Any]]
    iterations: int
    seconds: float


def run_envelope(loaded: Loaded, evaluator: Evaluator,
                 progress: Callable[[str], None] | None = None) -> EnvelopeResult:
    """Pre-scan, bracket and bisect every axis value (one kernel batch per step)."""
    spec: EnvelopeSpec = loaded.spec
    lo, hi = spec.limit.range
    tol = spec.limit.tolerance
    cols = [Column(a) for a in axis_values(spec)]
    points: list[dict[str, Any]] = []
    t0 = time.perf_counter()

    def judge(pairs: list[tuple[int, float]], phase: str, it: int) -> list[bool]:
        datas = [envelope_data(loaded, cols[i].axis_value, b,
                               f"{loaded.name}-{len(points) + k:06d}")
                 for k, (i, b) in enumerate(pairs)]
        try:
            rows = evaluator(datas, spec.targets)
        except InvalidCandidateError as exc:
            line, col = loaded.smap.position(("envelope", "limit", "range"))
            raise InputError([Problem(loaded.file, line, col, "envelope.limit.range", (
                f"a point inside the range is not a valid scenario: {exc.message}"))]) from None
        out = []
        for (i, b), row in zip(pairs, rows, strict=True):
            ok = not row["counterexample"]
            points.append({"axis_value": cols[i].axis_value, "limit_value": float(b),
                           "passed": ok, "margin": row["objective"], "phase": phase,
                           "iteration": it, "failed": row["failed"],
                           "eps_after_entry_m": row["eps_after_entry_m"]})
            out.append(ok)
        return out

    grid = [float(v) for v in np.linspace(lo, hi, spec.limit.prescan)]
    pairs = [(i, b) for i in range(len(cols)) for b in grid]
    ok = judge(pairs, "prescan", 0)
    for i, c in enumerate(cols):
        res = ok[i * len(grid):(i + 1) * len(grid)]
        first = next((k for k, r in enumerate(res) if not r), None)
        if first is None:
            c.status, c.lo = "passes_everywhere", hi
        elif first == 0:
            c.status, c.hi = "fails_at_lo", lo
        else:
            c.lo, c.hi = grid[first - 1], grid[first]
        if first is not None:
            c.anomalies = [grid[k] for k in range(first + 1, len(grid)) if res[k]]
            c.non_monotone = bool(c.anomalies)
    it = 0
    while it < MAX_STEPS:
        active = [i for i, c in enumerate(cols) if c.status == "bracketed"
                  and c.hi is not None and c.lo is not None and c.hi - c.lo > tol]
        if not active:
            break
        it += 1
        mids = [(i, 0.5 * (cols[i].lo + cols[i].hi)) for i in active]  # type: ignore[operator]
        for (i, b), passed in zip(mids, judge(mids, "bisect", it), strict=True):
            if passed:
                cols[i].lo = b
            else:
                cols[i].hi = b
        if progress is not None:
            progress(f"envelope {loaded.name}: bisection step {it}, {len(active)} brackets "
                     f"wider than {tol:g}")
    return EnvelopeResult([c.row(tol) for c in cols], points, it, time.perf_counter() - t0)


def paper_bound(loaded: Loaded) -> tuple[float | None, str]:
    """The limit the paper's guarantee implies for a current-speed envelope, and its label."""
    base = Scenario.model_validate(loaded.base_data)
    c = base.controller
    if loaded.spec.limit.path != "current.speed_mps":
        return None, ""
    if not c.knows_current and c.vmax_mps is not None:
        return c.vmax_mps, f"paper: guaranteed for speeds <= vmax = {c.vmax_mps:g} m/s"
    return None, "paper: no speed bound for a known constant current"
