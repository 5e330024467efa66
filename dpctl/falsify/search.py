"""The search loop: ask a generation, build its scenarios, evaluate them as one batch, tell.

The objective is the smallest normalised margin over the targeted criteria (`margins.py`); a
counterexample is a candidate for which a targeted criterion fails. The loop stops at the
budget, or after the generation holding the first counterexample when `until_first`.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpctl.criteria import NAMES
from dpctl.errors import InputError, Problem
from dpctl.falsify.adversary import SearchSpace
from dpctl.falsify.batch import InvalidCandidateError
from dpctl.falsify.margins import search_value
from dpctl.falsify.methods import Stop, make_method
from dpctl.falsify.tables import METRIC_COLUMNS, evaluation_cells

#: evaluates a batch of scenario mappings for the targets (see `batch.BatchEvaluator`)
Evaluator = Callable[[list[dict[str, Any]], list[str] | None], list[dict[str, Any]]]

@dataclass
class SearchRun:
    """One finished search: every evaluation in order."""

    method: str
    seed: int
    budget: int
    population: int
    objective: str = "averaged"
    records: list[dict[str, Any]] = field(default_factory=list)
    generations: int = 0
    seconds: float = 0.0
    sim_seconds: float = 0.0  # wall time inside batch evaluations

    @property
    def sims(self) -> int:
        return len(self.records)

    @property
    def best(self) -> dict[str, Any] | None:
        """The evaluation with the smallest margin (the first of equals)."""
        if not self.records:
            return None
        return min(self.records, key=lambda r: (r["margin"], r["eval"]))

    @property
    def first_counterexample(self) -> dict[str, Any] | None:
        return next((r for r in self.records if r["counterexample"]), None)

    def best_so_far(self) -> np.ndarray:
        """Best margin after each simulation (for the convergence figure)."""
        return np.minimum.accumulate(np.array([r["margin"] for r in self.records], float))

    def to_dict(self) -> dict[str, Any]:
        best, first = self.best, self.first_counterexample
        return {
            "method": self.method, "seed": self.seed, "budget": self.budget,
            "population": self.population, "simulations": self.sims,
            "best_margin": None if best is None else best["margin"],
            "best_eval": None if best is None else best["eval"],
            "best_eps_after_entry_m": None if best is None else best["eps_after_entry_m"],
            "counterexample": first is not None,
            "first_counterexample_eval": None if first is None else first["eval"],
            "first_counterexample_simulations": None if first is None else first["eval"] + 1,
            "seconds": self.seconds,
            "simulations_per_s": self.sims / self.seconds if self.seconds > 0 else None,
        }


def _record(run: SearchRun, gen: int, u: np.ndarray, phys: dict[str, Any],
            row: dict[str, Any]) -> dict[str, Any]:
    """One evaluation for the table, from the worker's results row."""
    rec: dict[str, Any] = {
        "eval": run.sims, "method": run.method, "seed": run.seed, "generation": gen,
        "name": row["name"], "u": [float(x) for x in u],
    }
    rec.update(evaluation_cells(phys))
    rec["margin"] = row["objective"]
    rec["counterexample"] = row["counterexample"]
    rec["passed"] = row["passed"]
    rec["failed"] = row["failed"]
    for c in NAMES:
        rec[f"margin_{c}"] = row.get(f"margin_{c}")
        rec[f"margin_normalised_{c}"] = row.get(f"margin_normalised_{c}")
    for k in METRIC_COLUMNS:
        rec[k] = row.get(k)
    rec["scenario_json"] = row["scenario_json"]
    return rec


def _progress_line(run: SearchRun, name: str) -> str:
    best, first = run.best, run.first_counterexample
    return (f"falsify {name} [{run.method}, seed {run.seed}]: {run.sims}/{run.budget} sims, "
            f"best margin {best['margin'] if best else math.nan:+.4f}"
            + (f", counterexample at sim {first['eval'] + 1}" if first else ""))


def _evaluate(space: SearchSpace, evaluator: Evaluator, datas: list[dict[str, Any]]
              ) -> list[dict[str, Any]]:
    """The evaluator's rows; an invalid candidate is an input error of the adversary."""
    try:
        return evaluator(datas, space.spec.targets)
    except InvalidCandidateError as exc:
        smap = space.loaded.smap
        line, col = smap.position(("falsify", "adversary"), key=True)
        raise InputError([Problem(smap.file, line, col, "falsify.adversary", (
            f"the adversary chose an invalid scenario: {exc.message}; narrow the ranges"))]
        ) from None


def run_search(
    space: SearchSpace, evaluator: Evaluator, *, method: str,
    budget: int, seed: int, population: int | None = None, sigma0: float = 0.5,
    objective: str = "averaged", until_first: bool = False, progress: bool = False,
    stream: Any = None,
) -> SearchRun:
    """Search `space` with `method` for at most `budget` simulations.

    `objective` names what the optimiser ranks by (`margins.OBJECTIVES`); each record's
    ``margin`` and counterexample flag are the criteria's own whatever it is.
    """
    opt = make_method(method, space.dim, seed, population, sigma0)
    run = SearchRun(method, seed, budget, opt.population, objective=objective)
    name = space.spec.name
    out = stream if stream is not None else sys.stderr
    t0 = time.perf_counter()
    last = [t0]

    def evaluate(x: np.ndarray) -> np.ndarray:
        if run.sims >= budget:
            raise Stop
        gen = run.generations
        x = np.asarray(x, dtype=float)[: budget - run.sims]
        phys = [space.physical(u) for u in x]
        datas = [space.data_of(p, f"{name}-{method}-{run.sims + i:06d}", (
            f"evaluation {run.sims + i} of falsification {name} ({method}, seed {seed}, "
            f"generation {gen})")) for i, p in enumerate(phys)]
        ts = time.perf_counter()
        rows = _evaluate(space, evaluator, datas)
        run.sim_seconds += time.perf_counter() - ts
        ranks = []
        for u, p, row in zip(x, phys, rows, strict=True):
            rec = _record(run, gen, u, p, row)
            rec["rank"] = search_value(objective, row, space.spec.targets)
            ranks.append(rec["rank"])
            run.records.append(rec)
        run.generations += 1
        stop = run.sims >= budget or (until_first and run.first_counterexample is not None)
        if progress and (stop or time.perf_counter() - last[0] >= 2.0):
            last[0] = time.perf_counter()
            out.write(_progress_line(run, name) + "\n")
            out.flush()
        if stop:
            raise Stop
        return np.array(ranks, dtype=float)

    with contextlib.suppress(Stop):
        opt.run(evaluate)
    run.seconds = time.perf_counter() - t0
    return run
