"""An interrupted `dpctl run` (SIGTERM, SIGINT) exits non-zero and leaves no partial file.

Outputs are written to a temporary name beside the final one and renamed when complete, so a
signal in the middle of a run leaves no file under its final name and no temporary behind.
The runs are real processes of the console entry point; the signal is sent while an MCAP log
is being written (its temporary file exists), i.e. right in the middle of the output.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIG4 = (ROOT / "scenarios" / "paper" / "fig4.yaml").read_text()
MCAP_MAGIC = b"\x89MCAP0\r\n"

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")


def _long(name: str) -> str:
    """fig4 over 60 s logged at 1000 Hz: writing its log takes a second or two."""
    return (FIG4.replace("name: fig4", f"name: {name}")
            .replace("duration_s: 20", "duration_s: 60")
            .replace("log_rate_hz: 100", "log_rate_hz: 1000"))


def _start(tmp: Path, *files: str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    return subprocess.Popen(
        [sys.executable, "-m", "dpctl", "run", *files, "--out", str(tmp / "logs"),
         "--json", str(tmp / "results.json"), "--junit", str(tmp / "results.xml"), "--quiet"],
        cwd=tmp, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, pattern: str, where: Path, timeout: float = 60) -> Path:
    """The first file matching pattern once it holds data (the writer is in full swing)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        hits = list(where.glob(pattern)) if where.exists() else []
        try:
            if hits and hits[0].stat().st_size > 0:
                return hits[0]
        except FileNotFoundError:
            pass
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"dpctl finished before {pattern} appeared: {proc.returncode}\n{err}")
        time.sleep(0.002)
    proc.kill()
    pytest.fail(f"{pattern} never appeared")


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, err


def _leftovers(tmp: Path) -> list[str]:
    """Temporaries left anywhere under tmp."""
    return sorted(p.name for p in tmp.rglob("*") if p.name.endswith(".tmp"))


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_while_the_log_is_written_leaves_nothing(tmp_path: Path, sig: int,
                                                        code: int) -> None:
    (tmp_path / "long.yaml").write_text(_long("long"))
    proc = _start(tmp_path, "long.yaml")
    tmp_log = _wait_for(proc, ".long.mcap.*.tmp", tmp_path / "logs")
    proc.send_signal(sig)
    rc, err = _finish(proc)
    assert rc == code, err
    assert "Traceback" not in err
    assert not (tmp_path / "logs" / "long.mcap").exists()
    assert not (tmp_path / "results.json").exists()
    assert not (tmp_path / "results.xml").exists()
    assert not tmp_log.exists() and _leftovers(tmp_path) == []


def test_sigterm_in_the_second_scenario_keeps_only_the_finished_log(tmp_path: Path) -> None:
    (tmp_path / "a.yaml").write_text(_long("first"))
    (tmp_path / "b.yaml").write_text(_long("second"))
    proc = _start(tmp_path, "a.yaml", "b.yaml")
    first = _wait_for(proc, "first.mcap", tmp_path / "logs")
    proc.send_signal(signal.SIGTERM)
    rc, err = _finish(proc)
    assert rc == 143, err
    data = first.read_bytes()  # the finished log is complete: it ends with the MCAP magic
    assert data.startswith(MCAP_MAGIC) and data.endswith(MCAP_MAGIC)
    assert not (tmp_path / "logs" / "second.mcap").exists()
    assert not (tmp_path / "results.json").exists()
    assert not (tmp_path / "results.xml").exists()
    assert _leftovers(tmp_path) == []



def _write_interrupted_at(k: int, final: Path) -> bool:
    """write_text_atomic(final), with SystemExit(143) (what dpctl's SIGTERM handler raises)
    raised before the k-th bytecode executed in dpctl/atomic.py; True if it fired."""
    import dpctl.atomic

    count, fired = [0], [False]

    def local(frame, event, arg):
        if event == "opcode":
            count[0] += 1
            if count[0] == k:
                fired[0] = True
                raise SystemExit(143)
        return local

    def calls(frame, event, arg):
        if frame.f_code.co_filename == dpctl.atomic.__file__:
            frame.f_trace_opcodes = True
            return local
        return None

    sys.settrace(calls)
    try:
        dpctl.atomic.write_text_atomic(final, "{}")
    except SystemExit:
        pass
    finally:
        sys.settrace(None)
    return fired[0]


def test_a_signal_at_any_bytecode_of_an_atomic_write_leaves_no_partial_file(
        tmp_path: Path) -> None:
    """Exhaustive: interrupt the write before each of its bytecodes in turn. Afterwards there
    is either nothing, or the complete file under its final name; never a temporary."""
    bad = []
    for k in range(1, 10_000):
        d = tmp_path / str(k)
        d.mkdir()
        fired = _write_interrupted_at(k, d / "out.json")
        left = sorted(p.name for p in d.iterdir())
        if left not in ([], ["out.json"]) or (left and (d / "out.json").read_text() != "{}"):
            bad.append((k, left))
        if not fired:
            break
    assert k > 20  # the write was really interrupted at every step
    assert bad == []
