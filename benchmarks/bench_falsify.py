"""Falsifiers measured the way the field measures them (ARCH-COMP's falsification category):
a suite of problems, S seeds each, a budget per search, stop at the first counterexample.

    python benchmarks/bench_falsify.py                          # the suite + throughput
    python benchmarks/bench_falsify.py --seeds 3 --budget 300 --problems fig7-r45 \\
        --methods cmaes,random --skip-throughput

Per problem and method: the falsification rate (x/S seeds that found a counterexample), the
median and mean simulations to the first counterexample (over the seeds that found one; the
median over all seeds counts a miss as "more than the budget", printed ">B"), and the best eps
after entry over every evaluation. Methods: dpctl's own (`cmaes`, the default; `bipop`, `de`,
`random`), and PSY-TaLiRo 3.2's `UniformRandom` (`taliro-uniform`) and `DualAnnealing`
(`taliro-annealing`) on the same decision variables (the unit cube of `SearchSpace`), the same
simulations (dpctl's kernel through `BatchEvaluator`) and the criteria's margin as the cost
(PSY-TaLiRo's robustness), installed with `pip install 'dpctl[bench]'`.

Suite (`--problems`, comma-separated; default all):
  fig7-r45 .. fig7-r25   scenarios/falsify/fig7-adversarial-current.yaml with
                         max_turn_rate_degps 45, 35, 30, 25
  fig6-known-current     scenarios/falsify/fig6-known-current.yaml
  fig7-gains-model-error scenarios/falsify/fig7-gains-model-error.yaml
  fig7-start-pose        scenarios/falsify/fig7-start-pose.yaml
  fig7-rare-excursion    scenarios/falsify/fig7-rare-excursion.yaml (eps 0.3 m at 30 deg/s)

`--sampling N`: instead of searches, N independent draws per problem from each of the
distributions the default method's initial design was chosen among (`SAMPLINGS`: uniform, random
corners, Beta(0.5, 0.5), Beta(0.2, 0.2)), and the fraction of each that is a counterexample.

Throughput: simulations per second of a falsification (random search, all workers) against
scenarios per second of a sweep of the very same scenarios (same workers); the ratio.

`--json FILE` writes every number (and every run's best-margin trace, for `--figure FILE`:
median and interquartile band over seeds of the best margin so far, one panel per problem).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FALSIFY = ROOT / "scenarios" / "falsify"
RATES = (45, 35, 30, 25)
FILES = ("fig6-known-current", "fig7-gains-model-error", "fig7-start-pose",
         "fig7-rare-excursion")
RATE_PROBLEMS = tuple(f"fig7-r{r}" for r in RATES)
PROBLEMS = RATE_PROBLEMS + FILES
DPCTL_METHODS = ("cmaes", "bipop", "de", "random")
TALIRO_METHODS = ("taliro-uniform", "taliro-annealing")
DEFAULT_METHODS = ("cmaes", "random", *TALIRO_METHODS)


def space_of(problem: str) -> Any:
    """The search space of a suite problem (a shipped file, or fig7's at another rate)."""
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.load import falsify_from_text

    if problem in RATE_PROBLEMS:
        file = FALSIFY / "fig7-adversarial-current.yaml"
        text = file.read_text().replace("max_turn_rate_degps: 45",
                                        f"max_turn_rate_degps: {problem[6:]}")
    else:
        file = FALSIFY / f"{problem}.yaml"
        text = file.read_text()
    return build_problem(falsify_from_text(text, str(file)))


class Tracker:
    """Evaluates batches of unit-cube points for a peer optimiser; stops at the first
    counterexample or the budget (raises `Stop`), keeps the best-margin trace."""

    def __init__(self, space: Any, ev: Any, budget: int, label: str):
        self.space, self.ev, self.budget, self.label = space, ev, budget, label
        self.sims = 0
        self.first: int | None = None
        self.margins: list[float] = []
        self.best_eps = -math.inf

    def batch(self, x: np.ndarray) -> list[float]:
        from dpctl.falsify.methods import Stop

        x = np.asarray(x, dtype=float)[: self.budget - self.sims]
        datas = [self.space.data_of(self.space.physical(u), f"{self.label}-{self.sims + i}", "")
                 for i, u in enumerate(x)]
        rows = self.ev(datas, self.space.spec.targets)
        out = []
        for row in rows:
            self.sims += 1
            self.margins.append(float(row["objective"]))
            eps = row.get("eps_after_entry_m")
            if eps is not None and math.isfinite(eps):
                self.best_eps = max(self.best_eps, eps)
            if row["counterexample"] and self.first is None:
                self.first = self.sims
            out.append(float(row["objective"]))
        if self.first is not None or self.sims >= self.budget:
            raise Stop
        return out


def run_taliro(method: str, space: Any, ev: Any, budget: int, seed: int) -> Tracker:
    """PSY-TaLiRo's optimiser on the unit cube of `space`, costs from dpctl's kernel."""
    from staliro.optimizers import DualAnnealing, Optimizer, UniformRandom
    from staliro.signals import Interval

    from dpctl.falsify.methods import Stop

    track = Tracker(space, ev, budget, method)

    class Func:  # staliro.optimizers.ObjFunc
        def eval_sample(self, sample: Any) -> float:
            return track.batch(np.asarray([sample.values]))[0]

        def eval_samples(self, samples: Any) -> list[float]:
            out: list[float] = []
            chunk: list[Any] = []
            for s in samples:  # UniformRandom hands over the whole budget: batches of 20
                chunk.append(s.values)
                if len(chunk) == 20:
                    out += track.batch(np.asarray(chunk))
                    chunk = []
            if chunk:
                out += track.batch(np.asarray(chunk))
            return out

    opt = UniformRandom() if method == "taliro-uniform" else DualAnnealing(min_cost=0.0)
    params = Optimizer.Params(seed=seed, budget=budget,
                              input_bounds=[Interval(0.0, 1.0)] * space.dim)
    with contextlib.suppress(Stop):
        opt.optimize(Func(), params)
    return track


def one(problem: str, space: Any, method: str, ev: Any, budget: int, seed: int
        ) -> dict[str, Any]:
    t0 = time.perf_counter()
    if method in TALIRO_METHODS:
        track = run_taliro(method, space, ev, budget, seed)
        sims, first, margins, eps = track.sims, track.first, track.margins, track.best_eps
    else:
        from dpctl.falsify.search import run_search

        run = run_search(space, ev, method=method, budget=budget, seed=seed, until_first=True)
        f = run.first_counterexample
        sims, first = run.sims, None if f is None else f["eval"] + 1
        margins = [r["margin"] for r in run.records]
        vals = [r["eps_after_entry_m"] for r in run.records
                if r["eps_after_entry_m"] is not None and math.isfinite(r["eps_after_entry_m"])]
        eps = max(vals, default=-math.inf)
    best = np.minimum.accumulate(np.array(margins, float)) if margins else np.array([])
    return {"problem": problem, "method": method, "seed": seed, "simulations": sims,
            "first": first, "best_eps_m": eps if math.isfinite(eps) else None,
            "best_margin": float(best[-1]) if len(best) else None,
            "trace": [float(v) for v in best], "seconds": time.perf_counter() - t0}


def summarise(runs: list[dict[str, Any]], budget: int) -> dict[str, Any]:
    firsts = [r["first"] for r in runs if r["first"] is not None]
    censored = sorted([r["first"] if r["first"] is not None else math.inf for r in runs])
    med = float(np.median(censored)) if censored else math.inf
    eps = [r["best_eps_m"] for r in runs if r["best_eps_m"] is not None]
    return {"found": len(firsts), "seeds": len(runs),
            "median_first": med if math.isfinite(med) else None,
            "median_first_of_found": float(np.median(firsts)) if firsts else None,
            "mean_first_of_found": float(np.mean(firsts)) if firsts else None,
            "best_eps_m": max(eps) if eps else None,
            "simulations": sum(r["simulations"] for r in runs),
            "seconds": sum(r["seconds"] for r in runs), "budget": budget}


def _cell(v: float | None, budget: int, fmt: str = "{:.0f}") -> str:
    return f">{budget}" if v is None else fmt.format(v)


def print_table(summary: dict[str, dict[str, dict[str, Any]]], budget: int) -> None:
    print("\n| problem | method | falsified | median sims to 1st (all seeds) | median / mean "
          "sims to 1st (found) | best eps (m) | sims | s |\n|---|---|---|---|---|---|---|---|")
    for problem, by in summary.items():
        for method, s in by.items():
            print(f"| {problem} | {method} | {s['found']}/{s['seeds']} | "
                  f"{_cell(s['median_first'], budget)} | "
                  + ("n/a" if s["median_first_of_found"] is None else
                     f"{s['median_first_of_found']:.0f} / {s['mean_first_of_found']:.0f}")
                  + f" | {_cell(s['best_eps_m'], budget, '{:.3f}')} | {s['simulations']} | "
                  f"{s['seconds']:.0f} |", flush=True)
    line = rate_envelope(summary)
    if line:
        print("\n" + line)


def rate_envelope(summary: dict[str, dict[str, dict[str, Any]]]) -> str | None:
    """The turn-rate envelope the fig7-r* problems support, over every method and seed run:
    the highest rate where none found a counterexample, the lowest where one did."""
    found: dict[float, bool] = {}
    for problem, by in summary.items():
        if problem in RATE_PROBLEMS:
            found[float(problem[6:])] = any(s["found"] for s in by.values())
    if not found:
        return None
    none = [r for r, f in found.items() if not f]
    some = [r for r, f in found.items() if f]
    runs = {p: sum(s["seeds"] for s in by.values()) for p, by in summary.items()
            if p in RATE_PROBLEMS}
    return ("turn-rate envelope (every method and seed run): "
            + (f"highest rate without a counterexample {max(none):g} deg/s" if none
               else "a counterexample at every rate tried")
            + (f"; lowest rate with one {min(some):g} deg/s" if some else "")
            + f" (searches per rate: {', '.join(f'{p}: {n}' for p, n in runs.items())}); a "
            "rate without one means only that these searches found none")


#: the distributions of `--sampling`: name -> n points of [0, 1]^dim from a generator
SAMPLINGS = {
    "uniform": lambda rng, n, dim: rng.random((n, dim)),
    "random corners": lambda rng, n, dim: (rng.random((n, dim)) < 0.5).astype(float),
    "Beta(0.5, 0.5)": lambda rng, n, dim: rng.beta(0.5, 0.5, (n, dim)),
    "Beta(0.2, 0.2)": lambda rng, n, dim: rng.beta(0.2, 0.2, (n, dim)),
}


def sampling_rates(problems: list[str], n: int, workers: int) -> dict[str, dict[str, float]]:
    """problem -> distribution -> fraction of n draws (``default_rng([0, k])``) that fail."""
    from dpctl.falsify.batch import BatchEvaluator

    out: dict[str, dict[str, float]] = {}
    print(f"\n| problem | {' | '.join(SAMPLINGS)} |\n|---|" + "---|" * len(SAMPLINGS))
    with BatchEvaluator(workers=workers) as ev:
        for problem in problems:
            space = space_of(problem)
            out[problem] = {}
            for k, (name, draw) in enumerate(SAMPLINGS.items()):
                x = draw(np.random.default_rng([0, k]), n, space.dim)
                found = 0
                for i in range(0, n, 200):
                    rows = ev([space.data_of(space.physical(u), f"s{i + j}", "")
                               for j, u in enumerate(x[i:i + 200])], space.spec.targets)
                    found += sum(bool(r["counterexample"]) for r in rows)
                out[problem][name] = found / n
            print(f"| {problem} | " + " | ".join(f"{100 * v:.2f} % ({round(v * n)}/{n})"
                                                for v in out[problem].values()) + " |",
                  flush=True)
    return out


def throughput(workers: int, n: int) -> dict[str, Any]:
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.search import run_search
    from dpctl.sweep.engine import run_sweep
    from dpctl.sweep.load import sweep_from_text

    space = space_of("fig7-r45")
    t0 = time.perf_counter()  # both timings include starting the worker pool
    with BatchEvaluator(workers=workers) as ev:
        run = run_search(space, ev, method="random", budget=n, seed=99)
    t_falsify = time.perf_counter() - t0
    currents = [json.loads(r["scenario_json"])["current"] for r in run.records]
    base = json.loads(run.records[0]["scenario_json"])
    base.pop("name")
    # the same scenarios: their first direction and schedule rows as two zipped axes (a list
    # axis is one JSON column of the sweep's table)
    text = json.dumps({"sweep": {"name": "same", "base": base, "combine": "zip", "vary": {
        "current.direction_deg": {"values": [c["direction_deg"] for c in currents]},
        "current.variation.schedule.rows": {
            "values": [c["variation"]["schedule"]["rows"] for c in currents]}}}})
    sweep = sweep_from_text(text, "bench.yaml")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = run_sweep(sweep, Path(d) / "s", workers=workers, progress=False, worst=0)
        t_sweep = time.perf_counter() - t0
        same = sorted(res.table["eps_after_entry_m"].to_pylist()) == sorted(
            r["eps_after_entry_m"] for r in run.records)
    return {"workers": workers, "n": n, "falsify_s": t_falsify, "sweep_s": t_sweep,
            "falsify_sims_per_s": n / t_falsify, "sweep_scenarios_per_s": n / t_sweep,
            "ratio": (n / t_falsify) / (n / t_sweep), "same_metrics": same}


def merged(docs: list[dict[str, Any]]) -> dict[str, Any]:
    """Several --json documents (one budget) as one: runs and per-problem summaries."""
    out: dict[str, Any] = {"budget": docs[0]["budget"], "runs": [], "summary": {}}
    for d in docs:
        if d["budget"] != out["budget"]:
            raise SystemExit("the --from-json files have different budgets")
        out["runs"] += d["runs"]
    for r in out["runs"]:
        out["summary"].setdefault(r["problem"], {}).setdefault(r["method"], None)
    for problem, by in out["summary"].items():
        for method in by:
            by[method] = summarise([r for r in out["runs"] if r["problem"] == problem
                                    and r["method"] == method], out["budget"])
    return out


#: one colour per method in every panel
METHOD_COLOURS = {"cmaes": "tab:blue", "random": "tab:orange", "taliro-uniform": "tab:green",
                  "taliro-annealing": "tab:red", "bipop": "tab:purple", "de": "tab:brown"}


def figure(doc: dict[str, Any], path: Path) -> None:
    """Best margin so far against simulations: median and interquartile band over seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs, budget = doc["runs"], doc["budget"]
    problems = list(dict.fromkeys(r["problem"] for r in runs))
    cols = min(3, len(problems))
    rows_n = math.ceil(len(problems) / cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.2 * rows_n), squeeze=False)
    for ax, problem in zip(axes.flat, problems, strict=False):
        for method in dict.fromkeys(r["method"] for r in runs if r["problem"] == problem):
            traces = [r["trace"] for r in runs if r["problem"] == problem
                      and r["method"] == method and r["trace"]]
            if not traces:
                continue
            m = np.full((len(traces), budget), np.nan)
            for i, t in enumerate(traces):  # held after the search stopped
                m[i, : len(t)] = t
                m[i, len(t):] = t[-1]
            x = np.arange(1, budget + 1)
            q1, med, q3 = np.nanpercentile(m, [25, 50, 75], axis=0)
            colour = METHOD_COLOURS.get(method)
            (line,) = ax.plot(x, med, label=method, linewidth=1.2, color=colour)
            ax.fill_between(x, q1, q3, color=line.get_color(), alpha=0.2)
        ax.axhline(0.0, color="k", linewidth=0.6, linestyle="--")
        ax.set_xscale("log")
        n = len({r["seed"] for r in runs if r["problem"] == problem})
        ax.set_title(f"{problem} ({n} seeds)", fontsize=9)
        ax.set_xlabel("simulations")
        ax.set_ylabel("best margin so far")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(problems):]:
        ax.set_visible(False)
    fig.suptitle("best margin so far: median and interquartile range over the seeds (held after "
                 "the first counterexample)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds 1..S per problem and method")
    ap.add_argument("--seed-from", type=int, default=1,
                    help="first seed (a suite split over several runs: --seed-from 4 --seeds 7 "
                    "gives seeds 4..10)")
    ap.add_argument("--budget", type=int, default=1500, help="simulations per search at most")
    ap.add_argument("--problems", default=",".join(PROBLEMS),
                    help=f"comma-separated, from {', '.join(PROBLEMS)}")
    ap.add_argument("--methods", default=",".join(DEFAULT_METHODS),
                    help=f"comma-separated, from {', '.join(DPCTL_METHODS + TALIRO_METHODS)}")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--skip-suite", action="store_true")
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--throughput-n", type=int, default=200,
                    help="scenarios in the throughput comparison (the sweep file holds them "
                    "all, 40 schedule rows each: under the 50,000 values a dpctl file may hold)")
    ap.add_argument("--json", type=Path, default=None, help="write every number here")
    ap.add_argument("--sampling", type=int, default=None, metavar="N",
                    help="only measure the failure rate of N draws from each distribution of "
                    "SAMPLINGS, per problem")
    ap.add_argument("--figure", type=Path, default=None,
                    help="convergence figure (PNG) from this run, or from --from-json")
    ap.add_argument("--from-json", type=Path, nargs="+", default=None,
                    help="only print the table and draw --figure from earlier --json files "
                    "(merged: runs split over several invocations)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    problems = [p for p in args.problems.split(",") if p]
    methods = [m for m in args.methods.split(",") if m]
    bad = [p for p in problems if p not in PROBLEMS] + [
        m for m in methods if m not in DPCTL_METHODS + TALIRO_METHODS]
    if bad:
        ap.error(f"unknown problem or method: {', '.join(bad)}")
    if args.from_json is not None:
        old = merged([json.loads(p.read_text()) for p in args.from_json])
        print_table(old["summary"], old["budget"])
        if args.figure is not None:
            figure(old, args.figure)
        return 0
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.prepare import prepare_kernel
    from dpctl.sweep.backends import default_workers

    prepare_kernel(batch=True)
    workers = args.workers or default_workers()
    doc: dict[str, Any] = {"workers": workers, "budget": args.budget, "seeds": args.seeds,
                           "problems": problems, "methods": methods, "runs": [],
                           "summary": {}}
    if args.sampling is not None:
        print(f"sampling: {args.sampling} draws per problem and distribution, {workers} workers")
        doc["sampling"] = sampling_rates(problems, args.sampling, workers)
        if args.json is not None:
            args.json.write_text(json.dumps(doc) + "\n")
        return 0
    seeds = f"{args.seed_from}..{args.seed_from + args.seeds - 1}"
    print(f"suite: {len(problems)} problems x {len(methods)} methods x seeds {seeds}, "
          f"budget {args.budget}, stop at the first counterexample, {workers} workers",
          flush=True)
    t0 = time.perf_counter()
    if not args.skip_suite:
        with BatchEvaluator(workers=workers) as ev:
            for problem in problems:
                space = space_of(problem)
                doc["summary"][problem] = {}
                for method in methods:
                    runs = [one(problem, space, method, ev, args.budget, seed)
                            for seed in range(args.seed_from, args.seed_from + args.seeds)]
                    doc["runs"] += runs
                    s = doc["summary"][problem][method] = summarise(runs, args.budget)
                    print(f"  {problem} {method}: {s['found']}/{s['seeds']}, firsts "
                          f"{[r['first'] for r in runs]}, best eps {s['best_eps_m']}, "
                          f"{s['seconds']:.0f} s", flush=True)
                    if args.json is not None:
                        args.json.write_text(json.dumps(doc) + "\n")
        print_table(doc["summary"], args.budget)
    if not args.skip_throughput:
        print(f"\nthroughput, {workers} workers, the same {args.throughput_n:,} scenarios:")
        doc["throughput"] = tp = throughput(workers, args.throughput_n)
        print(f"falsify {tp['falsify_sims_per_s']:.1f} sims/s, sweep "
              f"{tp['sweep_scenarios_per_s']:.1f} scenarios/s: ratio {tp['ratio']:.2f} "
              f"(same metrics: {tp['same_metrics']})")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json is not None:
        args.json.write_text(json.dumps(doc) + "\n")
    if args.figure is not None and doc["runs"]:
        figure(doc, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
