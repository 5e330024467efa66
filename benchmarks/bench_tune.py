"""The shipped tuning example, checked the way its issue asks: a fresh falsification of the tuned
and of the paper's gains (10 seeds at the suite's budget), every paper scenario with both, and
the loop's simulations per second against the falsifier's on the same workers.

Run: python benchmarks/bench_tune.py [--example FILE] [--out DIR] [--seeds 10]
                                     [--seed-from 101] [--budget 1500] [--workers N]
                                     [--json FILE]

1. `dpctl tune EXAMPLE --out DIR` (default EXAMPLE: scenarios/tune/fig7-turn45.yaml; skipped
   when DIR/tune.json exists).
2. For the tuned gains and for the paper's (DIR/falsify-tuned.yaml, DIR/falsify-start.yaml:
   the same adversary), the default falsifier with seeds seed-from .. seed-from + seeds - 1,
   each search stopping at its first counterexample or the budget: falsified x/N, median
   simulations to the first counterexample, best margin. The seeds differ from those the loop
   used (1, 2, 1001, 1002, ...), so the search is fresh.
3. Every scenario of scenarios/paper/ with the paper's and with the tuned gains: verdicts.
4. Throughput, alternated in this process on the same workers: simulations per second of
   tuning batches (40 random candidates x the first hard set, `dpctl.tune.loop.score_batch`)
   against a falsifier search of as many simulations on the tuned gains. The issue's bound:
   within 10 %.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "scenarios" / "tune" / "fig7-turn45.yaml"


def fresh_search(path: Path, ev: Any, seeds: list[int], budget: int) -> dict[str, Any]:
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.load import load_falsify
    from dpctl.falsify.search import run_search

    loaded = load_falsify(path)
    space = build_problem(loaded)
    s = loaded.spec.search
    firsts, best, sims, secs = [], [], 0, 0.0
    for seed in seeds:
        run = run_search(space, ev, method=s.method, budget=budget, seed=seed,
                         objective=s.objective, until_first=True)
        f = run.first_counterexample
        firsts.append(None if f is None else f["eval"] + 1)
        best.append(run.best["margin"] if run.best else None)
        sims += run.sims
        secs += run.sim_seconds
    found = [x for x in firsts if x is not None]
    return {"file": path.name, "seeds": seeds, "first": firsts, "falsified": len(found),
            "median_first": statistics.median([x if x is not None else budget + 1
                                               for x in firsts]),
            "best_margin": min(b for b in best if b is not None), "simulations": sims,
            "sim_seconds": secs, "sims_per_s": sims / secs if secs else None}


def paper_verdicts(tuned: dict[str, Any]) -> list[dict[str, Any]]:
    from dpctl.scenario.loader import load_scenario
    from dpctl.scenario.models import Scenario
    from dpctl.simulate import simulate
    from dpctl.tune.space import with_values
    from dpctl.verdict import evaluate

    out = []
    for p in sorted((ROOT / "scenarios" / "paper").glob("*.yaml")):
        s = load_scenario(p)
        t = Scenario.model_validate(with_values(s.model_dump(mode="json"), tuned))
        vs = [evaluate(x, simulate(x).metrics) for x in (s, t)]
        out.append({"scenario": p.name, "paper": vs[0].passed, "paper_margin": vs[0].margin,
                    "tuned": vs[1].passed, "tuned_margin": vs[1].margin})
    return out


def throughput(example: Path, out: Path, ev: Any, candidates: int, rounds: int = 2
               ) -> dict[str, Any]:
    """Simulations per second of tuning batches (`candidates` random parameter sets x the first
    hard set, `dpctl.tune.loop.score_batch`) and of the falsifier (a search of as many
    simulations against the tuned gains, not stopping at a counterexample), alternated
    `rounds` times so that both meet the same machine."""
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.load import load_falsify
    from dpctl.falsify.search import run_search
    from dpctl.tune.loop import initial_cases, score_batch
    from dpctl.tune.models import load_tune
    from dpctl.tune.space import decode

    loaded = load_tune(example)
    cases = initial_cases(loaded)
    fal = load_falsify(out / "falsify-tuned.yaml")
    space = build_problem(fal)
    n = candidates * len(cases)
    rng = np.random.default_rng(0)
    tune_s = fal_s = 0.0
    for r in range(rounds):
        cands = [decode(loaded.spec.parameters, u)
                 for u in rng.random((candidates, len(loaded.spec.parameters)))]
        t0 = time.perf_counter()
        score_batch(ev, cases, cands, f"throughput-{r}")
        tune_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        run_search(space, ev, method=fal.spec.search.method, budget=n, seed=900 + r)
        fal_s += time.perf_counter() - t0
    return {"simulations_each": n * rounds, "tuning_s": tune_s, "falsifier_s": fal_s,
            "tuning_sims_per_s": n * rounds / tune_s, "falsifier_sims_per_s": n * rounds / fal_s}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--example", type=Path, default=EXAMPLE,
                    help="the tuning file (default: scenarios/tune/fig7-turn45.yaml)")
    ap.add_argument("--out", type=Path, default=Path("bench-tune-out"))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-from", type=int, default=101)
    ap.add_argument("--budget", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    if not (args.out / "tune.json").is_file():
        cmd = [sys.executable, "-m", "dpctl", "tune", str(args.example), "--out", str(args.out),
               "-q"]
        if args.workers:
            cmd += ["--workers", str(args.workers)]
        print("running:", " ".join(cmd), flush=True)
        code = subprocess.run(cmd, check=False).returncode
        print(f"dpctl tune exit code {code}", flush=True)
    doc = json.loads((args.out / "tune.json").read_text())
    print(f"tune: survived={doc['survived']}; {doc['proved']}; tuned {doc['tuned']}; "
          f"{doc['simulations']} simulations in {doc['seconds']:.0f} s", flush=True)

    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.prepare import prepare_kernel

    prepare_kernel(batch=True)
    seeds = list(range(args.seed_from, args.seed_from + args.seeds))
    with BatchEvaluator(args.workers) as ev:
        searches = {which: fresh_search(args.out / f"falsify-{which}.yaml", ev, seeds,
                                        args.budget) for which in ("start", "tuned")}
        tput = throughput(args.example, args.out, ev, candidates=40)
    print(f"\nfresh falsification, seeds {seeds[0]}-{seeds[-1]}, budget {args.budget}:")
    print("| gains | falsified | median sims to 1st | best margin | sims |")
    print("|---|---|---|---|---|")
    for which, r in searches.items():
        med = r["median_first"]
        print(f"| {'paper' if which == 'start' else 'tuned'} | {r['falsified']}/{len(seeds)} | "
              f"{'>' + str(args.budget) if med > args.budget else f'{med:g}'} | "
              f"{r['best_margin']:+.4f} | {r['simulations']} |")
    verdicts = paper_verdicts(doc["tuned"])
    print("\npaper scenarios (each on its own criteria):")
    print("| scenario | paper gains | tuned gains |")
    print("|---|---|---|")
    for v in verdicts:
        print(f"| {v['scenario']} | {'PASS' if v['paper'] else 'FAIL'} {v['paper_margin']:+.3f} "
              f"| {'PASS' if v['tuned'] else 'FAIL'} {v['tuned_margin']:+.3f} |")
    print(f"\nthroughput, alternated on the same workers: tuning batches "
          f"{tput['tuning_sims_per_s']:.1f} sims/s, falsifier {tput['falsifier_sims_per_s']:.1f} "
          f"sims/s ({tput['simulations_each']} each): ratio "
          f"{tput['tuning_sims_per_s'] / tput['falsifier_sims_per_s']:.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps({"tune": doc, "searches": searches,
                                         "paper": verdicts, "throughput": tput}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
