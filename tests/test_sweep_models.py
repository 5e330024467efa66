"""Sweep files: validation with positions, expansion order, reproducibility, schema, discovery."""

from __future__ import annotations

from pathlib import Path

import jsonschema
import pytest
import yaml

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.sweep.expand import range_values
from dpctl.sweep.load import load_sweep, sweep_from_text
from dpctl.sweep.models import Range, sweep_schema

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"

BASE = """\
    base:
      current: {speed_mps: 0.1, direction_deg: 160}
      controller: {knows_current: true, vmax_mps: 0.1, r0_m: 0.15}
      initial: {x: -1.0, y: -0.5}
      simulation: {duration_s: 5}
"""


def sweep_text(vary: str, combine: str = "grid", extra: str = "") -> str:
    return f"sweep:\n  name: t\n  combine: {combine}\n{extra}{BASE.replace('    ', '  ', 1)}" \
        f"  vary:\n{vary}"


def problems(text: str, tmp_path: Path | None = None) -> list[str]:
    with pytest.raises(InputError) as exc:
        if tmp_path is None:
            sweep_from_text(text, "s.yaml")
        else:
            p = tmp_path / "s.yaml"
            p.write_text(text)
            load_sweep(p)
    return [str(p) for p in exc.value.problems]


def test_shipped_sweeps_load_with_the_promised_sizes() -> None:
    paper = load_sweep(SWEEPS / "paper-robustness.yaml")
    assert len(paper.rows) == 36 * 3 * 2 * 5 == 1080
    assert paper.axes == ["current.direction_deg", "current.speed_mps",
                          "controller.knows_current", "initial"]
    assert {r.scenario.simulation.duration_s for r in paper.rows} == {40.0}
    assert len({r.scenario_id for r in paper.rows}) == 1080
    small = load_sweep(SWEEPS / "ci-small.yaml")
    assert 20 <= len(small.rows) <= 50


def test_grid_order_first_axis_slowest_and_values_applied() -> None:
    s = sweep_from_text(sweep_text(
        "    current.direction_deg: {values: [0, 90]}\n"
        "    controller.gains.k1: {values: [0.1, 0.2, 0.3]}\n"
        "    initial: {values: [{x: 2.0}]}\n"))
    got = [(r.values["current.direction_deg"], r.values["controller.gains.k1"]) for r in s.rows]
    assert got == [(0, 0.1), (0, 0.2), (0, 0.3), (90, 0.1), (90, 0.2), (90, 0.3)]
    r = s.rows[4]
    assert r.name == "t-0004"
    assert r.scenario.current.direction_deg == 90.0 and r.scenario.controller.gains.k1 == 0.2
    # a mapping value is merged into the base's mapping: y stays
    assert r.scenario.initial.x == 2.0 and r.scenario.initial.y == -0.5
    assert r.scenario.controller.gains.k2 == 4.0  # untouched defaults stay defaults


def test_range_includes_stop_on_the_grid_and_rounds() -> None:
    assert range_values(Range(start=0, stop=350, step=10)) == list(range(0, 351, 10))
    assert range_values(Range(start=0, stop=355, step=10))[-1] == 350
    assert range_values(Range(start=0.0, stop=0.3, step=0.1)) == [0.0, 0.1, 0.2, 0.3]
    assert range_values(Range(start=1, stop=0, step=-0.5)) == [1.0, 0.5, 0.0]


def test_zip_and_random_are_reproducible_from_seed_and_index() -> None:
    z = sweep_from_text(sweep_text("    initial.x: {values: [1, 2, 3]}\n"
                                   "    initial.y: {values: [4, 5, 6]}\n", "zip"))
    assert [(r.scenario.initial.x, r.scenario.initial.y) for r in z.rows] == [
        (1, 4), (2, 5), (3, 6)]
    vary = ("    current.direction_deg: {distribution: {uniform: [0, 360]}}\n"
            "    controller.gains.k1: {distribution: {normal: [0.2, 0.01]}}\n"
            "    controller.knows_current: {distribution: {choice: [true, false]}}\n"
            "    initial.x: {values: [-1, 1]}\n")
    a = sweep_from_text(sweep_text(vary, "random", "  samples: 20\n  seed: 7\n"))
    b = sweep_from_text(sweep_text(vary, "random", "  samples: 5\n  seed: 7\n"))
    c = sweep_from_text(sweep_text(vary, "random", "  samples: 5\n  seed: 8\n"))
    assert [r.values for r in a.rows[:5]] == [r.values for r in b.rows]
    assert [r.scenario_id for r in a.rows[:5]] == [r.scenario_id for r in b.rows]
    assert [r.values for r in c.rows] != [r.values for r in b.rows]
    assert all(0 <= r.values["current.direction_deg"] < 360 for r in a.rows)
    assert {r.values["controller.knows_current"] for r in a.rows} == {True, False}
    assert a.fingerprint != b.fingerprint


