"""Regression gating against a baseline: `dpctl run --baseline` and `dpctl compare`.

The must-show: fig7 with k1 halved, against the shipped fig7, regresses (its entry-time
margin falls by about 47 percentage points of its limit) and exits 1; an unchanged rerun
passes. The changes are checked against the margins of the two JSON files themselves.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from dpctl import compare
from dpctl.cli import main
from dpctl.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
FIG7 = (ROOT / "scenarios" / "paper" / "fig7.yaml").read_text()


def _margins(doc: dict) -> dict[str, float]:
    (entry,) = doc["results"]
    return {c["name"]: c["margin_normalised"] for c in entry["criteria"]}


@pytest.fixture(scope="module")
def gated(tmp_path_factory) -> dict:
    """The shipped fig7 as the baseline, an unchanged rerun, and k1 halved, each against it."""
    tmp = tmp_path_factory.mktemp("gate")
    scen = tmp / "scenarios"
    scen.mkdir()
    f = scen / "fig7.yaml"
    f.write_text(FIG7)
    base, same, worse = tmp / "base.json", tmp / "same.json", tmp / "worse.json"
    summary = tmp / "summary.md"
    mp = pytest.MonkeyPatch()
    mp.chdir(tmp)
    mp.setenv("GITHUB_STEP_SUMMARY", str(summary))
    rel = Path("scenarios")
    try:
        codes = [main(["run", str(rel), "--no-log", "--json", "base.json", "-q"])]
        codes.append(main(["run", str(rel), "--no-log", "--json", "same.json", "--baseline",
                           "base.json", "-q"]))
        assert "k1: 0.2," in FIG7
        f.write_text(FIG7.replace("k1: 0.2,", "k1: 0.1,"))
        codes.append(main(["run", str(rel), "--no-log", "--json", "worse.json", "--junit",
                           "worse.xml", "--baseline", "base.json", "-q"]))
        compare_codes = [main(["compare", "base.json", "same.json"]),
                         main(["compare", "base.json", "worse.json"]),
                         main(["compare", "base.json", "worse.json", "--tolerance", "0.5"])]
    finally:
        mp.undo()
    return {"codes": codes, "compare": compare_codes, "base": json.loads(base.read_text()),
            "same": json.loads(same.read_text()), "worse": json.loads(worse.read_text()),
            "xml": ET.parse(tmp / "worse.xml").getroot(), "summary": summary.read_text()}


def test_halved_gain_regresses_and_unchanged_rerun_passes(gated: dict) -> None:
    assert gated["codes"] == [0, 0, 1]  # the halved gain still passes every criterion...
    assert gated["worse"]["passed"] is True  # ...and fails on the baseline alone
    assert gated["compare"] == [0, 1, 0]  # 47 pp falls within a tolerance of 50 pp
    assert gated["same"]["baseline"]["regressed"] is False
    assert all(c["status"] == "same" and c["change"] == 0.0
               for c in gated["same"]["baseline"]["scenarios"][0]["criteria"])


def test_the_changes_are_the_differences_of_the_two_files_margins(gated: dict) -> None:
    old, new = _margins(gated["base"]), _margins(gated["worse"])
    (s,) = gated["worse"]["baseline"]["scenarios"]
    assert s["status"] == "compared" and s["regressed"] is True
    by = {c["name"]: c for c in s["criteria"]}
    assert set(by) == set(old)
    for name, c in by.items():
        assert c["change"] == pytest.approx(new[name] - old[name], abs=1e-15)
        assert (c["status"] == "REGRESSED") == (old[name] - new[name] > 0.05)
    assert old["enter_within_s"] - new["enter_within_s"] > 0.4  # entry 9.9 s -> 19.2 s of 20
    assert by["enter_within_s"]["status"] == "REGRESSED"
    assert by["min_dwell_s"]["status"] == "better"
    assert any("enter_within_s margin fell" in r for r in s["regressions"])


def test_junit_and_the_step_summary_carry_the_comparison(gated: dict) -> None:
    (suite,) = gated["xml"].findall("testsuite")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["baseline_regressed"] == "true"
    old, new = _margins(gated["base"]), _margins(gated["worse"])
    assert float(props["margin_change_enter_within_s"]) == pytest.approx(
        new["enter_within_s"] - old["enter_within_s"], rel=1e-5)
    case = [c for c in suite.iter("testcase") if c.get("name") == "baseline"]
    assert len(case) == 1 and case[0].find("failure").get("type") == "BaselineRegression"
    assert suite.get("failures") == "1" and suite.get("tests") == str(len(old) + 1)
    md = gated["summary"]
    assert "### dpctl: against the baseline `base.json`" in md
    assert "| `enter_within_s` | +50.7 % | +3.89 % | -46.8 pp | ❌ regressed |" in md


def _doc(*entries: tuple[str, str, bool, dict[str, float]]) -> dict:
    return {"results": [
        {"scenario": n, "file": f, "passed": p, "metrics": {},
         "criteria": [{"name": k, "passed": v > 0, "margin_normalised": v}
                      for k, v in crit.items()]} for n, f, p, crit in entries]}


def test_pass_to_fail_regresses_whatever_the_tolerance() -> None:
    c = compare.compare(_doc(("a", "a.yaml", True, {"eps_m": 0.001})),
                        _doc(("a", "a.yaml", False, {"eps_m": -0.001})), tolerance=10.0)
    assert c.regressed
    assert c.scenarios[0].regressions == ["passed in the baseline, fails now"]
    fine = compare.compare(_doc(("a", "a.yaml", True, {"eps_m": 0.3})),
                           _doc(("a", "a.yaml", True, {"eps_m": 0.26})), tolerance=0.05)
    assert not fine.regressed and fine.scenarios[0].criteria[0].status == "worse"
    edge = compare.compare(_doc(("a", "a.yaml", True, {"eps_m": 0.3})),
                           _doc(("a", "a.yaml", True, {"eps_m": 0.24})), tolerance=0.05)
    assert edge.regressed


def test_new_missing_and_moved_scenarios_are_reported() -> None:
    old = _doc(("a", "a.yaml", True, {"eps_m": 0.3}), ("gone", "g.yaml", True, {"eps_m": 1}),
               ("moved", "old/m.yaml", True, {"eps_m": 0.5}))
    new = _doc(("a", "a.yaml", True, {"eps_m": 0.3}), ("fresh", "f.yaml", True, {"eps_m": 1}),
               ("moved", "new/m.yaml", True, {"eps_m": 0.5}))
    c = compare.compare(old, new, 0.05, "old.json")
    status = {s.scenario: s.status for s in c.scenarios}
    assert status == {"a": "compared", "moved": "compared", "fresh": "new", "gone": "missing"}
    text = "\n".join(compare.lines(c))
    assert "missing  gone (g.yaml): in the baseline, not in this run" in text
    assert "new      fresh (f.yaml): not in the baseline" in text
    assert text.splitlines()[-1].startswith("PASS against the baseline old.json: no "
                                            "regression in 2 scenario(s)")
    assert "1 new, 1 missing" in text


def test_bad_results_files_are_positioned_input_errors(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps(_doc(("a", "a.yaml", True, {"eps_m": 0.3}))))
    broken = tmp_path / "broken.json"
    broken.write_text('{\n  "results": [\n    {"scenario": "a",}\n  ]\n}\n')
    assert main(["compare", str(broken), str(good)]) == 2
    col = broken.read_text().splitlines()[2].index("}") + 1  # after the trailing comma
    assert f"error: {broken}:3:{col}: not valid JSON: Expecting property name" in \
        capsys.readouterr().err
    wrong = tmp_path / "wrong.json"
    wrong.write_text('{\n  "results": [\n    {"scenario": "a", "passed": "yes",\n'
                     '     "criteria": []}\n  ]\n}\n')
    assert main(["compare", str(good), str(wrong)]) == 2
    col = wrong.read_text().splitlines()[2].index('"yes"') + 1  # the value's column
    assert f"error: {wrong}:3:{col}: results[0].passed: must be true or false" in \
        capsys.readouterr().err
    assert main(["compare", str(good), str(tmp_path / "none.json"), "--tolerance", "x"]) == 2
    err = capsys.readouterr().err
    assert "none.json" in err and "--tolerance expects a normalised margin" in err
    with pytest.raises(InputError):
        compare.load_results(tmp_path)


def test_a_bad_baseline_stops_the_run_before_it_simulates(tmp_path: Path, capsys) -> None:
    (tmp_path / "fig7.yaml").write_text(FIG7)
    bad = tmp_path / "old.json"
    bad.write_text("[]")
    logs = tmp_path / "logs"
    assert main(["run", str(tmp_path / "fig7.yaml"), "--out", str(logs), "--baseline",
                 str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:1:1: not a `dpctl run --json` document" in err
    assert not logs.exists()
    assert main(["run", str(tmp_path / "fig7.yaml"), "--no-log", "--baseline", str(bad),
                 "--json", str(bad)]) == 2
    assert "is the input file" in capsys.readouterr().err
    assert bad.read_text() == "[]"


def test_non_finite_margins_compare_without_error(tmp_path: Path) -> None:
    """`dpctl run --json` writes Infinity/NaN for margins without a finite value; a fall to
    -inf is a regression, equal infinities are no change, NaN is not comparable."""
    inf = float("inf")
    old = _doc(("a", "a.yaml", True, {"x": inf, "y": 0.5, "z": float("nan"), "w": inf}))
    new = _doc(("a", "a.yaml", True, {"x": inf, "y": -inf, "z": 0.2, "w": 0.3}))
    for doc, name in ((old, "old.json"), (new, "new.json")):
        (tmp_path / name).write_text(json.dumps(doc))  # Infinity, NaN as Python writes them
    c = compare.compare(compare.load_results(tmp_path / "old.json"),
                        compare.load_results(tmp_path / "new.json"), 0.05)
    by = {k.name: k for k in c.scenarios[0].criteria}
    assert by["x"].status == "same" and by["x"].change == 0.0
    assert by["y"].status == "REGRESSED" and by["y"].change == -inf
    assert by["z"].change is None and by["z"].status == "changed"
    assert by["w"].status == "REGRESSED"  # from unlimited headroom to 30 %
    assert "-inf pp" in "\n".join(compare.lines(c))
