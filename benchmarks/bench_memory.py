"""Peak memory of a long log: `dpctl run` and `dpctl report` on 2,000 s at 1 kHz, each a process.

Run: python benchmarks/bench_memory.py [--duration-s 2000] [--rate-hz 1000] [--repeats 5]

Issue 25: a valid 2,000 s run logged at 1 kHz (2,000,001 samples, under the default
`simulation.max_log_mb: 500`) peaked at 7.3 GB RSS in `dpctl run` and 6.2 GB in `dpctl report`;
the target is below 1 GB for both. The scenario is fig7 with a longer horizon and the full log
rate. Each command runs as a child process; its peak RSS is the `ru_maxrss` that `os.wait4`
returns for it, its time the wall clock around it. The yardsticks, measured in the same run:
the kernel's own sample array (2M x 22 float64, which the run must hold), the peak of a child
that only imports dpctl's CLI, and that of a child that only simulates the scenario (so the
run's peak above it is what writing the log adds).

Then the write time of an ordinary fig7 log (40 s at 100 Hz), `dpctl.log.writer.write_log`
in this process (CPU time, the median of `--repeats`), against the simulation of the same run
as yardstick.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"
TARGET_MB = 1000.0


def child(args: list[str]) -> tuple[int, float, float, float]:
    """Run `python -m dpctl ARGS` (or `python ARGS` when args[0] == '-c'); return its exit
    code, its peak RSS in MB, its wall time and its CPU time (user + system) in s."""
    cmd = [sys.executable, *(args if args[0] == "-c" else ["-m", "dpctl", *args])]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode not in (0, 1):
        sys.exit(f"{' '.join(cmd)} exited {proc.returncode}:\n{err}")
    cpu = usage.ru_utime + usage.ru_stime
    return proc.returncode, usage.ru_maxrss / 1024, wall, cpu  # ru_maxrss: KiB on Linux


#: a child that simulates, then writes the log while a thread samples its RSS: what writing
#: adds above the trajectory it was given (the kernel's transient peak is over by then)
WRITER_PROBE = """
import sys, threading, time, dpctl
from dpctl.log.writer import write_log
def rss():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmRSS")) / 1024
s = dpctl.load_scenario(sys.argv[1]); traj = dpctl.simulate(s); v = dpctl.evaluate(s, traj.metrics)
before, peak, done = rss(), [0.0], []
def watch():
    while not done:
        peak[0] = max(peak[0], rss()); time.sleep(0.02)
th = threading.Thread(target=watch); th.start()
t0 = time.process_time(); write_log(sys.argv[2], traj, v); cpu = time.process_time() - t0
done.append(1); th.join()
print(f"{before:.0f} {max(peak[0], rss()):.0f} {cpu:.1f}")
"""


def writer_increment(scen: Path, log: Path) -> tuple[float, float, float]:
    """RSS before write_log and its peak during it (MB, sampled every 20 ms), and its CPU time
    (s), in a child that has just simulated `scen`."""
    out = subprocess.run([sys.executable, "-c", WRITER_PROBE, str(scen), str(log)], check=True,
                         capture_output=True, text=True).stdout.split()
    before, peak, cpu = (float(v) for v in out)
    return before, peak, cpu


def long_scenario(folder: Path, duration_s: float, rate_hz: float) -> Path:
    doc = yaml.safe_load(FIG7.read_text())
    doc["name"] = "fig7-long"
    doc["simulation"].update({"duration_s": duration_s, "log_rate_hz": rate_hz})
    path = folder / "fig7-long.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def write_time(repeats: int) -> tuple[float, float]:
    """Median write_log CPU time of fig7 (40 s at 100 Hz) and median simulate CPU time, in s
    (CPU rather than wall time: less sensitive to a loaded machine)."""
    import dpctl
    from dpctl.log.writer import write_log

    s = dpctl.load_scenario(FIG7)
    traj = dpctl.simulate(s)
    verdict = dpctl.evaluate(s, traj.metrics)
    writes, sims = [], []
    with tempfile.TemporaryDirectory() as d:
        for k in range(repeats):
            t0 = time.process_time()
            dpctl.simulate(s)
            sims.append(time.process_time() - t0)
            t0 = time.process_time()
            write_log(Path(d) / f"fig7-{k}.mcap", traj, verdict)
            writes.append(time.process_time() - t0)
    return statistics.median(writes), statistics.median(sims)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration-s", type=float, default=2000.0)
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n = int(round(args.duration_s * min(args.rate_hz, 1000.0))) + 1
    print(f"fig7 for {args.duration_s:g} s logged at {args.rate_hz:g} Hz ({n:,} samples); "
          f"target: peak RSS below {TARGET_MB:g} MB per command")
    print(f"  yardstick: the kernel's sample array, {n * 22 * 8 / 2**20:7.0f} MB")
    _, base, _, _ = child(["-c", "import dpctl.cli"])
    print(f"  yardstick: a process importing dpctl.cli, {base:7.0f} MB")
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        scen = long_scenario(folder, args.duration_s, args.rate_hz)
        sim = ["-c", f"import dpctl; dpctl.simulate(dpctl.load_scenario({str(scen)!r}))"]
        _, peak, wall, cpu = child(sim)
        print(f"  yardstick: dpctl.simulate alone, as a process: peak RSS {peak:7.0f} MB, wall "
              f"{wall:6.1f} s, CPU {cpu:6.1f} s")
        rows = [("dpctl run", *child(["run", str(scen), "--out", str(folder / "run"), "-q"])[1:])]
        log = folder / "run" / "fig7-long.mcap"
        for fmt in ("json", "md"):
            rows.append((f"dpctl report --format {fmt}", *child(
                ["report", str(log), "--format", fmt, "--out", str(folder / f"report-{fmt}"),
                 "-q"])[1:]))
        print(f"  log: {log.stat().st_size / 1e6:.0f} MB")
        before, peak, cpu = writer_increment(scen, folder / "probe.mcap")
        print(f"  write_log alone, after simulate: RSS {before:.0f} MB before, {peak:.0f} MB at "
              f"its peak (+{peak - before:.0f} MB), CPU {cpu:.1f} s")
        for what, peak, wall, cpu in rows:
            verdict = "ok" if peak < TARGET_MB else "OVER"
            print(f"  {what:28s} peak RSS {peak:7.0f} MB ({peak / TARGET_MB:.2f}x the target, "
                  f"{verdict}), wall {wall:6.1f} s, CPU {cpu:6.1f} s")
    w, sim = write_time(args.repeats)
    print(f"fig7 (40 s at 100 Hz): write_log CPU median {w * 1e3:.1f} ms, simulate CPU median "
          f"{sim * 1e3:.1f} ms ({w / sim:.2f}x the simulation)")


if __name__ == "__main__":
    main()
