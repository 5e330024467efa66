"""A hostile environment: special files, link loops, outputs that cannot be written or that
would overwrite inputs, full disks, closed pipes and signals. Each case gives exit 2 (or the
signal's exit code) with a message naming the path, never a traceback, never a hang."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile.tools import ROOT, dpctl, scenario, write_yaml

from dpctl.cli import main

pytestmark = [
    pytest.mark.skipif(sys.platform == "win32", reason="POSIX files and signals"),
    # the kernel is compiled before any test here starts a dpctl process: one that had to
    # compile it under a file-size limit, or be signalled meanwhile, would test the compile
    pytest.mark.usefixtures("warm_kernel"),
]


def _run(capsys, *args: str) -> tuple[int, str]:
    code = main(list(args))
    return code, capsys.readouterr().err


@pytest.fixture
def base(tmp_path: Path) -> Path:
    return write_yaml(tmp_path / "base.yaml", scenario())


# -- special files and links -------------------------------------------------------------------

@pytest.mark.parametrize("command", ["validate", "run", "report"])
def test_fifo_is_refused_without_blocking(tmp_path: Path, command: str, capsys) -> None:
    fifo = tmp_path / ("f.mcap" if command == "report" else "f.yaml")
    os.mkfifo(fifo)
    code, err = _run(capsys, command, str(fifo), "--out", str(tmp_path / "o")) \
        if command != "validate" else _run(capsys, command, str(fifo))
    assert code == 2 and "named pipe (FIFO)" in err and str(fifo) in err


def test_device_as_scenario_is_refused(capsys) -> None:
    code, err = _run(capsys, "validate", "/dev/zero")
    assert code == 2 and "/dev/zero:1:1: is a device" in err


@pytest.mark.parametrize("command", ["validate", "run", "report"])
@pytest.mark.parametrize("inside_folder", [False, True])
def test_symlink_loop_is_bad_input(tmp_path: Path, command: str, inside_folder: bool,
                                   capsys) -> None:
    d = tmp_path / "d"
    d.mkdir()
    name = "loop.mcap" if command == "report" else "loop.yaml"
    os.symlink(d / "other", d / name)
    os.symlink(d / name, d / "other")
    target = d if inside_folder else d / name
    args = [command, str(target)] + ([] if command == "validate" else
                                     ["--out", str(tmp_path / "o")])
    code, err = _run(capsys, *args)
    assert code == 2, err
    assert "symbolic link loop" in err and "no such file" not in err


def test_big_yaml_is_refused_before_parsing(tmp_path: Path, capsys) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("name: x\ndescription: |\n" + "  yyyyyyyyyyyyyyyyyyyy\n" * 400_000)
    t0 = time.perf_counter()
    code, err = _run(capsys, "validate", str(big))
    assert code == 2 and "more than the 1048576 a YAML file may hold" in err
    assert time.perf_counter() - t0 < 2


@pytest.mark.slow  # several seconds: the suite's time budget
def test_many_nodes_are_refused_while_parsing(tmp_path: Path, capsys) -> None:
    f = tmp_path / "many.yaml"
    f.write_text("name: x\nlist: [" + ",".join(["1"] * 60_000) + "]\n")
    code, err = _run(capsys, "validate", str(f))
    assert code == 2 and "more than 50000 values" in err


def test_deep_file_in_a_folder_is_reported_with_junit(tmp_path: Path, base: Path,
                                                      capsys) -> None:
    (tmp_path / "deep.yaml").write_text("name: deep\nx: " + "[" * 600 + "]" * 600 + "\n")
    junit = tmp_path / "j.xml"
    code, err = _run(capsys, "run", str(tmp_path), "--out", str(tmp_path / "o"), "--junit",
                     str(junit))
    assert code == 2 and "nested more than 64 levels deep" in err
    assert "InvalidInput" in junit.read_text() and "deep.yaml" in junit.read_text()


# -- outputs -------------------------------------------------------------------------------------

def test_json_onto_the_scenario_is_refused(tmp_path: Path, base: Path, capsys) -> None:
    before = base.read_text()
    code, err = _run(capsys, "run", str(base), "--no-log", "--json", str(base))
    assert code == 2 and "--json: is the input file" in err
    assert base.read_text() == before


def test_json_and_junit_on_one_file_is_refused(tmp_path: Path, base: Path, capsys) -> None:
    x = tmp_path / "x.out"
    code, err = _run(capsys, "run", str(base), "--no-log", "--json", str(x), "--junit", str(x))
    assert code == 2 and "--junit: is also the --json file" in err and not x.exists()


@pytest.mark.parametrize(("make", "message"), [
    ("file", "--out: exists and is not a folder"),
    ("dangling", "--out: is a dangling symbolic link"),
    ("parent_file", "(a parent of it) is not a folder"),
])
def test_unusable_out_is_refused_before_simulating(tmp_path: Path, base: Path, make: str,
                                                   message: str, capsys) -> None:
    if make == "file":
        out = tmp_path / "afile"
        out.write_text("keep")
    elif make == "dangling":
        out = tmp_path / "dang"
        os.symlink(tmp_path / "nowhere", out)
    else:
        (tmp_path / "afile").write_text("keep")
        out = tmp_path / "afile" / "sub"
    t0 = time.perf_counter()
    code, err = _run(capsys, "run", str(base), "--out", str(out), "--json",
                     str(tmp_path / "r.json"))
    assert code == 2 and message in err and str(out) in err
    assert not (tmp_path / "r.json").exists()
    assert "PASS" not in capsys.readouterr().out
    assert time.perf_counter() - t0 < 5


def test_full_disk_every_output_reported_none_destroyed(tmp_path: Path, base: Path) -> None:
    """RLIMIT_FSIZE makes writes past a size fail (EFBIG) as a full disk does (ENOSPC): the
    --json failure does not stop the --junit attempt, both are named, exit 2, and the JUnit of
    an earlier run is left as it was (outputs are replaced atomically, never truncated)."""
    (tmp_path / "j.xml").write_text("earlier run")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))
    r = dpctl("run", str(base), "--no-log", "--json", "r.json", "--junit", "j.xml",
              cwd=tmp_path, preexec=limit)
    assert r.code == 2, r.err
    assert "r.json:1:1: --json: cannot write" in r.err
    assert "j.xml:1:1: --junit: cannot write" in r.err and "Traceback" not in r.err
    assert (tmp_path / "j.xml").read_text() == "earlier run"
    assert not (tmp_path / "r.json").exists()
    assert not list(tmp_path.glob(".*.tmp"))


def test_log_that_cannot_be_written_is_exit_2_and_json_still_written(tmp_path: Path,
                                                                     base: Path) -> None:
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
    r = dpctl("run", str(base), "--out", "logs", "--json", "r.json", cwd=tmp_path,
              preexec=limit)
    assert r.code == 2, r.err
    assert "base.mcap:1:1: --out: cannot write the log" in r.err and "Traceback" not in r.err
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["results"][0]["log"] is None
    assert not list((tmp_path / "logs").glob("*"))


def test_epipe_ends_quietly_and_writes_the_files(tmp_path: Path, base: Path) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    env["PYTHONPATH"] = str(ROOT)
    cmd = (f"{sys.executable} -c 'from dpctl.console import entry; entry()' run base.yaml "
           "--out logs --json r.json | head -1; echo \"rc=${PIPESTATUS[0]}\" >&2")
    proc = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.stdout.count("\n") == 1
    assert "Broken pipe" not in proc.stderr and "Traceback" not in proc.stderr
    assert "rc=0" in proc.stderr or "rc=1" in proc.stderr
    assert json.loads((tmp_path / "r.json").read_text())["results"][0]["scenario"] == "base"
    assert (tmp_path / "logs" / "base.mcap").exists()


# -- signals -------------------------------------------------------------------------------------

def _start(tmp: Path, *args: str, code: str = "from dpctl.console import entry; entry()"
           ) -> subprocess.Popen:
    """`dpctl ARGS` started in `tmp` (by `code`, the console script's own by default)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    env["PYTHONPATH"] = str(ROOT)
    return subprocess.Popen([sys.executable, "-c", code, *args], cwd=tmp, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_a_long_kernel_call_acts_at_once(tmp_path: Path, sig: int,
                                                       code: int) -> None:
    """10^8 steps in one kernel call (no log): the signal used to wait for the kernel."""
    write_yaml(tmp_path / "long.yaml", scenario(**{
        "name": "long", "simulation.duration_s": 1e5, "simulation.log_rate_hz": 0.01}))
    proc = _start(tmp_path, "run", "long.yaml", "--no-log", "--json", "r.json")
    time.sleep(5)  # imports and the first kernel steps (the kernel is cached)
    assert proc.poll() is None
    t0 = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 5, "the signal waited for the kernel"
    assert proc.returncode == code and "Traceback" not in err
    assert not (tmp_path / "r.json").exists() and not list(tmp_path.glob(".*.tmp"))


#: the console script as pip writes it, with the import of typer held until the parent signals
_SLOW_TYPER = """
import sys, time
class HoldTyper:
    def find_spec(self, name, path=None, target=None):
        if name == "typer":
            print("importing typer", file=sys.stderr, flush=True)
            time.sleep(30)
        return None
sys.meta_path.insert(0, HoldTyper())
from dpctl.console import entry
sys.exit(entry())
"""


def test_ctrl_c_while_the_command_line_loads_is_no_traceback(tmp_path: Path) -> None:
    """A Ctrl-C in the tenths of a second before the CLI runs (its imports) is `interrupted`."""
    proc = _start(tmp_path, "--version", code=_SLOW_TYPER)
    assert proc.stderr is not None
    assert proc.stderr.readline().strip() == "importing typer"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert err.strip() == "interrupted" and out == ""


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGHUP, 129), (signal.SIGQUIT, 131)])
def test_sighup_sigquit_while_the_log_is_written_leave_nothing(tmp_path: Path, sig: int,
                                                               code: int) -> None:
    write_yaml(tmp_path / "w.yaml", scenario(**{
        "name": "w", "simulation.duration_s": 60, "simulation.log_rate_hz": 1000}))
    proc = _start(tmp_path, "run", "w.yaml", "--out", "logs", "--quiet")
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if list((tmp_path / "logs").glob(".w.mcap.*.tmp")) if (tmp_path / "logs").exists() \
                else False:
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.002)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert not list(tmp_path.rglob("*.tmp")) and not (tmp_path / "logs" / "w.mcap").exists()


