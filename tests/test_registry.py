"""The criterion registry (dpctl.criteria) and the margins every verdict carries.

Everything that names a criterion reads the registry; these tests fail when a part forgets one
(an unknown name raises, the scenario model, the Parquet columns and the verdict list exactly the
registry's), and check the margins against their definition on real runs: sign equals outcome,
limit - value recomputed independently, finite and negative when the vehicle never enters or
the run diverges, and continuous across the pass/fail boundary of a one-parameter family.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dpctl import ci, criteria
from dpctl.core import layout as L
from dpctl.scenario.models import Criteria, Scenario
from dpctl.simulate import metrics_from_vector, simulate_many
from dpctl.sweep.chunk import criterion_columns
from dpctl.verdict import CriterionResult, evaluate

FIG4 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "fig4.yaml"
BASE: dict[str, Any] = {
    "name": "reg", "current": {"speed_mps": 0.1, "direction_deg": -30},
    "controller": {"knows_current": True, "r0_m": 0.15},
    "initial": {"x": -1.0, "y": -0.5},
    "simulation": {"duration_s": 6.0, "dt_s": 0.001},
    "criteria": {"enter_within_s": 4.0, "eps_m": 0.2, "heading_tol_deg": 5, "max_tau_u": 50,
                 "max_tau_r": 5},
}


def scenario(**over: Any) -> Scenario:
    """BASE with sections updated key by key, e.g. scenario(initial={"x": -2})."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    for k, v in over.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    return Scenario.model_validate(d)


def judged(scenarios: list[Scenario]) -> list[tuple[Scenario, dict[str, Any], Any]]:
    out = []
    for s, m in zip(scenarios, simulate_many(scenarios), strict=True):  # named Metrics
        out.append((s, m, evaluate(s, m)))
    return out


# -- one table, read by everything ---------------------------------------------------------------

def test_every_criterion_judges_a_metric_the_kernel_reports() -> None:
    metrics = metrics_from_vector(np.zeros(L.N_METRICS))
    assert len(set(criteria.NAMES)) == len(criteria.CRITERIA)
    for c in criteria.CRITERIA:
        assert c.metric in metrics, c.name
        assert c.relation in ("upper", "lower") and c.unit and c.description and c.recompute


def test_the_scenario_model_is_built_from_the_registry() -> None:
    expected = []
    for c in criteria.SCENARIO_CRITERIA:
        expected += [c.name, *c.yaml_keys]
    assert list(Criteria.model_fields) == expected
    for c in criteria.SCENARIO_CRITERIA:
        f = Criteria.model_fields[c.name]
        assert (f.default, f.description) == (c.default, c.description)
    assert "finite" not in Criteria.model_fields  # judged on every run, not a scenario key
    with pytest.raises(ValueError, match="greater than 0"):
        Criteria(max_tau_u=0)
    assert Criteria(min_dwell_s=0).min_dwell_s == 0  # non-negative domain


def test_a_name_missing_from_the_registry_fails_loudly() -> None:
    with pytest.raises(KeyError, match=r"dpctl\.criteria\.CRITERIA"):
        criteria.get("rms_error")
    bogus = CriterionResult("rms_error", False, 1.0, 0.5, "x", -0.5, -1.0)
    with pytest.raises(KeyError, match="add a Criterion entry"):
        ci.measured_vs_limit(bogus)
    with pytest.raises(KeyError):
        ci.margin_text(bogus)


def test_verdict_and_sweep_columns_follow_the_registry(tmp_path) -> None:
    (s, _, v), = judged([scenario()])
    checked = [c.name for c in v.criteria]
    assert checked == [c.name for c in criteria.CRITERIA if c.limit(s) is not None]
    cols = criterion_columns(v)
    assert set(cols) == ({f"pass_{n}" for n in criteria.NAMES}
                         | {f"margin_{n}" for n in criteria.NAMES} | {"margin"})
    from dpctl.sweep.load import load_sweep
    from dpctl.sweep.store import table_schema

    p = tmp_path / "sw.yaml"
    p.write_text(f"sweep:\n  name: sw\n  base: {FIG4}\n  vary:\n"
                 "    current.speed_mps: {values: [0.05, 0.1]}\n")
    schema, _ = table_schema(load_sweep(p))
    assert set(cols) <= set(schema.names)


