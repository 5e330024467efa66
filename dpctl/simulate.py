"""Front end over the compiled kernel: `simulate(scenario) -> Trajectory`, `simulate_many`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpctl import modes as MODES
from dpctl.core import layout as L
from dpctl.core.kernel import simulate_batch, simulate_one

# re-exported for code outside the kernel's rooms: the names of `Trajectory.samples` and
# `.events` columns, and the length of a metrics vector
from dpctl.core.layout import EVENT_FIELDS as EVENT_FIELDS
from dpctl.core.layout import LOG_FIELDS as LOG_FIELDS
from dpctl.core.layout import N_METRICS as N_METRICS
from dpctl.pack import KernelInputs, pack
from dpctl.scenario.models import Scenario

#: how many |psi| values at the end of sigma=3 intervals the kernel keeps for the median
HEADING_BUFFER = 100_000
#: default capacity of the event log (metrics never depend on it)
EVENT_CAPACITY = 200_000


def metrics_from_vector(m: np.ndarray) -> dict[str, Any]:
    """Name the kernel's metrics vector. NaN becomes None (e.g. never entered the ball)."""

    def num(i: int) -> float | None:
        v = float(m[i])
        return None if math.isnan(v) else v

    n = len(MODES.NUMBERS)  # the kernel's transition table is n x n, row-major from sigma = 1
    transitions = {
        MODES.transition(a, b): int(m[L.M_TRANSITIONS + n * (a - 1) + b - 1])
        for a in MODES.NUMBERS for b in MODES.NUMBERS
        if a != b and m[L.M_TRANSITIONS + n * (a - 1) + b - 1] > 0
    }
    status = int(m[L.M_STATUS])
    return {
        "t_entry_s": num(L.M_T_ENTRY),
        "eps_after_entry_m": num(L.M_EPS_AFTER_ENTRY),
        "final_error_m": num(L.M_FINAL_ERROR),
        "max_error_m": num(L.M_MAX_POS_ERR),
        "rms_error_m": num(L.M_RMS_ERROR),
        "min_error_m": num(L.M_MIN_ERROR),
        "switches": int(m[L.M_SWITCHES]),
        "transitions": transitions,
        "min_dwell_s": num(L.M_MIN_DWELL),
        "time_in_mode_s": {str(s): float(m[L.M_TIME_IN_MODE + s - 1]) for s in MODES.NUMBERS},
        "heading_end_sigma3_median_rad": num(L.M_HEADING_END3_MEDIAN),
        "heading_end_sigma3_max_rad": num(L.M_HEADING_END3_MAX),
        "sigma3_intervals": int(m[L.M_HEADING_END3_COUNT]),
        "sigma3_intervals_total": int(m[L.M_SIGMA3_TOTAL]),
        "sgn_flips": int(m[L.M_SGN_FLIPS]),
        "heading_wraps": int(m[L.M_HEADING_WRAPS]),
        "peak_tau_u": float(m[L.M_PEAK_TAU_U]),
        "peak_tau_r": float(m[L.M_PEAK_TAU_R]),
        "events_located": int(m[L.M_EVENTS_LOCATED]),
        "events_capped": int(m[L.M_EVENTS_CAPPED]),
        "max_current_speed_mps": float(m[L.M_MAX_CURRENT_SPEED]),
        "current_exceeds_vmax": bool(m[L.M_CURRENT_ABOVE_BOUND]),
        "peak_tau_u_cmd": float(m[L.M_PEAK_TAU_U_CMD]),
        "peak_tau_r_cmd": float(m[L.M_PEAK_TAU_R_CMD]),
        "saturated_fraction_u": float(m[L.M_SAT_FRACTION_U]),
        "saturated_fraction_r": float(m[L.M_SAT_FRACTION_R]),
        "control_samples": int(m[L.M_CONTROL_SAMPLES]),
        "steps": int(m[L.M_STEPS]),
        "t_stop_s": float(m[L.M_T_STOP]),
        "status": L.STATUS_NAMES[status],
        "diverged": status != L.STATUS_OK,
    }


