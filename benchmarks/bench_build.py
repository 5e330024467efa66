"""The first compile: building the native kernel module from nothing, with and without the
frame-stack chunk cache (`dpctl.stack_chunks`).

Run: python benchmarks/bench_build.py [--only-default]

Each build goes into its own empty temporary cache folder (so numba's cache is cold too) and
runs in its own child process, as a user's first run does. Printed: wall time, the child's CPU
time (user + system) and its minor page faults. Target (issue 12): first compile <= 15 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from dpctl import cache, native, stack_chunks

TARGET_S = 15.0


def one_build(cache_on: bool) -> tuple[float, float, float, int]:
    """(wall s, user s, system s, minor page faults) of one cold native build."""
    os.environ[stack_chunks.ENV_VAR] = "1" if cache_on else "0"
    with tempfile.TemporaryDirectory(prefix="dpctl-bench-build-") as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        os.environ[cache.ENV_VAR] = tmp  # the child's numba cache: cold
        native.build(Path(tmp) / cache.KERNEL_SUBDIR, native.module_name())
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (wall, after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime,
            after.ru_minflt - before.ru_minflt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only-default", action="store_true",
                    help="one build, as dpctl does it (chunk cache on), not both")
    args = ap.parse_args()
    cases = [True] if args.only_default else [False, True]
    walls = {}
    for cache_on in cases:
        wall, user, system, faults = one_build(cache_on)
        walls[cache_on] = wall
        label = "chunk cache on (dpctl's default)" if cache_on else "chunk cache off"
        print(f"native build, {label}: {wall:.1f} s wall, {user:.1f} s user + {system:.1f} s "
              f"system CPU, {faults:,} minor page faults", flush=True)
    if len(walls) == 2:
        print(f"with / without the cache: {walls[True] / walls[False]:.2f}x wall")
    met = "met" if walls[True] <= TARGET_S else "NOT met"
    print(f"first compile {walls[True]:.1f} s (target <= {TARGET_S:.0f} s: {met})")


if __name__ == "__main__":
    main()
