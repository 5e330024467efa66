"""`dpctl tune`: the counterexample-guided loop, its files, determinism, and bad tuning files."""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import pytest

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.run import run_scenario
from dpctl.tune.models import tune_from_text

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
SHIPPED = ROOT / "scenarios" / "tune" / "fig7-turn45.yaml"
TURN30_CX = ROOT / "scenarios" / "falsify" / "counterexamples" / "fig7-turn30-counterexample.yaml"

SMALL = f"""\
tune:
  name: small
  base: {PAPER / 'fig7.yaml'}
  criteria: {{eps_m: 0.25}}
  targets: [eps_m]
  parameters:
    controller.gains.k1: [0.1, 1.0]
    controller.gains.k4: [1.0, 8.0]
  against:
    adversary:
      current:
        pieces: 40
        speed_mps: [0.1, 0.1]
        direction_deg: [0, 360]
        max_turn_rate_degps: 45
  samples: 1
  rounds: 2
  search: {{budget: 6, seed: 3}}
  falsifier: {{budget: 16, seed: 5}}
"""


def _write(tmp_path: Path, text: str, name: str = "t.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _stable(doc: dict) -> dict:
    """tune.json without what depends on time or on the worker count."""
    doc = json.loads(json.dumps(doc))
    for k in ("seconds", "workers", "file", "dpctl_version"):
        doc.pop(k, None)
    for r in doc["rounds"]:
        r.pop("tuning_seconds")
        for s in r["falsifier"]:
            s.pop("seconds"), s.pop("simulations_per_s")
    for s in doc["start_on_final_search"]:
        s.pop("seconds"), s.pop("simulations_per_s")
    return doc


def test_same_result_on_one_and_two_workers(tmp_path: Path) -> None:
    f = _write(tmp_path, SMALL)
    codes, docs = [], []
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        codes.append(main(["tune", str(f), "--out", str(out), "--workers", str(w), "-q"]))
        docs.append(_stable(json.loads((out / "tune.json").read_text())))
        assert (out / "tuned.yaml").is_file() and (out / "rounds.png").is_file()
    assert codes[0] == codes[1] and docs[0] == docs[1]
    assert codes[0] == (0 if docs[0]["survived"] else 1)
    assert docs[0]["rounds"][0]["tuning_simulations"] == 6 * docs[0]["rounds"][0]["cases"]


def test_files_replay_what_the_tables_say(tmp_path: Path) -> None:
    """Each case file, replayed by `dpctl run`, gives the margin and verdict tune.json records
    for it; tuned.yaml holds the tuned values; the falsify file of the tuned gains loads."""
    out = tmp_path / "o"
    main(["tune", str(_write(tmp_path, SMALL)), "--out", str(out), "--workers", "1", "-q"])
    doc = json.loads((out / "tune.json").read_text())
    assert set(doc["files"]) == {p.name for p in out.iterdir()}
    for case in doc["cases"]:
        for which in ("start", "tuned"):
            res = run_scenario(out / f"case-{case['label']}-{which}.yaml", None)
            crit = {c.name: c for c in res.verdict.criteria}
            targets = case["targets"] or list(crit)
            assert min(crit[t].margin_normalised for t in targets) == case[f"{which}_margin"]
            assert any(not crit[t].passed for t in targets) == case[f"{which}_failed"]
    tuned = run_scenario(out / "tuned.yaml", None).scenario
    assert tuned.controller.gains.k1 == doc["tuned"]["controller.gains.k1"]
    assert tuned.controller.gains.k4 == doc["tuned"]["controller.gains.k4"]
    assert main(["validate", str(out / "falsify-tuned.yaml"), str(out / "tune.yaml")]) == 0


def test_tuning_repairs_a_counterexample_of_the_paper_gains(tmp_path: Path) -> None:
    """A fixed set holding the shipped 30 deg/s counterexample: the paper's gains fail it, the
    tuned gains pass it (and the paper's fig7), replayed by `dpctl run`."""
    text = f"""\
tune:
  name: repair
  base: {PAPER / 'fig7.yaml'}
  parameters:
    controller.gains.k1: [0.1, 1.0]
    controller.gains.k4: [1.0, 8.0]
  against:
    scenarios: [{TURN30_CX}, {PAPER / 'fig7.yaml'}]
  search: {{budget: 24, seed: 1}}
"""
    out = tmp_path / "o"
    code = main(["tune", str(_write(tmp_path, text)), "--out", str(out), "--workers", "1", "-q"])
    doc = json.loads((out / "tune.json").read_text())
    assert code == 0 and doc["survived"]
    cx = next(c for c in doc["cases"] if "turn30" in c["label"])
    assert cx["start_failed"] and not cx["tuned_failed"]
    assert not run_scenario(out / f"case-{cx['label']}-start.yaml", None).verdict.passed
    assert run_scenario(out / f"case-{cx['label']}-tuned.yaml", None).verdict.passed
    assert "no falsifier was run" in doc["proved"]


def test_impossible_criterion_exit_1(tmp_path: Path) -> None:
    """Entering the goal ball 0.97 m away within 0.2 s is beyond this vehicle: no k1 does."""
    text = f"""\
tune:
  name: tight
  base: {PAPER / 'fig7.yaml'}
  criteria: {{enter_within_s: 0.2}}
  targets: [enter_within_s]
  parameters:
    controller.gains.k1: [0.1, 1.0]
  against:
    scenarios: [{PAPER / 'fig7.yaml'}]
  search: {{budget: 4}}
"""
    out = tmp_path / "o"
    assert main(["tune", str(_write(tmp_path, text)), "--out", str(out), "-q",
                 "--workers", "1"]) == 1
    doc = json.loads((out / "tune.json").read_text())
    assert not doc["survived"] and "still fail" in doc["reason"]


def _problems(text: str, tmp_path: Path) -> list:
    f = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        tune_from_text(f.read_text(), str(f))
    return exc.value.problems


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize(("old", "new", "needle", "message"), [
    ("controller.gains.k4: [1.0, 8.0]", "controller.gains.k3: [1.0, 3.0]", "k3:",
     "must be > 1"),
    ("controller.gains.k4: [1.0, 8.0]", "controller.gains.k4: [0.0, 8.0]", "k4:",
     "must be > 0"),
    ("controller.gains.k4: [1.0, 8.0]", "current.speed_mps: [0.0, 0.1]", "current.speed",
     "not a controller parameter"),
    ("controller.gains.k4: [1.0, 8.0]", "controller.gains.k4: [8.0, 1.0]", "k4:", "lo <= hi"),
    ("controller.gains.k4: [1.0, 8.0]", "controller.gains.k4: [2.0, 2.0]", "k4:",
     "nothing to tune"),
    ("controller.gains.k4: [1.0, 8.0]", "controller.gainz.k4: [1.0, 8.0]", "gainz",
     "controller.gainz"),
    ("  samples: 1", "  samples: 1\n  colour: red", "colour", "colour"),
    ("  rounds: 2", "  rounds: 0", "rounds:", "must be >= 1"),
    ("  falsifier: {budget: 16, seed: 5}", "  falsifier: {budget: 16, seeds: true}",
     "falsifier:", "must be a number"),
    ("        max_turn_rate_degps: 45", "        max_turn_rate_degps: -4", "max_turn",
     "must be > 0"),
    ("  criteria: {eps_m: 0.25}", "  criteria: {eps_m: 0.1}", "criteria:",
     "must be at least controller.r0_m"),
    ("controller.gains.k4: [1.0, 8.0]",
     "controller.velocity_feedback: {choices: [relative, bogus, ground, worst_case]}",
     "velocity_feedback", "velocity_feedback = 'bogus'"),
    ("controller.gains.k4: [1.0, 8.0]", "controller.r0_m: [0.1, 0.4]", "r0_m",
     "every parameter at 1 of its range, the base is not a valid scenario"),
])
def test_bad_file_is_a_positioned_problem(tmp_path: Path, old: str, new: str, needle: str,
                                          message: str) -> None:
    assert old in SMALL
    text = SMALL.replace(old, new)
    problems = _problems(text, tmp_path)
    assert any(message in p.message or message in p.field for p in problems), problems
    hit = next(p for p in problems if message in p.message or message in p.field)
    assert hit.line == _line_of(text, needle) and hit.col > 0


def test_adversary_and_parameter_overlap_is_refused(tmp_path: Path) -> None:
    text = SMALL.replace("""      current:""", """      parameters:
        controller.gains.k1: [0.1, 0.3]
      current:""")
    problems = _problems(text, tmp_path)
    assert any("also chosen by the adversary" in p.message for p in problems)


def test_a_must_pass_scenario_invalid_at_a_bound_is_refused(tmp_path: Path) -> None:
    """fig4 judges eps 0.2 m, which r0 = 0.22 m would make invalid (eps >= r0): the range
    is refused at load time, naming that scenario, not met by the kernel at run time."""
    text = SMALL.replace("controller.gains.k4: [1.0, 8.0]", "controller.r0_m: [0.1, 0.22]"
                         ).replace("    adversary:", f"    scenarios: [{PAPER / 'fig4.yaml'}]\n"
                                   "    adversary:")
    problems = _problems(text, tmp_path)
    hit = next(p for p in problems if "fig4.yaml is not a valid scenario" in p.message)
    assert hit.line == _line_of(text, "r0_m") and hit.field == "tune.parameters.controller.r0_m"


def test_missing_scenario_path_points_at_its_item(tmp_path: Path) -> None:
    text = SMALL.replace("  samples: 1", "  samples: 1").replace(
        "    adversary:", "    scenarios: [nowhere/missing.yaml]\n    adversary:")
    problems = _problems(text, tmp_path)
    hit = next(p for p in problems if "missing.yaml" in p.message)
    assert hit.line == _line_of(text, "nowhere/missing.yaml")


def test_cli_bad_file_exit_2_without_traceback(tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    f = _write(tmp_path, SMALL.replace("[0.1, 1.0]", "[0.1, 1.0, 3]"))
    assert main(["tune", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(r"t\.yaml:\d+:\d+", err)
    assert not (tmp_path / "o").exists()
    assert main(["tune", str(_write(tmp_path, SMALL, "ok.yaml")), "--out",
                 str(tmp_path / "o2"), "--rounds", "0"]) == 2


def test_shipped_example_is_valid_and_its_start_gains_fail_its_criteria() -> None:
    """The shipped example's criteria (eps 0.25 m at up to 45 deg/s) are broken by the paper's
    gains: its case for tuning is real (the counterexample file ships beside it)."""
    loaded = tune_from_text(SHIPPED.read_text(), str(SHIPPED))
    assert len(loaded.fixed) == len(list(PAPER.glob("*.yaml")))
    cx = ROOT / "scenarios" / "tune" / "counterexamples" / "fig7-turn45-paper-gains.yaml"
    res = run_scenario(cx, None)
    assert res.verdict.failed == ["eps_m"]
    assert res.scenario.controller.gains.k1 == 0.2  # the paper's gains
    rows = res.scenario.current.variation.schedule.rows
    turns = [abs((b[2] - a[2] + 180) % 360 - 180) for a, b in zip(rows, rows[1:], strict=False)]
    assert max(turns) <= 45.0 + 1e-9


def test_schema_on_disk_is_current() -> None:
    from dpctl.schemas import all_schemas, dumps

    on_disk = (ROOT / "schemas" / "tune.schema.json").read_text()
    assert on_disk == dumps(all_schemas()["tune.schema.json"])
    assert textwrap.dedent(on_disk).startswith("{")


def test_choices_parameter_is_tuned_and_written(tmp_path: Path) -> None:
    """A {choices: [...]} parameter decodes to one of its values everywhere it is written."""
    text = f"""\
tune:
  name: choice
  base: {PAPER / 'fig7.yaml'}
  parameters:
    controller.gains.k1: [0.1, 0.5]
    controller.velocity_feedback: {{choices: [relative, ground, worst_case]}}
  against:
    scenarios: [{PAPER / 'fig8.yaml'}]
  search: {{budget: 5, seed: 2}}
"""
    out = tmp_path / "o"
    main(["tune", str(_write(tmp_path, text)), "--out", str(out), "--workers", "1", "-q"])
    doc = json.loads((out / "tune.json").read_text())
    assert doc["start"]["controller.velocity_feedback"] == "relative"
    chosen = doc["tuned"]["controller.velocity_feedback"]
    assert chosen in ("relative", "ground", "worst_case")
    assert run_scenario(out / "tuned.yaml", None).scenario.controller.velocity_feedback == chosen
    tried = {r["parameters"]["controller.velocity_feedback"] for r in doc["rounds"]}
    assert tried <= {"relative", "ground", "worst_case"}


def test_decode_maps_the_cube_onto_ranges_and_choices() -> None:
    import numpy as np

    from dpctl.tune.models import Choices
    from dpctl.tune.space import decode

    params = {"a": (1.0, 3.0), "b": Choices(choices=["x", "y", "z"])}
    assert decode(params, np.array([0.0, 0.0])) == {"a": 1.0, "b": "x"}
    assert decode(params, np.array([0.5, 0.5])) == {"a": 2.0, "b": "y"}
    assert decode(params, np.array([1.0, 1.0])) == {"a": 3.0, "b": "z"}
    assert decode(params, np.array([2.0, 0.34])) == {"a": 3.0, "b": "y"}  # clipped


def test_rank_counts_every_failing_case_then_the_worst_margin() -> None:
    from dpctl.tune.loop import Score, rank

    def s(*m: float) -> Score:
        return Score({}, list(m), [x < 0 for x in m])

    # one case far below is worse than two just below; any failure ranks below every pass
    assert rank(s(-0.5, 0.3)) > rank(s(-0.1, -0.1, 0.3)) > rank(s(0.0, 0.3)) > rank(s(0.2, 0.3))
    # the worst margin alone would prefer ten failures at -0.01 to one at -0.02
    assert rank(s(*[-0.01] * 10)) > rank(s(-0.02, 0.5))
    assert rank(s(1e-12, 0.3)) == pytest.approx(rank(s(-1e-12, 0.3)), abs=1e-11)  # continuous


def test_dask_backend_gives_the_local_result(tmp_path: Path) -> None:
    """The same tuning through a Dask LocalCluster: the same rounds, cases and gains."""
    import distributed  # noqa: F401  (in the test extra: a missing Dask fails, it does not skip)

    f = _write(tmp_path, SMALL)
    docs = []
    for backend in ("local", "dask"):
        out = tmp_path / backend
        assert main(["tune", str(f), "--out", str(out), "--workers", "1", "--backend", backend,
                     "-q"]) in (0, 1)
        doc = _stable(json.loads((out / "tune.json").read_text()))
        assert doc.pop("backend") == backend
        docs.append(doc)
    assert docs[0] == docs[1]


def test_force_replaces_an_earlier_and_an_interrupted_tune_output(tmp_path: Path) -> None:
    """--force over a finished tune output, and over one interrupted before tune.json: the old
    files go, the new ones are written, a file of the user's stays; without --force, exit 2."""
    text = SMALL.replace("rounds: 2", "rounds: 1")
    file, out = _write(tmp_path, text), tmp_path / "o"
    args = ["tune", str(file), "--out", str(out), "--workers", "1", "-q"]
    assert main(args) in (0, 1)
    first = json.loads((out / "tune.json").read_text())["files"]
    (out / "notes.txt").write_text("mine")
    (out / "case-stale-tuned.yaml").write_text("old: case\n")
    assert main(args) == 2  # an earlier output, no --force
    assert main([*args, "--force"]) in (0, 1)
    assert sorted(p.name for p in out.iterdir()) == sorted([*first, "notes.txt"])
    for p in out.iterdir():  # interrupted: only the definition was written
        if p.name not in ("tune.yaml", "notes.txt"):
            p.unlink()
    (out / "case-stale-start.yaml").write_text("old: case\n")
    assert main([*args, "--force"]) in (0, 1)
    assert sorted(p.name for p in out.iterdir()) == sorted([*first, "notes.txt"])
    assert (out / "notes.txt").read_text() == "mine"


def test_falsify_files_carry_the_search_that_ran(tmp_path: Path) -> None:
    """--budget and --seed reach the written falsify files (a fresh search repeats that one)."""
    import yaml

    out = tmp_path / "o"
    main(["tune", str(_write(tmp_path, SMALL)), "--out", str(out), "--workers", "1", "-q",
          "--budget", "8", "--seed", "11", "--rounds", "1"])
    for which in ("tuned", "start"):
        search = yaml.safe_load((out / f"falsify-{which}.yaml").read_text())["falsify"]["search"]
        assert (search["budget"], search["seed"], search["method"]) == (8, 11, "cmaes")
        assert "seeds" not in search
