"""dpctl: simulate and verify the Panagou-Kyriakopoulos hybrid dynamic-positioning controller.

The Python API, as the CLI uses it::

    import dpctl
    scenario = dpctl.load_scenario("scenarios/paper/fig7.yaml")
    traj = dpctl.simulate(scenario)          # Trajectory: samples, events, metrics
    verdict = dpctl.evaluate(scenario, traj.metrics)
    dpctl.write_log("runs/fig7.mcap", traj, verdict)

or in one call: `result = dpctl.run_scenario("scenarios/paper/fig7.yaml", out_dir="runs")`.
"""

from __future__ import annotations

import importlib
from typing import Any

from dpctl import cache as _cache

__version__ = "0.1.0"

# before anything imports the kernel: numba's cache goes to the user's cache folder
_cache.configure()

_EXPORTS = {
    "Scenario": "dpctl.scenario.models",
    "InputError": "dpctl.errors",
    "load_scenario": "dpctl.scenario.loader",
    "scenario_from_text": "dpctl.scenario.loader",
    "pack": "dpctl.pack",
    "simulate": "dpctl.simulate",
    "simulate_many": "dpctl.simulate",
    "Trajectory": "dpctl.simulate",
    "evaluate": "dpctl.verdict",
    "Verdict": "dpctl.verdict",
    "write_log": "dpctl.log.writer",
    "run_scenario": "dpctl.run",
    "RunResult": "dpctl.run",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    # lazy, so that `dpctl schema` or `dpctl validate` never pay for compiling the kernel
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'dpctl' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
