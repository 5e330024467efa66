"""Hostile scenario files (the corpus in tests/hostile/): each is refused by `dpctl validate`
and by `dpctl run` with exit 2 and a positioned message, before anything runs or is written.

Every case of issue 10 that is a property of a scenario file is one file of the corpus;
tests/hostile/expected.yaml holds its exit code and fragments of the message it must give.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
import yaml
from hostile.tools import BASE, CORPUS, scenario, write_yaml

from dpctl.cli import main
from dpctl.errors import InputError
from dpctl.scenario.loader import load_scenario, scenario_from_text

EXPECTED = yaml.safe_load((CORPUS / "expected.yaml").read_text())
SECRETS = ("hunter2", "topsecretpassword", "hashhashhash", "saltsalt")


@pytest.fixture
def corpus(tmp_path: Path) -> Path:
    d = tmp_path / "corpus"
    shutil.copytree(CORPUS / "scenarios", d)
    return d


def test_corpus_lists_every_file() -> None:
    files = {p.stem for p in (CORPUS / "scenarios").glob("*.yaml")}
    assert files == set(EXPECTED)


@pytest.mark.parametrize("case", sorted(EXPECTED))
@pytest.mark.parametrize("command", ["validate", "run"])
def test_hostile_file_is_refused_with_its_message(case: str, command: str, corpus: Path,
                                                  tmp_path: Path, capsys) -> None:
    exp = EXPECTED[case]
    out = tmp_path / "out"
    args = [command, str(corpus / f"{case}.yaml")]
    if command == "run":
        args += ["--out", str(out), "--json", str(tmp_path / "r.json")]
    code = main(args)
    err = capsys.readouterr().err
    assert code == exp["exit"], err
    assert "Traceback" not in err and "internal error" not in err
    for fragment in exp["message"]:
        assert fragment in err, f"{fragment!r} not in {err!r}"
    assert f"{corpus / case}.yaml:" in err  # positioned: file:line:col
    for secret in SECRETS:
        assert secret not in err
    assert not out.exists() and not (tmp_path / "r.json").exists()  # nothing run or written


def test_messages_point_at_the_offending_line(corpus: Path) -> None:
    with pytest.raises(InputError) as info:
        load_scenario(corpus / "event_tolerance_1e-20.yaml")
    p = info.value.problems[0]
    line = (corpus / "event_tolerance_1e-20.yaml").read_text().splitlines()[p.line - 1]
    assert "event_tolerance_s" in line and p.col == line.index("1.0e-20") + 1


def test_negative_zero_half_width_runs(tmp_path: Path, capsys) -> None:
    """-0.0 used to reach numpy's uniform(-w, w) and fail there (exit 3)."""
    text = yaml.safe_dump({**BASE, "name": "hw0", "current": {
        "speed_mps": 0.1, "direction_deg": -30,
        "variation": {"kind": "uniform_deviation", "half_width_deg": -0.0}}})
    (tmp_path / "hw0.yaml").write_text(text)
    code = main(["run", str(tmp_path / "hw0.yaml"), "--no-log", "-q"])
    assert code in (0, 1), capsys.readouterr().err
    s = scenario_from_text(text)
    assert math.copysign(1.0, s.current.variation.half_width_deg) == 1.0


def test_headerless_schedule_with_bom_keeps_its_first_row(tmp_path: Path) -> None:
    (tmp_path / "s.csv").write_bytes("\ufeff0,0.1,10\n1,0.2,20\n".encode())
    d = {**BASE, "current": {"speed_mps": 0.1, "direction_deg": 0, "variation": {
        "kind": "schedule", "schedule": {"file": "s.csv"}}}}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    rows = load_scenario(tmp_path / "s.yaml").current.variation.schedule.rows
    assert rows == [(0.0, 0.1, 10.0), (1.0, 0.2, 20.0)]


def test_limits_are_user_overridable() -> None:
    """A user who means it raises the limit: the same scenario is then valid."""
    d = {**BASE, "simulation": {"duration_s": 1e5, "dt_s": 0.001, "log_rate_hz": 100}}
    with pytest.raises(InputError):
        scenario_from_text(yaml.safe_dump(d))
    d["simulation"]["max_log_mb"] = 2000
    assert scenario_from_text(yaml.safe_dump(d)).simulation.max_log_mb == 2000


