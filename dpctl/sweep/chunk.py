"""One chunk of a sweep, as a worker runs it: simulate its rows in one batch kernel call, judge
and flatten each row into a results record."""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dpctl import __version__
from dpctl.criteria import NAMES as CRITERIA
from dpctl.scenario.models import Scenario
from dpctl.sweep.columns import AxisLayout
from dpctl.trajectory import flat_metrics


@dataclass
class ChunkTask:
    """What a worker needs for one chunk: the rows' scenarios (already validated)."""

    chunk: int
    indices: list[int]
    scenario_ids: list[str]
    values: list[dict[str, Any]]
    scenarios: list[Scenario]
    scenario_jsons: list[str]
    log_failures: bool = False

    @classmethod
    def of_rows(cls, chunk: int, rows: list[Any], log_failures: bool) -> ChunkTask:
        """The task of built rows (`dpctl.sweep.models.Row`)."""
        return cls(chunk, [r.index for r in rows], [r.scenario_id for r in rows],
                   [r.values for r in rows], [r.scenario for r in rows],
                   [r.scenario_json for r in rows], log_failures)


@dataclass
class ChunkResult:
    chunk: int
    records: list[dict[str, Any]]
    logs: dict[str, bytes] = field(default_factory=dict)
    dpctl_version: str = __version__
    seconds: float = 0.0
    steps: int = 0


def criterion_columns(verdict: Any) -> dict[str, Any]:
    """`pass_<c>` and `margin_<c>` of every criterion (None where unchecked), and `margin`."""
    by_name = {c.name: c for c in verdict.criteria}
    out: dict[str, Any] = {}
    for name in CRITERIA:
        c = by_name.get(name)
        out[f"pass_{name}"] = None if c is None else c.passed
        out[f"margin_{name}"] = None if c is None else float(c.margin)
    out["margin"] = float(verdict.margin)
    return out


def row_record(index: int, sid: str, values: dict[str, Any], scenario: Scenario,
               mvec: Any, scenario_json: str, layout: AxisLayout | None = None
               ) -> dict[str, Any]:
    """One results row (`dpctl.sweep.store.table_schema`): what `dpctl run` computes."""
    from dpctl.simulate import metrics_from_vector
    from dpctl.verdict import evaluate

    metrics = metrics_from_vector(mvec)
    verdict = evaluate(scenario, metrics)
    rec: dict[str, Any] = {"index": index, "name": scenario.name, "scenario_id": sid}
    rec.update((layout or AxisLayout()).cells(values, scenario))
    rec["passed"] = verdict.passed
    rec["failed"] = verdict.failed
    rec.update(criterion_columns(verdict))
    rec["eps_limit_m"] = float(scenario.eps_m)
    rec["enter_limit_s"] = float(scenario.enter_within_s)
    rec.update(flat_metrics(metrics))
    rec["notes"] = list(verdict.notes)
    rec["scenario_json"] = scenario_json
    return rec


def run_chunk(task: ChunkTask, layout: AxisLayout | None = None) -> ChunkResult:
    """Simulate one chunk in one batch call into the kernel; judge and flatten every row."""
    from dpctl.pack import pack
    from dpctl.simulate import simulate_packed

    t0 = time.perf_counter()
    mvecs = simulate_packed([pack(s) for s in task.scenarios])
    records = [
        row_record(i, sid, vals, s, m, sj, layout)
        for i, sid, vals, s, m, sj in zip(task.indices, task.scenario_ids, task.values,
                                          task.scenarios, mvecs, task.scenario_jsons,
                                          strict=True)
    ]
    logs = {}
    if task.log_failures:
        for rec, s in zip(records, task.scenarios, strict=True):
            if not rec["passed"]:
                logs[s.name] = failure_log_bytes(s)
    steps = int(sum(r["steps"] for r in records))
    return ChunkResult(task.chunk, records, logs, __version__, time.perf_counter() - t0, steps)


def failure_log_bytes(scenario: Scenario) -> bytes:
    """The MCAP log `dpctl run` would write for this scenario, as bytes."""
    from dpctl.run import run_loaded

    with tempfile.TemporaryDirectory(prefix="dpctl-sweep-") as d:
        res = run_loaded(scenario, d)
        assert res.log is not None
        return Path(res.log).read_bytes()