# -- margins ------------------------------------------------------------------------------------

def check_margins(s: Scenario, m: dict[str, Any], v: Any) -> None:
    """The definition, checked independently of how dpctl.verdict computes it."""
    for c in v.criteria:
        crit = criteria.get(c.name)
        assert math.isfinite(c.margin) and math.isfinite(c.margin_normalised), c
        assert (c.margin >= 0) == c.passed and (c.passed or c.margin < 0), c
        assert c.margin_normalised == pytest.approx(c.margin / c.limit, rel=1e-12), c
        if c.value is not None and not m["diverged"] and c.name != "finite":
            own = c.limit - c.value if crit.relation == "upper" else c.value - c.limit
            assert c.margin == pytest.approx(own, rel=1e-12, abs=1e-15), c
    assert v.margin == min(c.margin_normalised for c in v.criteria)
    assert (v.margin >= 0) == v.passed


def test_margins_of_passing_failing_unentered_and_diverged_runs() -> None:
    runs = judged([
        scenario(),  # passes eps, heading, torques; enters after 4 s: fails enter_within_s
        scenario(initial={"x": -0.5}),  # enters just after 4 s
        scenario(simulation={"duration_s": 20.0},  # fig4: max |r| after entry 0.163 m
                 criteria={"enter_within_s": 10.0, "eps_m": 0.16}),
        scenario(initial={"x": -2.5}),  # never enters within 6 s
        scenario(controller={"allow_gain_violations": True, "gains": {"k1": -0.5}},
                 simulation={"sanity_radius_m": 1.5}),  # runs away: diverged
    ])
    for s, m, v in runs:
        check_margins(s, m, v)
    by = [{c.name: c for c in v.criteria} for _, _, v in runs]
    # entry at 4.37 s against 4 s: -0.37 s
    assert by[0]["enter_within_s"].margin == pytest.approx(4.0 - runs[0][1]["t_entry_s"])
    assert not by[2]["eps_m"].passed and -0.01 < by[2]["eps_m"].margin < 0
    # never entered: finite, negative, below what entering at the horizon would give
    s, m, v = runs[3]
    assert m["t_entry_s"] is None
    assert by[3]["enter_within_s"].margin < 4.0 - 6.0
    assert by[3]["eps_m"].margin_normalised == by[3]["enter_within_s"].margin_normalised
    # diverged: finite's margin is the time lost; eps (never entered) still finite negative
    s, m, v = runs[4]
    assert m["diverged"] and by[4]["finite"].margin == pytest.approx(m["t_stop_s"] - 6.0)
    assert by[4]["eps_m"].margin < 0 and not v.passed


def test_unentered_margin_decreases_with_the_distance_it_stayed_away() -> None:
    s = scenario(criteria={"enter_within_s": 6.0})
    base = {"t_entry_s": None, "final_error_m": 2.0, "diverged": False, "status": "ok"}
    margins = []
    for d in (0.16, 0.2, 0.5, 1.0, 5.0):
        v = evaluate(s, {**metrics_from_vector(np.zeros(L.N_METRICS)), **base,
                         "min_error_m": d})
        e = {c.name: c for c in v.criteria}["enter_within_s"]
        assert not e.passed and math.isfinite(e.margin) and e.margin < 0
        margins.append(e.margin)
    assert margins == sorted(margins, reverse=True) and len(set(margins)) == len(margins)
    # without min_error_m (an older kernel) the final error stands in for the closest approach
    m = {**metrics_from_vector(np.zeros(L.N_METRICS)), **base}
    m.pop("min_error_m", None)
    e = {c.name: c for c in evaluate(s, m).criteria}["enter_within_s"]
    assert e.margin == pytest.approx(-6.0 * (2.0 - 0.15) / 0.15)


