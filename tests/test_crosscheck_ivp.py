"""The compiled kernel against an independent event-driven integration (scipy solve_ivp,
DOP853, rtol 1e-10, restarted at every located event; tests/reference/ivp_reference.py).

The reference reads the scenario's fields itself (not dpctl.pack), so a wrong unit conversion or
option mapping in dpctl would show up here too.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dpctl.scenario.loader import load_scenario
from dpctl.scenario.models import Scenario
from dpctl.simulate import simulate
from tests.reference.ivp_reference import reference_simulate

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"


def reference_config(s: Scenario) -> dict:
    v, c, g = s.vehicle, s.controller, s.controller.gains
    cur = s.current
    assert cur is not None
    beta = math.radians(cur.direction_deg)
    if cur.variation.kind == "uniform_deviation":
        n = math.ceil(s.simulation.duration_s / cur.variation.hold_s - 1e-9)
        dev = np.random.default_rng(cur.variation.seed).uniform(
            -cur.variation.half_width_deg, cur.variation.half_width_deg, size=n)
        cur_t = [i * cur.variation.hold_s for i in range(n)]
        cur_dir = [beta + math.radians(d) for d in dev]
    elif cur.variation.kind == "schedule":
        sched = cur.variation.schedule
        assert sched is not None and sched.interpolation == "hold"
        cur_t = [float(r[0]) for r in sched.rows]
        cur_speed = [float(r[1]) for r in sched.rows]
        cur_dir = [math.radians(r[2]) for r in sched.rows]
    else:
        cur_t, cur_dir = [0.0], [beta]
    if cur.variation.kind != "schedule":
        cur_speed = [cur.speed_mps] * len(cur_t)
    return {
        "m11": v.m11, "m22": v.m22, "m33": v.m33, "m23": v.m23, "Xu": v.Xu, "Xuu": v.Xuu,
        "Yv": v.Yv, "Yvv": v.Yvv, "Yr": v.Yr, "Nr": v.Nr, "Nrr": v.Nrr, "Nv": v.Nv,
        "cm11": v.m11, "cm22": v.m22, "cm33": v.m33, "cXu": v.Xu, "cXuu": v.Xuu,
        "cNr": v.Nr, "cNrr": v.Nrr,
        "k1": g.k1, "k2": g.k2, "k3": g.k3, "k4": g.k4, "k5": g.k5, "ku": g.ku, "kr": g.kr,
        "r0": c.r0_m, "known": c.knows_current, "vmax": c.vmax_mps or cur.speed_mps,
        "cur_t": cur_t, "cur_speed": cur_speed, "cur_dir": cur_dir,
        "x0": s.initial.x, "y0": s.initial.y, "psi0": math.radians(s.initial.psi_deg),
        "duration": s.simulation.duration_s,
    }


CASES = ["fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"]


@pytest.mark.parametrize("name", CASES)
def test_kernel_agrees_with_solve_ivp(name: str) -> None:
    s = load_scenario(PAPER / f"{name}.yaml")
    ref = reference_simulate(reference_config(s))
    assert not ref["aborted"]
    m = simulate(s).metrics
    assert m["t_entry_s"] == pytest.approx(ref["t_entry"], abs=5e-3)
    assert m["eps_after_entry_m"] == pytest.approx(ref["eps_after_entry"], abs=1e-3)
    assert m["final_error_m"] == pytest.approx(ref["final_error"], abs=1e-3)
    ours = [(round(ev[0], 6), int(ev[2]), int(ev[3])) for ev in simulate(s).mode_switches]
    theirs = ref["switches"]
    if name != "fig10":  # Fig. 10 is oscillatory: compare statistics only
        assert [o[1:] for o in ours] == [(a, b) for _, a, b in theirs]
        for (t_ours, *_), (t_ref, *_) in zip(ours, theirs, strict=True):
            assert t_ours == pytest.approx(t_ref, abs=5e-3)
    else:
        assert abs(len(ours) - len(theirs)) <= 2
    for mode in (1, 2, 3):
        assert m["time_in_mode_s"][str(mode)] == pytest.approx(ref["time_in_mode"][mode], abs=0.05)
    assert m["sgn_flips"] == ref["sgn_flips"]
    assert m["peak_tau_u"] == pytest.approx(ref["peak_tau_u"], rel=2e-3)


COUNTEREXAMPLES = [
    Path(__file__).resolve().parents[1] / "scenarios" / "falsify" / "counterexamples"
    / "fig7-turn30-counterexample.yaml",
    Path(__file__).resolve().parents[1] / "scenarios" / "tune" / "counterexamples"
    / "fig7-turn45-paper-gains.yaml",
]


@pytest.mark.parametrize("path", COUNTEREXAMPLES, ids=lambda p: p.stem)
def test_shipped_counterexamples_fail_under_solve_ivp(path: Path) -> None:
    """The counterexamples the falsifier found against the paper's gains (a current schedule
    turning at the bound) break eps under the independent integrator too, by the same amount."""
    s = load_scenario(path)
    ref = reference_simulate(reference_config(s))
    assert not ref["aborted"]
    eps_limit = s.criteria.eps_m
    assert eps_limit is not None and ref["eps_after_entry"] > eps_limit
    m = simulate(s).metrics
    assert m["eps_after_entry_m"] == pytest.approx(ref["eps_after_entry"], abs=1e-3)
    assert m["t_entry_s"] == pytest.approx(ref["t_entry"], abs=5e-3)
