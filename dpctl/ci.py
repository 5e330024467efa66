"""What `dpctl run` gives a CI system: JUnit XML, a GitHub step summary and annotations.

- JUnit (``--junit FILE``): one ``<testsuite>`` per scenario file, one ``<testcase>`` per
  criterion; a failed criterion is a ``<failure>`` whose message gives measured value vs limit
  and whose text ends ``at: FILE:LINE``. Valid against Jenkins' xunit ``junit-10.xsd`` (a copy
  is in tests/junit/), read by GitLab (``artifacts:reports:junit``) and Jenkins' ``junit``
  step; test times are the scenario's wall time, shared equally by its criteria.
  Invalid input gives one ``<error>`` test case per problem, an internal error one
  ``<error>`` per scenario, and scenarios not run after ``--fail-fast`` one ``<skipped>``.
- GitHub Actions: with ``GITHUB_STEP_SUMMARY`` set a Markdown table is appended to that file;
  with ``GITHUB_ACTIONS=true`` every failed criterion and every input problem is printed as an
  ``::error file=...,line=...::`` workflow command pointing at its line of the YAML file.

Files are written atomically (`dpctl.atomic`): a reader never sees a half-written one.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import os
import re
import socket
import sys
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpctl import __version__, criteria
from dpctl.atomic import write_text_atomic
from dpctl.errors import Problem
from dpctl.github import on_github, problem_annotations, relpath, workflow_command

__all__ = ["BaselineOutputs", "Outcome", "junit_input_errors", "junit_xml", "on_github",
           "problem_annotations", "relpath", "results_document", "run_annotations",
           "step_summary", "workflow_command", "write_outputs"]


@dataclass
class Outcome:
    """One scenario file of a run: its result, or why it has none."""

    file: str
    scenario: Any  # dpctl.scenario.models.Scenario
    result: Any = None  # dpctl.run.RunResult
    error: str | None = None  # internal error, one line
    trace: str | None = None  # its traceback
    skipped: str | None = None  # why it was not run
    time_s: float = 0.0

    @property
    def name(self) -> str:
        return str(self.scenario.name)

    @property
    def status(self) -> str:
        if self.error is not None:
            return "error"
        if self.result is None:
            return "skipped"
        return "pass" if self.result.passed else "fail"


@dataclass
class BaselineOutputs:
    """A run's comparison against its baseline, as each output carries it: `document` (the
    ``baseline`` key of --json), `markdown` (appended to the step summary) and, per scenario
    file, the JUnit properties of its suite and the regressions that fail its ``baseline``
    test case."""

    document: dict[str, Any]
    markdown: str
    junit: dict[str, tuple[dict[str, str], list[str]]]


# -- positions -------------------------------------------------------------------------------

def criterion_position(scenario: Any, name: str) -> tuple[int, int]:
    """Line and column of a criterion in the scenario's YAML: its key under `criteria:`, else
    the `criteria:` key (the criterion took its default), else line 1."""
    smap = getattr(scenario, "_source_map", None)
    if smap is None:
        return 1, 1
    for k in (name, *criteria.get(name).yaml_keys):
        if ("criteria", k) in smap.keys:
            return smap.keys[("criteria", k)]
    return smap.keys.get(("criteria",), (1, 1))


# -- wording ---------------------------------------------------------------------------------

def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def margin_text(c: Any) -> str:
    """'margin -0.05 m (-17 %)' for a CriterionResult."""
    u = criteria.get(c.name).unit
    return f"margin {c.margin:+.4g}{' ' + u if u else ''} ({100 * c.margin_normalised:+.3g} %)"


def verdict_margin_text(v: Any) -> str:
    """'(margin +20.3 % on eps_m)': a Verdict's margin and the criterion that sets it."""
    tight = v.tightest
    if tight is None:
        return "(no criterion)"
    return f"(margin {100 * v.margin:+.3g} % on {tight})"


def measured_vs_limit(c: Any) -> str:
    """'measured 0.35 m, limit <= 0.3 m' for a CriterionResult."""
    crit = criteria.get(c.name)
    u = f" {crit.unit}" if crit.unit else ""
    measured = "n/a" if c.value is None else f"{_fmt(c.value)}{u}"
    return f"measured {measured}, limit {crit.symbol} {_fmt(c.limit)}{u}"


def failure_message(c: Any) -> str:
    """'eps_m: measured 0.35 m, limit <= 0.3 m' (the criterion's own words go below it)."""
    return f"{c.name}: {measured_vs_limit(c)}"


# -- JUnit -----------------------------------------------------------------------------------

_XML_BAD = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _x(s: Any) -> str:
    """Text safe for XML 1.0 (control characters dropped)."""
    return _XML_BAD.sub("", str(s))


