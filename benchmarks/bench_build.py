"""The first compile: building the native kernel module from nothing, as dpctl does it and with
each of its two build shortcuts turned off: the frame-stack chunk cache (`dpctl.stack_chunks`)
and the lean build, which skips numba's JIT by-products (`dpctl.lean_build`).

Run: python benchmarks/bench_build.py [--only-default] [--rounds N]

Each build goes into its own empty temporary cache folder (so numba's cache is cold too) and
runs in its own child process, as a user's first run does. Printed: wall time, the child's CPU
time (user + system) and its minor page faults. Target (issue 12): first compile <= 15 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

from dpctl import cache, lean_build, native, stack_chunks

TARGET_S = 15.0


#: what each build turns off: (label, environment)
VARIANTS = [
    ("dpctl's default (both shortcuts on)", {}),
    ("frame-stack chunk cache off", {stack_chunks.ENV_VAR: "0"}),
    ("lean build off (JIT wrappers, machine code and cache too)", {lean_build.ENV_VAR: "0"}),
]


def one_build(env: dict[str, str]) -> tuple[float, float, float, int]:
    """(wall s, user s, system s, minor page faults) of one cold native build."""
    saved = dict(os.environ)
    os.environ.update(env)
    with tempfile.TemporaryDirectory(prefix="dpctl-bench-build-") as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        os.environ[cache.ENV_VAR] = tmp  # the child's numba cache: cold
        try:
            native.build(Path(tmp) / cache.KERNEL_SUBDIR, native.module_name())
        finally:
            os.environ.clear()
            os.environ.update(saved)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (wall, after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime,
            after.ru_minflt - before.ru_minflt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only-default", action="store_true",
                    help="one build, as dpctl does it, not each variant")
    ap.add_argument("--rounds", type=int, default=1,
                    help="rounds of the variants, alternated (the machine is noisy)")
    args = ap.parse_args()
    variants = VARIANTS[:1] if args.only_default else VARIANTS
    walls: dict[str, list[float]] = {label: [] for label, _ in variants}
    for _ in range(max(1, args.rounds)):
        for label, env in variants:
            wall, user, system, faults = one_build(env)
            walls[label].append(wall)
            print(f"native build, {label}: {wall:.1f} s wall, {user:.1f} s user + "
                  f"{system:.1f} s system CPU, {faults:,} minor page faults", flush=True)
    default = statistics.median(walls[VARIANTS[0][0]])
    for label, _ in variants[1:]:
        print(f"default / {label}: {default / statistics.median(walls[label]):.2f}x wall "
              "(medians)")
    met = "met" if default <= TARGET_S else "NOT met"
    print(f"first compile {default:.1f} s (median; target <= {TARGET_S:.0f} s: {met})")


if __name__ == "__main__":
    main()
