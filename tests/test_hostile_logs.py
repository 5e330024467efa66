"""Logs that lie: valid CRCs around edited content. `dpctl report` validates every field it
reads (a bad log: exit 2) and checks the samples against the attached scenario (a
disagreement: MISMATCH, exit 1); it never crashes (exit 3) and never says PASS for a lie.
Logs of non-finite and stopped runs recompute cleanly."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from hostile.tools import edit_log, edit_messages, edit_scenario, meta, scenario, write_yaml

import dpctl
from dpctl.cli import main
from dpctl.report.build import read_checked_log
from dpctl.report.recompute import recheck


@pytest.fixture(scope="module")
def good_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A passing run's log (the base scenario with loose criteria)."""
    d = tmp_path_factory.mktemp("good")
    good = scenario(**{"name": "good", "initial.x": -0.3, "initial.y": -0.1,
                       "criteria.eps_m": 5.0})
    f = write_yaml(d / "good.yaml", good)
    res = dpctl.run_scenario(f, d)
    assert res.passed
    return res.log


def _report(capsys, log: Path, out: Path) -> tuple[int, str, str]:
    code = main(["report", str(log), "--out", str(out), "--format", "json"])
    io = capsys.readouterr()
    return code, io.out, io.err


def _set_metric(name: str, value: Any) -> Callable[[dict], None]:
    return lambda r: meta(r, "dpctl.metrics").__setitem__(name, json.dumps(value))


def _set_verdict(name: str, value: Any) -> Callable[[dict], None]:
    return lambda r: meta(r, "dpctl.verdict").__setitem__(name, json.dumps(value))


def _set_info(name: str, value: str) -> Callable[[dict], None]:
    return lambda r: meta(r, "dpctl").__setitem__(name, value)


def _mode(field: str, value: Any) -> Callable[[dict], None]:
    return lambda r: edit_messages(r, "/dpctl/mode", lambda d: d.__setitem__(field, value),
                                   slice(0, 1))


def _state(field: str, value: Any, which: slice = slice(1, 2)) -> Callable[[dict], None]:
    return lambda r: edit_messages(r, "/dpctl/state", lambda d: d.__setitem__(field, value),
                                   which)


def _deep_scenario(r: dict) -> None:
    edit_scenario(r, lambda t: t + "extra: " + "[" * 600 + "]" * 600 + "\n")


