"""The Python API judges what it is given: a scenario changed after validation (a field set, a
list edited in place, `Scenario.model_construct`) is validated again by `pack`, the boundary of
`simulate`, `simulate_many`, the sweep's chunks and the searches, and refused with the
InputError its file would get; buffers beyond a memory bound are refused before they are
allocated. Never a silent run, a bare ZeroDivisionError or a petabyte allocation."""

from __future__ import annotations

import math
import resource
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import yaml
from hostile.tools import BASE, scenario

import dpctl
from dpctl.errors import InputError
from dpctl.scenario.models import Scenario


def _valid(**changes: Any) -> Scenario:
    return dpctl.scenario_from_text(yaml.safe_dump(scenario(**changes)))


SCHEDULE = {"current.variation": {"kind": "schedule", "schedule": {
    "interpolation": "linear", "rows": [[0, 0.1, 10], [1, 0.2, 20]]}}}


def _set(path: str, value: Any) -> Callable[[Scenario], None]:
    def change(s: Scenario) -> None:
        *parents, last = path.split(".")
        obj: Any = s
        for p in parents:
            obj = getattr(obj, p)
        setattr(obj, last, value)
    return change


def _schedule(change: Callable[[Any], None]) -> Callable[[Scenario], None]:
    def edit(s: Scenario) -> None:
        change(s.current.variation.schedule)  # type: ignore[union-attr]
    return edit


# (what is changed, the field the error names, a fragment of its message)
CHANGES: list[tuple[str, Callable[[Scenario], None], str, str]] = [
    ("kind bogus", _set("current.variation.kind", "bogus"), "current.variation.kind",
     "must be one of"),
    ("interpolation cubic", _schedule(lambda sch: setattr(sch, "interpolation", "cubic")),
     "current.variation.schedule.interpolation", "must be one of"),
    ("rows unsorted", _schedule(lambda sch: sch.rows.reverse()),
     "current.variation.schedule", "must start at t_s = 0"),
    ("rows appended", _schedule(lambda sch: sch.rows.append((0.5, 0.1, 0.0))),
     "current.variation.schedule", "times must increase"),
    ("max_events_per_s -1", _set("simulation.max_events_per_s", -1),
     "simulation.max_events_per_s", "must be >= 1"),
    ("dt 0", _set("simulation.dt_s", 0.0), "simulation.dt_s", "must be > 0"),
    ("m11 0", _set("vehicle.m11", 0.0), "vehicle.m11", "must be > 0"),
    ("log rate 0", _set("simulation.log_rate_hz", 0.0), "simulation.log_rate_hz", "must be"),
    ("duration huge", _set("simulation.duration_s", 1e300), "simulation.duration_s",
     "must be <= 1e+09"),
    ("duration nan", _set("simulation.duration_s", math.nan), "simulation.duration_s",
     "finite"),
    ("dt above duration", _set("simulation.dt_s", 5.0), "simulation.dt_s", "duration_s"),
    ("gain a string", _set("controller.gains.k1", "fast"), "controller.gains.k1", "number"),
    ("controller None", _set("controller", None), "controller", ""),
    ("name a path", _set("name", "../../x"), "name", "holds '/'"),
    ("r0 negative", _set("controller.r0_m", -1.0), "controller.r0_m", "must be > 0"),
]


@pytest.mark.parametrize(("what", "change", "field", "says"), CHANGES,
                         ids=[c[0] for c in CHANGES])
@pytest.mark.parametrize("call", ["pack", "simulate", "simulate_many"])
def test_a_scenario_changed_after_validation_is_judged_again(what: str, change, field: str,
                                                             says: str, call: str) -> None:
    s = _valid(**SCHEDULE) if "schedule" in field else _valid()
    change(s)
    fn = {"pack": dpctl.pack, "simulate": dpctl.simulate,
          "simulate_many": lambda x: dpctl.simulate_many([_valid(), x])}[call]
    with pytest.raises(InputError) as exc:
        fn(s)
    text = str(exc.value)
    assert f": {field}" in text and says in text and "changed after validation" in text, text


