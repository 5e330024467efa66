"""Two builds of the native kernel module against each other, call by call in one process.

Run: python benchmarks/bench_kernel_ab.py OLD.so NEW.so [--calls N]

On a noisy shared machine two runs of `bench_kernel.py` minutes apart can differ by 2x; a
kernel change is judged reliably only by calling both builds alternately in one process, the
order swapped every call, and comparing per-pair ratios. Build the old module first (its file
stays in the kernel cache's `native/` folder under its own hash after the source changes; see
`dpctl cache`), then the new one, and pass both paths. Both must give bit-identical metrics on
fig7 (checked first); the benchmark prints the median per-pair ratio NEW / OLD of thread CPU
time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np
from bench_kernel import alternate, kernel_timer

from dpctl.core import layout as L
from dpctl.native import load
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario

FIG7 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig7.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--calls", type=int, default=200, help="calls of each build")
    args = ap.parse_args()
    inputs = pack(load_scenario(FIG7))
    runs, metrics = {}, {}
    for key, path in (("old", args.old), ("new", args.new)):
        if not path.is_file():
            sys.exit(f"bench_kernel_ab: {path}: no such file")
        metrics[key] = np.zeros(L.N_METRICS)
        runs[key] = kernel_timer(inputs, load(path, path.name.split(".")[0]), metrics[key])
        runs[key]()
    if not (metrics["old"].view(np.int64) == metrics["new"].view(np.int64)).all():
        sys.exit("bench_kernel_ab: the two builds give different metrics on fig7")
    old, new = alternate(lambda: runs["old"]()[1], lambda: runs["new"]()[1], args.calls)
    times = {"old": old, "new": new}  # thread CPU s
    ratios = [n / o for o, n in zip(old, new, strict=True)]
    print(f"fig7, {args.calls} calls of each build, alternating (thread CPU time):")
    print(f"  old {statistics.median(times['old']) * 1e3:.2f} ms, "
          f"new {statistics.median(times['new']) * 1e3:.2f} ms (medians)")
    print(f"  new / old, median of per-pair ratios: {statistics.median(ratios):.3f} "
          "(metrics bit-identical)")


if __name__ == "__main__":
    main()
