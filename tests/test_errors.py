"""Bad input: the malformed corpus (tests/malformed/), reported as file:line:col, exit code 2.

Every file of the corpus holds exactly one defect; tests/malformed/expected.yaml says where it is
reported (line, column, field path) and which words the message must contain.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.scenario.models import Scenario
from dpctl.sweep.load import load_sweep

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "malformed"
ROOT = HERE.parent
EXPECTED: dict[str, dict] = yaml.safe_load((CORPUS / "expected.yaml").read_text())
FILES = sorted(p.relative_to(CORPUS).as_posix() for p in CORPUS.rglob("*.yaml")
               if p.name != "expected.yaml")

VALID = """name: ok
current: {speed_mps: 0.1, direction_deg: 30}
controller:
  knows_current: true
  gains: {k1: 0.2, k2: 4, k3: 2, k4: 4, k5: 4, ku: 5, kr: 5}
initial: {x: -1.0, y: -0.5}
simulation: {duration_s: 20, dt_s: 0.001}
"""


def _load(path: Path) -> object:
    if path.parent.name == "sweep":
        return load_sweep(path)
    return load_scenario(path)


def test_corpus_is_large_enough_and_fully_described() -> None:
    assert set(FILES) == set(EXPECTED), "every corpus file needs an entry in expected.yaml"
    scen = [f for f in FILES if f.startswith("scenario/")]
    sweep = [f for f in FILES if f.startswith("sweep/")]
    assert len(FILES) >= 40 and len(scen) >= 40 and len(sweep) >= 15
    kinds = {f.split("/")[1].split("_")[0] for f in scen}
    assert {"syntax", "duplicate", "unknown", "type", "range", "gain", "known",
            "missing"} <= kinds
    for f in FILES:  # each file documents its defect on its first line
        first = (CORPUS / f).read_bytes().split(b"\n", 1)[0]
        assert first.startswith(b"# defect: "), f


@pytest.mark.parametrize("name", FILES)
def test_malformed_file_is_reported_at_its_line_and_column(name: str, capsys) -> None:
    exp = EXPECTED[name]
    path = CORPUS / name
    with pytest.raises(InputError) as info:
        _load(path)
    problems = info.value.problems
    assert len(problems) == 1, [str(p) for p in problems]  # one defect, one problem
    p = problems[0]
    assert Path(p.file) == path
    assert (p.line, p.col) == (exp["line"], exp["col"]), str(p)
    assert p.field == exp["field"], str(p)
    for fragment in exp["message"]:
        assert fragment in p.message, f"{fragment!r} not in {p.message!r}"

    # the command line: exit 2, `error: path:line:col: field: message`, no traceback
    capsys.readouterr()
    assert main(["validate", str(path)]) == 2
    cap = capsys.readouterr()
    where = f"{path}:{exp['line']}:{exp['col']}: "
    line = f"error: {where}{exp['field'] + ': ' if exp['field'] else ''}{p.message}"
    assert cap.err.strip().splitlines() == [line]
    assert "Traceback" not in cap.err and cap.out == ""


def test_validate_the_whole_corpus_in_one_go() -> None:
    """A real `dpctl validate` process on the folder: every file reported, exit 2."""
    proc = subprocess.run([sys.executable, "-m", "dpctl", "validate",
                           str(CORPUS / "scenario"), str(CORPUS / "sweep")],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error: ")]
    reported = {ln[len("error: "):].split(":", 1)[0] for ln in errors}
    assert {str(CORPUS / f) for f in FILES} <= reported
    assert len(errors) == len(FILES)  # one defect per file, nothing else


def test_every_problem_of_a_file_is_reported_at_once() -> None:
    text = """name: many
controller:
  knows_current: false
  gains: {k1: 0.2, k2: 4, k3: 0.5}
initial:
  x: .nan
  y: 0
  yy: 1
simulation:
  duration_s: 10
  dt_s: 15
  duration_s: 12
criteria:
  eps_m: 0.1
