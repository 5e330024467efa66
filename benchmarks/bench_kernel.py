"""Kernel speed on the paper's fig7 against the C yardstick, and the whole-process `dpctl run`.

Run: python benchmarks/bench_kernel.py [--pairs N] [--rounds N] [--skip-process]

The C yardstick (benchmarks/yardstick/refsim.c, plain C99 RK4 of the same model without event
location or logs: a lower bound) is built with `gcc -std=c99 -O2 -ffp-contract=off` into a
temporary directory when gcc is present, twice: as its command-line program, and as a shared
library whose one function runs fig7 as `refsim scenario=fig7 dt=1e-3` does.

The headline ratio is call by call: dpctl's kernel (fig7, 40 s at 1 kHz, no log) and the C
library's run alternate in this one thread, the order swapped every pair, and the median of the
per-pair ratios of thread CPU time is compared with the target. On a noisy virtual machine,
where separate runs of the same thing differ by 2x minutes apart, this is the figure that holds
still. The older figure follows it: rounds of kernel runs against the C program's repetitions
(its own loop timer, and its process CPU from rusage). Target (issue 12): kernel <= 1.25x the C
time.
"""

from __future__ import annotations

import argparse
import ctypes
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dpctl.cache import kernel_module
from dpctl.core import layout as L
from dpctl.pack import KernelInputs, pack
from dpctl.scenario.loader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"
YARDSTICK = ROOT / "benchmarks" / "yardstick" / "refsim.c"
KERNEL_TARGET = 1.25


