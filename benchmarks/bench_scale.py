"""Sweep scale: memory bounded by the chunk size, not the row count; start-up and resume times;
the Dask backend's throughput against the process pool's.

Run: python benchmarks/bench_scale.py [--rows 10000,100000,1000000] [--stop-after-s 60]
                                      [--workers 2] [--dask-rows 2000] [--skip-dask]

Memory: random sweeps of each size over fig7's set-up, shortened to `--duration-s` (default 1 s
at dt = 0.01 s: 100 steps a row, so that the per-row costs of a sweep, not the kernel, dominate,
which is the worst case for memory growth). Each runs as `dpctl sweep` in its own process, with
`--workers` workers; the benchmark samples the memory of the whole process tree (the sweep, the
forkserver and the workers, from /proc: proportional set size, so that pages the workers share
with the forkserver count once) every 0.1 s and prints its peak, the time to the first
finished chunk, and rows/s. The largest sweep is stopped with SIGINT (what Ctrl-C does) after
`--stop-after-s`; the others run to the end. A finished 10^5-row sweep is then resumed
(`--resume`, nothing to compute: every chunk file is recognised from its footer) and timed,
and `dpctl validate` of the largest sweep is timed.

Dask: the same sweep (`--dask-rows` rows of fig7, 40 s at 1 kHz) through `run_sweep` on the
process pool and on a LocalCluster with the same number of single-threaded worker processes,
interleaved twice; throughput in scenarios/s and the ratio (target: Dask >= 0.85 x the pool).
The cluster's own start-up (a few seconds, once per sweep) is reported separately.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"


def sweep_text(name: str, rows: int, duration_s: float, dt_s: float) -> str:
    return f"""\
sweep:
  name: {name}
  base: {FIG7}
  combine: random
  samples: {rows}
  seed: 1
  vary:
    current.direction_deg: {{distribution: {{uniform: [0, 360]}}}}
    current.speed_mps: {{distribution: {{uniform: [0.02, 0.1]}}}}
    simulation.duration_s: {{values: [{duration_s}]}}
    simulation.dt_s: {{values: [{dt_s}]}}
    simulation.log_rate_hz: {{values: [{1 / dt_s:g}]}}
    criteria.enter_within_s: {{values: [{duration_s}]}}
"""


def _memory_bytes(pid: int) -> int:
    """A process's proportional set size (shared pages split among their users: the workers
    share most of their pages with the forkserver they were forked from), else its RSS."""
    try:
        with open(f"/proc/{pid}/smaps_rollup", encoding="ascii") as f:
            for line in f:
                if line.startswith("Pss:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        with open(f"/proc/{pid}/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def tree_memory_bytes(pid: int) -> int:
    """Memory of a process and all its descendants (Linux /proc), PSS where available."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(entry))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        total += _memory_bytes(p)
        todo.extend(children.get(p, []))
    return total


def run_sampled(cmd: list[str], stop_after_s: float) -> dict[str, float]:
    """Run cmd, sampling the tree's memory; SIGINT it after stop_after_s. Peak, times."""
    t0 = time.perf_counter()
    # SIGINT as at a terminal, even when this benchmark runs in the background (where the shell
    # starts it with SIGINT ignored, which its children would inherit)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    peak, stopped = 0, False
    while proc.poll() is None:
        peak = max(peak, tree_memory_bytes(proc.pid))
        if not stopped and time.perf_counter() - t0 > stop_after_s:
            proc.send_signal(signal.SIGINT)
            stopped = True
        time.sleep(0.1)
    out = proc.stdout.read() if proc.stdout else ""
    return {"peak_mb": peak / 2**20, "seconds": time.perf_counter() - t0, "stopped": stopped,
            "rc": proc.returncode, "out": out}


def rows_done(out_dir: Path) -> int:
    import pyarrow.parquet as pq

    chunks = sorted((out_dir / "chunks").glob("chunk-*.parquet"))
    return sum(pq.read_metadata(p).num_rows for p in chunks)


def first_chunk_s(out_dir: Path, started: float) -> float:
    chunks = sorted((out_dir / "chunks").glob("chunk-*.parquet"), key=os.path.getmtime)
    return os.path.getmtime(chunks[0]) - started if chunks else float("nan")


