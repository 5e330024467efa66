"""`read_log` on a full-rate log against the bare pass of the `mcap` library it is built on.

Run: python benchmarks/bench_reader.py [--repeats N]

`dpctl/log/reader.py` reads a log with the library's `StreamReader(validate_crcs=True)` and
adds, as a thin layer, the checks the library lacks (summary and attachment CRCs, chunk sizes,
message counts, dpctl's versions and schemas) and the decoding of each chunk's JSON messages
into rows. The yardstick is the library alone: the same `StreamReader` iterating every record
of the same file with CRCs validated, decoding nothing. Both run on the same full-rate fig8 log
(40 s at 1 kHz, log_every=1), interleaved; the benchmark prints the median of each and their
ratio, and checks that `read_log` found every sample.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from mcap.stream_reader import StreamReader

from dpctl.log.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
FIG8 = ROOT / "scenarios" / "paper" / "fig8.yaml"


def library_pass(path: Path) -> int:
    """Every record of the file through the library, CRCs validated; the number of records."""
    with open(path, "rb") as fh:
        return sum(1 for _ in StreamReader(fh, validate_crcs=True).records)


def full_rate_log(folder: Path) -> tuple[Path, int]:
    """fig8 logged at every step (40,001 state samples), written by dpctl's writer."""
    from dpctl.log.writer import write_log
    from dpctl.scenario.loader import load_scenario
    from dpctl.simulate import simulate
    from dpctl.verdict import evaluate

    s = load_scenario(FIG8)
    traj = simulate(s, log_every=1)
    path = write_log(folder / "fig8-full-rate.mcap", traj, evaluate(s, traj.metrics))
    return path, len(traj.samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path, n = full_rate_log(Path(d))
        lib, own = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            records = library_pass(path)
            lib.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            log = read_log(path)
            own.append(time.perf_counter() - t0)
            if len(log.samples) != n:
                sys.exit(f"read_log found {len(log.samples)} samples of {n}")
        size = path.stat().st_size
    a, b = statistics.median(lib), statistics.median(own)
    print(f"full-rate fig8 log ({size / 1e6:.1f} MB, {sum(log.topics.values())} messages, "
          f"{records} records):")
    print(f"  mcap StreamReader alone   median {a * 1e3:7.1f} ms (CRCs, no decoding)")
    print(f"  read_log                  median {b * 1e3:7.1f} ms  ({b / a:.2f}x the library "
          "alone: its checks, JSON decoding into arrays, scenario and metadata)")


if __name__ == "__main__":
    main()
