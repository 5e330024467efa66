"""The one bridge from a validated Scenario to the kernel's flat input arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dpctl.core import layout as L
from dpctl.errors import InputError, Problem
from dpctl.scenario.loader import checked_scenario
from dpctl.scenario.models import Scenario, Simulation
from dpctl.scenario.options import SENSOR_CHANNELS, SENSOR_TO_SI, GaussMarkov


@dataclass(frozen=True)
class KernelInputs:
    """Everything `simulate_one` needs, as plain arrays (see `dpctl.core.layout`).

    Every array is made C-contiguous float64 here, the one form the kernel's entry points are
    compiled for (any other layout would make numba compile them again).
    """

    plant: np.ndarray
    controller: np.ndarray
    settings: np.ndarray
    current_t: np.ndarray
    current_speed: np.ndarray
    current_direction: np.ndarray
    initial_state: np.ndarray
    sensor_noise: np.ndarray  # standard normal draws, one row of N_SENSOR per control sample

    def __post_init__(self) -> None:
        for f in fields(self):
            a = getattr(self, f.name)
            object.__setattr__(self, f.name, np.ascontiguousarray(a, dtype=np.float64))

    def arguments(self) -> tuple[np.ndarray, ...]:
        """The arrays in `simulate_one`'s order (the fields' order), before its outputs."""
        return tuple(getattr(self, f.name) for f in fields(self))

    @property
    def n_steps(self) -> int:
        s = self.settings
        return int(math.ceil(s[L.S_T_END] / s[L.S_DT] - 1e-9))


def current_schedule(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The true current as a schedule: segment start times (s), speeds (m/s), directions (rad),
    and whether to interpolate linearly between rows (else piecewise constant)."""
    cur = scenario.current
    if cur is None:
        return np.zeros(1), np.zeros(1), np.zeros(1), False
    beta = math.radians(cur.direction_deg)
    var = cur.variation
    duration = scenario.simulation.duration_s
    if var.kind == "uniform_deviation":
        n = max(1, int(math.ceil(duration / var.hold_s - 1e-9)))
        rng = np.random.default_rng(var.seed)
        dev = np.radians(rng.uniform(-var.half_width_deg, var.half_width_deg, size=n))
        t = np.arange(n, dtype=float) * var.hold_s
        return t, np.full(n, cur.speed_mps), beta + dev, False
    if var.kind == "gauss_markov" and var.gauss_markov is not None:
        return (*gauss_markov_current(var.gauss_markov, cur.speed_mps, beta, duration), True)
    if var.kind == "schedule" and var.schedule is not None:
        sch = var.schedule
        if sch.rows is None:
            raise ValueError(f"the current schedule file {sch.file!r} was not read; load the "
                             "scenario with dpctl.load_scenario")
        rows = np.array(sch.rows, dtype=float)
        return rows[:, 0], rows[:, 1], np.radians(rows[:, 2]), sch.interpolation == "linear"
    return np.zeros(1), np.array([cur.speed_mps]), np.array([beta]), False


