"""Shared paths, and the one kernel cache every test of a session uses.

The native kernel module takes 15 to 60 s to build and numba's JIT of the kernel about as long
to compile, so the whole session (in-process tests, `dpctl` subprocesses, sweep workers) shares
ONE cache folder: the one dpctl would use anyway (``DPCTL_CACHE_DIR`` if set, as `.ci/run` and
the workflow do, else the user's cache folder). It is pinned in the environment here, before
any test imports the kernel, so a test that changes HOME or XDG_CACHE_HOME for a subprocess
still shares it.

The `fuzz` marker: the long fuzzing campaign runs only when asked for (`-m fuzz`); a run
without `-m fuzz` deselects it (reported as deselected, not skipped).
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from dpctl import cache
from dpctl.prepare import load_kernel

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER = SCENARIOS / "paper"
SWEEPS = SCENARIOS / "sweeps"

KERNEL_CACHE = cache.location()
os.environ[cache.ENV_VAR] = str(KERNEL_CACHE.root)


def cli_environment(**extra: str) -> dict[str, str]:
    """The environment for a `dpctl` subprocess: the session's kernel cache, no CI variables
    (GITHUB_* would turn on annotations), plus `extra`."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    env[cache.ENV_VAR] = str(KERNEL_CACHE.root)
    env.update(extra)
    return env


@pytest.fixture(scope="session")
def warm_kernel() -> None:
    """Both kernel entry points compiled (or loaded) and written to the session's cache, so a
    subprocess started after this finds them warm."""
    load_kernel(batch=False)
    load_kernel(batch=True)


#: compile (or load) numba's JIT of both entry points into the session's cache
_WARM_JIT = "from dpctl.prepare import load_kernel; load_kernel(False); load_kernel(True)"
#: the same, holding the lock named by argv[1], and leaving argv[1] + ".done" when it worked
_WARM_JIT_LOCKED = ("import fcntl, sys; held = open(sys.argv[1], 'w'); "
                    "fcntl.flock(held, fcntl.LOCK_EX); " + _WARM_JIT + "; "
                    "open(sys.argv[1] + '.done', 'w').close()")
#: names the lock in the environment of every test process of the session
_LOCK_VAR = "DPCTL_TESTS_JIT_LOCK"
_background: list[subprocess.Popen[bytes]] = []


def _start_jit_warm_up(config: pytest.Config) -> None:
    """In the session's first process, when the tests run in several workers: compile the JIT
    in the background from the start, on the time the workers leave over, rather than in the
    worker that first needs it while the others may wait."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    lock = Path(tempfile.mkdtemp(prefix="dpctl-tests-")) / "jit.lock"
    os.environ[_LOCK_VAR] = str(lock)  # the workers inherit it
    _background.append(subprocess.Popen(
        [sys.executable, "-c", _WARM_JIT_LOCKED, str(lock)], stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=cli_environment(DPCTL_KERNEL="jit")))


def _stop_jit_warm_up() -> None:
    for proc in _background:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    if _background and _LOCK_VAR in os.environ:
        shutil.rmtree(Path(os.environ.pop(_LOCK_VAR)).parent, ignore_errors=True)
    _background.clear()


@pytest.fixture(scope="session")
def warm_jit(tmp_path_factory: pytest.TempPathFactory) -> None:
    """numba's JIT kernel (both entry points) compiled into the session's cache, for the tests
    that call it or copy its cache. The native build leaves nothing of the JIT behind
    (`dpctl.lean_build`), so the session compiles it once (about 20 s): in the background from
    the start when it runs in workers, else here. Either way, one process compiles while any
    other waits on the lock, then finds it cached."""
    named = os.environ.get(_LOCK_VAR)
    lock = Path(named) if named else tmp_path_factory.getbasetemp() / "dpctl-jit.lock"
    with lock.open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        if not Path(str(lock) + ".done").is_file():  # not (or not yet) warmed in the background
            subprocess.run([sys.executable, "-c", _WARM_JIT], check=True, timeout=900,
                           env=cli_environment(DPCTL_KERNEL="jit"))


@pytest.fixture
def cli_env(warm_kernel: None) -> dict[str, str]:
    """`cli_environment()` with the kernel already in the cache."""
    return cli_environment()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "fuzz: the long fuzzing campaign (run with -m fuzz)")
    _start_jit_warm_up(config)


def pytest_unconfigure(config: pytest.Config) -> None:
    _stop_jit_warm_up()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if "fuzz" in (config.option.markexpr or ""):
        return
    keep = [i for i in items if i.get_closest_marker("fuzz") is None]
    dropped = [i for i in items if i.get_closest_marker("fuzz") is not None]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = keep


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, exitstatus: int,
                            config: pytest.Config) -> None:
    """Say that the fuzz campaign was left out: pytest-xdist reports no deselected count."""
    if "fuzz" not in (config.option.markexpr or ""):
        terminalreporter.write_line(
            "not run: the long fuzzing campaign (tests marked fuzz; run it with -m fuzz)")
