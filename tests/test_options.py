"""Options beyond the paper: each has a physical effect, and switched off changes nothing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dpctl.core import layout as L
from dpctl.errors import InputError
from dpctl.pack import pack
from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.simulate import simulate
from dpctl.verdict import evaluate

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
FIG7 = (PAPER / "fig7.yaml").read_text()


def variant(extra: str = "", controller: str = "", current: str = "", text: str = FIG7) -> str:
    text = text.replace("controller:\n", "controller:\n" + controller)
    text = text.replace("  direction_deg: 160\n", "  direction_deg: 160\n" + current)
    return text + extra


def run(text: str, log_every: int | None = 1):
    s = scenario_from_text(text)
    return s, simulate(s, log_every=log_every)


# -- every option off: the paper's numbers, bit for bit -----------------------------------

NEUTRAL = dict(
    extra="actuators: {tau_u_max_n: 1.0e+12, tau_r_max_nm: 1.0e+12}\n",
    controller="  model_error_pct: {m11: 0, m22: '0 %'}\n",
)


@pytest.mark.parametrize("name", ["fig4", "fig7", "fig9", "fig10"])
def test_options_switched_off_change_nothing(name: str) -> None:
    text = (PAPER / f"{name}.yaml").read_text()
    base = simulate(scenario_from_text(text))
    explicit_off = text + "actuators: null\nsensors: null\n"
    neutral = variant(text=text, **NEUTRAL)
    for t in (explicit_off, neutral):
        other = simulate(scenario_from_text(t))
        assert other.metrics_vector.tobytes() == base.metrics_vector.tobytes()
        assert other.events.tobytes() == base.events.tobytes()


def test_constant_schedule_and_quiet_gauss_markov_equal_a_constant_current() -> None:
    base = simulate(scenario_from_text(FIG7))
    sched = variant(current="  variation: {kind: schedule, schedule: {rows: [[0, 0.1, 160]]}}\n")
    quiet = variant(current="  variation: {kind: gauss_markov, gauss_markov: {speed: "
                    "{time_constant_s: 5, sigma_mps: 0}, direction: {time_constant_s: 5, "
                    "sigma_deg: 0}}}\n")
    for t in (sched, quiet):
        m = simulate(scenario_from_text(t)).metrics_vector
        assert m[L.M_T_ENTRY] == base.metrics_vector[L.M_T_ENTRY]
        assert m[L.M_EPS_AFTER_ENTRY] == base.metrics_vector[L.M_EPS_AFTER_ENTRY]
        assert m[L.M_SWITCHES] == base.metrics_vector[L.M_SWITCHES]


# -- actuators ------------------------------------------------------------------------------

def test_saturation_caps_the_peak_exactly_and_slows_the_entry() -> None:
    _, base = run(FIG7)
    assert base.metrics["peak_tau_u"] > 8.0
    _, sat = run(variant(extra="actuators: {tau_u_max_n: 5.0}\n"))
    m = sat.metrics
    assert m["peak_tau_u"] == 5.0
    assert m["peak_tau_u_cmd"] > 5.0
    assert m["t_entry_s"] > base.metrics["t_entry_s"]
    assert 0 < m["saturated_fraction_u"] < 1 and m["saturated_fraction_r"] == 0
    applied, cmd = sat.column("tau_u"), sat.column("tau_u_cmd")
    assert np.all(np.abs(applied) <= 5.0)
    clipped = np.abs(cmd) > 5.0
    assert clipped.any() and np.allclose(np.abs(applied[clipped]), 5.0)
    assert base.metrics["saturated_fraction_u"] == 0


def test_rate_limit_bounds_the_change_between_samples() -> None:
    rate, hz = 40.0, 100.0
    s, traj = run(variant(extra=f"actuators: {{tau_u_rate_nps: {rate}}}\n",
                          controller=f"  sample_rate_hz: {hz}\n"))
    tau = traj.column("tau_u")
    t = traj.column("t")
    on_samples = np.isclose(t * hz, np.round(t * hz), atol=1e-6) & (t < t[-1])
    steps = np.abs(np.diff(tau[on_samples]))
    assert steps.max() <= rate / hz * (1 + 1e-9)
    assert steps.max() == pytest.approx(rate / hz)  # the limit is reached: it acts
    assert traj.metrics["saturated_fraction_u"] > 0


def test_rate_limit_without_sampling_is_rejected() -> None:
    with pytest.raises(InputError) as exc:
        scenario_from_text(variant(extra="actuators: {tau_u_rate_nps: 40}\n"))
    assert "sample_rate_hz" in str(exc.value)


# -- sampled control ------------------------------------------------------------------------

def test_sampled_control_switches_only_at_sample_instants() -> None:
    hz = 20.0
    _, traj = run(variant(controller=f"  sample_rate_hz: {hz}\n"))
    modes = traj.mode_switches
    assert len(modes) > 5
    k = modes[:, L.E_T] * hz
    assert np.allclose(k, np.round(k), atol=1e-9)
    assert np.all(modes[:, L.E_LOCATED] == L.TIMING_SAMPLE)
    assert traj.metrics["control_samples"] == 40 * 20
    # zero-order hold: the torque is constant between samples
    t, tau = traj.column("t"), traj.column("tau_u")
    inside = (t > 10.0) & (t < 10.05 - 1e-9)
    assert np.ptp(tau[inside]) == 0.0
    assert not np.array_equal(traj.metrics_vector, simulate(load_scenario(PAPER / "fig7.yaml"))
                              .metrics_vector)


def test_sampled_control_converges_to_continuous_as_the_rate_grows() -> None:
    cont = simulate(load_scenario(PAPER / "fig7.yaml")).metrics["t_entry_s"]
    errors = []
    for hz in (10, 100, 1000):
        m = simulate(scenario_from_text(variant(controller=f"  sample_rate_hz: {hz}\n")))
        errors.append(abs(m.metrics["t_entry_s"] - cont))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-3


def test_sample_period_shorter_than_the_step_is_rejected() -> None:
    with pytest.raises(InputError) as exc:
        scenario_from_text(variant(controller="  sample_rate_hz: 5000\n"))
    assert "dt_s" in str(exc.value)


# -- sensors ----------------------------------------------------------------------------------

NOISY = "sensors: {noise_std: {x_m: 0.01, y_m: 0.01, psi_deg: 1.0}, seed: %d}\n"


def test_noise_is_reproducible_per_seed() -> None:
    texts = [variant(extra=NOISY % seed, controller="  sample_rate_hz: 50\n")
             for seed in (3, 3, 4)]
    a, b, c = (simulate(scenario_from_text(t)) for t in texts)
    assert a.metrics_vector.tobytes() == b.metrics_vector.tobytes()
    assert a.metrics_vector.tobytes() != c.metrics_vector.tobytes()
    _, quiet = run(variant(controller="  sample_rate_hz: 50\n"))
    assert a.metrics_vector.tobytes() != quiet.metrics_vector.tobytes()


def test_controller_sees_measurements_verdict_sees_truth() -> None:
    bias = 0.05
    _, traj = run(variant(extra=f"sensors: {{bias: {{x_m: {bias}}}}}\n",
                          controller="  sample_rate_hz: 50\n"))
    x, xm = traj.column("x"), traj.column("x_meas")
    t = traj.column("t")
    on_samples = np.isclose(t * 50, np.round(t * 50), atol=1e-6) & (t < t[-1])
    assert on_samples.sum() == 40 * 50
    assert np.allclose(xm[on_samples] - x[on_samples], bias)
    # the controller regulates the measured position, so the true one is off by the bias:
    # the first switch happens when the *measured* |r| reaches r0
    ev = traj.mode_switches[0]
    assert math.hypot(ev[L.E_X] + bias, ev[L.E_Y]) == pytest.approx(0.15, abs=0.01)
    assert abs(ev[L.E_POS_ERR] - 0.15) > 0.01
    # the entry time in the metrics is the true one: |r| = r0 on the true state
    t_entry = traj.metrics["t_entry_s"]
    i = np.searchsorted(t, t_entry)
    assert traj.column("pos_err")[i - 1] > 0.15 >= traj.column("pos_err")[i]


def test_sensors_without_sampling_are_rejected() -> None:
    with pytest.raises(InputError) as exc:
        scenario_from_text(variant(extra=NOISY % 1))
    assert "sample_rate_hz" in str(exc.value)


# -- model error ----------------------------------------------------------------------------

def test_model_error_scales_the_controllers_model_only() -> None:
    s = scenario_from_text(variant(controller="  model_error_pct: {m22: '+20 %', Xu: -10}\n"))
    base = pack(load_scenario(PAPER / "fig7.yaml"))
    p = pack(s)
    assert p.controller[L.C_M22] == pytest.approx(1.2 * 9.6572)
    assert p.controller[L.C_XU] == pytest.approx(0.9 * -2.3015)
    assert p.controller[L.C_M11] == base.controller[L.C_M11]
    assert p.plant.tobytes() == base.plant.tobytes()
    m = simulate(s).metrics
    assert m["t_entry_s"] != simulate(load_scenario(PAPER / "fig7.yaml")).metrics["t_entry_s"]


def test_model_error_and_absolute_model_conflict() -> None:
    with pytest.raises(InputError) as exc:
        scenario_from_text(variant(controller="  model: {m22: 9}\n  model_error_pct: {m22: 5}\n"))
    assert "model_error_pct.m22" in str(exc.value)


# -- currents -------------------------------------------------------------------------------

STEP = "  variation: {kind: schedule, schedule: {rows: [[0, 0.1, 160], [10, 0.1, 250]]}}\n"


def test_schedule_step_changes_the_logged_current_exactly_then() -> None:
    _, traj = run(variant(current=STEP))
    t, beta = traj.column("t"), traj.column("current_direction")
    assert np.allclose(beta[t < 10.0], math.radians(160))
    assert np.allclose(beta[t >= 10.0], math.radians(250))
    _, base = run(FIG7)
    assert traj.metrics["t_entry_s"] == base.metrics["t_entry_s"]  # entry before the step
    assert traj.metrics["switches"] != base.metrics["switches"]


def test_linear_schedule_interpolates() -> None:
    text = variant(current="  variation: {kind: schedule, schedule: {interpolation: linear, "
                   "rows: [[0, 0.0, 160], [20, 0.2, 160]]}}\n")
    _, traj = run(text)
    t, v = traj.column("t"), traj.column("current_speed")
    assert v[np.searchsorted(t, 5.0)] == pytest.approx(0.05)
    assert traj.metrics["max_current_speed_mps"] == pytest.approx(0.2)
    assert traj.metrics["current_exceeds_vmax"] is True
    assert run(FIG7)[1].metrics["current_exceeds_vmax"] is False
    s = scenario_from_text(text)
    v = evaluate(s, traj.metrics)
    assert any("exceeds the controller's bound" in n for n in v.notes)


def test_schedule_from_csv_equals_inline(tmp_path: Path) -> None:
    (tmp_path / "cur.csv").write_text("t_s,speed_mps,direction_deg\n0,0.1,160\n10,0.1,250\n")
    scen = tmp_path / "s.yaml"
    scen.write_text(variant(current="  variation: {kind: schedule, schedule: {file: cur.csv}}\n"))
    a = simulate(load_scenario(scen))
    b = simulate(scenario_from_text(variant(current=STEP)))
    assert a.metrics_vector.tobytes() == b.metrics_vector.tobytes()
    (tmp_path / "cur.csv").write_text("t_s,speed_mps,direction_deg\n0,0.1,160\n10,x,250\n")
    with pytest.raises(InputError) as exc:
        load_scenario(scen)
    assert "cur.csv:3" in str(exc.value)


GM = ("  variation: {kind: gauss_markov, gauss_markov: {speed: {time_constant_s: 20, "
      "sigma_mps: 0.03, min_mps: 0.05, max_mps: 0.14}, direction: {time_constant_s: 10, "
      "sigma_deg: 20, max_deviation_deg: 30}, seed: %d}}\n")


def test_gauss_markov_current_is_seeded_and_limited() -> None:
    a, b, c = (simulate(scenario_from_text(variant(current=GM % seed)), log_every=10)
               for seed in (2, 2, 5))
    assert a.metrics_vector.tobytes() == b.metrics_vector.tobytes()
    assert a.metrics_vector.tobytes() != c.metrics_vector.tobytes()
    v = a.column("current_speed")
    beta = a.column("current_direction")
    assert v.min() >= 0.05 and v.max() <= 0.14 and np.ptp(v) > 0.01
    assert np.all(np.abs(beta - math.radians(160)) <= math.radians(30) + 1e-12)
    assert np.ptp(beta) > math.radians(5)
    # linear interpolation between process samples: the current is continuous
    assert np.max(np.abs(np.diff(v))) < 0.01
