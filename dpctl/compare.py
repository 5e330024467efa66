"""Regression gating against a baseline: two `dpctl run --json` documents, compared.

As pytest-benchmark's ``--benchmark-compare-fail``: scenarios are matched by name and file
(relative to the workspace), then by a name left once on each side (a moved file); the rest are
``new`` or ``missing``. Criteria are compared by normalised margin (``margin / limit``, the
``(+4.86 %)`` of `dpctl run`). A **regression** is a margin that fell by more than the
tolerance (0.05: 5 % of its limit), or a scenario that passed and fails (or does not run) now.
Key metrics are reported beside the margins but decide nothing.
"""

from __future__ import annotations

import json
import math
import textwrap
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from dpctl.errors import InputError, Problem
from dpctl.github import md_cell, relpath
from dpctl.scenario.files import read_text
from dpctl.scenario.loader import parse_yaml_lenient

#: the default tolerance: a normalised margin may fall by 0.05 (5 % of its limit)
DEFAULT_TOLERANCE = 0.05
#: the metrics compared beside the margins (reported, not gated)
KEY_METRICS = ("t_entry_s", "eps_after_entry_m", "rms_error_m", "final_error_m", "min_error_m",
               "switches", "min_dwell_s", "peak_tau_u", "peak_tau_r")
#: largest results file read (a `dpctl run --json` of 10,000 scenarios is about 30 MB)
MAX_RESULTS_BYTES = 256 * 1024 * 1024
#: changes smaller than this (in normalised margin) are "same": float noise, not a change
SAME = 1e-12


def parse_tolerance(text: str | float, option: str = "--tolerance") -> float:
    """A tolerance in normalised margin: ``0.05`` or ``5%``; finite and at least 0."""
    raw = str(text).strip()
    try:
        v = float(raw[:-1]) / 100 if raw.endswith("%") else float(raw)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0):
        raise InputError([Problem.usage(option, (
            f"expects a normalised margin >= 0 such as 0.05, or a percentage such as 5% "
            f"(got {raw!r})"))])
    return v


# -- reading a results file ------------------------------------------------------------------

def _position(text: str, path: str, loc: tuple[str | int, ...]) -> tuple[int, int]:
    """Where `loc` sits in a JSON file (JSON is YAML's subset: the YAML source map says)."""
    try:
        _, smap, _ = parse_yaml_lenient(text, path)
    except InputError:
        return 1, 1
    return smap.position(loc)


def _where(loc: tuple[str | int, ...]) -> str:
    out = ""
    for k in loc:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


def _entry_problems(e: Any, loc: tuple[str | int, ...], kind: str) -> list[tuple[Any, str]]:
    """What is wrong with one entry of `results` (kind 'results') or `errors`/`skipped`."""
    if not isinstance(e, dict):
        return [(loc, "must be an object")]
    checks = [("scenario", isinstance(e.get("scenario"), str),
               "must be the scenario's name (a string)"),
              ("file", isinstance(e.get("file"), str | None), "must be a path (a string) or null"),
              ("passed", kind != "results" or isinstance(e.get("passed"), bool),
               "must be true or false")]
    bad = [((*loc, k), msg) for k, ok, msg in checks if not ok]
    if kind != "results":
        return bad
    crit = e.get("criteria")
    if not isinstance(crit, list):
        return [*bad, ((*loc, "criteria"), "must be a list of criteria")]
    for j, c in enumerate(crit):
        cl = (*loc, "criteria", j)
        if not isinstance(c, dict) or not isinstance(c.get("name"), str):
            bad.append((cl, "must be an object with a name"))
        elif not isinstance(c.get("passed"), bool):
            bad.append(((*cl, "passed"), "must be true or false"))
        elif (not isinstance(c.get("margin_normalised"), int | float)
              or isinstance(c.get("margin_normalised"), bool)):
            bad.append(((*cl, "margin_normalised"), "must be a number"))
    if not isinstance(e.get("metrics"), dict | None):
        bad.append(((*loc, "metrics"), "must be an object"))
    return bad


def check_results(doc: Any, text: str, path: str) -> dict[str, Any]:
    """`doc` if it is a `dpctl run --json` document, else InputError (every problem,
    positioned)."""
    if not isinstance(doc, dict) or not isinstance(doc.get("results"), list):
        return _fail(text, path, [((), "not a `dpctl run --json` document: expected an object "
                                   "with a `results` list")])
    bad = [p for i, e in enumerate(doc["results"])
           for p in _entry_problems(e, ("results", i), "results")]
    for key in ("errors", "skipped"):
        extra = doc.get(key, [])
        if not isinstance(extra, list):
            bad.append(((key,), "must be a list"))
            continue
        bad += [p for i, e in enumerate(extra) for p in _entry_problems(e, (key, i), key)]
    return _fail(text, path, bad) if bad else doc