def test_the_error_is_what_the_file_would_get() -> None:
    """Changed in Python or written in the file: the same field and message."""
    s = _valid()
    s.simulation.max_events_per_s = -1
    with pytest.raises(InputError) as api:
        dpctl.pack(s)
    with pytest.raises(InputError) as file:
        _valid(**{"simulation.max_events_per_s": -1})
    assert [p.field for p in api.value.problems] == [p.field for p in file.value.problems]
    assert api.value.problems[0].message.startswith(file.value.problems[0].message)


def test_a_loaded_file_keeps_its_positions(tmp_path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(BASE, sort_keys=False))
    s = dpctl.load_scenario(f)
    s.vehicle.m11 = -3.0
    with pytest.raises(InputError) as exc:
        dpctl.simulate(s)
    p = exc.value.problems[0]
    assert p.file == str(f) and p.line > 0 and p.field == "vehicle.m11"


def test_model_construct_is_validated_and_not_a_dict() -> None:
    with pytest.raises(InputError, match="never validated"):
        dpctl.pack(Scenario.model_construct(name="x"))
    with pytest.raises(InputError, match="must be a dpctl Scenario, got dict"):
        dpctl.pack(dict(BASE))  # type: ignore[arg-type]


def test_a_valid_change_simulates_as_the_file_would() -> None:
    s = _valid()
    s.initial.x = -0.7
    assert dpctl.simulate(s).metrics == dpctl.simulate(_valid(**{"initial.x": -0.7})).metrics
    # and once judged valid, the next call takes the fast path (the state is remembered)
    assert s._validated == s.model_dump()


def test_an_unchanged_scenario_is_not_validated_again(monkeypatch) -> None:
    s = _valid()
    calls = []
    real = Scenario.model_validate

    def spy(*a: Any, **k: Any) -> Any:
        calls.append(1)
        return real(*a, **k)
    monkeypatch.setattr(Scenario, "model_validate", spy)
    dpctl.pack(s)
    dpctl.pack(s)
    assert calls == []


@pytest.mark.parametrize(("kw", "says"), [
    ({"log_every": 1}, "log_every would need a"),  # 5e8 steps, every one logged: 82 GiB
    ({"event_capacity": 10**12}, "event_capacity would need a"),
    ({"event_capacity": 0}, "event_capacity must be at least 1"),
    ({"log_every": 2.5}, "log_every must be a whole number"),
])
def test_buffers_beyond_the_bound_are_refused_before_allocating(kw: dict[str, Any],
                                                                says: str) -> None:
    from dpctl.simulate import simulate_inputs

    s = _valid(**{"simulation.duration_s": 5e5, "simulation.dt_s": 1e-3,
                  "simulation.log_rate_hz": 1e-3})
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, hard))  # nothing big can be allocated
    try:
        with pytest.raises(InputError, match=says):
            if "event_capacity" in kw:
                simulate_inputs(dpctl.pack(s), s, **kw)
            else:
                dpctl.simulate(s, **kw)
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_the_sweep_path_refuses_a_changed_row() -> None:
    """A sweep chunk packs its rows through the same boundary."""
    from dpctl.sweep.chunk import ChunkTask, run_chunk

    s = _valid()
    s.controller.gains.k1 = float("inf")
    task = ChunkTask(0, [0], ["id"], [{}], [s], [s.model_dump_json()], False)
    with pytest.raises(InputError, match="controller.gains.k1"):
        run_chunk(task, None)


def test_many_threads_simulating_one_scenario_agree() -> None:
    from concurrent.futures import ThreadPoolExecutor

    s = _valid()
    with ThreadPoolExecutor(4) as ex:
        runs = list(ex.map(lambda _: dpctl.simulate(s).metrics, range(8)))
    assert all(r == runs[0] for r in runs)
    assert np.isfinite(runs[0]["final_error_m"])
