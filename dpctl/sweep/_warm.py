"""Imported once per worker process (or by the forkserver, before it forks workers): loads the
compiled kernel from numba's cache by running a two-step scenario, so that no chunk pays for it.
"""

from __future__ import annotations


def _warm() -> None:
    from dpctl.startup import import_numba_without_blas_probe

    import_numba_without_blas_probe()
    from dpctl.pack import pack
    from dpctl.scenario.models import Scenario
    from dpctl.simulate import simulate_packed

    s = Scenario.model_validate({
        "name": "warm", "current": {"speed_mps": 0.1, "direction_deg": 0},
        "controller": {"knows_current": True}, "initial": {"x": 1.0, "y": 1.0},
        "simulation": {"duration_s": 0.002, "dt_s": 0.001},
    })
    simulate_packed([pack(s)])


_warm()
