"""`dpctl run --junit`: the XML GitLab (artifacts:reports:junit) and Jenkins (junit step) read.

Every document is validated against Jenkins' xunit-plugin `junit-10.xsd` (two stored versions
under tests/junit/, see its README) with xmlschema; beyond the schema, the structure both
consumers rely on is checked after parsing the file back:
- Jenkins: <testsuites> holding <testsuite> elements with name, tests, failures, errors, time,
  timestamp, hostname, id, package, file; children in the order <properties>, <testcase>*,
  <system-out>, <system-err>; each <testcase> with name, classname, time; a <failure>/<error>
  with message and type, <skipped> with a message.
- GitLab: testsuite > testcase with name, classname, time; the status follows from a
  <failure>, <error> or <skipped> child; failure text shown from the element's text.
- The file is named once per suite (its `file` attribute), times are real and add up.
"""

from __future__ import annotations

import datetime as dt
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from dpctl.ci import criterion_position, junit_input_errors
from dpctl.cli import main
from dpctl.errors import Problem

ROOT = Path(__file__).resolve().parents[1]
FIG4 = (ROOT / "scenarios" / "paper" / "fig4.yaml").read_text()
SUITE_ATTRS = {"name", "tests", "failures", "errors", "skipped", "time", "timestamp",
               "hostname", "id", "package"}
XSDS = sorted((ROOT / "tests" / "junit").glob("junit-10*.xsd"))


def assert_valid_junit(xml: str | Path) -> None:
    """Validate against every stored junit-10.xsd (xmlschema names the offending element)."""
    xmlschema = pytest.importorskip("xmlschema")
    assert len(XSDS) == 2
    for xsd in XSDS:
        xmlschema.XMLSchema(xsd).validate(str(xml))


def _line_of(text: str, key: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(key))


@pytest.fixture(scope="module")
def junit_run(tmp_path_factory) -> dict:
    """One run of three files: one passes, one fails eps_m, one has no criteria section."""
    d = tmp_path_factory.mktemp("junit")
    failing = FIG4.replace("name: fig4", "name: tight").replace("eps_m: 0.2", "eps_m: 0.16")
    defaults = FIG4.replace("name: fig4", "name: defaults").split("criteria:")[0]
    files = {"a_pass.yaml": FIG4, "b_fail.yaml": failing, "c_defaults.yaml": defaults}
    for name, text in files.items():
        (d / name).write_text(text)
    xml_path = d / "out" / "results.xml"
    code = main(["run", str(d), "--junit", str(xml_path), "--no-log", "--quiet"])
    return {"dir": d, "code": code, "xml": xml_path, "files": files,
            "root": ET.parse(xml_path).getroot()}


def _check_jenkins_gitlab_structure(root: ET.Element) -> None:
    assert root.tag == "testsuites"
    assert "skipped" not in root.attrib
    suites = root.findall("testsuite")
    assert suites
    for s in suites:
        assert set(s.attrib) >= SUITE_ATTRS, set(s.attrib)
        dt.datetime.fromisoformat(s.get("timestamp"))
        assert float(s.get("time")) >= 0
        tags = [c.tag for c in s]
        assert tags[0] == "properties" and tags[-2:] == ["system-out", "system-err"]
        assert set(tags[1:-2]) == {"testcase"}
        cases = s.findall("testcase")
        assert int(s.get("tests")) == len(cases)
        for attr, child in (("failures", "failure"), ("errors", "error"),
                            ("skipped", "skipped")):
            assert int(s.get(attr)) == sum(c.find(child) is not None for c in cases)
        for c in cases:
            assert set(c.attrib) == {"name", "classname", "time"}
            assert c.get("name") and c.get("classname") and float(c.get("time")) >= 0
            outcomes = [x for x in c if x.tag in ("failure", "error", "skipped")]
            assert len(outcomes) <= 1
            for x in outcomes:
                assert x.get("message")
                if x.tag != "skipped":
                    assert x.get("type") and x.text
    for attr in ("tests", "failures", "errors"):
        assert int(root.get(attr)) == sum(int(s.get(attr)) for s in suites)


def test_exit_code_and_one_suite_per_file(junit_run: dict) -> None:
    assert junit_run["code"] == 1
    root = junit_run["root"]
    _check_jenkins_gitlab_structure(root)
    assert_valid_junit(junit_run["xml"])
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == ["fig4", "tight", "defaults"]
    assert [Path(s.get("file")).name for s in suites] == list(junit_run["files"])
    assert int(root.get("failures")) == 1 and int(root.get("errors")) == 0


