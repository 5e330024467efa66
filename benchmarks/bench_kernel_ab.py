"""dpctl's kernel (numba's JIT) against another build of it, call by call in one process.

Run: python benchmarks/bench_kernel_ab.py --against-so PATH [--calls N] [--batch K]

On a noisy shared machine two runs of `bench_kernel.py` minutes apart can differ by 2x; a
kernel change is judged reliably only by calling both builds alternately in one process, the
order swapped every call, and comparing per-pair ratios. PATH is a compiled kernel module
exporting ``simulate_one`` and ``simulate_batch`` with the kernel's arguments: e.g. the native
module that dpctl 9793fda built on its first run (``dpctl_kernel_*.so`` in the ``native/``
subfolder of its kernel cache), loaded here with importlib. Both must give bit-identical
metrics on fig7 (checked first); the benchmark prints the per-pair ratios JIT / PATH of
thread CPU time (median and quartiles). ``--batch K`` times the sweeps' entry point instead,
`simulate_batch` on K fig7 scenarios (current directions 0, 10, ... degrees) per call.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from bench_kernel import alternate, kernel_timer

from dpctl.cache import kernel_module
from dpctl.core import layout as L
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario
from dpctl.simulate import batch_arguments

FIG7 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig7.yaml"
#: the issue's bound: the JIT within 5 % of the native module
TARGET = 1.05


def load_module(path: Path) -> ModuleType:
    """Import the extension module at `path` (its name is the file name up to the first dot)."""
    spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
    if spec is None or spec.loader is None:
        sys.exit(f"bench_kernel_ab: {path}: not an importable module")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--against-so", type=Path, required=True, metavar="PATH",
                    help="the other build (a compiled kernel module)")
    ap.add_argument("--calls", type=int, default=200, help="calls of each build")
    ap.add_argument("--batch", type=int, default=0, metavar="K",
                    help="time simulate_batch on K scenarios per call instead")
    args = ap.parse_args()
    if not args.against_so.is_file():
        sys.exit(f"bench_kernel_ab: {args.against_so}: no such file")
    builds: dict[str, Any] = {"jit": kernel_module(), "other": load_module(args.against_so)}
    runs, metrics = {}, {}
    for key, module in builds.items():
        if args.batch > 0:
            runs[key], metrics[key] = batch_timer(module, args.batch)
        else:
            metrics[key] = np.zeros(L.N_METRICS)
            runs[key] = kernel_timer(pack(load_scenario(FIG7)), module, metrics[key])
        runs[key]()  # compile or load
    if not (metrics["jit"].view(np.int64) == metrics["other"].view(np.int64)).all():
        sys.exit("bench_kernel_ab: the two builds give different metrics on fig7")
    jit, other = alternate(lambda: runs["jit"]()[1], lambda: runs["other"]()[1], args.calls)
    ratios = [j / o for j, o in zip(jit, other, strict=True)]
    q1, median, q3 = statistics.quantiles(ratios, n=4)
    what = f"simulate_batch of {args.batch} fig7 scenarios" if args.batch > 0 else "fig7"
    print(f"{what}, {args.calls} calls of each build, alternating (thread CPU time):")
    print(f"  JIT {statistics.median(jit) * 1e3:.2f} ms, {args.against_so.name} "
          f"{statistics.median(other) * 1e3:.2f} ms (medians)")
    print(f"  JIT / other, per-pair ratios: median {median:.3f}, quartiles {q1:.3f}-{q3:.3f} "
          f"(target <= {TARGET}: {'met' if median <= TARGET else 'NOT met'}; metrics "
          "bit-identical)")


def batch_timer(module: Any, count: int) -> tuple[Any, np.ndarray]:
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
        simulate_batch = module.simulate_batch  # numba's dispatcher after the first call
        c0 = time.thread_time()
        t0 = time.perf_counter()
        simulate_batch(*args, metrics)
        return time.perf_counter() - t0, time.thread_time() - c0

    return once, metrics


if __name__ == "__main__":
    main()
