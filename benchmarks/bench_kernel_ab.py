"""Two builds of the native kernel module against each other, call by call in one process.

Run: python benchmarks/bench_kernel_ab.py OLD.so NEW.so [--calls N] [--batch K]

On a noisy shared machine two runs of `bench_kernel.py` minutes apart can differ by 2x; a
kernel change is judged reliably only by calling both builds alternately in one process, the
order swapped every call, and comparing per-pair ratios. Build the old module first (its file
stays in the kernel cache's `native/` folder under its own hash after the source changes; see
`dpctl cache`), then the new one, and pass both paths. Both must give bit-identical metrics on
fig7 (checked first); the benchmark prints the median per-pair ratio NEW / OLD of thread CPU
time. ``--batch K`` times the sweeps' entry point instead, `simulate_batch` on K fig7
scenarios (current directions 0, 10, ... degrees) per call.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from bench_kernel import alternate, kernel_timer

from dpctl.core import layout as L
from dpctl.native import load
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario
from dpctl.simulate import batch_arguments

FIG7 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig7.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--calls", type=int, default=200, help="calls of each build")
    ap.add_argument("--batch", type=int, default=0, metavar="K",
                    help="time simulate_batch on K scenarios per call instead")
    args = ap.parse_args()
    runs, metrics = {}, {}
    for key, path in (("old", args.old), ("new", args.new)):
        if not path.is_file():
            sys.exit(f"bench_kernel_ab: {path}: no such file")
        module = load(path, path.name.split(".")[0])
        if args.batch > 0:
            runs[key], metrics[key] = batch_timer(module, args.batch)
        else:
            metrics[key] = np.zeros(L.N_METRICS)
            runs[key] = kernel_timer(pack(load_scenario(FIG7)), module, metrics[key])
        runs[key]()
    if not (metrics["old"].view(np.int64) == metrics["new"].view(np.int64)).all():
        sys.exit("bench_kernel_ab: the two builds give different metrics on fig7")
    old, new = alternate(lambda: runs["old"]()[1], lambda: runs["new"]()[1], args.calls)
    times = {"old": old, "new": new}  # thread CPU s
    ratios = [n / o for o, n in zip(old, new, strict=True)]
    what = f"simulate_batch of {args.batch} fig7 scenarios" if args.batch > 0 else "fig7"
    print(f"{what}, {args.calls} calls of each build, alternating (thread CPU time):")
    print(f"  old {statistics.median(times['old']) * 1e3:.2f} ms, "
          f"new {statistics.median(times['new']) * 1e3:.2f} ms (medians)")
    print(f"  new / old, median of per-pair ratios: {statistics.median(ratios):.3f} "
          "(metrics bit-identical)")


def batch_timer(module, count: int):
    """(a function timing one `simulate_batch` call of `count` fig7 scenarios on `module`,
    the metrics table it fills)."""
    base = load_scenario(FIG7)
    packed = []
    for k in range(count):
        s = base.model_copy(deep=True)
        s.current.direction_deg = 10.0 * k
        packed.append(pack(s))
    args = batch_arguments(packed)
    metrics = np.zeros((count, L.N_METRICS))

    def once() -> tuple[float, float]:
        """(wall s, CPU s of this thread) of one call."""
        c0 = time.thread_time()
        t0 = time.perf_counter()
        module.simulate_batch(*args, metrics)
        return time.perf_counter() - t0, time.thread_time() - c0

    return once, metrics


if __name__ == "__main__":
    main()
