"""Counterexample-guided tuning: tune on a hard set, falsify, add what breaks, repeat.

Round r tunes the parameters on the hard set H with a method of the falsifier's registry over
the unit cube of the parameters (each generation one kernel batch of candidates x cases): it
minimises the total shortfall of the failing cases while any fails, then maximises the worst
margin over H (the smallest normalised margin of the targeted criteria over every case; see
`rank`). Then the
falsifier searches the adversary against the round's best parameters; every counterexample it
finds (the worst `cases_per_round` per search) joins H. The loop ends when a round's searches
find nothing and the parameters pass every case of H (they survived), when the searches find
nothing but some case still fails (no parameters within the bounds were found that pass the
set), or after `rounds` rounds. Every random draw derives from the file's seeds, never from
the number of workers, so the same file gives the same result on any worker count.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpctl.criteria import NAMES
from dpctl.falsify.margins import counterexample, objective
from dpctl.falsify.methods import Stop, make_method
from dpctl.falsify.search import SearchRun, run_search
from dpctl.tune.models import ROUND_SEED_STRIDE, LoadedTune
from dpctl.tune.space import current_values, decode, with_values

Evaluator = Callable[[list[dict[str, Any]], list[str] | None], list[dict[str, Any]]]


@dataclass
class Case:
    """One scenario of the hard set; the tuned paths are overwritten by each candidate."""

    label: str
    origin: str
    data: dict[str, Any]
    targets: list[str] | None  # None: every criterion of the scenario


@dataclass
class Score:
    """A parameter set judged on the hard set."""

    values: dict[str, Any]
    margins: list[float]  # per case, the smallest normalised margin of its targets
    failed: list[bool]  # per case, whether a targeted criterion failed

    @property
    def worst(self) -> float:
        return min(self.margins) if self.margins else math.inf

    @property
    def n_failed(self) -> int:
        return sum(self.failed)


@dataclass
class Round:
    """One round: the tuned parameters, their score on the set, what the falsifier found."""

    index: int
    cases: int  # size of the hard set the round tuned on
    score: Score
    candidates: int
    tuning_sims: int
    tuning_s: float
    searches: list[SearchRun] = field(default_factory=list)
    added: list[str] = field(default_factory=list)  # labels of the cases added

    @property
    def falsifier_sims(self) -> int:
        return sum(s.sims for s in self.searches)

    @property
    def found(self) -> bool:
        return any(s.first_counterexample is not None for s in self.searches)


@dataclass
class TuneResult:
    start: dict[str, Any]
    final: Score
    cases: list[Case]
    rounds: list[Round]
    survived: bool
    reason: str
    seconds: float
    start_score: Score  # the start parameters on the final set

    @property
    def simulations(self) -> int:
        return sum(r.tuning_sims + r.falsifier_sims for r in self.rounds)


def case_outcome(row: dict[str, Any], targets: list[str] | None) -> tuple[float, bool]:
    """(smallest normalised margin of the targets, a target failed) of a results row."""
    judged = {c: (bool(row[f"pass_{c}"]), float(row[f"margin_normalised_{c}"])) for c in NAMES
              if row.get(f"pass_{c}") is not None}
    return objective(judged, targets), counterexample(judged, targets)


def score_batch(ev: Evaluator, cases: list[Case], candidates: list[dict[str, Any]],
                name: str) -> list[Score]:
    """Each candidate's score on every case: one kernel batch of candidates x cases."""
    datas = []
    for i, values in enumerate(candidates):
        for j, c in enumerate(cases):
            d = with_values(c.data, values)
            d["name"], d["description"] = f"{name}-c{i:05d}-{j:05d}", c.origin
            datas.append(d)
    rows = ev(datas, None)
    out = []
    for i, values in enumerate(candidates):
        res = [case_outcome(rows[i * len(cases) + j], c.targets) for j, c in enumerate(cases)]
        out.append(Score(values, [m for m, _ in res], [f for _, f in res]))
    return out


def rank(s: Score) -> float:
    """What the optimiser minimises: while some case fails, the total shortfall (the sum of
    the failing cases' negative margins), so that every failing case pulls; once every case
    passes, minus the worst margin. The two meet at 0, so the ranking is continuous; the
    worst margin alone would let one case's margin hide any number of failures."""
    shortfall = sum(-m for m in s.margins if m < 0)
    if shortfall > 0:
        return float(shortfall)
    return -s.worst if math.isfinite(s.worst) else 0.0


def tune_round(loaded: LoadedTune, ev: Evaluator, cases: list[Case], incumbent: dict[str, Any],
               r: int) -> tuple[Score, int, int]:
    """The best parameters on `cases` by `rank` (the incumbent kept unless beaten), the
    candidates tried and the simulations run."""
    spec = loaded.spec
    best = score_batch(ev, cases, [incumbent], f"{spec.name}-r{r}")[0]
    tried = [1]
    budget = spec.search.budget

    def evaluate(x: np.ndarray) -> np.ndarray:
        nonlocal best
        if tried[0] >= budget:
            raise Stop
        x = np.asarray(x, float)[: budget - tried[0]]
        scores = score_batch(ev, cases, [decode(spec.parameters, u) for u in x],
                             f"{spec.name}-r{r}-g{tried[0]}")
        tried[0] += len(scores)
        for s in scores:
            if rank(s) < rank(best):
                best = s
        if tried[0] >= budget:
            raise Stop
        return np.array([rank(s) for s in scores])

    s = spec.search
    method = make_method(s.method, len(spec.parameters), s.seed + r, s.population, s.sigma0,
                         purpose="tune")
    with contextlib.suppress(Stop):
        method.run(evaluate)
    return best, tried[0], tried[0] * len(cases)


