"""Shared paths, and the one kernel cache every test of a session uses.

numba's JIT of the kernel takes 20 to 60 s to compile, so the whole session (in-process tests,
`dpctl` subprocesses, sweep workers) shares ONE cache folder: the one dpctl would use anyway
(``DPCTL_CACHE_DIR`` if set, as `.ci/run` and the workflow do, else the user's cache folder).
It is pinned in the environment here, before
any test imports the kernel, so a test that changes HOME or XDG_CACHE_HOME for a subprocess
still shares it.

The `slow` and `fuzz` markers (`OPT_IN`): those groups run only when asked for (`-m slow`,
`-m fuzz`; `.ci/run` runs both); a run without them deselects them (reported, not skipped).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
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
    """Both kernel entry points compiled (or loaded) into the session's cache, so that a
    subprocess started after this finds them warm. Under pytest-xdist the first worker that
    needs them compiles (about 30 s) while the others wait on a file lock, then load."""
    key = hashlib.sha256(str(KERNEL_CACHE.kernel_dir).encode()).hexdigest()[:16]
    lock = Path(tempfile.gettempdir()) / f"dpctl-tests-{key}.lock"
    with lock.open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        load_kernel(batch=False)
        load_kernel(batch=True)


@pytest.fixture
def cli_env(warm_kernel: None) -> dict[str, str]:
    """`cli_environment()` with the kernel already in the cache."""
    return cli_environment()


#: groups left out of the default run (`python -m pytest`), each run by `-m NAME` (`.ci/run`
#: runs them all): marker -> what it holds and roughly how long it takes on 2 cores
OPT_IN = {
    "slow": "cold compiles, killed and concurrent processes, long runs (about 3 min)",
    "fuzz": "the long hostile-input campaign (about 10 min with DPCTL_FUZZ_EXAMPLES=1000)",
}


def _asked_for(config: pytest.Config, marker: str) -> bool:
    return marker in (config.option.markexpr or "")


def pytest_configure(config: pytest.Config) -> None:
    for marker, what in OPT_IN.items():
        config.addinivalue_line("markers", f"{marker}: {what} (run with -m {marker})")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    left_out = [m for m in OPT_IN if not _asked_for(config, m)]
    dropped = [i for i in items if any(i.get_closest_marker(m) for m in left_out)]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = [i for i in items if i not in dropped]


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter, exitstatus: int,
                            config: pytest.Config) -> None:
    """Say which opt-in groups were left out: pytest-xdist reports no deselected count."""
    for marker, what in OPT_IN.items():
        if not _asked_for(config, marker):
            terminalreporter.write_line(
                f"not run: {what} (tests marked {marker}; run them with -m {marker})")