def test_alias_bomb_is_refused_quickly() -> None:
    import time

    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True)) + "name: x\n"
    t0 = time.perf_counter()
    with pytest.raises(InputError) as info:
        scenario_from_text(bomb)
    assert time.perf_counter() - t0 < 5
    assert "nodes" in str(info.value)


def test_capped_sigma3_count_says_so() -> None:
    from dpctl.verdict import guarantee_notes

    s = scenario_from_text(yaml.safe_dump(BASE))
    notes = guarantee_notes(s, {"sigma3_intervals": 100_000, "sigma3_intervals_total": 228_870})
    assert any("first 100000 of 228870 sigma=3 intervals" in n for n in notes)
    assert not any("capped" in n for n in guarantee_notes(
        s, {"sigma3_intervals": 5, "sigma3_intervals_total": 5}))


SECRET = "tok_9f8e7d6c5b4a"


@pytest.mark.parametrize(("csv_text", "where"), [
    (f"t_s,speed_mps,direction_deg\n{SECRET},0.1,10\n",
     ":2:1: column 1 (t_s) is not a finite number"),
    (f"0,0.1,10\n1,{SECRET},20\n", ":2:2: column 2 (speed_mps) is not a finite number >= 0"),
    (f"0,0.1,10\n1,0.1,{SECRET}\n", ":2:3: column 3 (direction_deg)"),
    (f"t_s,speed_mps,direction_deg\n0,0.1,10\n{SECRET}\n", ":3: expected 3 columns"),
    (f"0,0.1,10\n{SECRET},x,y,z\n", ":2: expected 3 columns"),
    ("0,0.1,10\n1,-0.5,20\n", ":2:2: column 2 (speed_mps) is not a finite number >= 0"),
])
def test_schedule_csv_errors_say_line_and_column_not_content(tmp_path: Path, capsys,
                                                             csv_text: str, where: str) -> None:
    (tmp_path / "s.csv").write_text(csv_text)
    data = scenario(**{"current.variation": {"kind": "schedule",
                                             "schedule": {"file": "s.csv"}}})
    f = write_yaml(tmp_path / "s.yaml", data)
    code = main(["validate", str(f)])
    err = capsys.readouterr().err
    assert code == 2 and f"s.csv{where}" in err, err
    assert SECRET not in err and "tok_" not in err and "Traceback" not in err


@pytest.mark.parametrize("content", [
    f"root:$6${SECRET}$hash:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n",  # /etc/shadow
    f'{{"api_token": "{SECRET}", "user": "me"}}\n',  # a JSON configuration
    f"{SECRET}: 1\nother: 2\n",  # a YAML mapping of another program
    f"[{SECRET}]\nkey = value\n",  # an INI file
])
def test_a_file_that_is_not_a_scenario_is_not_echoed(tmp_path: Path, capsys,
                                                     content: str) -> None:
    f = tmp_path / "x.yaml"
    f.write_text(content)
    for cmd in (["validate", str(f)], ["run", str(f), "--no-log"]):
        code = main(cmd)
        err = capsys.readouterr().err
        assert code == 2 and "Traceback" not in err, err
        assert SECRET not in err and SECRET[:8] not in err and "root:" not in err, err


@pytest.mark.parametrize("kind", ["falsify/fig7-adversarial-current.yaml",
                                  "envelope/fig7-unknown-current.yaml", "sweeps/ci-small.yaml"])
def test_a_base_path_with_a_nul_character_is_a_positioned_error(
        tmp_path: Path, kind: str, capsys: pytest.CaptureFixture) -> None:
    """The falsify/envelope fuzz campaign found `base: "\\x00"` exiting 3 (os.open raises
    ValueError for it): every file kind with a base says where and why, exit 2."""
    root = Path(__file__).resolve().parents[1] / "scenarios"
    (tmp_path / "paper").mkdir()
    for f in (root / "paper").glob("*.yaml"):
        shutil.copy2(f, tmp_path / "paper" / f.name)
    data = yaml.safe_load((root / kind).read_text())
    data[next(iter(data))]["base"] = "fig\x007.yaml"
    (tmp_path / "cases").mkdir()
    target = tmp_path / "cases" / "case.yaml"
    target.write_text(yaml.safe_dump(data))
    assert main(["validate", str(target)]) == 2
    err = capsys.readouterr().err
    assert "base: not a valid path: it holds a NUL character" in err and "\x00" not in err
