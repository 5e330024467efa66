"""`dpctl run` in a CI pipeline: exit codes, --fail-fast, --json, GitHub summary and annotations,
and the project's own workflow."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from dpctl.ci import workflow_command
from dpctl.cli import main

ROOT = Path(__file__).resolve().parents[1]
FIG4 = (ROOT / "scenarios" / "paper" / "fig4.yaml").read_text()
TIGHT = FIG4.replace("name: fig4", "name: tight").replace("eps_m: 0.2", "eps_m: 0.16")


def _line_of(text: str, key: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith(key))


@pytest.fixture(autouse=True)
def _no_github(monkeypatch) -> None:
    for k in ("GITHUB_ACTIONS", "GITHUB_STEP_SUMMARY", "GITHUB_WORKSPACE", "CI_PROJECT_DIR"):
        monkeypatch.delenv(k, raising=False)


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    out = {}
    for name, text in (("a_tight", TIGHT), ("b_ok", FIG4),
                       ("c_ok", FIG4.replace("name: fig4", "name: fig4b"))):
        out[name] = tmp_path / f"{name}.yaml"
        out[name].write_text(text)
    return out


def test_help_documents_the_exit_codes(capsys) -> None:
    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for words in ("0 all criteria passed", "1 a criterion failed", "2 invalid input or usage",
                  "3 internal error"):
        assert words in text
    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for words in ("--junit", "--fail-fast", "--json", "GITHUB_STEP_SUMMARY", "GITHUB_ACTIONS",
                  "3 internal error"):
        assert words in text


def test_exit_0_when_all_pass_and_json_is_complete(tmp_path: Path, files, capsys) -> None:
    js = tmp_path / "out" / "results.json"
    assert main(["run", str(files["b_ok"]), str(files["c_ok"]), "--no-log", "--json",
                 str(js)]) == 0
    doc = json.loads(js.read_text())
    assert doc["passed"] is True and [r["scenario"] for r in doc["results"]] == ["fig4", "fig4b"]
    assert "errors" not in doc and "skipped" not in doc
    assert list((tmp_path / "out").iterdir()) == [js]  # no temporary left beside it


def test_fail_fast_stops_after_the_first_failure(tmp_path: Path, files, capsys) -> None:
    js, xml = tmp_path / "r.json", tmp_path / "r.xml"
    code = main(["run", str(tmp_path), "--fail-fast", "--no-log", "--quiet", "--json", str(js),
                 "--junit", str(xml)])
    cap = capsys.readouterr()
    assert code == 1
    assert "FAIL tight (eps_m)" in cap.out and "fig4" not in cap.out.replace("fig4b", "")
    assert "--fail-fast" in cap.err and "0/3 scenarios passed (2 skipped)" in cap.out
    doc = json.loads(js.read_text())
    assert doc["passed"] is False and [r["scenario"] for r in doc["results"]] == ["tight"]
    assert [s["scenario"] for s in doc["skipped"]] == ["fig4", "fig4b"]
    root = ET.parse(xml).getroot()
    assert (root.get("tests"), root.get("failures")) == ("7", "1")  # junit-10.xsd: no skipped
    assert sum(int(s.get("skipped")) for s in root.findall("testsuite")) == 2
    skipped = root.findall("testsuite/testcase/skipped")
    assert len(skipped) == 2 and all("--fail-fast" in s.get("message") for s in skipped)

    # without --fail-fast every scenario runs and the exit code is still 1
    assert main(["run", str(tmp_path), "--no-log", "--quiet"]) == 1
    assert "2/3 scenarios passed" in capsys.readouterr().out


def test_internal_error_exits_3_and_is_reported(tmp_path: Path, files, capsys,
                                                monkeypatch) -> None:
    import dpctl.commands.run

    real = dpctl.commands.run.run_loaded

    def flaky(scenario, out_dir=None, file=None, log_name=None):
        if scenario.name == "fig4":
            raise RuntimeError("kernel exploded")
        return real(scenario, out_dir, file, log_name)

    monkeypatch.setattr(dpctl.commands.run, "run_loaded", flaky)
    js, xml = tmp_path / "r.json", tmp_path / "r.xml"
    code = main(["run", str(files["b_ok"]), str(files["c_ok"]), "--no-log", "--quiet",
                 "--json", str(js), "--junit", str(xml)])
    err = capsys.readouterr().err
    assert code == 3
    assert "internal error: RuntimeError: kernel exploded" in err and "Traceback" not in err
    doc = json.loads(js.read_text())
    assert doc["passed"] is False and doc["errors"][0]["scenario"] == "fig4"
    assert [r["scenario"] for r in doc["results"]] == ["fig4b"]  # the other one still ran
    root = ET.parse(xml).getroot()
    (error,) = root.findall("testsuite/testcase/error")
    assert error.get("type") == "InternalError" and "kernel exploded" in error.text
    assert main(["--debug", "run", str(files["b_ok"]), "--no-log"]) == 3
    assert "Traceback" in capsys.readouterr().err


def test_step_summary_is_appended_as_a_markdown_table(tmp_path: Path, files, capsys,
                                                      monkeypatch) -> None:
    summary = tmp_path / "summary.md"
    summary.write_text("earlier step\n")
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    monkeypatch.setenv("GITHUB_WORKSPACE", str(tmp_path))
    assert main(["run", str(files["a_tight"]), str(files["b_ok"]), "--no-log", "-q"]) == 1
    text = summary.read_text()
    assert text.startswith("earlier step\n")  # appended, not replaced
    lines = text.splitlines()
    assert "### dpctl run: 1/2 scenarios passed" in lines
    header = lines.index("| result | scenario | file | criteria | failed: measured vs limit |")
    assert lines[header + 1] == "|---|---|---|---|---|"
    tight, ok = lines[header + 2], lines[header + 3]
    assert tight.startswith("| ❌ fail | tight | `a_tight.yaml` | 4/5 passed | `eps_m` measured ")
    assert "limit <= 0.16 m" in tight
    assert ok.startswith("| ✅ pass | fig4 | `b_ok.yaml` | 5/5 passed |")
    assert "::error" not in capsys.readouterr().out  # GITHUB_ACTIONS is not set


def test_annotations_point_at_the_criterion_line(tmp_path: Path, files, capsys,
                                                 monkeypatch) -> None:
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    monkeypatch.setenv("GITHUB_WORKSPACE", str(tmp_path))
    assert main(["run", str(files["a_tight"]), str(files["b_ok"]), "--no-log", "-q"]) == 1
    out = capsys.readouterr().out
    errors = [ln for ln in out.splitlines() if ln.startswith("::error ")]
    line = _line_of(TIGHT, "eps_m:")
    assert len(errors) == 1
    assert errors[0].startswith(f"::error file=a_tight.yaml,line={line},col=3,"
                                "title=dpctl tight%3A eps_m failed::eps_m: measured ")
    assert "limit <= 0.16 m%0A" in errors[0]  # the criterion's own words on a second line


def test_input_problems_are_annotated_on_github(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("GITHUB_ACTIONS", "true")
    monkeypatch.setenv("GITHUB_WORKSPACE", str(tmp_path))
    summary = tmp_path / "summary.md"
    monkeypatch.setenv("GITHUB_STEP_SUMMARY", str(summary))
    bad = tmp_path / "bad.yaml"
    bad.write_text(FIG4.replace("k3: 2", "k3: 0.5"))
    line = _line_of(FIG4, "gains:")
    col = bad.read_text().splitlines()[line - 1].index("0.5") + 1
    assert main(["validate", str(bad)]) == 2
    cap = capsys.readouterr()
    # once in the job's log: the annotation, whose message is the whole error line
    assert "k3" not in cap.err
    assert cap.out.startswith(f"::error file=bad.yaml,line={line},col={col},title=dpctl%3A "
                              f"invalid input::{bad}:{line}:{col}: controller.gains.k3: must "
                              "be > 1")
    assert cap.out.count("controller.gains.k3") == 1
    assert main(["run", str(bad), "--no-log"]) == 2
    assert "### dpctl: invalid input (1 problem(s))" in summary.read_text()
    assert f"| `bad.yaml:{line}:{col}` | controller.gains.k3 |" in summary.read_text()


def test_each_problem_is_printed_once_per_channel(tmp_path: Path, monkeypatch) -> None:
    """The console script, as a CI job runs it: outside GitHub Actions a problem is an
    `error:` line on stderr only; under it, an ::error annotation on stdout only (the job's log
    merges both streams, so either way it shows once)."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(FIG4.replace("k3: 2", "k3: 0.5"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("GITHUB_")}
    for github in (False, True):
        e = {**env, "GITHUB_ACTIONS": "true"} if github else env
        p = subprocess.run([sys.executable, "-m", "dpctl", "validate", str(bad)], env=e,
                           capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert p.returncode == 2
        both = p.stdout + p.stderr
        assert both.count("controller.gains.k3: must be > 1") == 1, (github, both)
        assert ("::error file=bad.yaml" in p.stdout) is github
        assert ("error: " in p.stderr) is not github


def test_invalid_input_stops_before_anything_runs(tmp_path: Path, files, capsys) -> None:
    (tmp_path / "z_bad.yaml").write_text(FIG4.replace("dt_s: 0.001", "dt_s: 30"))
    logs = tmp_path / "logs"
    assert main(["run", str(tmp_path), "--out", str(logs), "--json", str(tmp_path / "r.json")
                 ]) == 2
    cap = capsys.readouterr()
    assert "z_bad.yaml:" in cap.err and "simulation.dt_s" in cap.err
    assert not logs.exists() and not (tmp_path / "r.json").exists()
    assert "PASS" not in cap.out and "FAIL" not in cap.out


def test_a_copy_beside_the_original_runs_and_logs_after_its_file(tmp_path: Path,
                                                                 capsys) -> None:
    """Two scenarios sharing a name: each log is named after its file, and the JSON and the
    JUnit tell them apart by file (and log)."""
    (tmp_path / "fig4.yaml").write_text(FIG4)
    (tmp_path / "fig4-copy.yaml").write_text(FIG4.replace("k3: 2", "k3: 2.5"))
    logs, js, xml = tmp_path / "logs", tmp_path / "r.json", tmp_path / "r.xml"
    assert main(["run", str(tmp_path), "--out", str(logs), "--json", str(js), "--junit",
                 str(xml), "-q"]) == 0
    assert sorted(p.name for p in logs.iterdir()) == ["fig4-copy.mcap", "fig4.mcap"]
    res = json.loads(js.read_text())["results"]
    assert [r["scenario"] for r in res] == ["fig4", "fig4"]
    assert {(Path(r["file"]).name, Path(r["log"]).name) for r in res} == {
        ("fig4.yaml", "fig4.mcap"), ("fig4-copy.yaml", "fig4-copy.mcap")}
    suites = ET.parse(xml).getroot().findall("testsuite")
    assert sorted(Path(s.get("file")).name for s in suites) == ["fig4-copy.yaml", "fig4.yaml"]
    classes = {c.get("classname") for s in suites for c in s.iter("testcase")}
    assert len(classes) == 2
    assert main(["report", str(logs), "--out", str(tmp_path / "report"), "--format", "json",
                 "-q"]) == 0  # the report reads both logs of the same name


def test_logs_that_still_collide_are_refused_before_running(tmp_path: Path, capsys) -> None:
    """Same name and same file stem in two folders: both logs would be logs/fig4.mcap."""
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / "fig4.yaml").write_text(FIG4)
    logs = tmp_path / "logs"
    assert main(["run", str(tmp_path), "--out", str(logs)]) == 2
    err = capsys.readouterr().err
    assert f"log of {tmp_path / 'b' / 'fig4.yaml'}: is also the log of " in err
    assert not logs.exists()
    assert main(["run", str(tmp_path), "--no-log", "-q"]) == 0  # no logs, no collision


def test_workflow_command_escapes_its_values() -> None:
    cmd = workflow_command("error", "50% done\nnext: a, b", "dir/a,b:c.yaml", 3, 4,
                           title="t: x, y")
    assert cmd == ("::error file=dir/a%2Cb%3Ac.yaml,line=3,col=4,title=t%3A x%2C y::"
                   "50%25 done%0Anext: a, b")


def test_the_project_workflow_gates_on_the_scenarios() -> None:
    wf = yaml.safe_load((ROOT / ".github" / "workflows" / "scenarios.yml").read_text())
    steps = [s for job in wf["jobs"].values() for s in job["steps"]]
    runs = " ".join(s.get("run", "") for s in steps)
    assert "pip install" in runs
    assert "dpctl validate scenarios/" in runs
    assert "dpctl run scenarios/" in runs and "--junit" in runs and "--json" in runs
    uploads = [s for s in steps if str(s.get("uses", "")).startswith("actions/upload-artifact")]
    assert uploads and all(s.get("if") == "always()" for s in uploads)
    paths = " ".join(str(s["with"]["path"]) for s in uploads)
    assert "results.xml" in paths and "logs" in paths
