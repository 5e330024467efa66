"""Kill a sweep hard part-way, --resume it, and get exactly the uninterrupted table."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dpctl.sweep.engine import run_sweep
from dpctl.sweep.load import load_sweep
from dpctl.sweep.store import tables_equal

#: killed and concurrent processes: the `slow` group (`.ci/run` runs it)
pytestmark = pytest.mark.slow

SWEEP = """\
sweep:
  name: kill
  base:
    current: {speed_mps: 0.1, direction_deg: 160}
    controller: {knows_current: false, vmax_mps: 0.1}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 8}
    criteria: {enter_within_s: 8, eps_m: 0.2}
  vary:
    current.direction_deg: {range: {start: 0, stop: 355, step: 5}}
    initial.x: {values: [-1.0, 1.0, 0.5]}
"""
CLI = [sys.executable, "-c", "import sys; from dpctl.cli import main; sys.exit(main())"]


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


def descendants(pid: int) -> list[int]:
    """Every process below pid (Linux /proc)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError, ValueError, IndexError):
                parent[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        todo += kids
    return out


def _sweep_until_chunks(tmp_path: Path, n_chunks: int = 4,
                        ) -> tuple[list[str], Path, subprocess.Popen[str]]:
    """Start the kill sweep (chunks of 4 rows, 2 workers) and wait until `n_chunks` chunk files
    are written: (its command, its --out, the running process)."""
    f = tmp_path / "kill.yaml"
    f.write_text(SWEEP)
    out = tmp_path / "out"
    cmd = [*CLI, "sweep", str(f), "--out", str(out), "--workers", "2", "--chunk-size", "4",
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chunks = out / "chunks"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if chunks.is_dir() and len(list(chunks.glob("chunk-*.parquet"))) >= n_chunks:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the sweep finished before it could be stopped"
    return cmd, out, proc


def test_killed_sweep_resumes_to_the_uninterrupted_table(tmp_path: Path) -> None:
    cmd, out, proc = _sweep_until_chunks(tmp_path)
    chunks = out / "chunks"
    f = tmp_path / "kill.yaml"
    family = descendants(proc.pid)
    assert family, "no worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done_at_kill = len(list(chunks.glob("chunk-*.parquet")))
    assert 4 <= done_at_kill < 54
    assert not (out / "results.parquet").exists()

    # the sweep's worker processes notice that it is gone and exit (no orphans)
    t0 = time.monotonic()
    while any(_alive(p) for p in family) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [p for p in family if _alive(p)]

    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "rows resumed" in res.stdout
    resumed = pq.read_table(out / "results.parquet")

    ref = run_sweep(load_sweep(f), tmp_path / "ref", workers=1, chunk_size=4, progress=False)
    assert resumed.num_rows == 216
    assert resumed["index"].to_pylist() == list(range(216))  # no lost, no duplicated rows
    assert tables_equal(resumed, ref.table)


@pytest.mark.parametrize(("to_group", "delay_s"), [(False, 0.0), (True, 0.0), (True, 0.5)])
def test_ctrl_c_while_the_workers_start_leaves_no_traceback(tmp_path: Path, to_group: bool,
                                                            delay_s: float) -> None:
    """SIGINT as soon as the pool's forkserver exists (the parent then waits for it to fork the
    first worker), to the parent alone or, as a terminal's Ctrl-C, to the whole process group:
    exit 130 with one line, no worker traceback, no leaked semaphores, no process left."""
    f = tmp_path / "kill.yaml"
    f.write_text(SWEEP)
    cmd = [sys.executable, "-c", "from dpctl.console import entry; entry()", "sweep", str(f),
           "--out", str(tmp_path / "out"), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and not descendants(proc.pid):
        time.sleep(0.005)
    time.sleep(delay_s)
    family = descendants(proc.pid)
    assert family and proc.poll() is None, "the sweep ended before its pool started"
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)  # EOF once every process holding stderr is gone
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "leaked" not in err, err
    assert err.strip().endswith("interrupted"), err
    t0 = time.monotonic()
    while any(_alive(p) for p in family) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not [p for p in family if _alive(p)]


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_sweep_says_what_it_kept_and_how_to_go_on(tmp_path: Path, sig: int,
                                                              code: int) -> None:
    """Ctrl-C or SIGTERM part-way: the exit code of the signal, and a line that counts the
    finished chunks kept in --out and names --resume; then --resume finishes the sweep."""
    cmd, out, proc = _sweep_until_chunks(tmp_path)
    chunks = out / "chunks"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err, err
    kept = len(list(chunks.glob("chunk-*.parquet")))
    assert f"{kept} finished chunks kept in {out}" in err, err
    assert "--resume" in err, err
    res = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert pq.read_table(out / "results.parquet").num_rows == 216
