"""The kernel's array layout: one definition per table, slots unique and contiguous; and the
kernel's robustness limits (bounded bisection, tiny schedule segments)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from dpctl.core import kernel as K
from dpctl.core import layout as L
from dpctl.pack import pack
from dpctl.scenario.loader import scenario_from_text
from dpctl.simulate import simulate

FIG7 = (Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig7.yaml").read_text()

# table: (constant prefix, names tuple, length constant)
TABLES = [
    ("P_", L.PLANT_SLOTS, L.N_PLANT),
    ("C_", L.CONTROLLER_SLOTS, L.N_CTRL),
    ("S_", L.SETTINGS_SLOTS, L.N_SETTINGS),
    ("L_", L.LOG_FIELDS, L.N_LOG),
    ("E_", L.EVENT_FIELDS, L.N_EVENT),
    ("M_", L.METRIC_SLOTS, L.N_METRICS),
    ("D_", L.DISC_SLOTS, L.N_DISC),
]


def constants(prefix: str) -> dict[str, int]:
    return {k: v for k, v in vars(L).items()
            if k.startswith(prefix) and isinstance(v, int) and not isinstance(v, bool)}


@pytest.mark.parametrize(("prefix", "names", "n"), TABLES, ids=[t[0] for t in TABLES])
def test_slots_are_unique_contiguous_and_named(prefix: str, names: tuple, n: int) -> None:
    assert len(names) == n == len(set(names))
    consts = constants(prefix)
    assert len(set(consts.values())) == len(consts), f"two {prefix}* constants share a slot"
    starts = sorted(consts.values())
    assert starts[0] == 0 and all(0 <= v < n for v in starts)
    # every slot is covered: a constant's slot, or a later slot of a multi-slot field name[i]
    for i, name in enumerate(names):
        base, _, rest = name.partition("[")
        if rest:
            assert names[i - int(rest.rstrip("]"))] == f"{base}[0]"
        else:
            assert i in starts, f"{prefix} slot {i} ({name}) has no constant"


def test_constant_names_match_the_field_names() -> None:
    assert L.LOG_FIELDS[L.L_R] == "r" and L.LOG_FIELDS[L.L_POS_ERR] == "pos_err"
    short_names = {"L_CUR_SPEED": "current_speed", "L_CUR_DIR": "current_direction"}
    for k, v in constants("L_").items():
        if k in short_names:
            assert L.LOG_FIELDS[v] == short_names[k]
        else:
            assert L.LOG_FIELDS[v].replace("_", "").upper() == k[2:].replace("_", ""), k
    for k, v in constants("E_").items():
        assert L.EVENT_FIELDS[v].replace("_", "").upper() == k[2:].replace("_", ""), k
    assert L.EVENT_FIELDS[:4] == ("t", "kind", "from", "to")
    assert [L.PLANT_SLOTS[i] for i in range(len(L.PLANT_FIELDS))] == list(L.PLANT_FIELDS)
    for k, v in constants("P_").items():
        assert L.PLANT_SLOTS[v].upper().replace("_", "") == k[2:].replace("_", ""), k
    for k, v in constants("C_").items():
        if k not in ("C_SIGMA2_STAY_IN_A", "C_GAMMA3_USE_K5", "C_VEL_FEEDBACK"):
            assert L.CONTROLLER_SLOTS[v].upper().replace("_", "") == k[2:].replace("_", ""), k
    assert L.GAIN_FIELDS == ("k1", "k2", "k3", "k4", "k5", "ku", "kr")
    assert L.METRIC_SLOTS[L.M_TRANSITIONS + 8] == "transitions[8]"
    assert L.SETTINGS_SLOTS[L.S_SENSOR_BIAS + L.N_SENSOR - 1] == f"sensor_bias[{L.N_SENSOR - 1}]"


def test_a_slot_defined_twice_is_refused() -> None:
    t = L.Slots()
    assert (t("a"), t("b", 3), t("c")) == (0, 1, 4)
    assert t.names == ("a", "b[0]", "b[1]", "b[2]", "c")
    with pytest.raises(ValueError, match="twice"):
        t("b")


def test_kernel_outputs_use_the_layout_widths() -> None:
    traj = simulate(scenario_from_text(FIG7.replace("duration_s: 40", "duration_s: 1")))
    assert traj.samples.shape[1] == len(L.LOG_FIELDS)
    assert traj.events.shape[1] == len(L.EVENT_FIELDS)
    assert traj.metrics_vector.shape == (len(L.METRIC_SLOTS),)


def short(text: str, seconds: float = 3.0) -> str:
    return text.replace("duration_s: 40", f"duration_s: {seconds}")


def test_bisection_is_bounded_whatever_the_tolerance() -> None:
    base = simulate(scenario_from_text(short(FIG7, 12)))
    # validation (of a file, and again by pack of a changed scenario) refuses a tolerance
    # below 1e-12 dt; the kernel must stay bounded anyway: given the packed arrays directly
    from dpctl.simulate import simulate_inputs

    tiny = scenario_from_text(short(FIG7, 12))
    inputs = pack(tiny)
    inputs.settings[L.S_EVENT_TOL] = 1e-20
    t0 = time.perf_counter()
    traj = simulate_inputs(inputs, tiny)
    assert time.perf_counter() - t0 < 5.0
    m, b = traj.metrics, base.metrics
    assert m["switches"] == b["switches"] > 0 and m["status"] == "ok"
    # located to the floor (a few ulps of t), so within the default tolerance of the default
    assert m["t_entry_s"] == pytest.approx(b["t_entry_s"], abs=1e-10)
    mode = K.Mode(1, 1.0, 1.0, 0.0)
    seg = K.Segment(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    hold = K.Hold(False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    inputs = pack(scenario_from_text(short(FIG7)))
    s = K.State(0.2, 0.0, 0.0, -1.0, 0.0, 0.0)  # moving into the ball: a guard changes
    k1 = K.closed_loop(inputs.plant, inputs.controller, 0.0, s, mode, seg, hold).d
    hi = K.locate_crossing(inputs.plant, inputs.controller, 0.0, 0.1, s, mode, seg, hold, k1,
                           0.0)
    assert 0.0 < hi <= 0.1
    end, f = K.step(inputs.plant, inputs.controller, 0.0, hi, hi, s, mode, seg, hold, k1)
    assert K.jump_pending(inputs.controller, mode, end.x, end.y, f.e, f.rh, math.nan, math.nan)


def test_a_subnormal_linear_schedule_segment_gives_no_nan() -> None:
    rows = "[[0, 0.1, 160], [5.0e-324, 0.05, 200], [1, 0.1, 250]]"
    text = short(FIG7).replace(
        "  direction_deg: 160\n",
        f"  direction_deg: 160\n  variation: {{kind: schedule, schedule: {{interpolation: "
        f"linear, rows: {rows}}}}}\n")
    traj = simulate(scenario_from_text(text), log_every=1)
    assert traj.metrics["status"] == "ok"
    assert np.isfinite(traj.samples).all() and np.isfinite(traj.events).all()
    speed = traj.column("current_speed")
    assert speed[0] == 0.1 and speed[1] == pytest.approx(0.05 + 0.05 * 1e-3)


def test_an_event_row_is_written_whole() -> None:
    """simulate's event buffer is not zeroed, and the torques of an event are filled in only
    if the run evaluates the law after the jump: the event itself writes every column."""
    events = np.full((2, L.N_EVENT), np.nan)
    disc = np.zeros(L.N_DISC)
    metrics = np.zeros(L.N_METRICS)
    K.record_event(events, disc, metrics, 1.5, L.KIND_MODE, 1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.4,
                   0.0)
    assert not np.isnan(events[0]).any(), [f for f, v in zip(L.EVENT_FIELDS, events[0],
                                                            strict=True) if np.isnan(v)]
    assert np.isnan(events[1]).all() and disc[L.D_N_EVENTS] == 1