def test_scenario_id_ignores_the_name_and_fingerprint_tracks_content() -> None:
    s1 = sweep_from_text(sweep_text("    initial.x: {values: [1, 1, 2]}\n"))
    assert s1.rows[0].scenario_id == s1.rows[1].scenario_id != s1.rows[2].scenario_id
    s2 = sweep_from_text(sweep_text("    initial.x: {values: [1, 1, 2.5]}\n"))
    assert s1.fingerprint != s2.fingerprint
    assert s1.find("2") is s1.rows[2] and s1.find("t-0002") is s1.rows[2]
    assert s1.find(s1.rows[2].scenario_id) is s1.rows[2]


def test_rows_share_nothing_with_the_base_and_carry_its_canonical_json() -> None:
    """A row's id is the SHA-256 of its scenario's sorted compact JSON without name and
    description, and its JSON is the whole of it; making rows never changes the base."""
    import copy
    import hashlib
    import json

    from dpctl.sweep.expand import build_row, row_base

    s = sweep_from_text(sweep_text(
        "    initial: {values: [{x: 2.0}, {y: 1.5}]}\n"
        "    controller.gains.k1: {values: [0.1, 0.2]}\n"))
    base = row_base(s)
    before = copy.deepcopy(base)
    rows = [build_row(base, s.name, s.space.n, i, s.space.values(i)) for i in range(s.space.n)]
    assert base == before
    assert [(r.scenario.initial.x, r.scenario.initial.y) for r in rows] == [
        (2.0, -0.5), (2.0, -0.5), (-1.0, 1.5), (-1.0, 1.5)]
    for r in rows:
        full = r.scenario.model_dump(mode="json")
        assert json.loads(r.scenario_json) == full
        assert r.scenario_json == json.dumps(full, sort_keys=True, separators=(",", ":"))
        simulated = {k: v for k, v in full.items() if k not in ("name", "description")}
        canonical = json.dumps(simulated, sort_keys=True, separators=(",", ":"))
        assert r.scenario_id == hashlib.sha256(canonical.encode()).hexdigest()[:16]
    assert rows[1].scenario.description == (
        'row 1 of sweep t: initial={"x":2.0}, controller.gains.k1=0.2')


def test_unknown_keys_and_paths_are_positioned_with_did_you_mean() -> None:
    text = sweep_text("    current.directon_deg: {values: [0]}\n"
                      "    controller.gains.k1: {valuez: [1]}\n")
    got = problems(text)
    assert any("s.yaml:" in p and "current.directon_deg" in p
               and "did you mean 'current.direction_deg'" in p for p in got), got
    assert any("valuez" in p and "unknown key" in p for p in got), got
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "directon" in ln)
    assert any(p.startswith(f"s.yaml:{line}:") for p in got), got

    got = problems("sweep:\n  name: t\n  bogus: 1\n  base: x.yaml\n  vary: {}\n")
    assert any("s.yaml:3:3" in p and "bogus" in p for p in got), got
    assert problems(sweep_text("    name: {values: [a]}\n"))[0].endswith(
        "'name' cannot be varied: each row is named <sweep name>-<index>")
    assert "is a value, not a mapping" in problems(sweep_text(
        "    initial.x.y: {values: [1]}\n"))[0]


def test_invalid_rows_are_load_time_errors_on_the_value() -> None:
    text = sweep_text("    current.direction_deg: {values: [0, 90]}\n"
                      "    controller.gains.k1: {values: [0.2, -1, 0.3]}\n")
    got = problems(text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "gains.k1" in ln)
    assert len(got) == 1, got
    assert got[0].startswith(f"s.yaml:{line}:")
    assert "row 1 (" in got[0] and "and 1 more rows" in got[0] and "must be > 0" in got[0]
    got = problems(sweep_text("    current.direction_deg: {values: [0, north]}\n"))
    assert "valid number" in got[0] and "row 1" in got[0]