def _classname(file: str | None) -> str:
    """scenarios/paper/fig4.yaml -> scenarios.paper.fig4 (Jenkins: package and class)."""
    if file is None:
        return "dpctl"
    rel = relpath(file)
    stem = rel.rsplit(".", 1)[0] if rel.endswith((".yaml", ".yml")) else rel
    return re.sub(r"[/\\]+", ".", stem).strip(".") or "dpctl"


def _time(seconds: float) -> str:
    """A JUnit time: seconds with 3 decimals, no exponent (Surefire's pattern)."""
    return f"{max(0.0, seconds):.3f}"


def _suite(parent: ET.Element, name: str, file: str | None, counts: tuple[int, int, int, int],
           time_s: float, timestamp: str) -> ET.Element:
    """A <testsuite>; `counts` is (tests, failures, errors, skipped). The file is named once,
    by the `file` attribute (not again as a property or on every test case)."""
    cls = _classname(file)
    tests, failures, errors, skipped = counts
    attrs = {
        "name": _x(name), "tests": str(tests), "failures": str(failures),
        "errors": str(errors), "skipped": str(skipped), "time": _time(time_s),
        "timestamp": timestamp, "hostname": _x(socket.gethostname() or "localhost"),
        "id": str(len(parent.findall("testsuite"))),
        "package": _x(cls.rsplit(".", 1)[0] if "." in cls else "dpctl"),
    }
    if file is not None:
        attrs["file"] = _x(relpath(file))
    return ET.SubElement(parent, "testsuite", attrs)


def _close_suite(suite: ET.Element, out: str = "") -> None:
    """The children Jenkins' schema wants after the test cases (present even when empty)."""
    ET.SubElement(suite, "system-out").text = _x(out)
    ET.SubElement(suite, "system-err").text = ""


def _case(suite: ET.Element, name: str, classname: str, time_s: float) -> ET.Element:
    """A <testcase> with only the attributes Jenkins' junit-10.xsd allows (name, classname,
    time); where in the file it points is in its failure text."""
    return ET.SubElement(suite, "testcase", {
        "name": _x(name), "classname": _x(classname), "time": _time(time_s)})


def _props(suite: ET.Element, items: Mapping[str, Any]) -> None:
    props = ET.SubElement(suite, "properties")
    for k, v in items.items():
        if v is not None:
            ET.SubElement(props, "property", {"name": _x(k), "value": _x(v)})