def adversary_for(loaded: LoadedTune, values: dict[str, Any]) -> Any:
    """The adversary's search space with the tuned paths at `values`."""
    from dpctl.falsify.adversary import build_problem

    assert loaded.adversary is not None
    return build_problem(dataclasses.replace(
        loaded.adversary, base_data=with_values(loaded.adversary.base_data, values)))


def falsify(loaded: LoadedTune, ev: Evaluator, values: dict[str, Any], seeds: list[int],
            progress: bool = False) -> list[SearchRun]:
    """The falsifier's searches against `values`, each stopping after the generation that holds
    its first counterexample."""
    f = loaded.spec.falsifier
    space = adversary_for(loaded, values)
    return [run_search(space, ev, method=f.method, budget=f.budget, seed=seed,
                       population=f.population, sigma0=f.sigma0, objective=f.objective,
                       until_first=True, progress=progress) for seed in seeds]


def round_seeds(loaded: LoadedTune, r: int) -> list[int]:
    f = loaded.spec.falsifier
    return [f.seed + ROUND_SEED_STRIDE * r + i for i in range(f.seeds)]


def _new_cases(loaded: LoadedTune, r: int, runs: list[SearchRun]) -> list[Case]:
    """The worst counterexamples of each search, as cases."""
    out = []
    k = loaded.spec.cases_per_round
    for run in runs:
        found = sorted((rec for rec in run.records if rec["counterexample"]),
                       key=lambda rec: (rec["margin"], rec["eval"]))[:k]
        out += [Case(f"r{r}-s{run.seed}-e{rec['eval']}", (
            f"counterexample of round {r}'s parameters: {run.method} (seed {run.seed}), "
            f"evaluation {rec['eval']}, margin {rec['margin']:+.6g}"),
            json.loads(rec["scenario_json"]), loaded.spec.targets) for rec in found]
    return out


def initial_cases(loaded: LoadedTune) -> list[Case]:
    """The base, the fixed set, and `samples` uniform draws of the adversary."""
    spec = loaded.spec
    cases = [Case("base", "the base scenario", loaded.base_data, spec.targets)]
    cases += [Case(label, origin, data, targets) for label, origin, data, targets in loaded.fixed]
    if loaded.adversary is not None and spec.samples:
        space = adversary_for(loaded, {})
        u = np.random.default_rng([spec.search.seed, 7]).random((spec.samples, space.dim))
        cases += [Case(f"sample-{i}", f"adversary draw {i} (uniform, seed {spec.search.seed})",
                       space.data_of(space.physical(x), f"{spec.name}-sample-{i}", ""),
                       spec.targets) for i, x in enumerate(u)]
    return cases


def _say(progress: bool, msg: str) -> None:
    if progress:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()


def run_tuning(loaded: LoadedTune, ev: Evaluator, progress: bool = False) -> TuneResult:
    """The counterexample-guided loop (see the module's docstring)."""
    spec = loaded.spec
    t0 = time.perf_counter()
    start = current_values(spec.parameters, loaded.base_data)
    cases = initial_cases(loaded)
    values, rounds = start, []
    reason = f"the falsifier still found counterexamples after {spec.rounds} round(s)"
    survived = False
    for r in range(spec.rounds):
        ts = time.perf_counter()
        score, n_cand, n_sims = tune_round(loaded, ev, cases, values, r)
        values = score.values
        rnd = Round(r, len(cases), score, n_cand, n_sims, time.perf_counter() - ts)
        rounds.append(rnd)
        _say(progress, f"tune {spec.name} round {r}: worst margin {score.worst:+.4f} over "
             f"{len(cases)} case(s), {score.n_failed} failing ({n_sims} sims)")
        if loaded.adversary is None:
            survived = score.n_failed == 0
            reason = ("every scenario of the set passes" if survived
                      else f"{score.n_failed} scenario(s) of the set still fail")
            break
        rnd.searches = falsify(loaded, ev, values, round_seeds(loaded, r), progress)
        new = _new_cases(loaded, r, rnd.searches)
        rnd.added = [c.label for c in new]
        cases += new
        _say(progress, f"tune {spec.name} round {r}: the falsifier "
             + (f"found {len(new)} counterexample(s)" if new else "found none")
             + f" in {rnd.falsifier_sims} sims")
        if not new:
            survived = score.n_failed == 0
            reason = ("the final search found no counterexample and every case of the set "
                      "passes" if survived else
                      f"the final search found nothing new but {score.n_failed} case(s) of the "
                      "set still fail: no parameters within the bounds were found that pass "
                      "them all")
            break
    final = rounds[-1].score
    if len(cases) > rounds[-1].cases:  # the last round added cases: score on them all
        final = score_batch(ev, cases, [values], f"{spec.name}-final")[0]
    start_score = score_batch(ev, cases, [start], f"{spec.name}-start")[0]
    return TuneResult(start, final, cases, rounds, survived and final.n_failed == 0, reason,
                      time.perf_counter() - t0, start_score)