def test_margin_is_continuous_across_the_pass_fail_boundary() -> None:
    """A one-parameter family (start further and further away): the run's margin changes sign
    where the verdict does, by no more than its neighbouring steps change it."""
    xs = np.linspace(-0.9, -2.5, 17)
    runs = judged([scenario(initial={"x": float(x)},
                            criteria={"enter_within_s": 5.0, "heading_tol_deg": None})
                   for x in xs])
    margins = np.array([{c.name: c for c in v.criteria}["enter_within_s"].margin_normalised
                        for _, _, v in runs])
    passed = [{c.name: c for c in v.criteria}["enter_within_s"].passed for _, _, v in runs]
    assert passed[0] and not passed[-1]
    flip = passed.index(False)
    assert all(passed[:flip]) and not any(passed[flip:])
    steps = np.abs(np.diff(margins))
    assert margins[flip - 1] > 0 > margins[flip]
    assert steps[flip - 1] <= 1.5 * max(steps[flip - 2], steps[flip])
    assert np.all(np.diff(margins) < 0)  # further away is always worse
    unentered = [m["t_entry_s"] is None for _, m, _ in runs]
    assert any(unentered) and not unentered[0]  # the family also crosses 'never entered'


def test_margins_reach_the_log_the_report_and_junit(tmp_path) -> None:
    from dpctl.log.reader import read_log
    from dpctl.report.recompute import recheck
    from dpctl.run import run_loaded

    res = run_loaded(scenario(), tmp_path)
    log = read_log(res.log)
    assert log.stored_verdict["margin"] == res.verdict.margin
    stored = {c["name"]: c for c in log.stored_verdict["criteria"]}
    for c in res.verdict.criteria:
        assert stored[c.name]["margin"] == c.margin
    rc = recheck(log)
    for cc in rc.criterion_checks:
        assert cc.stored_margin == stored[cc.name]["margin"]
        if cc.status == "agree":
            assert cc.margin == pytest.approx(cc.stored_margin, rel=1e-9, abs=1e-12)
    xml = ci.junit_xml([ci.Outcome("x.yaml", res.scenario, res)])
    assert f'name="margin" value="{ci._fmt(res.verdict.margin)}"' in xml
    assert 'name="margin_enter_within_s"' in xml


@pytest.mark.parametrize("sampled", [False, True])
def test_error_metrics_recompute_exactly_from_a_full_rate_log(tmp_path, sampled: bool) -> None:
    from dpctl.log.reader import read_log
    from dpctl.report.recompute import recheck
    from dpctl.run import run_loaded

    over: dict[str, Any] = {"simulation": {"log_rate_hz": 1000.0}}
    if sampled:
        over["controller"] = {"sample_rate_hz": 20.0}
    full = recheck(read_log(run_loaded(scenario(**over), tmp_path / "full").log))
    coarse = recheck(read_log(run_loaded(scenario(), tmp_path / "coarse").log))
    for rc, ok in ((full, {"equal"}), (coarse, {"equal", "upper", "approx"})):
        checks = {c.name: c for c in rc.metric_checks}
        for name in ("rms_error_m", "min_error_m", "sigma3_intervals_total"):
            assert checks[name].status in ok, checks[name]
    assert full.metrics["rms_error_m"] is not None and full.metrics["min_error_m"] < 0.15
    c = {c.name: c for c in coarse.metric_checks}
    assert c["min_error_m"].recomputed >= c["min_error_m"].stored  # an upper bound


def test_rms_error_criterion_in_every_output(tmp_path) -> None:
    """rms_error_m: judged on the kernel's metric, recomputed from a full-rate log, in the JSON,
    JUnit, terminal lines and Parquet columns."""
    from dpctl.log.reader import read_log
    from dpctl.report.recompute import recheck
    from dpctl.run import run_loaded

    tight = scenario(criteria={"rms_error_m": 0.1}, simulation={"log_rate_hz": 1000.0})
    res = run_loaded(tight, tmp_path)
    c = {c.name: c for c in res.verdict.criteria}["rms_error_m"]
    rms = res.trajectory.metrics["rms_error_m"]
    assert 0.05 < rms < 0.15 and c.value == rms and c.passed == (rms <= 0.1)
    assert c.margin == pytest.approx(0.1 - rms)
    rc = recheck(read_log(res.log))
    cc = {c.name: c for c in rc.criterion_checks}["rms_error_m"]
    assert cc.status == "agree" and cc.value == rms
    assert "rms_error_m" in {c["name"] for c in res.to_dict()["criteria"]}
    assert 'name="rms_error_m"' in ci.junit_xml([ci.Outcome("x.yaml", tight, res)])
    assert {"pass_rms_error_m", "margin_rms_error_m"} <= set(criterion_columns(res.verdict))
    from dpctl.summary import summary_lines

    assert any("rms_error_m" in ln and "RMS |r| after entry" in ln
               for ln in summary_lines(res))
    # never entered: a finite negative margin like eps_m's
    far = evaluate(tight, {**res.trajectory.metrics, "t_entry_s": None, "rms_error_m": None,
                           "eps_after_entry_m": None, "min_error_m": 1.0})
    by = {c.name: c for c in far.criteria}
    assert not by["rms_error_m"].passed
    assert by["rms_error_m"].margin_normalised == by["enter_within_s"].margin_normalised < 0