#: the ten causes of issue 10 that crashed `report` (exit 3), each now a bad log (exit 2)
BAD = {
    "criteria_1e9": (_set_verdict("criteria", 1e9), "criteria = 1000000000.0 is not a list"),
    "criteria_null": (_set_verdict("criteria", None), "criteria = None is not a list"),
    "log_every_text": (_set_info("log_every_steps", "1e9"), "log_every_steps is not a number"),
    "dt_text": (_set_info("dt_s", "x"), "dt_s or dpctl.log_every_steps is not a number"),
    "mode_to_nan": (_mode("to", math.nan), "/dpctl/mode record has to = nan"),
    "mode_to_1e308": (_mode("to", 1e308), "/dpctl/mode record has to = 1e+308"),
    "state_t_negative": (_state("t", -1e308), "times are not increasing from 0"),
    "metric_dict": (_set_metric("max_error_m", {"a": 1}), "max_error_m = {'a': 1} is not"),
    "metric_list": (_set_metric("peak_tau_u", [1, 2]), "peak_tau_u = [1, 2] is not"),
    "switches_text": (_set_metric("switches", "x"), "switches = 'x' is not a count"),
    "deep_scenario": (_deep_scenario, "nested more than 64 levels deep"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_edited_field_is_a_bad_log(case: str, good_log: Path, tmp_path: Path, capsys) -> None:
    edit, message = BAD[case]
    bad = edit_log(good_log, tmp_path / f"{case}.mcap", edit)
    code, _, err = _report(capsys, bad, tmp_path / "r")
    assert code == 2, err
    assert message in err and str(bad) in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def _duration(r: dict) -> None:
    edit_scenario(r, lambda t: t.replace("duration_s: 2", "duration_s: 1"))


def _current(r: dict) -> None:
    edit_scenario(r, lambda t: t.replace("speed_mps: 0.1", "speed_mps: 0.3"))


def _rate(r: dict) -> None:
    edit_scenario(r, lambda t: t.replace("log_rate_hz: 100", "log_rate_hz: 50"))


def _dt(r: dict) -> None:
    edit_scenario(r, lambda t: t.replace("dt_s: 0.001", "dt_s: 0.0005"))


def _moved(r: dict) -> None:
    edit_messages(r, "/dpctl/state", lambda d: d.__setitem__("x", d["x"] + 0.5), slice(3, 4))


LIES = {"duration": (_duration, "log.duration_s"), "current": (_current, "log.current"),
        "log_rate": (_rate, "log.log_every_steps"), "dt": (_dt, "log.dt_s"),
        "moved_sample": (_moved, "log.pos_err")}


@pytest.mark.parametrize("case", sorted(LIES))
def test_samples_that_contradict_the_attachment_are_a_mismatch(case: str, good_log: Path,
                                                               tmp_path: Path, capsys) -> None:
    edit, metric = LIES[case]
    code, _, _ = _report(capsys, good_log, tmp_path / "ok")
    assert code == 0  # the untouched log passes
    lie = edit_log(good_log, tmp_path / f"{case}.mcap", edit)
    code, out, err = _report(capsys, lie, tmp_path / "r")
    assert code == 1, out + err
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    run = doc["results"][0]
    text = json.dumps(run)
    assert metric in text and "mismatch" in text


@pytest.mark.parametrize("kind", ["nonfinite", "sanity", "sanity_late"])
def test_stopped_and_nonfinite_runs_recompute_cleanly(kind: str, tmp_path: Path) -> None:
    changes: dict[str, Any] = {"name": kind}
    if kind == "nonfinite":
        changes.update({"controller.allow_gain_violations": True, "controller.gains": {
            "k1": 1e300, "k2": 1e300, "k3": 2, "k4": 4, "k5": 4, "ku": 1e300, "kr": 1e300}})
    elif kind == "sanity":
        changes["simulation.sanity_radius_m"] = 1.05
    else:
        changes.update({"initial.x": -1.2, "initial.y": 0.0, "simulation.sanity_radius_m": 1.3,
                        "current.speed_mps": 0.5, "current.direction_deg": 180,
                        "controller.knows_current": False, "controller.vmax_mps": 0.1})
    f = write_yaml(tmp_path / f"{kind}.yaml", scenario(**changes))
    res = dpctl.run_scenario(f, tmp_path)
    assert res.trajectory.metrics["status"] != "ok"
    rc = recheck(read_checked_log(res.log))
    assert rc.mismatches == [], [(m.name, m.stored, m.recomputed) for m in rc.metric_checks
                                 if m.status == "mismatch"]
    assert all(v >= 0 for v in rc.metrics["time_in_mode_s"].values())
    assert not rc.passed  # a stopped run fails `finite`


def test_report_markdown_escapes_scenario_text(tmp_path: Path, capsys) -> None:
    evil = '<script>alert(1)</script><img src=x onerror=alert(2)> ``` [x](javascript:1)'
    f = write_yaml(tmp_path / "evil.yaml", scenario(name="evil", description=evil))
    res = dpctl.run_scenario(f, tmp_path)
    code = main(["report", str(res.log), "--out", str(tmp_path / "r"), "--format", "md"])
    assert code in (0, 1)
    md = (tmp_path / "r" / "report.md").read_text()
    body = md.split("<details>")[0]
    assert "<script>" not in body and "<img" not in body and "](javascript" not in body
    assert "&lt;script&gt;" in body
    # the attached YAML sits in a fence its own ``` cannot close
    fence = next(line for line in md.splitlines() if line.endswith("yaml") and "`" in line)
    assert fence.startswith("````")


def test_scenario_yaml_kept_positions(good_log: Path) -> None:
    """The corpus logs are real: the attachment is the scenario that ran."""
    log = read_checked_log(good_log)
    assert yaml.safe_load(log.scenario_text)["simulation"]["duration_s"] == 2


def test_a_run_stopped_between_two_logged_samples_reads(tmp_path: Path) -> None:
    """Issue 25: `k3: 1e308` stops the run at a switch between two logged samples; its mode
    record lies after the last sample, within one log interval, and the genuine log is read
    (it was "a /dpctl/mode record ... lies outside the run"). One interval further is a lie."""
    from dpctl.errors import InputError

    d = yaml.safe_load((Path(__file__).parent.parent / "scenarios/paper/fig4.yaml").read_text())
    d["name"] = "k3"
    d["controller"].update({"allow_gain_violations": True})
    d["controller"]["gains"]["k3"] = 1e308
    res = dpctl.run_scenario(write_yaml(tmp_path / "k3.yaml", d), tmp_path)
    log = read_checked_log(res.log)
    assert log.stored_metrics["status"] != "ok"
    t_last, interval = log.samples[-1, 0], log.log_every_steps * log.dt_s
    assert t_last < log.modes[-1, 0] <= t_last + interval
    far = t_last + 2 * interval
    lie = edit_log(res.log, tmp_path / "far.mcap", lambda r: edit_messages(
        r, "/dpctl/mode", lambda m: m.__setitem__("t", far), slice(-1, None)))
    with pytest.raises(InputError, match="lies outside the run"):
        read_checked_log(lie)
