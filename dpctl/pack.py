"""The one bridge from a validated Scenario to the kernel's flat input arrays."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dpctl.core import layout as L
from dpctl.scenario.models import Scenario


@dataclass(frozen=True)
class KernelInputs:
    """Everything `simulate_one` needs, as plain arrays (see `dpctl.core.layout`)."""

    plant: np.ndarray
    controller: np.ndarray
    settings: np.ndarray
    current_t: np.ndarray
    current_speed: np.ndarray
    current_direction: np.ndarray
    initial_state: np.ndarray
    sensor_noise: np.ndarray  # standard normal draws, one row of N_SENSOR per control sample

    @property
    def n_steps(self) -> int:
        s = self.settings
        return int(math.ceil(s[L.S_T_END] / s[L.S_DT] - 1e-9))


def current_schedule(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment start times (s), speeds (m/s) and directions (rad) of the true current."""
    cur = scenario.current
    if cur is None:
        return np.zeros(1), np.zeros(1), np.zeros(1)
    beta = math.radians(cur.direction_deg)
    var = cur.variation
    if var.kind == "uniform_deviation":
        n = max(1, int(math.ceil(scenario.simulation.duration_s / var.hold_s - 1e-9)))
        rng = np.random.default_rng(var.seed)
        dev = np.radians(rng.uniform(-var.half_width_deg, var.half_width_deg, size=n))
        t = np.arange(n, dtype=float) * var.hold_s
        return t, np.full(n, cur.speed_mps), beta + dev
    return np.zeros(1), np.array([cur.speed_mps]), np.array([beta])


def pack(scenario: Scenario) -> KernelInputs:
    """Translate a scenario into kernel inputs (degrees to radians, options to codes)."""
    v = scenario.vehicle
    plant = np.full(L.N_PLANT, math.inf)
    plant[: len(L.PLANT_FIELDS)] = [getattr(v, f) for f in L.PLANT_FIELDS]

    c = scenario.controller
    model = c.model
    ctrl = np.zeros(L.N_CTRL)
    for slot, name in zip(
        (L.C_M11, L.C_M22, L.C_M33, L.C_XU, L.C_XUU, L.C_NR, L.C_NRR),
        ("m11", "m22", "m33", "Xu", "Xuu", "Nr", "Nrr"), strict=True,
    ):
        own = getattr(model, name) if model is not None else None
        ctrl[slot] = getattr(v, name) if own is None else own
    g = c.gains
    ctrl[L.C_K1:L.C_KR + 1] = [g.k1, g.k2, g.k3, g.k4, g.k5, g.ku, g.kr]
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
    settings[L.S_LOG_EVERY] = max(1, round(1.0 / (sim.log_rate_hz * sim.dt_s)))
    settings[L.S_MAX_EVENTS_PER_S] = sim.max_events_per_s
    settings[L.S_SANITY_RADIUS] = sim.sanity_radius_m
    settings[L.S_CURRENT_LINEAR] = 0.0
    settings[L.S_EVENT_TOL] = sim.event_tolerance_s

    cur_t, cur_v, cur_b = current_schedule(scenario)

    ini = scenario.initial
    psi0 = math.radians(ini.psi_deg)
    if ini.relative_velocity is not None:
        rv = ini.relative_velocity
        nu0 = (rv.u_r_mps, rv.v_r_mps, rv.r_radps)
    else:  # at rest over ground: nu_r = -nu_c
        vc0, b0 = cur_v[0], cur_b[0]
        nu0 = (-vc0 * math.cos(b0 - psi0), -vc0 * math.sin(b0 - psi0), 0.0)
    y0 = np.array([ini.x, ini.y, psi0, *nu0], dtype=float)
    noise = np.zeros((0, L.N_SENSOR))
    return KernelInputs(plant, ctrl, settings, cur_t, cur_v, cur_b, y0, noise)