def test_one_testcase_per_criterion(junit_run: dict) -> None:
    suites = {s.get("name"): s for s in junit_run["root"].findall("testsuite")}
    names = [c.get("name") for c in suites["fig4"].findall("testcase")]
    assert names == ["finite", "enter_within_s", "eps_m", "heading_tol_deg", "min_dwell_s"]
    # no criteria section: the defaults (finite, entry by the duration, eps = 2 r0, dwell)
    names = [c.get("name") for c in suites["defaults"].findall("testcase")]
    assert names == ["finite", "enter_within_s", "eps_m", "min_dwell_s"]
    classnames = {c.get("classname") for c in suites["fig4"].findall("testcase")}
    assert len(classnames) == 1 and classnames.pop().endswith("a_pass")


def test_failure_shows_measured_value_vs_limit_at_the_criterion_line(junit_run: dict) -> None:
    suite = next(s for s in junit_run["root"].findall("testsuite") if s.get("name") == "tight")
    assert (suite.get("tests"), suite.get("failures")) == ("5", "1")
    failed = [c for c in suite.findall("testcase") if c.find("failure") is not None]
    assert [c.get("name") for c in failed] == ["eps_m"]
    f = failed[0].find("failure")
    assert f.get("type") == "CriterionFailed"
    m = re.fullmatch(r"eps_m: measured ([0-9.]+) m, limit <= 0\.16 m", f.get("message"))
    assert m and float(m.group(1)) > 0.16
    assert "measured: " in f.text and "limit: 0.16" in f.text
    text = junit_run["files"]["b_fail.yaml"]
    at = f.text.strip().splitlines()[-1]
    assert at.startswith("at: ") and at.endswith(f"b_fail.yaml:{_line_of(text, 'eps_m:')}")


def test_passing_cases_have_no_outcome_element_and_keep_the_summary(junit_run: dict) -> None:
    suite = next(s for s in junit_run["root"].findall("testsuite") if s.get("name") == "fig4")
    assert all(len(list(c)) == 0 for c in suite.findall("testcase"))
    assert "PASS fig4" in suite.find("system-out").text
    props = {p.get("name"): p.get("value") for p in suite.find("properties")}
    assert props["passed"] == "true" and "file" not in props  # named once: the attribute
    assert suite.get("file").endswith("a_pass.yaml")
    named = [v for e in suite.iter() for v in e.attrib.values() if "a_pass.yaml" in v]
    assert named == [suite.get("file")]  # classname is the dotted module-like name


def test_times_are_the_wall_time_of_each_scenario(junit_run: dict) -> None:
    root = junit_run["root"]
    for s in root.findall("testsuite"):
        cases = [float(c.get("time")) for c in s.findall("testcase")]
        assert float(s.get("time")) > 0.001, "a 40 s simulation takes measurable time"
        assert sum(cases) == pytest.approx(float(s.get("time")), abs=0.002 * len(cases))
        assert max(cases) - min(cases) <= 0.001  # an equal share per criterion
    total = sum(float(s.get("time")) for s in root.findall("testsuite"))
    assert float(root.get("time")) == pytest.approx(total, abs=0.002)


def test_default_criteria_point_at_the_criteria_key_or_line_1(junit_run: dict) -> None:
    from dpctl.scenario.loader import load_scenario

    d = junit_run["dir"]
    text = junit_run["files"]["a_pass.yaml"]
    s = load_scenario(d / "a_pass.yaml")
    assert criterion_position(s, "finite")[0] == _line_of(text, "criteria:")  # the key
    assert criterion_position(s, "heading_tol_deg")[0] == _line_of(text, "heading_tol_deg:")
    s = load_scenario(d / "c_defaults.yaml")
    assert {criterion_position(s, c)[0] for c in ("finite", "eps_m")} == {1}