"""
    with pytest.raises(InputError) as info:
        scenario_from_text(text, "many.yaml")
    got = [(p.line, p.col, p.field) for p in info.value.problems]
    assert got == [
        (2, 1, "controller.vmax_mps"),       # unknown current without vmax
        (4, 31, "controller.gains.k3"),      # k3 <= 1
        (6, 6, "initial.x"),                 # .nan
        (8, 3, "initial.yy"),                # unknown key
        (11, 9, "simulation.dt_s"),          # dt_s >= duration_s (the kept duration: 12)
        (12, 3, "simulation.duration_s"),    # duplicate key
        (14, 10, "criteria.eps_m"),          # eps < r0
    ], got


def test_gain_violations_load_when_the_scenario_opts_in() -> None:
    bad = VALID.replace("k3: 2", "k3: 0.8").replace("k1: 0.2", "k1: -0.2")
    with pytest.raises(InputError) as info:
        scenario_from_text(bad)
    assert [p.field for p in info.value.problems] == ["controller.gains.k1",
                                                      "controller.gains.k3"]
    opted = bad.replace("  knows_current: true", "  knows_current: true\n"
                        "  allow_gain_violations: true")
    s = scenario_from_text(opted)
    assert s.controller.gains.k3 == 0.8 and s.controller.gains.k1 == -0.2


def test_rules_carry_the_field_location_for_api_users() -> None:
    """Scenario.model_validate (used by sweeps) locates rule errors on the field itself."""
    from pydantic import ValidationError

    data = yaml.safe_load(VALID)
    data["controller"]["gains"]["k3"] = 1
    data["simulation"]["dt_s"] = 30
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    locs = sorted(e["loc"] for e in info.value.errors())
    assert locs == [("controller", "gains", "k3"), ("simulation", "dt_s")]


def test_a_valid_file_loads_and_keeps_its_source_map() -> None:
    s = scenario_from_text(VALID, "ok.yaml")
    assert s.name == "ok" and s.controller.gains.k3 == 2
    assert s._source_map.position(("simulation", "dt_s")) == (7, 36)


def test_debug_shows_the_traceback_and_still_exits_2(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(VALID.replace("dt_s: 0.001", "dt_s: -1"))
    assert main(["validate", str(bad)]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert main(["--debug", "validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and f"{bad}:7:36: simulation.dt_s: must be > 0" in err


def test_validate_takes_files_folders_and_globs(tmp_path: Path, capsys) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "one.yaml").write_text(VALID)
    (tmp_path / "a" / "two.yml").write_text(VALID.replace("name: ok", "name: ok2"))
    (tmp_path / "three.yaml").write_text(VALID.replace("name: ok", "name: ok3"))
    sweep = ROOT / "scenarios" / "sweeps" / "ci-small.yaml"
    args = ["validate", str(tmp_path / "a"), str(tmp_path / "*.yaml")]
    if sweep.exists():
        args.append(str(sweep))
    assert main(args) == 0
    assert f"{3 + sweep.exists()} file(s) valid" in capsys.readouterr().out
    assert main(["validate", str(tmp_path / "nothing-*.yaml")]) == 2
    assert "pattern matches no file" in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    assert "no such file or folder" in capsys.readouterr().err


def test_the_project_scenarios_are_valid(capsys) -> None:
    assert main(["validate", str(ROOT / "scenarios")]) == 0
    assert "file(s) valid" in capsys.readouterr().out


def test_usage_errors_exit_2(capsys) -> None:
    assert main(["validate"]) == 2
    assert main(["run", "--no-such-option", "x.yaml"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_aliases_that_explode_are_refused() -> None:
    rows = ["a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for i, k in enumerate("bcdefg"):
        prev = "abcdefg"[i]
        rows.append(f"{k}: &{k} [{', '.join(['*' + prev] * 10)}]")
    with pytest.raises(InputError) as info:
        scenario_from_text("\n".join(rows) + "\n")
    assert "aliases" in str(info.value)
