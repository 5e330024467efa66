"""dpctl: simulate and verify the Panagou-Kyriakopoulos hybrid dynamic-positioning controller.

The Python API, as the CLI uses it::

    import dpctl
    scenario = dpctl.load_scenario("scenarios/paper/fig7.yaml")
    traj = dpctl.simulate(scenario)          # Trajectory: traj["x"], traj.t, traj.metrics
    df = traj.to_pandas()                    # samples (events: traj.to_pandas("events"))
    verdict = dpctl.evaluate(scenario, traj.metrics)
    dpctl.write_log("runs/fig7.mcap", traj, verdict)
    table = dpctl.simulate_many([scenario] * 10, as_frame=True)   # one row per scenario

or in one call: `result = dpctl.run_scenario("scenarios/paper/fig7.yaml", out_dir="runs")`.
See docs/api.md for a worked example.

The exports are loaded lazily (``dpctl validate`` never pays for compiling the kernel). Two of
them share their name with the module that defines them (`dpctl.simulate`, `dpctl.pack`): the
package attribute is always the function, whatever is imported when; the modules stay
reachable as ``sys.modules["dpctl.simulate"]`` and through ``from dpctl.simulate import ...``.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

from dpctl import cache as _cache

__version__ = "0.1.0"

# before anything imports the kernel: numba's cache goes to the user's cache folder
_cache.configure()

_EXPORTS = {
    "Scenario": "dpctl.scenario.models",
    "InputError": "dpctl.errors",
    "Problem": "dpctl.errors",
    "load_scenario": "dpctl.scenario.loader",
    "scenario_from_text": "dpctl.scenario.loader",
    "pack": "dpctl.pack",
    "simulate": "dpctl.simulate",
    "simulate_many": "dpctl.simulate",
    "Trajectory": "dpctl.trajectory",
    "Metrics": "dpctl.trajectory",
    "evaluate": "dpctl.verdict",
    "Verdict": "dpctl.verdict",
    "write_log": "dpctl.log.writer",
    "run_scenario": "dpctl.run",
    "RunResult": "dpctl.run",
}

__all__ = ["__version__", *_EXPORTS]


class _Package(types.ModuleType):
    """The `dpctl` package object: importing a submodule named like an export (the import
    system then sets ``dpctl.simulate = <module dpctl.simulate>``) keeps the export."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == value.__name__:
            value = getattr(value, name)
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    # lazy, so that `dpctl schema` or `dpctl validate` never pay for compiling the kernel
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'dpctl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # found directly from now on (and never replaced by a module)
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
