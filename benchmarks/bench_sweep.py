"""Sweep throughput: 10,000 fig7 scenarios of 40 s at 1 kHz, with every worker and with one.

    python benchmarks/bench_sweep.py            # all CPUs, then 1 worker
    python benchmarks/bench_sweep.py --n 2000 --skip-one
    python benchmarks/bench_sweep.py --mix poses --skip-one

Prints wall time, scenarios/s and scenario-steps/s (kernel steps actually integrated per wall
second, summed over scenarios), and the same against the C yardstick
(benchmarks/yardstick/refsim.c, built with gcc into a temporary directory when gcc is present):
its one-core batch figure (`batch=1000`, fig7 over 1000 current directions) is measured in the
same run, before and after the sweep, and the sweep's figure is quoted as a fraction of two C
cores. Target (issue 12): sweep >= 1.5x the C one-core figure (75 % of two C cores). It also
runs one C process per worker at once, before and after: what the cores really give together
(two vCPUs of a virtual machine are not twice one).

The mix. A step's cost depends on the mode it is in (outside the goal ball each of the four
evaluations calls atan2), so the ratio means something only when both do the same work:
`--mix directions` (the default) varies the current direction alone, uniformly over the circle,
as the yardstick's batch does. `--mix poses` also draws the start pose (x, y in [-2, 2] m, any
heading): longer approaches, more steps outside the ball, so fewer steps per second on both
sides; the yardstick cannot run that mix, and its figure is then only a reference.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP_TARGET = 1.5  # x the C one-core batch figure

SWEEP = """\
sweep:
  name: bench
  base: {base}
  combine: random
  samples: {n}
  seed: 2024
  vary:
    current.direction_deg: {{distribution: {{uniform: [0, 360]}}}}
{more}"""
#: what each mix varies besides the current direction
MIXES = {
    "directions": "",
    "poses": "    initial.x: {distribution: {uniform: [-2.0, 2.0]}}\n"
             "    initial.y: {distribution: {uniform: [-2.0, 2.0]}}\n"
             "    initial.psi_deg: {distribution: {uniform: [-180, 180]}}\n",
}


def one(sweep_file: Path, out: Path, workers: int, chunk: int | None) -> dict[str, float]:
    from dpctl.sweep.engine import run_sweep
    from dpctl.sweep.load import load_sweep

    t0 = time.perf_counter()
    sweep = load_sweep(sweep_file)
    t_load = time.perf_counter() - t0
    res = run_sweep(sweep, out, workers=workers, chunk_size=chunk, progress=True, worst=0)
    wall = time.perf_counter() - t0
    steps = int(sum(res.table["steps"].to_pylist()))
    return {"workers": workers, "rows": res.n_rows, "wall": wall, "load": t_load,
            "run": res.seconds, "steps": steps, "passed": res.n_passed}


def show(r: dict[str, float]) -> None:
    print(f"  workers {r['workers']:>2}: {r['rows']:,} scenarios in {r['wall']:.1f} s "
          f"(load+expand {r['load']:.1f} s) -> {r['rows'] / r['wall']:.1f} scenarios/s, "
          f"{r['steps'] / r['wall'] / 1e6:.2f} M scenario-steps/s "
          f"({r['steps']:,} steps; {r['passed']:,} passed)", flush=True)


def c_batch_steps_per_s(tmp: Path, processes: int = 1) -> float | None:
    """The C yardstick's scenario-steps/s (fig7 x 1000 directions) with `processes` copies
    running at once (their sum), or None without gcc."""
    import subprocess

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_kernel import build_yardstick

    exe = build_yardstick(tmp)
    if exe is None:
        return None
    cmd = [str(exe), "scenario=fig7", "dt=1e-3", "batch=1000"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(processes)]
    total = 0.0
    for p in procs:
        out, _ = p.communicate()
        fields = dict(line.split("=", 1) for line in out.splitlines() if "=" in line)
        total += float(fields["scenario_steps_per_s"])
    return total


def main() -> int:
    from dpctl.sweep.backends import default_workers

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10_000, help="scenarios (default 10,000)")
    ap.add_argument("--workers", type=int, default=default_workers())
    ap.add_argument("--chunk-size", type=int, default=None)
    ap.add_argument("--skip-one", action="store_true", help="skip the 1-worker run")
    ap.add_argument("--mix", choices=sorted(MIXES), default="directions",
                    help="what varies: the current direction only (as the C batch), or the "
                         "start pose too")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="dpctl-bench-sweep-"))
    try:
        f = tmp / "bench.yaml"
        f.write_text(SWEEP.format(base=ROOT / "scenarios" / "paper" / "fig7.yaml", n=args.n,
                                  more=MIXES[args.mix]))
        varied = "current direction" if args.mix == "directions" else "direction and start pose"
        print(f"bench_sweep: {args.n:,} fig7 scenarios, 40 s at 1 kHz "
              f"({args.n * 40_000 / 1e6:.0f} M nominal steps), random {varied}", flush=True)
        c_before = c_batch_steps_per_s(tmp)
        c2_before = c_batch_steps_per_s(tmp, args.workers)
        results = [one(f, tmp / "all", args.workers, args.chunk_size)]
        show(results[0])
        c_after = c_batch_steps_per_s(tmp)
        c2_after = c_batch_steps_per_s(tmp, args.workers)
        if not args.skip_one and args.workers != 1:
            results.append(one(f, tmp / "one", 1, args.chunk_size))
            show(results[1])
            print(f"  scaling: {results[1]['wall'] / results[0]['wall']:.2f}x with "
                  f"{args.workers} workers")
        best = results[0]["steps"] / results[0]["wall"]
        if c_before is not None and c_after is not None:
            c = 0.5 * (c_before + c_after)
            ratio = best / c
            print(f"C yardstick one-core batch: {c_before / 1e6:.2f} M before, "
                  f"{c_after / 1e6:.2f} M after the sweep (scenario-steps/s)")
            verdict = "met" if ratio >= SWEEP_TARGET else "NOT met"
            if args.mix != "directions":
                verdict = "not comparable: the C batch varies the direction only"
            print(f"sweep / C one core = {ratio:.2f}x = {ratio / 2:.0%} of two C cores "
                  f"(target >= {SWEEP_TARGET}x: {verdict})")
        if c2_before is not None and c2_after is not None and c_before and c_after:
            c2 = 0.5 * (c2_before + c2_after)
            print(f"C yardstick, {args.workers} processes at once: {c2_before / 1e6:.2f} M before, "
                  f"{c2_after / 1e6:.2f} M after (= {c2 / c:.2f}x one process: what "
                  f"{args.workers} cores of this machine really give); sweep / that = "
                  f"{best / c2:.0%}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