def _fail(text: str, path: str, bad: list[tuple[Any, str]]) -> Any:
    problems = []
    for loc, msg in bad[:20]:
        line, col = _position(text, path, loc)
        problems.append(Problem(path, line, col, _where(loc), msg))
    if len(bad) > 20:
        problems.append(Problem.in_file(path, f"... and {len(bad) - 20} more problems"))
    raise InputError(problems)


def load_results(path: str | Path, option: str = "") -> dict[str, Any]:
    """Read and check a `dpctl run --json` file; InputError (positioned) when it is not one."""
    p = str(path)
    text = read_text(Path(path), MAX_RESULTS_BYTES, "JSON file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError([Problem(p, exc.lineno, exc.colno, option,
                                  f"not valid JSON: {exc.msg}")]) from None
    except RecursionError:
        raise InputError([Problem(p, 1, 1, option, "not valid JSON: nested too deeply")]
                         ) from None
    return check_results(doc, text, p)


# -- comparing -------------------------------------------------------------------------------

@dataclass(frozen=True)
class CriterionChange:
    """One criterion's normalised margin, then (baseline) and now; None where it is absent."""

    name: str
    old: float | None
    new: float | None
    old_passed: bool | None
    new_passed: bool | None
    tolerance: float

    @property
    def change(self) -> float | None:
        """now minus then (negative: worse); None when one side is missing or not a number."""
        if self.old is None or self.new is None or math.isnan(self.old) or math.isnan(self.new):
            return None
        return 0.0 if self.old == self.new else self.new - self.old  # inf == inf: no change

    @property
    def fell(self) -> bool:
        """The margin fell by more than the tolerance."""
        return self.change is not None and -self.change > self.tolerance

    @property
    def regressed(self) -> bool:
        return self.fell or (self.old_passed is True and self.new_passed is False)

    @property
    def status(self) -> str:
        if self.old is None:
            return "new"
        if self.new is None:
            return "removed"
        if self.regressed:
            return "REGRESSED"
        d = self.change
        if d is None:
            return "changed"
        return "better" if d > SAME else "worse" if d < -SAME else "same"

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "baseline_margin_normalised": self.old,
                "margin_normalised": self.new, "change": self.change,
                "baseline_passed": self.old_passed, "passed": self.new_passed,
                "status": self.status}


class MetricChange(NamedTuple):
    """One key metric, then and now."""

    name: str
    baseline: Any
    value: Any


@dataclass
class ScenarioChange:
    """One scenario against the baseline: `status` is 'compared', 'new' or 'missing'."""

    scenario: str
    file: str | None
    baseline_file: str | None
    status: str
    old_passed: bool | None = None
    new_passed: bool | None = None
    criteria: list[CriterionChange] = field(default_factory=list)
    metrics: list[MetricChange] = field(default_factory=list)

    @property
    def regressions(self) -> list[str]:
        """Why this scenario regressed (empty: it did not)."""
        out = []
        if self.old_passed is True and self.new_passed is False:
            out.append("passed in the baseline, fails now")
        out += [f"{c.name} margin fell {_pp(c.change)[1:]} (more than the tolerance, "
                f"{_tol(c.tolerance)})"
                for c in self.criteria if c.fell]
        return out

    @property
    def regressed(self) -> bool:
        return bool(self.regressions)

    @property
    def label(self) -> str:
        """'fig7 (scenarios/fig7.yaml)', with the baseline's file when it differs."""
        now, then = (None if f is None else relpath(f)
                     for f in (self.file, self.baseline_file))
        where = now or then or "?"
        if now is not None and then is not None and now != then:
            where += f"; baseline {then}"
        return f"{self.scenario} ({where})"

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "file": self.file,
                "baseline_file": self.baseline_file, "status": self.status,
                "baseline_passed": self.old_passed, "passed": self.new_passed,
                "regressed": self.regressed, "regressions": self.regressions,
                "criteria": [c.to_dict() for c in self.criteria],
                "metrics": [m._asdict() for m in self.metrics]}


