"""Grid and Monte Carlo sweeps: sweep files, expansion, batch engine, Parquet store, reports.

    from dpctl.sweep import load_sweep, run_sweep
    outcome = run_sweep(load_sweep("scenarios/sweeps/ci-small.yaml"), "sweep-out")
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_sweep", "run_sweep", "sweep_report", "sweep_schema"]


def __getattr__(name: str) -> Any:  # lazy: `dpctl validate` never imports the kernel
    if name == "load_sweep":
        from dpctl.sweep.load import load_sweep

        return load_sweep
    if name == "sweep_schema":
        from dpctl.sweep.models import sweep_schema

        return sweep_schema
    if name == "run_sweep":
        from dpctl.sweep.engine import run_sweep

        return run_sweep
    if name == "sweep_report":
        from dpctl.sweep.report import sweep_report

        return sweep_report
    raise AttributeError(f"module 'dpctl.sweep' has no attribute {name!r}")
