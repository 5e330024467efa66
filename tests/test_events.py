"""Event location: switches happen at the true crossing, not at step boundaries, and
surfaces crossed at one instant are all handled."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dpctl.core import layout as L
from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"


def with_sim(name: str, **sim: float) -> str:
    return with_sim_text((PAPER / name).read_text(), **sim)


def test_switch_time_is_the_crossing_not_the_step_boundary() -> None:
    coarse = simulate(scenario_from_text(with_sim("fig7.yaml", dt_s=0.01, log_rate_hz=100)))
    fine = simulate(scenario_from_text(with_sim("fig7.yaml", dt_s=0.0005, log_rate_hz=100)))
    t_c = coarse.metrics["t_entry_s"]
    t_f = fine.metrics["t_entry_s"]
    # not on the 10 ms grid, and the same instant as with a 20x finer step
    assert abs(t_c / 0.01 - round(t_c / 0.01)) > 1e-3
    assert t_c == pytest.approx(t_f, abs=1e-6)
    ev = coarse.mode_switches[0]
    assert ev[L.E_POS_ERR] == pytest.approx(0.15, abs=1e-9)  # on the ball's surface
    assert ev[L.E_LOCATED] == 1.0


def test_every_ball_crossing_is_on_the_surface() -> None:
    traj = simulate(load_scenario(PAPER / "fig8.yaml"))
    modes = traj.mode_switches
    assert len(modes) > 10
    for ev in modes:
        r = ev[L.E_POS_ERR]
        frm, to = int(ev[L.E_FROM]), int(ev[L.E_TO])
        if frm == 1 or to == 1:  # unknown current: every switch crosses |r| = r0
            assert abs(r - 0.15) < 1e-9, (ev[L.E_T], r)


def region_invariants_hold(traj, known: bool) -> None:
    r0 = traj.scenario.controller.r0_m
    pos = traj.column("pos_err")
    sigma = traj.column("sigma")
    inside = pos < r0 - 1e-7
    outside = pos > r0 + 1e-7
    assert not np.any(inside & (sigma == 1)), "sigma = 1 inside the goal ball"
    assert not np.any(outside & (sigma == 2)), "sigma = 2 outside the goal ball"
    if not known:
        assert not np.any(outside & (sigma == 3)), "sigma = 3 outside (unknown current)"


@pytest.mark.parametrize("name,known", [("fig4.yaml", True), ("fig6.yaml", True),
                                        ("fig8.yaml", False), ("fig9.yaml", False)])
def test_mode_is_consistent_with_region_at_every_step(name: str, known: bool) -> None:
    traj = simulate(load_scenario(PAPER / name), log_every=1)
    region_invariants_hold(traj, known)


DRIFT = """
name: drift
current: {speed_mps: 0.1, direction_deg: 53.13010235415598}
controller:
  knows_current: false
  vmax_mps: 1.0e-12
  r0_m: 0.15
  gains: {k1: 0.0, k2: 0.0, k3: 2, k4: 0.0, k5: 0.0, ku: 5, kr: 5}
  allow_gain_violations: true
initial: {x: -0.3, y: -0.55, psi_deg: 0, relative_velocity: {u_r_mps: 0, v_r_mps: 0}}
simulation: {duration_s: 8, dt_s: 0.001}
"""


def test_coincident_surfaces_lose_no_event() -> None:
    """A vehicle that only drifts (all position/heading gains zero) on the straight line
    through (0, -r0) in direction (0.6, 0.8) enters B(0, r0) exactly where the side surface
    (x = 0, unknown current) and gamma1's sgn(p . r) surface cross the ball, at t = 5 s:
    three surfaces at one instant. All must be handled there, none lost or deferred."""
    traj = simulate(scenario_from_text(DRIFT), log_every=1)
    modes = traj.mode_switches
    entry = modes[0]
    assert int(entry[L.E_FROM]) == 1
    assert entry[L.E_T] == pytest.approx(5.0, abs=1e-9)
    assert abs(entry[L.E_X]) < 1e-9 and entry[L.E_POS_ERR] == pytest.approx(0.15, abs=1e-9)
    # the law chosen is the one of the region the state is in at that instant
    region = L.REGION_NAMES[int(entry[L.E_REGION])]
    assert region in ("G1", "G2")
    assert int(entry[L.E_TO]) == (2 if region == "G1" else 3)
    # nothing else happened at that instant or pending right after it
    near = traj.events[np.abs(traj.events[:, L.E_T] - 5.0) < 1e-3]
    assert np.all(np.abs(near[:, L.E_T] - entry[L.E_T]) < 1e-9)
    after = traj.samples[(traj.column("t") > 5.0) & (traj.column("t") < 5.3)]
    assert np.all(after[:, L.L_SIGMA] == entry[L.E_TO])
    # the line leaves the ball at s = 1.6 r0 along it: t = 5 + 0.24 / 0.1 s, into B -> gamma1
    exit_ = modes[1]
    assert exit_[L.E_T] == pytest.approx(5.0 + 2.4, abs=1e-6)
    region_invariants_hold(traj, known=False)


def test_zeno_guard_caps_and_reports() -> None:
    text = with_sim("fig8.yaml", duration_s=10, max_events_per_s=1)
    traj = simulate(scenario_from_text(text))
    assert traj.metrics["events_capped"] > 0
    capped = traj.mode_switches[traj.mode_switches[:, L.E_LOCATED] == 0.0]
    assert len(capped) > 0
    # an unlocated jump is applied at a grid point
    assert np.allclose(capped[:, L.E_T] / 1e-3, np.round(capped[:, L.E_T] / 1e-3), atol=1e-6)


def test_k3_below_one_chatters_and_the_verdict_says_so() -> None:
    from dpctl.verdict import evaluate

    text = (PAPER / "fig7.yaml").read_text().replace("k3: 2", "k3: 0.5").replace(
        "knows_current: false", "knows_current: false\n  allow_gain_violations: true")
    s = scenario_from_text(with_sim_text(text, duration_s=20))
    traj = simulate(s)
    v = evaluate(s, traj.metrics)
    assert not v.passed
    assert any("k3" in n for n in v.notes)
    assert "min_dwell_s" in v.failed or "enter_within_s" in v.failed


def with_sim_text(text: str, **sim: float) -> str:
    for key, value in sim.items():
        lines = [ln for ln in text.splitlines() if not ln.strip().startswith(f"{key}:")]
        i = lines.index("simulation:")
        lines.insert(i + 1, f"  {key}: {value}")
        text = "\n".join(lines) + "\n"
    return text
