"""Falsification on issue 14's Fig. 7 adversary: CMA-ES against random search, the rate
envelope, and throughput beside the sweep's.

    python benchmarks/bench_falsify.py                    # everything (~15 min on 2 cores)
    python benchmarks/bench_falsify.py --seeds 2 --budget 300 --skip-rate --skip-throughput

1. For seeds 1..S and a turn-rate limit of 45 deg/s: cmaes and random, `--budget` simulations
   each; the first counterexample (eps > 0.25 m) and the worst margin at 300 and at the budget.
2. The rate envelope: the largest turn rate R at which a guided search (cmaes, `--budget`
   simulations, stopping at the first counterexample) finds none, bisected over [5, 45] deg/s.
3. Throughput: simulations per second of a falsification (random search, all workers) and
   scenarios per second of a sweep of the very same scenarios (same workers).

Prints Markdown tables; `--json FILE` also writes every number.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "scenarios" / "falsify" / "fig7-adversarial-current.yaml"


def space_for(rate: float):  # type: ignore[no-untyped-def]
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.load import falsify_from_text

    text = FILE.read_text().replace("max_turn_rate_degps: 45", f"max_turn_rate_degps: {rate}")
    return build_problem(falsify_from_text(text, str(FILE)))


def compare(ev, seeds: int, budget: int) -> list[dict]:  # type: ignore[no-untyped-def]
    from dpctl.falsify.search import run_search

    space = space_for(45)
    rows = []
    for seed in range(1, seeds + 1):
        row = {"seed": seed}
        for method in ("cmaes", "random"):
            run = run_search(space, ev, method=method, budget=budget, seed=seed)
            margins = [r["margin"] for r in run.records]
            first = run.first_counterexample
            row[method] = {
                "first_counterexample": None if first is None else first["eval"] + 1,
                "best_300": min(margins[:300]), "best": min(margins),
                "worst_eps_m": run.best["eps_after_entry_m"], "sims_per_s": run.sims / run.seconds,
            }
        rows.append(row)
        c, r = row["cmaes"], row["random"]
        print(f"  seed {seed}: cmaes best {c['best']:+.3f} (eps {c['worst_eps_m']:.3f} m, first "
              f"at {c['first_counterexample']}), random best {r['best']:+.3f} (eps "
              f"{r['worst_eps_m']:.3f} m, first at {r['first_counterexample']})", flush=True)
    return rows


def rate_envelope(ev, budget: int, lo: float = 5.0, hi: float = 45.0, steps: int = 4
                  ) -> dict:  # type: ignore[no-untyped-def]
    from dpctl.falsify.search import run_search

    def found(rate: float) -> tuple[bool, int]:
        run = run_search(space_for(rate), ev, method="cmaes", budget=budget, seed=1,
                         until_first=True)
        first = run.first_counterexample
        print(f"  R = {rate:g} deg/s: " + (f"counterexample after {first['eval'] + 1} sims"
                                           if first else f"none in {run.sims} sims"),
              flush=True)
        return first is not None, run.sims

    trail = []
    for rate in (lo, hi):
        trail.append((rate, *found(rate)))
    if trail[0][1] or not trail[1][1]:
        return {"trail": trail, "bracket": None}
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        f, n = found(mid)
        trail.append((mid, f, n))
        lo, hi = (lo, mid) if f else (mid, hi)
    return {"trail": trail, "largest_pass": lo, "smallest_fail": hi}


def throughput(workers: int, n: int) -> dict:  # type: ignore[no-untyped-def]
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.search import run_search
    from dpctl.sweep.engine import run_sweep
    from dpctl.sweep.load import sweep_from_text

    space = space_for(45)
    t0 = time.perf_counter()  # both timings include starting the worker pool
    with BatchEvaluator(workers=workers) as ev:
        run = run_search(space, ev, method="random", budget=n, seed=99)
    t_falsify = time.perf_counter() - t0
    currents = [json.loads(r["scenario_json"])["current"] for r in run.records]
    base = json.loads(run.records[0]["scenario_json"])
    base.pop("name")
    text = json.dumps({"sweep": {"name": "same", "base": base, "combine": "grid",
                                 "vary": {"current": {"values": currents}}}})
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--skip-compare", action="store_true")
    ap.add_argument("--skip-rate", action="store_true")
    ap.add_argument("--skip-throughput", action="store_true")
    ap.add_argument("--throughput-n", type=int, default=1000)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.sweep.backends import default_workers

    workers = args.workers or default_workers()
    doc: dict = {"workers": workers, "budget": args.budget}
    t0 = time.perf_counter()
    with BatchEvaluator(workers=workers) as ev:
        if not args.skip_compare:
            print(f"cmaes vs random, R = 45 deg/s, {args.budget} simulations each:")
            rows = doc["compare"] = compare(ev, args.seeds, args.budget)
            print("\n| seed | cmaes: first counterexample | cmaes best margin @300 | @budget "
                  "| random: first | random @300 | @budget |\n|---|---|---|---|---|---|---|")
            for r in rows:
                c, q = r["cmaes"], r["random"]
                print(f"| {r['seed']} | {c['first_counterexample']} | {c['best_300']:+.3f} | "
                      f"{c['best']:+.3f} (eps {c['worst_eps_m']:.3f} m) | "
                      f"{q['first_counterexample']} | {q['best_300']:+.3f} | {q['best']:+.3f} "
                      f"(eps {q['worst_eps_m']:.3f} m) |")
            within = sum(1 for r in rows if r["cmaes"]["first_counterexample"] is not None
                         and r["cmaes"]["first_counterexample"] <= 300)
            beats = sum(1 for r in rows if r["cmaes"]["best"] < r["random"]["best"])
            doc["cmaes_within_300"], doc["cmaes_beats_random"] = within, beats
            print(f"\ncmaes found a counterexample within 300 simulations for {within}/"
                  f"{len(rows)} seeds; its worst margin beat random's on {beats}/{len(rows)}")
        if not args.skip_rate:
            print(f"\nrate envelope (cmaes, seed 1, up to {args.budget} simulations per R):")
            doc["rate_envelope"] = env = rate_envelope(ev, args.budget)
            if env.get("largest_pass") is not None:
                print(f"largest R without a counterexample: {env['largest_pass']:g} deg/s "
                      f"(counterexample at {env['smallest_fail']:g} deg/s)")
    if not args.skip_throughput:
        print(f"\nthroughput, {workers} workers, the same {args.throughput_n:,} scenarios:")
        doc["throughput"] = tp = throughput(workers, args.throughput_n)
        print(f"falsify {tp['falsify_sims_per_s']:.1f} sims/s, sweep "
              f"{tp['sweep_scenarios_per_s']:.1f} scenarios/s: ratio {tp['ratio']:.2f} "
              f"(same metrics: {tp['same_metrics']})")
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
