"""How a `dpctl` process ends: the console script's normal exit against `os._exit`.

Run: python benchmarks/bench_cli_exit.py [--repeats N]

The console script (`dpctl.cli.entry`) ends with a normal interpreter exit, so that atexit
handlers run and the streams are flushed, after `gc.freeze()`. The yardstick is the same
command ended by `os._exit` (what the console script did before: no atexit, no teardown), and
the third variant a plain `sys.exit` without the freeze. The three run interleaved, `repeats`
times each, for `dpctl --help`, `dpctl validate` and a warm `dpctl run fig7 --no-log`; the
benchmark prints the medians of wall time and each variant's ratio to the yardstick (target:
the shipped exit within 5 % of `os._exit`).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIG7 = ROOT / "scenarios" / "paper" / "fig7.yaml"

#: the command, run in a fresh process, then ended by `{end}`
PROGRAM = ("import gc, os, sys\nfrom dpctl.cli import main, process_defaults\n"
           "process_defaults()\ncode = main(sys.argv[1:])\n"
           "sys.stdout.flush(); sys.stderr.flush()\n{end}\n")
ENDS = {
    "os._exit (yardstick)": "os._exit(code)",
    "sys.exit, no freeze": "sys.exit(code)",
}
CASES = {
    "--help": ["--help"],
    "validate fig7": ["validate", str(FIG7)],
    "run fig7": ["run", str(FIG7), "--no-log", "--quiet"],
}


def _time(argv: list[str]) -> float:
    t0 = time.perf_counter()
    p = subprocess.run(argv, capture_output=True)
    elapsed = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{argv} exited {p.returncode}: {p.stderr.decode()[-400:]}")
    return elapsed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    n = ap.parse_args().repeats
    _time([sys.executable, "-m", "dpctl", *CASES["run fig7"]])  # warm the kernel cache
    for name, args in CASES.items():
        times: dict[str, list[float]] = {k: [] for k in [*ENDS, "shipped (entry)"]}
        for _ in range(n):
            for label, end in ENDS.items():
                times[label].append(_time([sys.executable, "-c", PROGRAM.format(end=end),
                                           *args]))
            times["shipped (entry)"].append(_time([sys.executable, "-m", "dpctl", *args]))
        base = statistics.median(times["os._exit (yardstick)"])
        print(f"{name} (median of {n}):")
        for label, ts in times.items():
            med = statistics.median(ts)
            print(f"  {label:22s} {med:.3f} s  ratio {med / base:.2f}")


if __name__ == "__main__":
    main()