# -- modes ----------------------------------------------------------------------------------------

def test_the_kernel_modes_are_the_registry_modes() -> None:
    """The kernel keeps its own integers for sigma; they must be the registry's."""
    from dpctl import modes
    from dpctl.core.kernel import next_sigma
    from dpctl.pack import pack

    n = len(modes.MODES)
    # the kernel's named integers (layout.SIGMA_GAMMA1 ...) are the registry's numbers, laws
    # and roles; the per-mode tables are indexed by sigma - SIGMA_GAMMA1
    assert L.MODE_NUMBERS == modes.NUMBERS and n == L.N_MODES
    assert tuple(range(L.SIGMA_GAMMA1, L.SIGMA_GAMMA1 + n)) == modes.NUMBERS
    for m in modes.MODES:
        assert getattr(L, f"SIGMA_{m.law.upper()}") == m.number, m.law
    assert (modes.APPROACH, modes.HOLD_HEADING) == (L.SIGMA_GAMMA1, L.SIGMA_GAMMA3)
    assert len(set(m.colour for m in modes.MODES)) == n
    assert modes.APPROACH in modes.NUMBERS and modes.HOLD_HEADING in modes.NUMBERS
    slots = getattr(L, "METRIC_SLOTS", None)
    if slots is not None:  # slots named by the layout
        assert sum(s.startswith("transitions[") for s in slots) == n * n
        assert sum(s.startswith("time_in_mode[") for s in slots) == n
    # the hysteresis table maps every mode and region to a registry mode, and a run starting
    # outside the ball starts in the approach mode
    for knows in (True, False):
        s = scenario(controller={"knows_current": knows, "vmax_mps": 0.1})
        C = pack(s).controller
        for sigma in modes.NUMBERS:
            for region in range(len(L.REGION_NAMES)):
                assert next_sigma(C, sigma, region) in modes.NUMBERS
    from dpctl.simulate import simulate

    traj = simulate(scenario(simulation={"duration_s": 20.0}))
    assert set(np.unique(traj.column("sigma")).astype(int)) <= set(modes.NUMBERS)
    assert int(traj.column("sigma")[0]) == modes.APPROACH
    m = traj.metrics
    assert set(m["transitions"]) <= set(modes.TRANSITIONS) and len(m["transitions"]) >= 2
    assert list(m["time_in_mode_s"]) == [str(k) for k in modes.NUMBERS]
    assert sum(m["time_in_mode_s"].values()) == pytest.approx(20.0)
    with pytest.raises(KeyError, match=r"dpctl\.modes\.MODES"):
        modes.get(4)


# -- one event-row layout ------------------------------------------------------------------------

def test_log_event_columns_are_the_kernel_event_row_by_name(tmp_path) -> None:
    """The log's mode and flip rows are the kernel's event rows (layout.EVENT_FIELDS), read and
    written by name: a round trip through a log gives back every shared column bit for bit."""
    from dpctl.log.reader import read_log
    from dpctl.log.schemas import FLIP_FIELDS, MODE_FIELDS, mode_schema
    from dpctl.run import run_loaded
    from dpctl.simulate import EVENT_FIELDS

    order = [EVENT_FIELDS.index(f) for f in MODE_FIELDS]
    assert order == sorted(order) and "kind" not in MODE_FIELDS
    assert mode_schema()["required"] == list(MODE_FIELDS)
    assert [f for f in FLIP_FIELDS if f != "which"] == [
        f for f in EVENT_FIELDS if f in FLIP_FIELDS]
    s = scenario(simulation={"duration_s": 20.0})
    res = run_loaded(s, tmp_path)
    log = read_log(res.log)
    ev = res.trajectory.events
    kind = ev[:, EVENT_FIELDS.index("kind")]
    modes_k, flips_k = ev[kind == L.KIND_MODE], ev[kind != L.KIND_MODE]
    assert len(log.modes) == len(modes_k) >= 3
    for f in MODE_FIELDS:
        if f not in ("region", "located"):
            assert np.array_equal(log.modes[:, MODE_FIELDS.index(f)],
                                  modes_k[:, EVENT_FIELDS.index(f)]), f
    assert np.array_equal(log.modes[:, MODE_FIELDS.index("region")],
                          modes_k[:, EVENT_FIELDS.index("region")])
    assert len(log.flips) == len(flips_k)
    for f in FLIP_FIELDS:
        if f not in ("which", "located"):
            assert np.array_equal(log.flips[:, FLIP_FIELDS.index(f)],
                                  flips_k[:, EVENT_FIELDS.index(f)]), f


