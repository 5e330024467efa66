"""Front end over the compiled kernel: `simulate(scenario) -> Trajectory`, `simulate_many`."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from dpctl import metrics as MX
from dpctl.cache import kernel_module
from dpctl.core import layout as L

# re-exported for code outside the kernel's rooms: the names of `Trajectory.samples` and
# `.events` columns, and the length of a metrics vector
from dpctl.core.layout import EVENT_FIELDS as EVENT_FIELDS
from dpctl.core.layout import LOG_FIELDS as LOG_FIELDS
from dpctl.core.layout import N_METRICS as N_METRICS
from dpctl.pack import KernelInputs, pack
from dpctl.scenario.models import Scenario
from dpctl.trajectory import Metrics, Trajectory, metrics_frame

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["Trajectory", "metrics_from_vector", "simulate", "simulate_many", "simulate_packed"]

#: how many |psi| values at the end of sigma=3 intervals the kernel keeps for the median
HEADING_BUFFER = 100_000
#: default capacity of the event log (metrics never depend on it)
EVENT_CAPACITY = 200_000


def metrics_from_vector(m: np.ndarray) -> dict[str, Any]:
    """Name the kernel's metrics vector: every metric of `dpctl.metrics.METRICS`, read from
    its slot. NaN becomes None where a metric may be undefined (e.g. never entered the ball).

    Parameters
    ----------
    m : numpy.ndarray, shape (layout.N_METRICS,)
        A metrics vector of the kernel (`dpctl.core.layout`, ``M_*`` slots).

    Returns
    -------
    dict
        Metric name -> value, in the registry's order; units and meanings in
        `dpctl.metrics.METRICS`.
    """
    return MX.from_vector(m)


def simulate_inputs(
    inputs: KernelInputs, scenario: Scenario, log_every: int | None = None,
    event_capacity: int = EVENT_CAPACITY,
) -> Trajectory:
    """Run the kernel on packed inputs (the scenario is carried along for the results).

    Parameters
    ----------
    inputs : KernelInputs
        ``dpctl.pack(scenario)``.
    scenario : Scenario
        The scenario `inputs` were packed from.
    log_every : int, optional
        Log decimation override (1: every step).
    event_capacity : int
        Rows of the event log (metrics never depend on it).

    Returns
    -------
    Trajectory
    """
    run_inputs, out = run_buffers(inputs, log_every, event_capacity)
    n_samples, n_events = kernel_module().simulate_one(*run_inputs.arguments(), *out)
    return Trajectory(scenario, _trimmed(out.samples, n_samples), out.events[:n_events].copy(),
                      out.metrics, metrics_from_vector(out.metrics))


def _trimmed(buffer: np.ndarray, rows: int) -> np.ndarray:
    """The first `rows` rows of a kernel buffer: a view when they are most of it (a full-rate
    log's samples would otherwise be held twice at the peak), else a copy, which frees the
    rest."""
    return buffer[:rows] if 2 * rows >= len(buffer) else buffer[:rows].copy()


class OutputBuffers(NamedTuple):
    """What `simulate_one` fills, in its order after the inputs."""

    samples: np.ndarray
    events: np.ndarray
    heading_buffer: np.ndarray
    metrics: np.ndarray


def run_buffers(inputs: KernelInputs, log_every: int | None = None,
                event_capacity: int = EVENT_CAPACITY) -> tuple[KernelInputs, OutputBuffers]:
    """The inputs of one `simulate_one` call (`log_every` applied) and fresh output buffers.

    The sample, event and heading buffers are left unzeroed: the kernel writes every value of
    the rows it reports and reads only what it wrote (the tests fill them with NaN and compare).
    Zeroing the 22 MB event log cost about a fifth of a fig7 run on every call after a
    process's first, once the allocator serves blocks that size from its heap.
    """
    settings = inputs.settings.copy()
    if log_every is not None:
        if not isinstance(log_every, int | np.integer) or isinstance(log_every, bool):
            from dpctl.errors import InputError, Problem

            raise InputError([Problem.usage("log_every", (
                f"must be a whole number of steps >= 1, got {type(log_every).__name__}"))])
        settings[L.S_LOG_EVERY] = max(1, int(log_every))
    n_log = inputs.n_steps // int(settings[L.S_LOG_EVERY]) + 2
    # refused before anything is allocated: a log_every or event_capacity beyond what the
    # scenario's own log (bounded by simulation.max_log_mb when it was validated) or 1 GiB
    # needs; a request for petabytes would otherwise reach numpy
    row, bound = L.N_LOG * 8, 1 << 30
    own = (inputs.n_steps // max(1, int(inputs.settings[L.S_LOG_EVERY])) + 2) * row
    for what, need, limit, fix in (
            ("log_every", n_log * row, max(bound, own), "log fewer steps (a larger log_every)"),
            ("event_capacity", event_capacity * L.N_EVENT * 8, bound,
             "a smaller event_capacity")):
        if need > limit or need <= 0:
            from dpctl.errors import InputError, Problem

            raise InputError([Problem.usage(what, (
                f"would need a {need / 2**20:,.0f} MiB buffer (limit {limit / 2**20:,.0f} MiB);"
                f" ask for {fix}" if need > 0 else "must be at least 1"))])
    return replace(inputs, settings=settings), OutputBuffers(
        np.empty((n_log, L.N_LOG)), np.empty((event_capacity, L.N_EVENT)),
        np.empty(HEADING_BUFFER), np.zeros(L.N_METRICS))


def simulate(scenario: Scenario, log_every: int | None = None) -> Trajectory:
    """Simulate one scenario.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (`dpctl.load_scenario`, `dpctl.scenario_from_text`).
    log_every : int, optional
        Log every n-th integration step (1: every step); default: as the scenario's
        ``simulation.log_rate_hz`` says. The metrics never depend on it: they are computed at every
        step.

    Returns
    -------
    Trajectory
        Samples (``traj["x"]``, ``traj.t``, ``traj.to_pandas()``), events
        (``traj.to_pandas("events")``) and metrics (``traj.metrics``, with units).

    Examples
    --------
    >>> traj = dpctl.simulate(dpctl.load_scenario("scenarios/paper/fig7.yaml"))  # doctest: +SKIP
    >>> traj.metrics["t_entry_s"]                                                # doctest: +SKIP
    """
    return simulate_inputs(pack(scenario), scenario, log_every=log_every)


def simulate_many(scenarios: list[Scenario], *, as_frame: bool = False
                  ) -> list[Metrics] | pd.DataFrame:
    """The metrics of many scenarios, computed in one kernel call, without logs.

    Bit for bit the metrics `simulate` computes for each scenario alone.

    Parameters
    ----------
    scenarios : list of Scenario
        Validated scenarios.
    as_frame : bool, default False
        False: a list of `Metrics` (one per scenario, in order). True: a pandas DataFrame,
        one row per scenario: ``name``, then one named column per flat metric
        (``t_entry_s``, ..., ``transitions_1_2``, ``time_in_mode_s_1``, ...); units in
        ``df.attrs["units"]``.

    Returns
    -------
    list of Metrics or pandas.DataFrame

    See Also
    --------
    simulate_packed : the raw metrics vectors, for the sweep engine.
    """
    vectors = simulate_packed([pack(s) for s in scenarios])
    rows = [Metrics(metrics_from_vector(m)) for m in vectors]
    if as_frame:
        return metrics_frame(rows, [s.name for s in scenarios])
    return rows


def simulate_packed(packed: list[KernelInputs]) -> np.ndarray:
    """Metrics vectors of already packed scenarios (one batch call into the kernel).

    Parameters
    ----------
    packed : list of KernelInputs
        ``[dpctl.pack(s) for s in scenarios]``.

    Returns
    -------
    numpy.ndarray, shape (len(packed), layout.N_METRICS)
        One metrics vector per scenario (name them with `metrics_from_vector`).
    """
    metrics = np.zeros((len(packed), L.N_METRICS))
    if packed:
        kernel_module().simulate_batch(*batch_arguments(packed), metrics)
    return metrics


def batch_arguments(packed: list[KernelInputs]) -> tuple[Any, ...]:
    """`simulate_batch`'s arguments for `packed` (one or more), all but the metrics table:
    the scenarios' vectors stacked row by row, their schedules and noise draws concatenated
    with offsets (C-contiguous float64 and int64, as KernelInputs guarantees)."""
    n = len(packed)
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([p.current_t.size for p in packed])
    noise_offsets = np.zeros(n + 1, dtype=np.int64)
    noise_offsets[1:] = np.cumsum([p.sensor_noise.shape[0] for p in packed])
    return (np.stack([p.plant for p in packed]), np.stack([p.controller for p in packed]),
            np.stack([p.settings for p in packed]), offsets,
            np.concatenate([p.current_t for p in packed]),
            np.concatenate([p.current_speed for p in packed]),
            np.concatenate([p.current_direction for p in packed]),
            np.stack([p.initial_state for p in packed]), noise_offsets,
            np.concatenate([p.sensor_noise for p in packed]), HEADING_BUFFER)