def _serialise(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(
        root, encoding="unicode") + "\n"


def _totals(root: ET.Element) -> None:
    """Totals on <testsuites>: tests, failures, errors and time (the schema has no skipped)."""
    for attr in ("tests", "failures", "errors"):
        root.set(attr, str(sum(int(s.get(attr, "0")) for s in root.iter("testsuite"))))
    root.set("time", _time(sum(float(s.get("time", "0")) for s in root.iter("testsuite"))))


def _now() -> str:
    return _dt.datetime.now().replace(microsecond=0).isoformat()


def _result_suite(root: ET.Element, o: Outcome, ts: str,
                  baseline: tuple[dict[str, str], list[str]] | None = None) -> ET.Element:
    """The suite of a scenario that ran: a test case per criterion, each taking an equal share
    of the scenario's wall time (simulation and log), so that the cases add up to the suite;
    with a baseline, its properties and a ``baseline`` test case (failed on a regression)."""
    cls = _classname(o.file)
    crit = o.result.verdict.criteria
    fails = sum(not c.passed for c in crit)
    regressions = baseline[1] if baseline is not None else []
    n_tests = len(crit) + (baseline is not None)
    suite = _suite(root, o.name, o.file, (n_tests, fails + bool(regressions), 0, 0), o.time_s,
                   ts)
    _props(suite, {"dpctl_version": __version__, "log": o.result.log,
                   "passed": str(o.result.passed).lower(),
                   "margin": _fmt(o.result.verdict.margin),
                   **{f"margin_{c.name}": _fmt(c.margin) for c in crit},
                   **{f"margin_normalised_{c.name}": _fmt(c.margin_normalised) for c in crit},
                   **(baseline[0] if baseline is not None else {})})
    if baseline is not None:
        case = _case(suite, "baseline", cls, 0.0)
        if regressions:
            f = ET.SubElement(case, "failure", {"message": _x("; ".join(regressions)),
                                                "type": "BaselineRegression"})
            f.text = _x("\n".join(regressions) + "\n")
    share = o.time_s / len(crit) if crit else 0.0
    for c in crit:
        case = _case(suite, c.name, cls, share)
        if not c.passed:
            line, _ = criterion_position(o.scenario, c.name)
            f = ET.SubElement(case, "failure", {
                "message": _x(failure_message(c)), "type": "CriterionFailed"})
            f.text = _x(
                f"{c.message}\nmeasured: {_fmt(c.value)}\nlimit: {_fmt(c.limit)}\n"
                f"margin: {_fmt(c.margin)}\nmargin_normalised: {_fmt(c.margin_normalised)}\n"
                f"unit: {criteria.get(c.name).unit}\nat: {relpath(o.file)}:{line}\n")
    return suite


def _unrun_suite(root: ET.Element, o: Outcome, ts: str) -> ET.Element:
    """The suite of a scenario with an internal error, or not run (--fail-fast)."""
    bad = o.error is not None
    suite = _suite(root, o.name, o.file, (1, 0, int(bad), int(not bad)), o.time_s, ts)
    _props(suite, {"dpctl_version": __version__})
    case = _case(suite, "run", _classname(o.file), o.time_s)
    if bad:
        e = ET.SubElement(case, "error", {"message": _x(f"internal error: {o.error}"),
                                          "type": "InternalError"})
        e.text = _x(o.error)  # the traceback stays behind --debug
    else:
        ET.SubElement(case, "skipped", {"message": _x(o.skipped or "not run")})
    return suite


def junit_xml(outcomes: Iterable[Outcome], summary: Mapping[str, list[str]] | None = None,
              timestamp: str | None = None, baseline: BaselineOutputs | None = None) -> str:
    """The JUnit document of a run: valid against Jenkins' xunit ``junit-10.xsd``, read by
    GitLab (``artifacts:reports:junit``). `summary` maps a file to the lines printed for it
    (kept as the suite's system-out)."""
    ts = timestamp or _now()
    root = ET.Element("testsuites", {"name": "dpctl"})
    for o in outcomes:
        if o.result is not None:
            b = baseline.junit.get(o.file) if baseline is not None else None
            suite = _result_suite(root, o, ts, b)
        else:
            suite = _unrun_suite(root, o, ts)
        notes = list(o.result.verdict.notes) if o.result is not None else []
        out_lines = list((summary or {}).get(o.file, [])) or [f"note: {n}" for n in notes]
        _close_suite(suite, "\n".join(out_lines) + "\n" if out_lines else "")
    _totals(root)
    return _serialise(root)


def junit_input_errors(problems: Iterable[Problem], timestamp: str | None = None) -> str:
    """The JUnit document of a run stopped by invalid input: per file one suite (one for the
    command line), per problem one test case with an <error>."""
    ts = timestamp or _now()
    root = ET.Element("testsuites", {"name": "dpctl"})
    by_file: dict[str | None, list[Problem]] = {}
    for p in problems:
        by_file.setdefault(p.file, []).append(p)
    for file, probs in by_file.items():
        what = "command line (invalid usage)" if file is None else \
            f"{relpath(file)} (invalid input)"
        suite = _suite(root, what, file, (len(probs), 0, len(probs), 0), 0.0, ts)
        _props(suite, {"dpctl_version": __version__})
        for p in probs:
            where = f" (line {p.line}, col {p.col})" if p.positioned else ""
            case = _case(suite, f"{p.field or 'file'}{where}", _classname(file), 0.0)
            e = ET.SubElement(case, "error", {"message": _x(p.message), "type": "InvalidInput"})
            e.text = _x(str(p))
        _close_suite(suite)
    _totals(root)
    return _serialise(root)


# -- GitHub Actions --------------------------------------------------------------------------

def run_annotations(outcomes: Iterable[Outcome]) -> list[str]:
    """::error lines for failed criteria and internal errors, ::warning for verdict notes."""
    out = []
    for o in outcomes:
        if o.error is not None:
            out.append(workflow_command("error", f"internal error: {o.error}", o.file, 1,
                                        title=f"dpctl {o.name}: internal error"))
        if o.result is None:
            continue
        for c in o.result.verdict.criteria:
            if not c.passed:
                line, col = criterion_position(o.scenario, c.name)
                out.append(workflow_command(
                    "error", f"{failure_message(c)}\n{c.message}; {margin_text(c)}", o.file,
                    line, col,
                    title=f"dpctl {o.name}: {c.name} failed"))
        for n in o.result.verdict.notes:
            out.append(workflow_command("warning", n, o.file, 1, title=f"dpctl {o.name}"))
    return out


def _md(s: Any) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def step_summary(outcomes: list[Outcome]) -> str:
    """Markdown for GITHUB_STEP_SUMMARY: one row per scenario, failures with measured vs limit."""
    n_pass = sum(o.status == "pass" for o in outcomes)
    icon = {"pass": "✅ pass", "fail": "❌ fail", "error": "💥 error", "skipped": "⏭ skipped"}
    lines = [f"### dpctl run: {n_pass}/{len(outcomes)} scenarios passed", "",
             "| result | scenario | file | criteria | failed: measured vs limit |",
             "|---|---|---|---|---|"]
    for o in outcomes:
        if o.result is not None:
            crit = o.result.verdict.criteria
            ok = f"{sum(c.passed for c in crit)}/{len(crit)} passed"
            bad = "<br>".join(f"`{c.name}` {measured_vs_limit(c)}, {margin_text(c)}"
                              for c in crit if not c.passed)
        else:
            ok = "-"
            bad = o.error or o.skipped or ""
        line = f"| {icon[o.status]} | {_md(o.name)} | `{_md(relpath(o.file))}` | {ok} | "
        lines.append(line + f"{_md(bad) if o.result is None else bad} |")
    return "\n".join(lines) + "\n\n"


def _where_md(p: Problem) -> str:
    if p.file is None:
        return "command line"
    rel = _md(relpath(p.file))
    return f"`{rel}:{p.line}:{p.col}`" if p.positioned else f"`{rel}`"


def input_step_summary(problems: list[Problem]) -> str:
    lines = [f"### dpctl: invalid input ({len(problems)} problem(s))", "",
             "| where | field | problem |", "|---|---|---|"]
    lines += [f"| {_where_md(p)} | {_md(p.field)} | {_md(p.message)} |" for p in problems]
    return "\n".join(lines) + "\n\n"


def append_step_summary(markdown: str, env: Mapping[str, str] | None = None) -> bool:
    """Append to the file GITHUB_STEP_SUMMARY names (GitHub's runner owns it; append only)."""
    env = os.environ if env is None else env
    target = env.get("GITHUB_STEP_SUMMARY")
    if not target:
        return False
    with open(target, "a", encoding="utf-8") as fh:
        fh.write(markdown)
    return True


# -- the end of a run ------------------------------------------------------------------------

def write_outputs(outcomes: list[Outcome], json_file: Path | None, junit_file: Path | None,
                  summary: Mapping[str, list[str]] | None = None,
                  baseline: BaselineOutputs | None = None) -> tuple[list[str], list[Problem]]:
    """Write --json and --junit (atomically, each on its own: one that fails does not stop the
    other), append the step summary (each with the comparison against `baseline`); return
    the workflow commands to print (none unless on GitHub Actions) and a problem per output
    that could not be written."""
    failed: list[Problem] = []

    def doc() -> str:
        d = results_document(outcomes)
        if baseline is not None:
            d["baseline"] = baseline.document
        return json.dumps(d, indent=2) + "\n"

    for opt, target, text in (
            ("--json", json_file, doc),
            ("--junit", junit_file, lambda: junit_xml(outcomes, summary, baseline=baseline))):
        if target is None:
            continue
        try:
            write_text_atomic(target, text())
        except OSError as exc:
            failed.append(Problem(str(target), 1, 1, opt,
                                  f"cannot write: {exc.strerror or exc}"))
    try:
        append_step_summary(step_summary(outcomes)
                            + (baseline.markdown if baseline is not None else ""))
    except OSError as exc:  # the runner's file; a run's verdict must not depend on it
        print(f"warning: cannot append to GITHUB_STEP_SUMMARY: {exc}", file=sys.stderr)
    return (run_annotations(outcomes) if on_github() else []), failed


def results_document(outcomes: list[Outcome]) -> dict[str, Any]:
    """`dpctl run --json`: `dpctl.run.results_json`, plus scenarios that errored or were
    skipped (keys `errors`, `skipped`, present only when non-empty)."""
    from dpctl.run import results_json  # here: the CLI's error path imports this module, and
    # dpctl.run imports the simulation

    doc = results_json([o.result for o in outcomes if o.result is not None])
    errors = [{"scenario": o.name, "file": o.file, "error": o.error}
              for o in outcomes if o.error is not None]
    skipped = [{"scenario": o.name, "file": o.file, "reason": o.skipped}
               for o in outcomes if o.status == "skipped"]
    if errors:
        doc["errors"] = errors
        doc["passed"] = False
    if skipped:
        doc["skipped"] = skipped
        doc["passed"] = False
    return doc


def report_input_errors(problems: list[Problem], junit_file: Path | None) -> None:
    """A run stopped by invalid input: JUnit with the problems, and the step summary (best
    effort: the problems themselves are what the caller reports)."""
    with contextlib.suppress(OSError):
        if junit_file is not None and not junit_file.is_dir():
            write_text_atomic(junit_file, junit_input_errors(problems))
    with contextlib.suppress(OSError):
        append_step_summary(input_step_summary(problems))