def test_no_literal_mode_numbers_in_the_kernel_or_the_named_results() -> None:
    """Modes go by name: the kernel compares sigma with layout.SIGMA_* (numba folds them), and
    the Python side reads dpctl.modes; no `sigma == 1`, `new = 3`, `time1` or ("1", "2", "3")."""
    import re

    root = Path(__file__).resolve().parents[1] / "dpctl"
    kernel = (root / "core" / "kernel.py").read_text(encoding="utf-8")
    code = "\n".join(ln.split("#")[0] for ln in kernel.splitlines()
                     if not ln.lstrip().startswith(('"', "'")))
    assert not re.findall(r"sigma\w* [=!]= \d|new = \d|\b(?:if|else) [123](?![.\d])|time[123]\b"
                          r"|M_TIME_IN_MODE \+ \d|M_TRANSITIONS \+ \d", code)
    for name in ("pack.py", "simulate.py", "trajectory.py", "units.py", "metrics.py"):
        text = (root / name).read_text(encoding="utf-8")
        assert not re.findall(r'"1", "2", "3"|sigma == \d|\(a - 1\)|s - 1\]', text), name


# -- the metric registry -----------------------------------------------------------------------

FLIPPING: dict[str, Any] = {"initial": {"x": -1.0, "y": -0.5, "psi_deg": 180.0},
                            "simulation": {"duration_s": 10.0, "log_rate_hz": 1000.0}}


def test_metric_registry_is_the_kernel_vector_by_name() -> None:
    """Every metric reads a slot of the kernel's metrics vector (or derives from one), in the
    registry's order, with the type its kind says."""
    from dpctl import metrics as MX
    from dpctl.simulate import simulate

    assert len(set(MX.NAMES)) == len(MX.METRICS)
    slots = [m.slot for m in MX.METRICS if m.slot is not None]
    assert len(set(slots)) == len(slots) and all(0 <= i < L.N_METRICS for i in slots)
    for m in MX.METRICS:
        assert m.unit is not None and m.description and m.log in MX.EXACTNESS and m.log_how
        assert (m.slot is None) == (m.from_vector is not None), m.name
        if m.slot is not None and m.kind not in ("per_mode", "per_transition"):
            vec = np.zeros(L.N_METRICS)
            vec[m.slot] = 7.0  # this metric, and only this one, reads its slot
            named = metrics_from_vector(vec)
            assert named[m.name] == (True if m.kind == "flag" else 7), m.name
            zero = metrics_from_vector(np.zeros(L.N_METRICS))
            assert [k for k in named if named[k] != zero[k]] == [m.name]
    traj = simulate(scenario(**FLIPPING))
    got = traj.metrics
    assert list(got) == list(MX.NAMES)
    types = {"float_or_none": (float, type(None)), "float": (float,), "count": (int,),
             "flag": (bool,), "label": (str,), "per_mode": (dict,), "per_transition": (dict,)}
    for m in MX.METRICS:
        assert isinstance(got[m.name], types[m.kind]), (m.name, got[m.name])
        if m.kind == "count":
            assert not isinstance(got[m.name], bool)
    assert list(got["time_in_mode_s"]) == [str(k) for k in L.MODE_NUMBERS]
    assert got["sgn_flips"] >= 1 and got["switches"] >= 2


def _fake_metric() -> Any:
    """A metric only the registry knows: the kernel's sum of |r|^2 (a slot no metric reads)."""
    from dpctl import metrics as MX

    return MX.Metric("err2_sum_m2", "m^2", "sum of |r|^2 over the grid points after entry",
                     "float", L.M_ERR2_SUM, MX.UNAVAILABLE, "not in the log", mappable=True)


