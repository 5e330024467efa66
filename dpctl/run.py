"""One scenario end to end: load, simulate, evaluate, write the log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpctl import __version__
from dpctl.log.writer import write_log
from dpctl.scenario.loader import load_scenario
from dpctl.scenario.models import Scenario
from dpctl.simulate import Trajectory, simulate
from dpctl.verdict import Verdict, evaluate


@dataclass
class RunResult:
    """A finished run: what was simulated, how it went, where its log is."""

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
        return {
            "scenario": self.scenario.name,
            "file": self.file,
            "passed": self.passed,
            "margin": d["margin"],
            "criteria": d["criteria"],
            "notes": d["notes"],
            "metrics": self.trajectory.metrics,
            "log": None if self.log is None else str(self.log),
        }


def run_loaded(
    scenario: Scenario, out_dir: str | Path | None = "runs", file: str | None = None
) -> RunResult:
    """Simulate and judge a validated scenario; write its log into out_dir (None: no log)."""
    traj = simulate(scenario)
    verdict = evaluate(scenario, traj.metrics)
    log = None
    if out_dir is not None:
        log = write_log(Path(out_dir) / f"{scenario.name}.mcap", traj, verdict)
    return RunResult(scenario, file, traj, verdict, log)


def run_scenario(path: str | Path, out_dir: str | Path | None = "runs") -> RunResult:
    """Load, simulate, judge and log one scenario file."""
    scenario = load_scenario(path)
    return run_loaded(scenario, out_dir, str(path))


def results_json(results: list[RunResult]) -> dict[str, Any]:
    """The document `dpctl run --json` writes."""
    return {
        "dpctl_version": __version__,
        "passed": all(r.passed for r in results),
        "results": [r.to_dict() for r in results],
    }
