"""What `dpctl run` gives a CI system: JUnit XML, a GitHub step summary and annotations.

- JUnit (``--junit FILE``), valid against Jenkins' xunit ``junit-10.xsd`` (tests/junit/):
  a ``<testsuite>`` per scenario file, a ``<testcase>`` per criterion (a ``<failure>`` gives
  measured vs limit, ``at: FILE:LINE``); an ``<error>`` per input problem or internal error,
  a ``<skipped>`` per scenario not run after ``--fail-fast``. Written atomically.
- GitHub Actions: a Markdown table appended to ``GITHUB_STEP_SUMMARY``; with
  ``GITHUB_ACTIONS=true`` an ``::error file=...,line=...::`` per failed criterion.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import re
import socket
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dpctl import __version__, criteria
from dpctl.atomic import write_text_atomic
from dpctl.errors import Problem
from dpctl.github import append_step_summary, md_cell, on_github, relpath, workflow_command

if TYPE_CHECKING:
    from dpctl.compare import Comparison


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
    return "(no criterion)" if v.tightest is None else \
        f"(margin {100 * v.margin:+.3g} % on {v.tightest})"


def measured_vs_limit(c: Any) -> str:
    """'measured 0.35 m, limit <= 0.3 m' for a CriterionResult."""
    crit = criteria.get(c.name)
    u = f" {crit.unit}" if crit.unit else ""
    measured = "n/a" if c.value is None else f"{_fmt(c.value)}{u}"
    return f"measured {measured}, limit {crit.symbol} {_fmt(c.limit)}{u}"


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


def _suite(name: str, file: str | None, counts: tuple[int, int, int, int],
           time_s: float, timestamp: str, props: Mapping[str, Any] | None = None) -> ET.Element:
    """A <testsuite> and its <properties>; `counts` is (tests, failures, errors, skipped). The
    file is named once, by the `file` attribute."""
    cls = _classname(file)
    attrs = dict(zip(("tests", "failures", "errors", "skipped"), map(str, counts), strict=True))
    attrs |= {"name": _x(name), "time": _time(time_s), "timestamp": timestamp,
              "hostname": _x(socket.gethostname() or "localhost"),
              "package": _x(cls.rsplit(".", 1)[0] if "." in cls else "dpctl")}
    if file is not None:
        attrs["file"] = _x(relpath(file))
    suite = ET.Element("testsuite", attrs)
    items = {"dpctl_version": __version__, **(props or {})}
    p = ET.SubElement(suite, "properties")
    for k, v in items.items():
        if v is not None:
            ET.SubElement(p, "property", {"name": _x(k), "value": _x(v)})
    return suite


def _case(suite: ET.Element, name: str, classname: str, time_s: float, kind: str | None = None,
          message: str = "", text: str | None = None, type_: str = "") -> ET.Element:
    """A <testcase> (only name, classname, time: junit-10.xsd allows no more), with a
    <failure>, <error> or <skipped> child of that `kind`."""
    case = ET.SubElement(suite, "testcase", {
        "name": _x(name), "classname": _x(classname), "time": _time(time_s)})
    if kind is not None:
        child = ET.SubElement(case, kind, {"message": _x(message), **(
            {"type": type_} if type_ else {})})
        if text is not None:
            child.text = _x(text)
    return case


def _document(suites: Iterable[tuple[ET.Element, str]]) -> str:
    """<testsuites> around the suites, each closed with its system-out, and the totals
    (the schema has no skipped total)."""
    root = ET.Element("testsuites", {"name": "dpctl"})
    for i, (suite, out) in enumerate(suites):
        suite.set("id", str(i))
        ET.SubElement(suite, "system-out").text = _x(out)
        ET.SubElement(suite, "system-err").text = ""
        root.append(suite)
    for attr in ("tests", "failures", "errors"):
        root.set(attr, str(sum(int(s.get(attr, "0")) for s in root.iter("testsuite"))))
    root.set("time", _time(sum(float(s.get("time", "0")) for s in root.iter("testsuite"))))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(
        root, encoding="unicode") + "\n"


def _now() -> str:
    return _dt.datetime.now().replace(microsecond=0).isoformat()


def _result_suite(o: Outcome, ts: str, baseline: tuple[dict[str, str], list[str]] | None
                  ) -> ET.Element:
    """The suite of a scenario that ran: a test case per criterion, sharing the scenario's
    wall time equally; with a baseline, its properties and a ``baseline`` test case (failed
    on a regression)."""
    cls = _classname(o.file)
    crit = o.result.verdict.criteria
    props, regressions = baseline if baseline is not None else ({}, [])
    counts = (len(crit) + (baseline is not None), sum(not c.passed for c in crit)
              + bool(regressions), 0, 0)
    suite = _suite(o.name, o.file, counts, o.time_s, ts, {
        "log": o.result.log, "passed": str(o.result.passed).lower(),
        "margin": _fmt(o.result.verdict.margin),
        **{f"margin_{c.name}": _fmt(c.margin) for c in crit},
        **{f"margin_normalised_{c.name}": _fmt(c.margin_normalised) for c in crit}, **props})
    if baseline is not None:
        _case(suite, "baseline", cls, 0.0, "failure" if regressions else None,
              "; ".join(regressions), "\n".join(regressions) + "\n", "BaselineRegression")
    for c in crit:
        if c.passed:
            _case(suite, c.name, cls, o.time_s / len(crit))
            continue
        line, _ = criterion_position(o.scenario, c.name)
        _case(suite, c.name, cls, o.time_s / len(crit), "failure",
              f"{c.name}: {measured_vs_limit(c)}",
              f"{c.message}\nmeasured: {_fmt(c.value)}\nlimit: {_fmt(c.limit)}\n"
              f"margin: {_fmt(c.margin)}\nmargin_normalised: {_fmt(c.margin_normalised)}\n"
              f"unit: {criteria.get(c.name).unit}\nat: {relpath(o.file)}:{line}\n",
              "CriterionFailed")
    return suite


def _unrun_suite(o: Outcome, ts: str) -> ET.Element:
    """The suite of a scenario with an internal error (its traceback stays behind --debug),
    or not run (--fail-fast)."""
    bad = o.error is not None
    suite = _suite(o.name, o.file, (1, 0, int(bad), int(not bad)), o.time_s, ts)
    if bad:
        _case(suite, "run", _classname(o.file), o.time_s, "error",
              f"internal error: {o.error}", o.error, "InternalError")
    else:
        _case(suite, "run", _classname(o.file), o.time_s, "skipped", o.skipped or "not run")
    return suite


def junit_xml(outcomes: Iterable[Outcome], summary: Mapping[str, list[str]] | None = None,
              timestamp: str | None = None, baseline: Comparison | None = None) -> str:
    """The JUnit document of a run: valid against Jenkins' xunit ``junit-10.xsd``, read by
    GitLab (``artifacts:reports:junit``). `summary` maps a file to the lines printed for it
    (kept as the suite's system-out)."""
    ts = timestamp or _now()
    by_file = baseline.junit() if baseline is not None else {}
    suites = []
    for o in outcomes:
        if o.result is None:
            suites.append((_unrun_suite(o, ts), ""))
            continue
        out = list((summary or {}).get(o.file, [])) or [
            f"note: {n}" for n in o.result.verdict.notes]
        suites.append((_result_suite(o, ts, by_file.get(o.file)), "\n".join(out) + "\n" if out
                       else ""))
    return _document(suites)


def junit_input_errors(problems: Iterable[Problem], timestamp: str | None = None) -> str:
    """The JUnit document of a run stopped by invalid input: per file one suite (one for the
    command line), per problem one test case with an <error>."""
    ts = timestamp or _now()
    by_file: dict[str | None, list[Problem]] = {}
    for p in problems:
        by_file.setdefault(p.file, []).append(p)
    suites = []
    for file, probs in by_file.items():
        what = "command line (invalid usage)" if file is None else \
            f"{relpath(file)} (invalid input)"
        suite = _suite(what, file, (len(probs), 0, len(probs), 0), 0.0, ts)
        for p in probs:
            where = f" (line {p.line}, col {p.col})" if p.positioned else ""
            _case(suite, f"{p.field or 'file'}{where}", _classname(file), 0.0, "error",
                  p.message, str(p), "InvalidInput")
        suites.append((suite, ""))
    return _document(suites)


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
                    "error", f"{c.name}: {measured_vs_limit(c)}\n{c.message}; {margin_text(c)}",
                    o.file, line, col, title=f"dpctl {o.name}: {c.name} failed"))
        for n in o.result.verdict.notes:
            out.append(workflow_command("warning", n, o.file, 1, title=f"dpctl {o.name}"))
    return out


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
            ok, bad = "-", md_cell(o.error or o.skipped or "")
        lines.append(f"| {icon[o.status]} | {md_cell(o.name)} | `{md_cell(relpath(o.file))}` "
                     f"| {ok} | {bad} |")
    return "\n".join(lines) + "\n\n"