def test_a_metric_added_to_the_registry_reaches_every_reader(tmp_path, monkeypatch) -> None:
    """One entry in dpctl.metrics.METRICS and nothing else: it appears in the named metrics,
    their units, the flat columns (sweep rows, simulate_many frames), the log's stored metrics
    and the recompute (as not in the log)."""
    # the tables built at import from the registry are built before the patch (they stay the
    # registry's; the next test checks them)
    import dpctl.log.checks
    import dpctl.sweep.models  # noqa: F401
    from dpctl import metrics as MX
    from dpctl import units
    from dpctl.log.reader import read_log
    from dpctl.report.recompute import recheck
    from dpctl.run import run_loaded
    from dpctl.trajectory import Metrics, flat_metrics, metrics_frame

    fake = _fake_metric()
    monkeypatch.setattr(MX, "METRICS", (*MX.METRICS, fake))
    monkeypatch.setattr(MX, "BY_NAME", {**MX.BY_NAME, fake.name: fake})
    s = scenario(**FLIPPING)
    res = run_loaded(s, tmp_path)
    m = res.trajectory.metrics
    assert m[fake.name] == res.trajectory.metrics_vector[L.M_ERR2_SUM] > 0
    assert m.units[fake.name] == "m^2" and fake.name in m.descriptions
    assert units.flat_metric_units()[fake.name] == "m^2"
    assert flat_metrics(m)[fake.name] == m[fake.name]
    frame = metrics_frame([Metrics(m)], ["a"])
    assert frame[fake.name].iloc[0] == m[fake.name] and frame.attrs["units"][fake.name] == "m^2"
    assert list(simulate_many([s])[0]) == list(MX.NAMES) + [fake.name]
    log = read_log(res.log)
    assert log.stored_metrics[fake.name] == m[fake.name]
    rc = recheck(log)
    (mc,) = [c for c in rc.metric_checks if c.name == fake.name]
    assert (mc.kind, mc.status, mc.stored) == ("unavailable", "n/a", m[fake.name])
    assert rc.agrees


def test_the_log_checks_and_the_sweep_maps_are_typed_by_the_registry() -> None:
    """dpctl.log.checks types every stored metric by its registry kind (counts, numbers, flags;
    the mappings and the label by name), and the sweep's map choices are the mappable ones."""
    from dpctl import metrics as MX
    from dpctl.log import checks
    from dpctl.sweep.models import MAP_METRICS, HeatmapSpec

    by_kind = {k: MX.of_kind(k) for k in ("count", "float_or_none", "float", "flag", "label",
                                          "per_mode", "per_transition")}
    assert by_kind["count"] == checks.COUNT_METRICS
    assert set(checks.NUMBER_METRICS) == set(by_kind["float_or_none"] + by_kind["float"])
    assert by_kind["flag"] == checks.FLAG_METRICS
    # checks.py types these three by name: they must be the registry's mappings and label
    assert set(by_kind["per_mode"] + by_kind["per_transition"]) == {"transitions",
                                                                    "time_in_mode_s"}
    assert by_kind["label"] == ("status",)
    typed = (checks.COUNT_METRICS + checks.NUMBER_METRICS + checks.FLAG_METRICS
             + by_kind["per_mode"] + by_kind["per_transition"] + by_kind["label"])
    assert sorted(typed) == sorted(MX.NAMES)
    assert (*(m.name for m in MX.METRICS if m.mappable), "pass") == MAP_METRICS
    enum = HeatmapSpec.model_json_schema()["properties"]["metric"]["enum"]
    assert tuple(enum) == MAP_METRICS
    assert all(MX.get(n).kind in ("float_or_none", "float", "count") for n in MAP_METRICS[:-1])