def build_yardstick(tmp: Path) -> Path | None:
    """Compile refsim.c into tmp; None (and say why) without gcc or when the build fails."""
    gcc = shutil.which("gcc")
    if gcc is None:
        print("C yardstick: gcc not found, timing dpctl's kernel only", flush=True)
        return None
    exe = tmp / "refsim"
    cmd = [gcc, "-std=c99", "-O2", "-ffp-contract=off", "-o", str(exe), str(YARDSTICK), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(f"C yardstick: build failed ({res.stderr.strip()[:200]}), kernel only", flush=True)
        return None
    return exe


def yardstick_output(exe: Path, *args: str) -> dict[str, str]:
    """key=value lines of one refsim run."""
    out = subprocess.run([str(exe), *args], check=True, capture_output=True, text=True).stdout
    return dict(line.split("=", 1) for line in out.splitlines() if "=" in line)


#: the C library's source: refsim.c itself, with its `main` renamed and one entry point added
LIBRARY_SOURCE = """
#define main refsim_command_line
#include "refsim.c"
/* one fig7 run at step dt, as `refsim scenario=fig7 dt=...` does it; returns its steps */
long refsim_fig7(double dt)
{
    Config c;
    Metrics m;
    set_scenario(&c, "fig7");
    c.dt = dt;
    run(&c, &m, NULL);
    return m.steps;
}
"""


def build_yardstick_library(tmp: Path) -> ctypes.CDLL | None:
    """refsim.c as a shared library with `refsim_fig7`; None (and say why) if it cannot be."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    src, lib = tmp / "refsim_lib.c", tmp / "librefsim.so"
    src.write_text(LIBRARY_SOURCE, encoding="utf-8")
    cmd = [gcc, "-std=c99", "-O2", "-ffp-contract=off", "-shared", "-fPIC",
           f"-I{YARDSTICK.parent}", "-o", str(lib), str(src), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        print(f"C yardstick library: build failed ({res.stderr.strip()[:200]})", flush=True)
        return None
    library = ctypes.CDLL(str(lib))
    library.refsim_fig7.argtypes = [ctypes.c_double]
    library.refsim_fig7.restype = ctypes.c_long
    return library


def alternate(first, second, pairs: int) -> tuple[list[float], list[float]]:
    """The results (CPU seconds) of `pairs` calls of each of two timed functions, called
    alternately in this thread, the order swapped every pair: on a noisy machine the one
    comparison that holds still."""
    a: list[float] = []
    b: list[float] = []
    for k in range(pairs):
        if k % 2 == 0:
            a.append(first())
            b.append(second())
        else:
            b.append(second())
            a.append(first())
    return a, b


def c_timer(library: ctypes.CDLL):
    """A function timing one fig7 run of the C library (thread CPU seconds)."""

    def once() -> float:
        c0 = time.thread_time()
        library.refsim_fig7(1e-3)
        return time.thread_time() - c0

    return once


def c_seconds(exe: Path, reps: int) -> tuple[list[float], float]:
    """Wall times of the C RK4 loop on fig7 (40 s at 1 kHz), timed inside the binary, and the
    process's CPU time per repetition (user + system from rusage; includes its tiny start-up)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = yardstick_output(exe, "scenario=fig7", "dt=1e-3", f"reps={reps}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime) / reps
    return [float(v) for v in out["wall_s_each"].split(",")], cpu


def kernel_timer(inputs: KernelInputs, module=None, metrics: np.ndarray | None = None):
    """A function timing one no-log kernel run of `inputs` on `module` (default: dpctl's
    kernel, compiled or loaded on first call); each run fills `metrics` if given."""
    samples = np.zeros((0, L.N_LOG))
    events = np.zeros((0, L.N_EVENT))
    hbuf = np.zeros(10_000)
    metrics = np.zeros(L.N_METRICS) if metrics is None else metrics

    entry_points = kernel_module() if module is None else module
    arguments = inputs.arguments()

    def once() -> tuple[float, float, int]:
        """(wall s, CPU s of this thread, RK4 sub-steps) of one run."""
        simulate_one = entry_points.simulate_one  # numba's dispatcher after the first call
        c0 = time.thread_time()
        t0 = time.perf_counter()
        simulate_one(*arguments, samples, events, hbuf, metrics)
        t1 = time.perf_counter()
        return t1 - t0, time.thread_time() - c0, int(metrics[L.M_STEPS])

    return once


def process_seconds(repeats: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "dpctl", "run", str(FIG7), "--out", out, "--quiet"]
        subprocess.run(cmd, check=True, capture_output=True)  # warm the cache
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=100,
                    help="kernel and C calls alternated in one thread (default 100)")
    ap.add_argument("--rounds", type=int, default=10, help="interleaved rounds (default 10)")
    ap.add_argument("--per-round", type=int, default=5, help="runs of each per round")
    ap.add_argument("--skip-process", action="store_true", help="skip the whole-process timing")
    args = ap.parse_args()

    t0 = time.perf_counter()
    once = kernel_timer(pack(load_scenario(FIG7)))
    steps = once()[2]
    print(f"kernel: numba's JIT; first call (compile or load): {time.perf_counter() - t0:.2f} s")
    with tempfile.TemporaryDirectory(prefix="dpctl-bench-") as tmp:
        library = build_yardstick_library(Path(tmp))
        if library is not None:
            library.refsim_fig7(1e-3)
            kernel_cpu, c_cpu = alternate(lambda: once()[1], c_timer(library), args.pairs)
            ratios = [k / c for k, c in zip(kernel_cpu, c_cpu, strict=True)]
            q1, median, q3 = statistics.quantiles(ratios, n=4)
            print(f"kernel / C, call by call in one thread ({len(ratios)} pairs, thread CPU "
                  f"time): median {median:.2f}x, quartiles {q1:.2f}x-{q3:.2f}x (target <= "
                  f"{KERNEL_TARGET}x: {'met' if median <= KERNEL_TARGET else 'NOT met'})",
                  flush=True)
        exe = build_yardstick(Path(tmp))
        k_wall: list[float] = []
        k_cpu: list[float] = []
        c_wall: list[float] = []
        c_cpu: list[float] = []
        for _ in range(args.rounds):
            for _ in range(args.per_round):
                w, c, _ = once()
                k_wall.append(w)
                k_cpu.append(c)
            if exe is not None:
                w_list, c = c_seconds(exe, args.per_round)
                c_wall += w_list
                c_cpu.append(c)
    kw = statistics.median(k_wall)
    kc = statistics.median(k_cpu)
    print(f"kernel, fig7 (40 s at 1 kHz, no log, {steps} RK4 sub-steps incl. event cuts): "
          f"median {kw * 1e3:.2f} ms wall, {kc * 1e3:.2f} ms CPU over {len(k_wall)} runs "
          f"-> {steps / kw / 1e6:.2f} M steps/s")
    if c_wall:
        cw = statistics.median(c_wall)
        cc = statistics.median(c_cpu)
        print(f"C yardstick, same case, interleaved: median {cw * 1e3:.2f} ms wall, "
              f"{cc * 1e3:.2f} ms CPU (per repetition) -> {40_000 / cw / 1e6:.2f} M steps/s")
        for what, ratio in (("wall", kw / cw), ("CPU", kc / cc)):
            print(f"kernel / C ({what} time) = {ratio:.2f}x (target <= {KERNEL_TARGET}x: "
                  f"{'met' if ratio <= KERNEL_TARGET else 'NOT met'})")
    if not args.skip_process:
        proc = process_seconds(5)
        print(f"whole process, `dpctl run fig7.yaml` (warm cache, incl. MCAP log): "
              f"median {proc:.3f} s")


if __name__ == "__main__":
    main()