@dataclass
class Comparison:
    """A run against its baseline (`compare`)."""

    baseline: str
    tolerance: float
    scenarios: list[ScenarioChange]

    @property
    def regressed(self) -> bool:
        return any(s.regressed for s in self.scenarios)

    def count(self, status: str) -> int:
        return sum(s.status == status for s in self.scenarios)

    def headline(self) -> str:
        n = self.count("compared")
        bad = [s for s in self.scenarios if s.regressed]
        word = "FAIL" if bad else "PASS"
        what = (f"{len(bad)} of {n} scenario(s) regressed" if bad
                else f"no regression in {n} scenario(s)")
        return (f"{word} against the baseline {self.baseline}: {what} (tolerance "
                f"{_tol(self.tolerance)}; {self.count('new')} new, "
                f"{self.count('missing')} missing)")

    def junit(self) -> dict[str, tuple[dict[str, str], list[str]]]:
        """Per scenario file of this run: its JUnit properties and its regressions."""
        out = {}
        for s in self.scenarios:
            if s.status != "missing" and s.file is not None:
                props = {"baseline_status": s.status,
                         "baseline_regressed": str(s.regressed).lower()}
                for k in s.criteria:
                    props |= {f"baseline_margin_normalised_{k.name}": _num(k.old),
                              f"margin_change_{k.name}": _num(k.change)}
                out[s.file] = (props, s.regressions)
        return out

    def markdown(self) -> str:
        """The comparison for GITHUB_STEP_SUMMARY: a row per changed criterion, new and missing
        scenarios, and the regressions."""
        icon = {"REGRESSED": "❌ regressed", "worse": "🔻 worse", "better": "🔺 better",
                "new": "🆕 new", "removed": "➖ removed", "changed": "changed"}
        rows = []
        for s in self.scenarios:
            label = md_cell(s.label)
            if s.status in ("new", "missing"):
                rows.append((label, "-", "-", "-", "-", icon.get(s.status, s.status)))
                continue
            rows += [(label, f"`{md_cell(k.name)}`", _pct(k.old), _pct(k.new), _pp(k.change),
                      icon.get(k.status, k.status)) for k in s.criteria if k.status != "same"]
            if s.old_passed and not s.new_passed:
                rows.append((label, "(verdict)", "pass", "fail", "-", "❌ regressed"))
        md = [f"### dpctl: against the baseline `{md_cell(self.baseline)}`", "",
              md_cell(self.headline()), "", "| scenario | criterion | baseline | now | change | |",
              "|---|---|---|---|---|---|", *(f"| {' | '.join(r)} |" for r in rows)]
        return "\n".join(md) + "\n\n"

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.baseline, "tolerance": self.tolerance,
                "regressed": self.regressed, "compared": self.count("compared"),
                "new": self.count("new"), "missing": self.count("missing"),
                "scenarios": [s.to_dict() for s in self.scenarios]}