def memory_section(args: argparse.Namespace, tmp: Path) -> None:
    dpctl = [sys.executable, "-m", "dpctl"]
    print(f"memory: random sweeps of fig7, {args.duration_s:g} s at dt = {args.dt_s:g} s a row, "
          f"{args.workers} workers, whole process tree")
    print(f"  {'rows':>9} {'peak PSS':>9} {'1st chunk':>9} {'wall':>8} {'rows done':>10} "
          f"{'rows/s':>8}")
    resumable: Path | None = None
    for n in args.rows:
        f = tmp / f"scale{n}.yaml"
        f.write_text(sweep_text(f"scale{n}", n, args.duration_s, args.dt_s))
        out = tmp / f"out{n}"
        started = time.time()
        stop = args.stop_after_s if n == max(args.rows) else float("inf")
        r = run_sampled([*dpctl, "sweep", str(f), "--out", str(out), "--workers",
                         str(args.workers), "--quiet"], stop)
        done = rows_done(out)
        note = " (stopped)" if r["stopped"] else ""
        print(f"  {n:>9,} {r['peak_mb']:>7.0f} MB {first_chunk_s(out, started):>8.1f}s "
              f"{r['seconds']:>7.1f}s {done:>10,} {done / r['seconds']:>8.0f}{note}")
        if not r["stopped"] and r["rc"] in (0, 1) and n >= 100_000 and resumable is None:
            resumable, resumable_out = f, out
    if resumable is not None:
        t0 = time.perf_counter()
        done = subprocess.run([*dpctl, "sweep", str(resumable), "--out", str(resumable_out),
                               "--resume", "--quiet"], capture_output=True, text=True)
        print(f"  --resume of the finished {rows_done(resumable_out):,}-row sweep (nothing to "
              f"compute): {time.perf_counter() - t0:.1f} s, exit {done.returncode}")
    big = tmp / f"scale{max(args.rows)}.yaml"
    t0 = time.perf_counter()
    subprocess.run([*dpctl, "validate", str(big)], check=True, capture_output=True)
    print(f"  dpctl validate of the {max(args.rows):,}-row sweep: "
          f"{time.perf_counter() - t0:.1f} s (whole process)")


def dask_section(args: argparse.Namespace, tmp: Path) -> None:
    import distributed

    from dpctl.sweep.engine import run_sweep
    from dpctl.sweep.load import sweep_from_text

    f = tmp / "dask.yaml"
    f.write_text(sweep_text("dask", args.dask_rows, 40.0, 0.001))
    sweep = sweep_from_text(f.read_text(), str(f))
    t0 = time.perf_counter()
    cluster = distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    start_s = time.perf_counter() - t0
    rates: dict[str, list[float]] = {"pool": [], "dask": []}
    try:
        for rep in range(2):
            for backend in ("pool", "dask"):
                out = tmp / f"d-{backend}-{rep}"
                res = run_sweep(sweep, out, workers=args.workers, progress=False, worst=0,
                                backend="dask" if backend == "dask" else "local",
                                client=client if backend == "dask" else None)
                rates[backend].append(res.rows_run / res.seconds)
    finally:
        client.close()
        cluster.close()
    pool, dask = statistics.median(rates["pool"]), statistics.median(rates["dask"])
    print(f"dask: {args.dask_rows:,} rows of fig7 (40 s at 1 kHz), {args.workers} workers, "
          "median of 2, interleaved")
    print(f"  process pool          {pool:8.1f} scenarios/s")
    print(f"  Dask LocalCluster     {dask:8.1f} scenarios/s  ({dask / pool:.2f}x the pool; "
          "target >= 0.85)")
    print(f"  (starting the LocalCluster took {start_s:.1f} s, once, not counted above)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", default="10000,100000,1000000",
                    type=lambda s: [int(x) for x in s.split(",")])
    ap.add_argument("--stop-after-s", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=1.0)
    ap.add_argument("--dt-s", type=float, default=0.01)
    ap.add_argument("--dask-rows", type=int, default=2000)
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--skip-memory", action="store_true")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # type: ignore[union-attr]
    with tempfile.TemporaryDirectory(prefix="dpctl-bench-scale-") as d:
        if not args.skip_memory:
            memory_section(args, Path(d))
        if not args.skip_dask:
            dask_section(args, Path(d))


if __name__ == "__main__":
    main()
