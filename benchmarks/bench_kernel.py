"""Kernel speed on the paper's fig7 and the whole-process time of `dpctl run`.

Run: python benchmarks/bench_kernel.py [--repeats N]
Prints medians over repeats (the machine is noisy; compare figures from one run only).
Targets (issue 2): >= 3 M RK4 steps/s after compilation (40 s at 1 kHz in <= 13 ms) and
`dpctl run scenarios/paper/fig7.yaml` in <= 1.0 s with a warm cache.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dpctl.core import layout as L
from dpctl.core.kernel import simulate_one
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"


def kernel_seconds(repeats: int) -> tuple[float, int]:
    inputs = pack(load_scenario(FIG7))
    samples = np.zeros((0, L.N_LOG))
    events = np.zeros((0, L.N_EVENT))
    hbuf = np.zeros(10_000)
    metrics = np.zeros(L.N_METRICS)

    def once() -> float:
        t0 = time.perf_counter()
        simulate_one(inputs.plant, inputs.controller, inputs.settings, inputs.current_t,
                     inputs.current_speed, inputs.current_direction, inputs.initial_state,
                     inputs.sensor_noise, samples, events, hbuf, metrics)
        return time.perf_counter() - t0

    once()  # compile or load from cache
    times = [once() for _ in range(repeats)]
    return statistics.median(times), int(metrics[L.M_STEPS])


def process_seconds(repeats: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "dpctl.cli", "run", str(FIG7), "--out", out, "--quiet"]
        subprocess.run(cmd, check=True, capture_output=True)  # warm the cache
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    sec, steps = kernel_seconds(args.repeats)
    print(f"kernel, fig7 (40 s at 1 kHz, {steps} RK4 sub-steps incl. event cuts): "
          f"median {sec * 1e3:.2f} ms -> {steps / sec / 1e6:.2f} M steps/s "
          f"(target >= 3 M steps/s, <= 13 ms)")
    proc = process_seconds(max(3, args.repeats // 4))
    print(f"whole process, `dpctl run fig7.yaml` (warm cache, incl. MCAP log): "
          f"median {proc:.3f} s (target <= 1.0 s)")


if __name__ == "__main__":
    main()