def gauss_markov_current(
    gm: GaussMarkov, speed: float, beta: float, duration: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of d' = -d/T + w at period gm.sample_s, started at d = 0."""
    n = int(math.ceil(duration / gm.sample_s - 1e-9)) + 2
    t = np.arange(n, dtype=float) * gm.sample_s
    rng = np.random.default_rng(gm.seed)
    z = rng.standard_normal((n, 2))

    def process(tau: float, sigma: float, col: int) -> np.ndarray:
        a = math.exp(-gm.sample_s / tau)
        b = sigma * math.sqrt(1.0 - a * a)
        d = np.zeros(n)
        for i in range(1, n):
            d[i] = a * d[i - 1] + b * z[i, col]
        return d

    speeds = np.full(n, speed)
    if gm.speed is not None:
        sp = gm.speed
        hi = math.inf if sp.max_mps is None else sp.max_mps
        speeds = np.clip(speed + process(sp.time_constant_s, sp.sigma_mps, 0), sp.min_mps, hi)
    dirs = np.full(n, beta)
    if gm.direction is not None:
        dr = gm.direction
        dev = process(dr.time_constant_s, math.radians(dr.sigma_deg), 1)
        if dr.max_deviation_deg is not None:
            lim = math.radians(dr.max_deviation_deg)
            dev = np.clip(dev, -lim, lim)
        dirs = beta + dev
    return t, speeds, dirs


def sensor_noise(scenario: Scenario) -> np.ndarray:
    """Standard normal draws, one row per control sample (none without sensor noise)."""
    sens = scenario.sensors
    rate = scenario.controller.sample_rate_hz
    if sens is None or rate is None:
        return np.zeros((0, L.N_SENSOR))
    stds = [getattr(sens.noise_std, ch) for ch in SENSOR_CHANNELS]
    if not any(stds):
        return np.zeros((0, L.N_SENSOR))
    n = int(math.ceil(scenario.simulation.duration_s * rate + 1e-9)) + 1
    return np.random.default_rng(sens.seed).standard_normal((n, L.N_SENSOR))


def pack(scenario: Scenario) -> KernelInputs:
    """Translate a scenario into kernel inputs (degrees to radians, options to codes).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario. One changed since it was validated is validated again
        (`dpctl.scenario.loader.checked_scenario`).

    Returns
    -------
    KernelInputs
        The flat arrays the compiled kernel takes (slots: `dpctl.core.layout`).

    Raises
    ------
    InputError
        The scenario, as it is now, is not valid (what its file would get).
    """
    scenario = checked_scenario(scenario)
    try:
        return _pack(scenario)
    except ValueError as exc:  # a schedule whose file: was never read
        raise InputError([Problem.usage("current.variation.schedule", str(exc))]) from None


def log_every(sim: Simulation) -> int:
    """Integration steps between two logged samples (a scenario's log decimation)."""
    return max(1, round(1.0 / (sim.log_rate_hz * sim.dt_s)))


def _pack(scenario: Scenario) -> KernelInputs:
    v = scenario.vehicle
    plant = np.full(L.N_PLANT, math.inf)
    plant[: len(L.PLANT_FIELDS)] = [getattr(v, f) for f in L.PLANT_FIELDS]
    det = v.m22 * v.m33 - v.m23 * v.m23
    plant[L.P_INV_M11] = 1.0 / v.m11
    plant[L.P_I22] = v.m33 / det  # the inverse's (v_r, v_r) entry
    plant[L.P_I23] = v.m23 / det
    plant[L.P_I33] = v.m22 / det  # the inverse's (r, r) entry
    act = scenario.actuators
    if act is not None:
        for slot, value in ((L.P_TAU_U_MAX, act.tau_u_max_n), (L.P_TAU_R_MAX, act.tau_r_max_nm),
                            (L.P_TAU_U_RATE, act.tau_u_rate_nps),
                            (L.P_TAU_R_RATE, act.tau_r_rate_nmps)):
            if value is not None:
                plant[slot] = value

    c = scenario.controller
    model = c.model
    ctrl = np.zeros(L.N_CTRL)
    for slot, name in enumerate(L.CONTROLLER_MODEL_FIELDS, start=L.C_M11):
        own = getattr(model, name) if model is not None else None
        pct = getattr(c.model_error_pct, name) if c.model_error_pct is not None else None
        if own is not None:
            ctrl[slot] = own
        elif pct is not None:
            ctrl[slot] = getattr(v, name) * (1.0 + pct / 100.0)
        else:
            ctrl[slot] = getattr(v, name)
    g = c.gains
    ctrl[L.C_K1:L.C_K1 + len(L.GAIN_FIELDS)] = [getattr(g, name) for name in L.GAIN_FIELDS]
    ctrl[L.C_R0] = c.r0_m
    ctrl[L.C_KNOWN] = 1.0 if c.knows_current else 0.0
    # the bound is all an unknown-current controller gets; a known one may use it for worst_case
    vmax = c.vmax_mps if c.vmax_mps is not None else scenario.current_speed_mps
    ctrl[L.C_VMAX] = vmax
    ctrl[L.C_SIGMA2_STAY_IN_A] = 1.0 if c.sigma2_in_A == "stay" else 0.0
    ctrl[L.C_GAMMA3_USE_K5] = 1.0 if c.gamma3_unknown_heading_gain == "k5" else 0.0
    ctrl[L.C_VEL_FEEDBACK] = {
        "relative": L.VEL_RELATIVE, "ground": L.VEL_GROUND, "worst_case": L.VEL_WORST_CASE,
    }[c.velocity_feedback]

    sim = scenario.simulation
    settings = np.zeros(L.N_SETTINGS)
    settings[L.S_DT] = sim.dt_s
    settings[L.S_T_END] = sim.duration_s
    settings[L.S_LOG_EVERY] = log_every(sim)
    settings[L.S_MAX_EVENTS_PER_S] = sim.max_events_per_s
    settings[L.S_SANITY_RADIUS] = sim.sanity_radius_m
    settings[L.S_EVENT_TOL] = sim.event_tolerance_s
    if c.sample_rate_hz is not None:
        settings[L.S_CONTROL_PERIOD] = 1.0 / c.sample_rate_hz
    if scenario.sensors is not None:
        sens = scenario.sensors
        for i, (ch, si) in enumerate(zip(SENSOR_CHANNELS, SENSOR_TO_SI, strict=True)):
            settings[L.S_SENSOR_STD + i] = getattr(sens.noise_std, ch) * si
            settings[L.S_SENSOR_BIAS + i] = getattr(sens.bias, ch) * si

    cur_t, cur_v, cur_b, linear = current_schedule(scenario)
    settings[L.S_CURRENT_LINEAR] = 1.0 if linear else 0.0

    ini = scenario.initial
    psi0 = math.radians(ini.psi_deg)
    if ini.relative_velocity is not None:
        rv = ini.relative_velocity
        nu0 = (rv.u_r_mps, rv.v_r_mps, rv.r_radps)
    else:  # at rest over ground: nu_r = -nu_c
        vc0, b0 = cur_v[0], cur_b[0]
        nu0 = (-vc0 * math.cos(b0 - psi0), -vc0 * math.sin(b0 - psi0), 0.0)
    y0 = np.array([ini.x, ini.y, psi0, *nu0], dtype=float)
    return KernelInputs(plant, ctrl, settings, cur_t, cur_v, cur_b, y0, sensor_noise(scenario))
