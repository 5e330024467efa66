"""Fuzzing with hypothesis: mutated scenarios (every leaf of the scenario models) and
content-mutated logs with valid CRCs go through the real CLI. Every outcome is exit 0, 1 or
2; never exit 3, a traceback, a hang (> 20 s) or a write outside --out.

The CI runs a short campaign; `python -m pytest -m fuzz tests/test_hostile_fuzz.py` runs the
long one (DPCTL_FUZZ_EXAMPLES per kind, default 1000) and prints its figures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from hostile.fuzz import (
    Tally,
    api_attempt,
    api_mutation,
    log_attempt,
    log_mutation,
    scenario_attempt,
    scenario_mutation,
)
from hostile.tools import scenario, write_yaml
from hypothesis import HealthCheck, given, settings

import dpctl
from dpctl.errors import InputError
from dpctl.scenario.loader import scenario_from_text

LONG = int(os.environ.get("DPCTL_FUZZ_EXAMPLES", "1000"))
FAST = dict(deadline=None, derandomize=True, database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@given(data=scenario_mutation())
@settings(max_examples=150, **FAST)
def test_every_value_validate_accepts_runs(data: dict) -> None:
    """The property: whatever `validate` accepts, `run` runs (no exception, so no exit 3)."""
    try:
        s = scenario_from_text(yaml.safe_dump(data))
    except InputError as exc:
        assert exc.problems and all(str(p) for p in exc.problems)
        return
    import tempfile

    from dpctl.run import run_loaded

    with tempfile.TemporaryDirectory() as d:
        res = run_loaded(s, d)
        assert res.log is not None and res.log.stat().st_size > 0
    assert res.trajectory.metrics["steps"] <= s.simulation.max_steps


def _logs(root: Path) -> list[Path]:
    """Real logs to mutate: decimated (a passing run), full rate, Gauss-Markov current, a
    stopped run."""
    variants = [
        scenario(**{"name": "dec", "initial.x": -0.3, "initial.y": -0.1, "criteria.eps_m": 5}),
        scenario(**{"name": "full", "simulation.duration_s": 0.5,
                    "simulation.log_rate_hz": 1000}),
        scenario(**{"name": "gm", "current.variation": {
            "kind": "gauss_markov", "gauss_markov": {
                "sample_s": 0.05, "speed": {"time_constant_s": 1, "sigma_mps": 0.02}}}}),
        scenario(**{"name": "stop", "simulation.sanity_radius_m": 1.05}),
    ]
    return [dpctl.run_scenario(write_yaml(root / f"{v['name']}.yaml", v), root).log
            for v in variants]


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return _logs(tmp_path_factory.mktemp("fuzzlogs"))


def _campaign(tmp: Path, n_scen: int, n_logs: int, logs: list[Path], derandomize: bool = True
              ) -> tuple[Tally, Tally]:
    sandbox = tmp / "sandbox"
    sandbox.mkdir()
    scen, logt = Tally(), Tally()
    k = [0]

    opts = {**FAST, "derandomize": derandomize}

    @given(data=scenario_mutation())
    @settings(max_examples=n_scen, **opts)
    def scenarios(data: dict) -> None:
        k[0] += 1
        scenario_attempt(data, sandbox, scen, k[0])

    @given(edit=log_mutation(), which=__import__("hypothesis").strategies.integers(0, 3))
    @settings(max_examples=n_logs, **opts)
    def mutated_logs(edit, which: int) -> None:
        k[0] += 1
        log_attempt(logs[which % len(logs)], edit, sandbox, logt, k[0])

    scenarios()
    mutated_logs()
    return scen, logt


def _api_campaign(n: int, derandomize: bool = True) -> Tally:
    tally = Tally()
    k = [0]

    @given(case=api_mutation())
    @settings(max_examples=n, **{**FAST, "derandomize": derandomize})
    def mutated(case) -> None:
        k[0] += 1
        api_attempt(*case, tally, k[0])

    mutated()
    return tally


def test_short_api_campaign() -> None:
    """Validated scenarios changed afterwards, through dpctl.simulate: InputError or a run."""
    t = _api_campaign(60)
    assert t.clean(), t.summary() + "\n" + "\n".join(t.internal[:3] + t.hangs[:3])
    assert t.by_code.get(2, 0) > 0 and t.by_code.get(0, 0) > 0, t.summary()


@pytest.mark.fuzz
def test_long_api_campaign() -> None:
    t = _api_campaign(LONG, derandomize=False)
    print(f"\nPython API, scenarios changed after validation: {t.summary()}")
    assert t.clean(), t.summary() + "\n" + "\n".join(t.internal[:5] + t.hangs[:5])


def test_short_campaign(tmp_path: Path, logs: list[Path]) -> None:
    scen, logt = _campaign(tmp_path, 30, 40, logs)
    for t in (scen, logt):
        assert t.clean(), t.summary() + "\n" + "\n".join(
            t.internal[:3] + t.tracebacks[:3] + t.hangs[:3] + t.outside[:3])
    assert logt.by_code.get(2, 0) > 0 and scen.by_code.get(2, 0) > 0  # the fuzzer bites


@pytest.mark.fuzz
def test_long_campaign(tmp_path: Path, logs: list[Path]) -> None:
    from hostile import fuzz

    dump = os.environ.get("DPCTL_FUZZ_HANG_DUMP")
    if dump:  # every thread's stack at a hang, and the command that hung
        fuzz.HANG_DUMP.append(open(dump, "wb"))  # noqa: SIM115
    scen, logt = _campaign(tmp_path, LONG, LONG, logs, derandomize=False)
    print(f"\nscenario mutations: {scen.summary()}\ncontent-mutated logs: {logt.summary()}")
    kinds: dict[str, int] = {}
    for label in logt.passed:  # what a mutated log that still passed had edited
        key = label.split(": ", 1)[1].split(" <- ")[0]
        kinds[key] = kinds.get(key, 0) + 1
    print(f"mutated logs that still pass, by what was edited: {kinds}")
    for t in (scen, logt):
        assert t.clean(), t.summary() + "\n" + "\n".join(
            t.internal[:5] + t.tracebacks[:5] + t.hangs[:5] + t.outside[:5])


def _search_campaign(tmp: Path, n: int, derandomize: bool = True) -> Tally:
    from hostile.fuzz import search_attempt, search_mutation, search_sandbox

    sandbox = tmp / "sandbox"
    search_sandbox(sandbox)
    tally = Tally()
    k = [0]

    @given(case=search_mutation())
    @settings(max_examples=n, **{**FAST, "derandomize": derandomize})
    def mutated(case) -> None:
        k[0] += 1
        search_attempt(*case, sandbox, tally, k[0])

    mutated()
    return tally


def test_short_search_file_campaign(tmp_path: Path) -> None:
    """Mutated falsify/envelope files: validate (and some runs) end in 0, 1 or 2 only."""
    t = _search_campaign(tmp_path, 40)
    assert t.clean(), t.summary() + "\n" + "\n".join(t.internal[:3] + t.tracebacks[:3]
                                                     + t.hangs[:3] + t.outside[:3])
    assert t.by_code.get(2, 0) > 0 and t.by_code.get(0, 0) > 0, t.summary()


@pytest.mark.fuzz
def test_long_search_file_campaign(tmp_path: Path) -> None:
    t = _search_campaign(tmp_path, LONG, derandomize=False)
    print(f"\nfalsify/envelope file mutations: {t.summary()}")
    assert t.clean(), t.summary() + "\n" + "\n".join(t.internal[:5] + t.tracebacks[:5]
                                                     + t.hangs[:5] + t.outside[:5])
