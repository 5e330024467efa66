"""One writer per sweep folder (an OS file lock), a full disk, and the environment checked
before anything is written: real `dpctl sweep` processes, each an exit 2 with a clear message,
never a mixed table or a lost chunk."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from hostile.tools import ROOT, dpctl

from dpctl.cli import main
from dpctl.sweep.store import tables_equal

#: killed and concurrent processes: the `slow` group (`.ci/run` runs it)
pytestmark = pytest.mark.slow

SWEEP = """\
sweep:
  name: {name}
  base:
    current: {{speed_mps: 0.1, direction_deg: 160}}
    controller: {{knows_current: false, vmax_mps: 0.1, r0_m: 0.15}}
    initial: {{x: -0.3, y: -0.2}}
    simulation: {{duration_s: {duration}, dt_s: 0.002}}
  vary:
    current.direction_deg: {{range: {{start: 0, stop: 360, step: {step}}}}}
"""


def _sweep_file(tmp: Path, name: str, duration: float = 1, step: float = 9) -> Path:
    f = tmp / f"{name}.yaml"
    f.write_text(SWEEP.format(name=name, duration=duration, step=step))
    return f


def _start(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-c", "from dpctl.console import entry; entry()",
                             *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_a_second_sweep_into_a_running_sweeps_folder_stops_at_once(tmp_path: Path,
                                                                   warm_kernel) -> None:
    """A runs; B (the same sweep, --resume) is started while A holds the folder: B exits 2
    at once, A's table is exactly one sweep's rows."""
    f = _sweep_file(tmp_path, "lk", duration=20, step=1.8)  # 201 rows of 20 s
    out = tmp_path / "o"
    a = _start("sweep", str(f), "--out", str(out), "--workers", "1", "--chunk-size", "10",
               "-q", cwd=tmp_path)
    deadline = time.monotonic() + 120
    while not (out / "sweep.json").exists():
        assert a.poll() is None and time.monotonic() < deadline, a.communicate()
        time.sleep(0.005)
    os.kill(a.pid, signal.SIGSTOP)  # A holds the folder and cannot finish meanwhile
    try:
        assert a.poll() is None, "A finished before B started: make A's sweep longer"
        b = dpctl("sweep", str(f), "--out", str(out), "--workers", "1", "--resume", "-q",
                  cwd=tmp_path, timeout=120)
    finally:
        os.kill(a.pid, signal.SIGCONT)
    a_out, a_err = a.communicate(timeout=600)
    assert b.code == 2, (b.out, b.err)
    assert "another dpctl sweep is writing there" in b.err and "Traceback" not in b.err
    assert a.returncode in (0, 1), a_err
    table = pq.read_table(out / "results.parquet")
    assert table["index"].to_pylist() == list(range(201))  # 0 to 360 degrees


def test_two_sweeps_started_together_never_share_a_table(tmp_path: Path, warm_kernel) -> None:
    """Two different sweeps into one new folder at the same moment: one runs, the other
    exits 2 (the folder is locked, or already holds the other sweep)."""
    fa, fb = _sweep_file(tmp_path, "one", step=4), _sweep_file(tmp_path, "two", step=6)
    out = tmp_path / "shared"
    procs = [_start("sweep", str(f), "--out", str(out), "--workers", "1", "--chunk-size", "3",
                    "-q", cwd=tmp_path) for f in (fa, fb)]
    results = [(p.wait(timeout=600), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes[0] in (0, 1) and codes[1] == 2, results
    loser = next(r for r in results if r[0] == 2)
    assert ("another dpctl sweep is writing there" in loser[2]
            or "already holds a sweep" in loser[2]), loser
    table = pq.read_table(out / "results.parquet")
    names = {n.rsplit("-", 1)[0] for n in table["name"].to_pylist()}
    assert len(names) == 1 and table.num_rows == (91 if names == {"one"} else 61)
    assert table["index"].to_pylist() == list(range(table.num_rows))


def _limit_file_size(limit: int):
    def pre() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write then fails with EFBIG
    return pre


def test_a_full_disk_is_exit_2_and_keeps_every_finished_chunk(tmp_path: Path, capsys,
                                                              warm_kernel) -> None:
    f = _sweep_file(tmp_path, "full", step=9)  # 41 rows
    ref = tmp_path / "ref"
    assert main(["sweep", str(f), "--out", str(ref), "--workers", "1", "--chunk-size", "2",
                 "-q"]) in (0, 1)
    capsys.readouterr()
    biggest = max(p.stat().st_size for p in ref.rglob("*")
                  if p.is_file() and p.name != "results.parquet")
    assert (ref / "results.parquet").stat().st_size > biggest + 1000
    out = tmp_path / "o"
    r = dpctl("sweep", str(f), "--out", str(out), "--workers", "1", "--chunk-size", "2", "-q",
              cwd=tmp_path, timeout=300, preexec=_limit_file_size(biggest + 500))
    assert r.code == 2, (r.code, r.err)
    assert "Traceback" not in r.err and "internal error" not in r.err
    assert "the 21 finished chunks are kept" in r.err and "--resume" in r.err
    assert len(list((out / "chunks").glob("chunk-*.parquet"))) == 21
    assert not list(out.rglob(".*.tmp"))  # no half-written file left behind
    assert main(["sweep", str(f), "--out", str(out), "--resume", "-q"]) in (0, 1)
    assert tables_equal(pq.read_table(out / "results.parquet"),
                        pq.read_table(ref / "results.parquet"))


@pytest.mark.parametrize(("var", "value", "says"), [
    ("DPCTL_SWEEP_START_METHOD", "bogus", "choose "),
    ("DPCTL_DASK_TIMEOUT", "soon", "is not a timeout"),
])
def test_a_bad_environment_variable_is_exit_2_before_anything_is_written(
        tmp_path: Path, capsys, monkeypatch, var: str, value: str, says: str) -> None:
    f = _sweep_file(tmp_path, "env")
    monkeypatch.setenv(var, value)
    out = tmp_path / "o"
    code = main(["sweep", str(f), "--out", str(out), "--workers", "2", "-q"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"{var} (environment variable) = {value!r}" in err and says in err
    assert not out.exists()
