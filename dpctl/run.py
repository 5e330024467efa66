"""One scenario end to end: load, simulate, evaluate, write the log."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar, cast

from dpctl import __version__
from dpctl.cache import Background
from dpctl.errors import OutputError, Problem
from dpctl.log.writer import write_log
from dpctl.paths import output_under
from dpctl.scenario.loader import load_scenario
from dpctl.scenario.models import Scenario
from dpctl.simulate import Trajectory, simulate
from dpctl.verdict import Verdict, evaluate


@dataclass
class RunResult:
    """A finished run: what was simulated, how it went, where its log is.

    Attributes
    ----------
    scenario : Scenario
    file : str or None
        The scenario file (None for a scenario built in Python).
    trajectory : Trajectory
    verdict : Verdict
    log : Path or None
        The MCAP log written (None: no log).
    """

    scenario: Scenario
    file: str | None
    trajectory: Trajectory
    verdict: Verdict
    log: Path | None

    @property
    def passed(self) -> bool:
        return self.verdict.passed

    def to_dict(self) -> dict[str, Any]:
        """The per-scenario entry of `dpctl run --json`."""
        d = self.verdict.to_dict()
        return {"scenario": self.scenario.name, "file": self.file, "passed": self.passed,
                **{k: d[k] for k in ("margin", "criteria", "notes")},
                "metrics": self.trajectory.metrics,
                "log": None if self.log is None else str(self.log)}


T = TypeVar("T")

#: how often (s) the main thread wakes while the kernel runs, to let signal handlers run
POLL_S = 0.05


def interruptible(fn: Callable[..., T], *args: Any) -> T:
    """fn(*args) in a daemon thread while the main thread waits in POLL_S slices, so that a
    signal handler runs (and its exception propagates) during a long nogil kernel call."""
    if threading.current_thread() is not threading.main_thread():
        return fn(*args)
    job = Background("dpctl-kernel", fn, *args)
    while not job.wait(POLL_S):
        pass
    return cast(T, job.result())


def log_path(scenario: Scenario, out_dir: str | Path, log_name: str | None = None) -> Path:
    """Where `run_loaded` writes the log: ``<log_name or scenario name>.mcap`` under out_dir."""
    return output_under(Path(out_dir), log_name or scenario.name, ".mcap")


def run_loaded(
    scenario: Scenario, out_dir: str | Path | None = "runs", file: str | None = None,
    log_name: str | None = None,
) -> RunResult:
    """Simulate and judge a validated scenario; write its log into `out_dir`.

    The kernel runs in a worker thread (`interruptible`), so SIGTERM/SIGINT act at once.

    Parameters
    ----------
    scenario : Scenario
    out_dir : str or Path or None
        Folder for ``<scenario name>.mcap``; None writes no log.
    file : str, optional
        The file the scenario came from (reported in the results).
    log_name : str, optional
        The log's file name without ``.mcap`` (default: the scenario's name).

    Returns
    -------
    RunResult

    Raises
    ------
    OutputError
        The log could not be written (it carries the finished RunResult).
    """
    traj = interruptible(simulate, scenario)
    verdict = evaluate(scenario, traj.metrics)
    result = RunResult(scenario, file, traj, verdict, None)
    if out_dir is not None:
        path = log_path(scenario, out_dir, log_name)
        try:
            result.log = write_log(path, traj, verdict)
        except OSError as exc:
            raise OutputError([Problem(str(path), 1, 1, "--out", f"cannot write the log: "
                                       f"{exc.strerror or exc}")], result) from None
    return result


def run_scenario(path: str | Path, out_dir: str | Path | None = "runs") -> RunResult:
    """Load, simulate, judge and log one scenario file (what `dpctl run FILE` does).

    Parameters
    ----------
    path : str or Path
        A scenario file.
    out_dir : str or Path or None
        Folder for the MCAP log; None writes none.

    Returns
    -------
    RunResult
        ``.passed``, ``.verdict``, ``.trajectory``, ``.log``.

    Raises
    ------
    InputError
        The file is invalid.
    """
    return run_loaded(load_scenario(path), out_dir, str(path))


def results_json(results: list[RunResult]) -> dict[str, Any]:
    """The document `dpctl run --json` writes."""
    return {"dpctl_version": __version__, "passed": all(r.passed for r in results),
            "results": [r.to_dict() for r in results]}