def test_combine_rules() -> None:
    assert "needs combine: random" in problems(sweep_text(
        "    initial.x: {distribution: {uniform: [0, 1]}}\n"))[0]
    assert "equal length" in problems(sweep_text(
        "    initial.x: {values: [1, 2]}\n    initial.y: {values: [1]}\n", "zip"))[0]
    assert "samples: N and seed: S" in problems(sweep_text(
        "    initial.x: {values: [1, 2]}\n", "random"))[0]
    assert "lo < hi" in problems(sweep_text(
        "    initial.x: {distribution: {uniform: [1, 0]}}\n", "random",
        "  samples: 3\n  seed: 1\n"))[0]
    assert "exactly one" in problems(sweep_text(
        "    initial.x: {values: [1], range: {start: 0, stop: 1, step: 1}}\n"))[0]


def test_base_file_relative_to_the_sweep_and_its_errors(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text((ROOT / "scenarios/paper/fig7.yaml").read_text())
    p = tmp_path / "s.yaml"
    p.write_text("sweep:\n  name: t\n  base: base.yaml\n  vary:\n"
                 "    current.direction_deg: {values: [1, 2]}\n")
    assert len(load_sweep(p).rows) == 2
    p.write_text("sweep:\n  name: t\n  base: nope.yaml\n  vary:\n"
                 "    current.direction_deg: {values: [1, 2]}\n")
    with pytest.raises(InputError) as exc:
        load_sweep(p)
    assert "s.yaml:3:9" in str(exc.value) and "does not exist" in str(exc.value)
    (tmp_path / "bad.yaml").write_text("name: b\ncontroller: {knows_current: 3}\n")
    p.write_text("sweep:\n  name: t\n  base: bad.yaml\n  vary:\n    initial.x: {values: [1]}\n")
    with pytest.raises(InputError) as exc:
        load_sweep(p)
    assert "bad.yaml:2:" in str(exc.value)


def test_inline_base_errors_are_positioned_in_the_sweep_file() -> None:
    text = "sweep:\n  name: t\n  base:\n    controller: {knows_current: false}\n" \
           "    initial: {x: 1, y: 1}\n    simulation: {duration_s: 5}\n" \
           "  vary:\n    initial.x: {values: [1]}\n"
    got = problems(text)
    assert any(p.startswith("s.yaml:4:") and "vmax_mps" in p for p in got), got


def test_shipped_sweeps_validate_against_the_json_schema() -> None:
    schema = sweep_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    for p in sorted(SWEEPS.glob("*.yaml")):
        assert not list(v.iter_errors(yaml.safe_load(p.read_text()))), p
    inline = yaml.safe_load(sweep_text("    initial.x: {values: [1]}\n"))
    assert not list(v.iter_errors(inline))
    inline["sweep"]["vary"]["initial.x"]["bogus"] = 1
    assert list(v.iter_errors(inline))


def test_validate_and_run_on_folders_handle_both_kinds(tmp_path: Path, capsys) -> None:
    assert main(["validate", str(ROOT / "scenarios")]) == 0
    assert "file(s) valid" in capsys.readouterr().out
    bad = tmp_path / "bad-sweep.yaml"
    bad.write_text(sweep_text("    initial.q: {values: [1]}\n"))
    assert main(["validate", str(tmp_path)]) == 2
    assert "initial.q" in capsys.readouterr().err
    # dpctl run on a folder skips sweep files, and refuses one named explicitly
    assert main(["run", str(SWEEPS / "ci-small.yaml"), "--no-log"]) == 2
    assert "dpctl sweep" in capsys.readouterr().err
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "a-sweep.yaml").write_text(sweep_text("    initial.x: {values: [1]}\n"))
    (mixed / "b-scenario.yaml").write_text(
        "name: b\ncontroller: {knows_current: false, vmax_mps: 0.1}\n"
        "initial: {x: 0.1, y: 0.0}\nsimulation: {duration_s: 1}\n")
    assert main(["run", str(mixed), "--no-log", "--quiet"]) in (0, 1)
    got = capsys.readouterr().out
    assert "/1 scenarios passed" in got and "a-sweep" not in got  # the sweep was skipped
    assert main(["validate", str(mixed)]) == 0


def test_emit_scenario_prints_a_replayable_scenario_file(tmp_path: Path, capsys) -> None:
    p = tmp_path / "s.yaml"
    p.write_text(sweep_text("    initial.x: {values: [1, 2]}\n"))
    assert main(["sweep", str(p), "--emit-scenario", "1"]) == 0
    text = capsys.readouterr().out
    assert "# Row 1 of sweep t" in text
    f = tmp_path / "row.yaml"
    f.write_text(text)
    assert main(["validate", str(f)]) == 0
    assert main(["sweep", str(p), "--emit-scenario", "nope"]) == 2