# -- JUnit ---------------------------------------------------------------------------------------

def test_junit_error_carries_the_message_not_the_traceback() -> None:
    from dpctl import ci
    from dpctl.scenario.loader import scenario_from_text

    s = scenario_from_text(__import__("yaml").safe_dump(scenario()))
    o = ci.Outcome("base.yaml", s, error="ValueError: boom",
                   trace='Traceback (most recent call last):\n  File "/x/secret.py"\n')
    xml = ci.junit_xml([o])
    assert "ValueError: boom" in xml and "Traceback" not in xml and "secret.py" not in xml


def test_device_as_log_is_refused(tmp_path: Path, capsys) -> None:
    code, err = _run(capsys, "report", "/dev/zero", "--out", str(tmp_path / "r"))
    assert code == 2 and "/dev/zero:1:1: is a device" in err


def test_fifo_as_schedule_is_refused_without_blocking(tmp_path: Path, capsys) -> None:
    os.mkfifo(tmp_path / "s.csv")
    f = write_yaml(tmp_path / "s.yaml", scenario(**{"current.variation": {
        "kind": "schedule", "schedule": {"file": "s.csv"}}}))
    code, err = _run(capsys, "validate", str(f))
    assert code == 2 and "current.variation.schedule.file" in err and "named pipe" in err