def _where_md(p: Problem) -> str:
    if p.file is None:
        return "command line"
    rel = md_cell(relpath(p.file))
    return f"`{rel}:{p.line}:{p.col}`" if p.positioned else f"`{rel}`"


def input_step_summary(problems: list[Problem]) -> str:
    lines = [f"### dpctl: invalid input ({len(problems)} problem(s))", "",
             "| where | field | problem |", "|---|---|---|"]
    lines += [f"| {_where_md(p)} | {md_cell(p.field)} | {md_cell(p.message)} |" for p in problems]
    return "\n".join(lines) + "\n\n"


# -- the end of a run ------------------------------------------------------------------------

def write_outputs(outcomes: list[Outcome], json_file: Path | None, junit_file: Path | None,
                  summary: Mapping[str, list[str]] | None = None,
                  baseline: Comparison | None = None) -> tuple[list[str], list[Problem]]:
    """Write --json and --junit (atomically, each on its own: one that fails does not stop the
    other), append the step summary (each with the comparison against `baseline`); return
    the workflow commands to print (none unless on GitHub Actions) and a problem per output
    that could not be written."""
    doc = {**results_document(outcomes), **({} if baseline is None else {
        "baseline": baseline.to_dict()})}
    failed: list[Problem] = []
    for opt, target, text in (
            ("--json", json_file, lambda: json.dumps(doc, indent=2) + "\n"),
            ("--junit", junit_file, lambda: junit_xml(outcomes, summary, baseline=baseline))):
        try:
            if target is not None:
                write_text_atomic(target, text())
        except OSError as exc:
            failed.append(Problem(str(target), 1, 1, opt, f"cannot write: {exc.strerror or exc}"))
    append_step_summary(step_summary(outcomes) + (baseline.markdown() if baseline else ""))
    return (run_annotations(outcomes) if on_github() else []), failed


def results_document(outcomes: list[Outcome]) -> dict[str, Any]:
    """`dpctl run --json`: `dpctl.run.results_json`, plus scenarios that errored or were
    skipped (keys `errors`, `skipped`, present only when non-empty)."""
    from dpctl.run import results_json  # here: the CLI's error path imports this module, and
    # dpctl.run imports the simulation

    doc = results_json([o.result for o in outcomes if o.result is not None])
    errors = [{"scenario": o.name, "file": o.file, "error": o.error}
              for o in outcomes if o.status == "error"]
    skipped = [{"scenario": o.name, "file": o.file, "reason": o.skipped}
               for o in outcomes if o.status == "skipped"]
    doc |= {k: v for k, v in (("errors", errors), ("skipped", skipped)) if v}
    doc["passed"] = doc["passed"] and not (errors or skipped)
    return doc


def report_input_errors(problems: list[Problem], junit_file: Path | None) -> None:
    """A run stopped by invalid input: JUnit with the problems, and the step summary (best
    effort: the problems themselves are what the caller reports)."""
    with contextlib.suppress(OSError):
        if junit_file is not None and not junit_file.is_dir():
            write_text_atomic(junit_file, junit_input_errors(problems))
    append_step_summary(input_step_summary(problems))