def test_invalid_input_gives_error_testcases_and_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(FIG4.replace("k3: 2", "k3: 0.5").replace("dt_s: 0.001", "dt_s: 0.001\n"
                                                             "  dt: 1"))
    xml_path = tmp_path / "r.xml"
    assert main(["run", str(bad), "--junit", str(xml_path), "--no-log"]) == 2
    root = ET.parse(xml_path).getroot()
    _check_jenkins_gitlab_structure(root)
    assert_valid_junit(xml_path)
    (suite,) = root.findall("testsuite")
    errors = [c.find("error") for c in suite.findall("testcase")]
    assert len(errors) == 2 and int(root.get("errors")) == 2
    assert all(e.get("type") == "InvalidInput" for e in errors)
    assert "must be > 1" in errors[0].get("message")
    assert "unknown key 'dt'" in errors[1].get("message")


def test_text_is_escaped_and_control_characters_dropped() -> None:
    p = Problem("we<ird>&.yaml", 3, 4, "a.b", 'bad "value" <x> & \x07bell\x00')
    xml = junit_input_errors([p])
    root = ET.fromstring(xml.encode())
    e = root.find("testsuite/testcase/error")
    assert e.get("message") == 'bad "value" <x> & bell'
    assert root.find("testsuite").get("file").endswith("we<ird>&.yaml")


def test_usage_problems_and_skips_validate(tmp_path: Path) -> None:
    from dpctl.ci import Outcome, junit_xml
    from dpctl.scenario.loader import scenario_from_text

    xml = tmp_path / "u.xml"
    xml.write_text(junit_input_errors([Problem.usage("--out", "is required"),
                                       Problem.in_file("x.yaml", "no such file")]))
    assert_valid_junit(xml)
    root = ET.parse(xml).getroot()
    assert [s.get("name") for s in root.findall("testsuite")] == [
        "command line (invalid usage)", "x.yaml (invalid input)"]
    assert root.find("testsuite").get("file") is None
    s = scenario_from_text(FIG4)
    o = Outcome("fig4.yaml", s, skipped="not run: --fail-fast")
    e = Outcome("fig4.yaml", s, error="RuntimeError: boom", trace="Traceback ...", time_s=0.25)
    xml.write_text(junit_xml([o, e]))
    assert_valid_junit(xml)
    root = ET.parse(xml).getroot()
    _check_jenkins_gitlab_structure(root)
    assert root.findall("testsuite")[1].find("testcase").get("time") == "0.250"


def test_the_schema_rejects_what_jenkins_rejects(tmp_path: Path) -> None:
    """The stored XSD is the strict one: the old output (skipped on <testsuites>, file and line
    on <testcase>) fails it."""
    xmlschema = pytest.importorskip("xmlschema")
    old = tmp_path / "old.xml"
    old.write_text('<testsuites name="dpctl" tests="1" failures="0" errors="0" skipped="0">'
                   '<testsuite name="a" tests="1" failures="0" errors="0"><testcase name="x" '
                   'classname="a" file="a.yaml" line="3" time="0.000"/></testsuite>'
                   '</testsuites>')
    with pytest.raises(xmlschema.XMLSchemaValidationError):
        xmlschema.XMLSchema(ROOT / "tests" / "junit" / "junit-10.xsd").validate(str(old))


def test_a_baseline_regression_is_a_failed_baseline_case_and_valid(tmp_path: Path) -> None:
    """--baseline adds a `baseline` test case per suite (failed on a regression) and the
    comparison's properties; the document stays valid against junit-10.xsd."""
    f = tmp_path / "fig4.yaml"
    f.write_text(FIG4)
    base, xml = tmp_path / "base.json", tmp_path / "r.xml"
    assert main(["run", str(f), "--no-log", "--json", str(base), "-q"]) == 0
    assert "k1: 0.2," in FIG4
    f.write_text(FIG4.replace("k1: 0.2,", "k1: 0.1,"))
    code = main(["run", str(f), "--no-log", "--junit", str(xml), "--baseline", str(base),
                 "--tolerance", "0", "-q"])
    assert_valid_junit(xml)
    (suite,) = ET.parse(xml).getroot().findall("testsuite")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    case = next(c for c in suite.iter("testcase") if c.get("name") == "baseline")
    regressed = props["baseline_regressed"] == "true"
    assert code == (1 if regressed else 0)
    assert (case.find("failure") is not None) is regressed
    assert int(suite.get("failures")) == int(regressed)
    changes = {k.removeprefix("margin_change_"): float(v) for k, v in props.items()
               if k.startswith("margin_change_")}
    assert regressed == any(v < 0 for v in changes.values())  # tolerance 0: any drop
    assert regressed and changes  # halving k1 slows fig4's entry: a drop