def test_every_metric_a_log_gives_back_has_its_recompute(tmp_path) -> None:
    """The recompute iterates the registry: each metric the registry says a log gives back has
    a recompute, none is recomputed that the registry does not know, and a full-rate log of a
    continuous-control run that reached the horizon gets exactly the registry's kinds."""
    from dpctl import metrics as MX
    from dpctl.log.reader import read_log
    from dpctl.report.recompute import RECOMPUTE, recheck
    from dpctl.run import run_loaded

    assert set(RECOMPUTE) <= set(MX.NAMES)
    assert {m.name for m in MX.METRICS if m.log != MX.UNAVAILABLE} <= set(RECOMPUTE)
    with pytest.raises(KeyError, match=r"dpctl\.metrics\.METRICS"):
        MX.get("no_such_metric_m")
    rc = recheck(read_log(run_loaded(scenario(**FLIPPING), tmp_path).log))
    assert list(rc.metrics) == list(MX.NAMES)
    assert rc.kinds == {m.name: m.log for m in MX.METRICS}
    assert rc.agrees and not rc.mismatches
    events = {m.name for m in MX.METRICS if m.from_events}
    assert {"switches", "transitions", "sgn_flips"} <= events and "peak_tau_u" not in events


#: dict literals keyed by metric names outside the registry (a second table of a metric's facts),
#: each with why it is left; the test fails on any other, and on these once they are gone
KNOWN_METRIC_TABLES = {
    "dpctl/sweep/report.py": "the sweep report's labels, units and column types of the map "
                             "metrics (its owner's file): they should read dpctl.metrics",
}


def test_no_other_module_holds_a_table_of_metric_facts() -> None:
    """A dict keyed by three or more registry metric names (units, labels, types) anywhere but
    dpctl/metrics.py is a second table that can drift from the registry."""
    import ast

    from dpctl import metrics as MX

    root = Path(__file__).resolve().parents[1]
    found = set()
    for path in sorted((root / "dpctl").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel == "dpctl/metrics.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Dict):
                keys = [k.value for k in node.keys
                        if isinstance(k, ast.Constant) and k.value in MX.BY_NAME]
                if len(keys) >= 3:
                    found.add(rel)
    assert found == set(KNOWN_METRIC_TABLES)


# -- one result type -----------------------------------------------------------------------------

def test_a_log_reads_back_as_a_trajectory(tmp_path) -> None:
    """read_log gives a Trajectory: the same names, units, samples and tables as the run; its
    events are the mode and flip records as kernel event rows, in time order (NaN for what a
    flip record does not carry), its metrics the stored ones."""
    from dpctl.log.reader import LogData, read_log
    from dpctl.run import run_loaded
    from dpctl.trajectory import Trajectory

    res = run_loaded(scenario(**FLIPPING), tmp_path)
    traj, log = res.trajectory, read_log(res.log)
    assert isinstance(log, Trajectory) and isinstance(log, LogData)
    assert log.names == traj.names and log.keys() == traj.keys() and log.units == traj.units
    assert np.array_equal(log.samples, traj.samples) and np.array_equal(log["x"], traj["x"])
    assert log.metrics == traj.metrics == log.stored_metrics
    assert log.metrics.units == traj.metrics.units and log.metrics_vector is None
    assert log.events.shape == traj.events.shape and len(log.sign_flips) >= 1
    flip = log.events[:, L.E_KIND] != L.KIND_MODE
    missing = [L.E_REGION, L.E_PSI, L.E_POS_ERR]  # not in a /dpctl/flip record
    assert np.isnan(log.events[np.ix_(flip, missing)]).all()
    keep = np.ones(L.N_EVENT, bool)
    assert np.array_equal(log.events[~flip], traj.events[~flip])
    keep[missing] = False
    assert np.array_equal(log.events[np.ix_(flip, keep)], traj.events[np.ix_(flip, keep)])
    samples, ev_log, ev_run = log.to_pandas(), log.to_pandas("events"), traj.to_pandas("events")
    assert samples.equals(traj.to_pandas()) and samples.attrs == traj.to_pandas().attrs
    assert list(ev_log.columns) == list(ev_run.columns) and ev_log.attrs == ev_run.attrs
    same = [c for c in ev_run.columns if c not in ("psi", "pos_err", "region", "region_name")]
    assert ev_log[same].equals(ev_run[same])
    mode = ev_run["kind_name"] == "mode"
    assert ev_log.loc[mode, ["region", "psi", "pos_err"]].equals(
        ev_run.loc[mode, ["region", "psi", "pos_err"]])
    assert ev_log.loc[~mode, "region"].isna().all()
    assert "switches" in repr(log) and "Trajectory" in repr(log)
    assert log.full_rate and log.dt_s == 0.001 and log.column("t")[-1] == 10.0