def _entries(doc: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every scenario of a results document: results, then errors and skipped (not run)."""
    out = [dict(e) for e in doc["results"]]
    for key in ("errors", "skipped"):
        out += [{"scenario": e["scenario"], "file": e.get("file"), "passed": False,
                 "criteria": [], "metrics": {}, "not_run": key} for e in doc.get(key, [])]
    return out


def _key(e: Mapping[str, Any]) -> tuple[str, str | None]:
    f = e.get("file")
    return str(e["scenario"]), None if f is None else relpath(f)


def _pair(old: list[dict[str, Any]], new: list[dict[str, Any]]
          ) -> tuple[list[tuple[dict[str, Any], dict[str, Any]]], list[Any], list[Any]]:
    """(matched pairs, new only, baseline only): by name and file, then by a name left once
    on each side."""
    by_key: dict[tuple[str, str | None], dict[str, Any]] = {}
    for e in old:
        by_key.setdefault(_key(e), e)
    pairs, rest_new = [], []
    for e in new:
        o = by_key.pop(_key(e), None)
        (pairs.append((o, e)) if o is not None else rest_new.append(e))
    rest_old = list(by_key.values())

    def once(entries: list[Any]) -> dict[str, Any]:  # name -> entry, for names found once
        counts = Counter(str(e["scenario"]) for e in entries)
        return {str(e["scenario"]): e for e in entries if counts[str(e["scenario"])] == 1}

    o1, n1 = once(rest_old), once(rest_new)
    for name in [n for n in n1 if n in o1]:
        pairs.append((o1[name], n1[name]))
        rest_old.remove(o1[name])
        rest_new.remove(n1[name])
    return pairs, rest_new, rest_old


def _criteria(old: Mapping[str, Any], new: Mapping[str, Any], tol: float
              ) -> list[CriterionChange]:
    o = {c["name"]: (float(c["margin_normalised"]), c["passed"]) for c in old.get("criteria", [])}
    n = {c["name"]: (float(c["margin_normalised"]), c["passed"]) for c in new.get("criteria", [])}
    out = []
    for name in {**n, **o}:  # the current run's order, then the baseline's removed criteria
        (old_m, old_p), (new_m, new_p) = o.get(name, (None, None)), n.get(name, (None, None))
        out.append(CriterionChange(name, old_m, new_m, old_p, new_p, tol))
    return out


def _metrics(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[MetricChange]:
    o, n = old.get("metrics") or {}, new.get("metrics") or {}
    return [MetricChange(k, o.get(k), n.get(k)) for k in KEY_METRICS if k in o or k in n]


def compare(baseline: Mapping[str, Any], current: Mapping[str, Any], tolerance: float,
            baseline_name: str = "baseline") -> Comparison:
    """Compare two checked results documents (`load_results`, `dpctl.ci.results_document`).

    Parameters
    ----------
    baseline, current : mapping
        The earlier and the new `dpctl run --json` documents.
    tolerance : float
        How far a normalised margin may fall before it is a regression (0.05: 5 % of the
        criterion's limit).
    baseline_name : str
        How the baseline is named in the output (its file).

    Returns
    -------
    Comparison
    """
    pairs, only_new, only_old = _pair(_entries(baseline), _entries(current))
    out = []
    for o, n in pairs:
        out.append(ScenarioChange(
            str(n["scenario"]), n.get("file"), o.get("file"), "compared", o["passed"],
            n["passed"], _criteria(o, n, tolerance), _metrics(o, n)))
    out += [ScenarioChange(str(n["scenario"]), n.get("file"), None, "new", None, n["passed"],
                           _criteria({}, n, tolerance)) for n in only_new]
    out += [ScenarioChange(str(o["scenario"]), None, o.get("file"), "missing", o["passed"])
            for o in only_old]
    return Comparison(baseline_name, tolerance, out)


# -- wording ---------------------------------------------------------------------------------

def _pct(v: float | None, unit: str = " %") -> str:
    """A normalised margin as a percentage of the limit ('+4.86 %', '+inf'), or with
    unit=' pp' a change of one in percentage points ('-46.8 pp', '-inf pp')."""
    if v is None or math.isnan(v):
        return "n/a"
    return f"{100 * v:+.3g}" + ("" if math.isinf(v) and unit == " %" else unit)


def _pp(v: float | None) -> str:
    return _pct(v, " pp")


def _tol(v: float) -> str:
    """A tolerance in percentage points of the limit: '5 pp'."""
    return f"{100 * v:.3g} pp"


def _num(v: Any, fmt: str = ".6g") -> str:
    return "n/a" if v is None else f"{v:{fmt}}" if isinstance(v, float) else str(v)


def _metric_lines(changes: Iterable[MetricChange]) -> list[str]:
    """The key metrics that changed, 'name then -> now', wrapped between metrics."""
    items = [f"{m.name}\xa0{_num(m.baseline, '.4g')}\xa0->\xa0{_num(m.value, '.4g')}"
             for m in changes if m.baseline != m.value]  # no-break spaces: wrapped between
    return [ln.replace("\xa0", " ") for ln in textwrap.wrap(
        ", ".join(items), 98, initial_indent="    metrics: ", subsequent_indent="      ",
        break_long_words=False, break_on_hyphens=False)]


def lines(c: Comparison) -> list[str]:
    """The terminal table: per scenario the criteria whose margin changed (then, now, change in
    percentage points of the limit), the key metrics that changed, and a headline."""
    out = [f"against the baseline {c.baseline} (normalised margins in % of each limit, "
           f"changes in percentage points; tolerance {_tol(c.tolerance)}):"]
    for s in c.scenarios:
        if s.status != "compared":
            out.append(f"  {s.status:<8} {s.label}: " + (
                "not in the baseline" if s.status == "new" else "in the baseline, not in this run"))
            continue
        changed = [k for k in s.criteria if k.status != "same"]
        same = len(s.criteria) - len(changed)
        out.append(f"  {s.label}: " + (
            ("passed then, fails now; " if s.old_passed and not s.new_passed else "")
            + (f"{len(changed)} criteria changed, {same} unchanged" if changed
               else f"{same} criteria unchanged")))
        w = max((len(k.name) for k in changed), default=0)
        out += [f"    {k.name:<{w}}  {_pct(k.old):>9} -> {_pct(k.new):>9}  "
                f"{_pp(k.change):>10}  {k.status}" for k in changed]
        out += _metric_lines(s.metrics)
    out += [f"  REGRESSED {s.label}: {why}" for s in c.scenarios for why in s.regressions]
    return [*out, c.headline()]
