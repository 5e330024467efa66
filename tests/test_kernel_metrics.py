"""The kernel's error metrics against an independent computation from a full-rate log."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dpctl.core import layout as L
from dpctl.core.kernel import simulate_one
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.simulate import simulate

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
#: these call numba's JIT kernel in this process
pytestmark = pytest.mark.usefixtures("warm_kernel")


def log_rms_and_min(traj) -> tuple[float, float]:
    """rms_error_m and min_error_m from the rows of a log_every=1 log (the grid points)."""
    t, x, y = traj.column("t"), traj.column("x"), traj.column("y")
    p2 = x * x + y * y
    after = p2[t >= traj.metrics["t_entry_s"]]
    rms = math.sqrt(np.cumsum(after)[-1] / after.size)  # cumsum: summed in time order
    entry = traj.mode_switches[0, L.E_POS_ERR]
    return rms, min(float(np.sqrt(p2.min())), float(entry))


@pytest.mark.parametrize("name", ["fig7", "fig10"])
def test_rms_and_min_error_equal_the_full_rate_log_exactly(name: str) -> None:
    traj = simulate(load_scenario(PAPER / f"{name}.yaml"), log_every=1)
    m = traj.metrics
    rms, closest = log_rms_and_min(traj)
    assert m["rms_error_m"] == rms
    assert m["min_error_m"] == closest
    assert 0 < m["min_error_m"] < m["rms_error_m"] < m["eps_after_entry_m"]


def test_sampled_entry_counts_r0_as_the_closest_approach_at_entry() -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("controller:\n",
                                                     "controller:\n  sample_rate_hz: 5\n")
    traj = simulate(scenario_from_text(text), log_every=1)
    t, x, y = traj.column("t"), traj.column("x"), traj.column("y")
    p2 = x * x + y * y
    assert traj.metrics["min_error_m"] == min(float(np.sqrt(p2.min())), 0.15)
    after = p2[t >= traj.metrics["t_entry_s"]]
    assert traj.metrics["rms_error_m"] == math.sqrt(np.cumsum(after)[-1] / after.size)


def test_never_entered_has_no_rms_but_a_finite_closest_approach() -> None:
    text = (PAPER / "fig7.yaml").read_text().replace("duration_s: 40", "duration_s: 2")
    traj = simulate(scenario_from_text(text), log_every=1)
    m = traj.metrics
    assert m["t_entry_s"] is None and m["rms_error_m"] is None
    assert m["min_error_m"] == float(traj.column("pos_err").min())
    assert m["min_error_m"] > 0.15  # never within r0: the margin min - r0 is finite and > 0


def test_sigma3_total_counts_past_the_heading_buffer() -> None:
    inputs = pack(load_scenario(PAPER / "fig10.yaml"))

    def run(hbuf_len: int) -> np.ndarray:
        m = np.zeros(L.N_METRICS)
        simulate_one(inputs.plant, inputs.controller, inputs.settings, inputs.current_t,
                     inputs.current_speed, inputs.current_direction, inputs.initial_state,
                     inputs.sensor_noise, np.zeros((0, L.N_LOG)), np.zeros((0, L.N_EVENT)),
                     np.zeros(hbuf_len), m)
        return m

    full, capped = run(100), run(2)
    from_3 = sum(full[L.M_TRANSITIONS + 3 * 2 + j] for j in range(3))
    ends_in_3 = simulate(load_scenario(PAPER / "fig10.yaml")).samples[-1, L.L_SIGMA] == 3
    assert full[L.M_SIGMA3_TOTAL] == from_3 + ends_in_3 == full[L.M_HEADING_END3_COUNT] > 2
    assert capped[L.M_HEADING_END3_COUNT] == 2
    assert capped[L.M_SIGMA3_TOTAL] == full[L.M_SIGMA3_TOTAL]