@dataclass
class Trajectory:
    """A simulated run: logged samples, every discrete event, and the metrics of every step.

    `samples` has one row per log instant, columns `layout.LOG_FIELDS`; `events` one row per
    jump, columns `layout.EVENT_FIELDS` (kind 0: mode switch, 1/2: gamma1 sgn flips).
    """

    scenario: Scenario
    samples: np.ndarray
    events: np.ndarray
    metrics_vector: np.ndarray
    metrics: dict[str, Any] = field(init=False)

    def __post_init__(self) -> None:
        self.metrics = metrics_from_vector(self.metrics_vector)

    def column(self, name: str) -> np.ndarray:
        """One logged signal by name, e.g. `traj.column("x")`."""
        return self.samples[:, L.LOG_FIELDS.index(name)]

    @property
    def mode_switches(self) -> np.ndarray:
        """Rows of `events` that are mode switches."""
        return self.events[self.events[:, L.E_KIND] == L.KIND_MODE]

    @property
    def diverged(self) -> bool:
        return bool(self.metrics["diverged"])


def simulate_inputs(
    inputs: KernelInputs, scenario: Scenario, log_every: int | None = None,
    event_capacity: int = EVENT_CAPACITY,
) -> Trajectory:
    """Run the kernel on packed inputs (the scenario is carried along for the results)."""
    settings = inputs.settings.copy()
    if log_every is not None:
        settings[L.S_LOG_EVERY] = max(1, int(log_every))
    n_log = inputs.n_steps // int(settings[L.S_LOG_EVERY]) + 2
    samples = np.zeros((n_log, L.N_LOG))
    events = np.zeros((event_capacity, L.N_EVENT))
    hbuf = np.zeros(HEADING_BUFFER)
    metrics = np.zeros(L.N_METRICS)
    ns, ne = simulate_one(
        inputs.plant, inputs.controller, settings, inputs.current_t, inputs.current_speed,
        inputs.current_direction, inputs.initial_state, inputs.sensor_noise, samples, events,
        hbuf, metrics,
    )
    return Trajectory(scenario, samples[:ns].copy(), events[:ne].copy(), metrics)


def simulate(scenario: Scenario, log_every: int | None = None) -> Trajectory:
    """Simulate one scenario. `log_every` overrides the log decimation (1 = every step)."""
    return simulate_inputs(pack(scenario), scenario, log_every=log_every)


def simulate_many(scenarios: list[Scenario]) -> np.ndarray:
    """Metrics vectors (rows) of many scenarios in one kernel call, without logs.

    Bit for bit the metrics `simulate` computes for each scenario alone.
    """
    packed = [pack(s) for s in scenarios]
    return simulate_packed(packed)


def simulate_packed(packed: list[KernelInputs]) -> np.ndarray:
    """Metrics vectors of already packed scenarios (one batch call into the kernel)."""
    n = len(packed)
    metrics = np.zeros((n, L.N_METRICS))
    if n == 0:
        return metrics
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([p.current_t.size for p in packed])
    noise_offsets = np.zeros(n + 1, dtype=np.int64)
    noise_offsets[1:] = np.cumsum([p.sensor_noise.shape[0] for p in packed])
    simulate_batch(
        np.stack([p.plant for p in packed]), np.stack([p.controller for p in packed]),
        np.stack([p.settings for p in packed]), offsets,
        np.concatenate([p.current_t for p in packed]),
        np.concatenate([p.current_speed for p in packed]),
        np.concatenate([p.current_direction for p in packed]),
        np.stack([p.initial_state for p in packed]), noise_offsets,
        np.concatenate([p.sensor_noise for p in packed]), HEADING_BUFFER, metrics,
    )
    return metrics
