"""Text forms of a report: terminal lines, a Markdown page, a self-contained HTML page, JSON.

Each takes `Section`s (one per log: its `Recheck` and the figures written for it). None of this
imports matplotlib; the figures are files by the time they get here.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from dpctl import __version__, criteria
from dpctl import metrics as MX
from dpctl.github import md_cell
from dpctl.report.recompute import Recheck
from dpctl.summary import describe, metric_lines
from dpctl.units import unit_from_name

STATUS_WORDS = {
    "agree": "agrees", "limited": "agrees (the log's value is a lower bound or estimate)",
    "unconfirmed": "UNCONFIRMED (log too coarse)", "mismatch": "MISMATCH",
    "new": "MISMATCH (not judged at run time)", "missing": "MISMATCH (not judged from the log)",
}
METRIC_WORDS = {
    "equal": "equal", "close": "equal (float rounding)", "lower": "lower bound",
    "upper": "upper bound", "approx": "estimate",
    "mismatch": "MISMATCH", "n/a": "not in the log",
}


def metric_unit(name: str) -> str:
    """'m' for 'rms_error_m', '' for a count or a fraction: the registry's unit, else the
    name's suffix (a metric of a newer dpctl)."""
    unit = MX.BY_NAME[name].unit if name in MX.BY_NAME else unit_from_name(name) or ""
    return "" if unit == "1" else unit


FIGURE_CAPTIONS = {
    "path": "Path in the x-y plane, coloured by mode, with the goal ball B(0, r0), the ε ring, "
            "the start pose, heading arrows and the current's direction; right: near the goal.",
    "error": "Position error e(t) = |r| with r0 and ε (as the paper's figures (c)); right: "
             "the time after the entry into B(0, r0).",
    "states": "The six states x, y, ψ, u_r, v_r, r against time, shaded by mode (as the "
              "paper's figures (a)); dashed: the desired u_rd and r_d.",
    "modes": "Mode timeline σ(t).",
    "torques": "Control inputs τ_u and τ_r, shaded by mode, with ± their peak in the run "
               "(dashed: the commanded value where actuator limits acted).",
}


@dataclass
class Section:
    """One log's part of a report."""

    id: str
    recheck: Recheck
    figures: dict[str, dict[str, Path]] = field(default_factory=dict)  # kind -> fmt -> path

    @property
    def name(self) -> str:
        return self.recheck.scenario.name


def num(v: Any, unit: str = "", digits: int = 4) -> str:
    if v is None or isinstance(v, str):
        return "n/a" if v is None else v
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, dict):
        return ", ".join(f"{k}: {num(x, unit, digits)}" for k, x in v.items()) or "none"
    if not isinstance(v, int) and not math.isfinite(v):
        return "n/a"
    return f"{v if isinstance(v, int) else format(v, f'.{digits}g')}{' ' + unit if unit else ''}"


def criterion_unit(name: str) -> str:
    """A criterion's unit; a criterion stored by another dpctl and unknown here has none."""
    c = criteria.BY_NAME.get(name)
    return "" if c is None else c.unit


def percent(v: float | None) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{100 * v:+.3g} %"


def margin_text(c: Any) -> str:
    """'+0.0097 m (+4.86 %)' for a CriterionCheck."""
    if c.margin is None:
        return "n/a"
    unit = criterion_unit(c.name)
    return f"{c.margin:+.4g}{' ' + unit if unit else ''} ({percent(c.margin_normalised)})"


def _word(passed: bool) -> str:
    return "PASS" if passed else "FAIL"


def _run_text(c: Any, paren: bool) -> str:
    """A criterion's stored value and result: '0.19 m PASS' (or '(PASS)')."""
    if c.stored_passed is None:
        return "n/a"
    word = _word(c.stored_passed)
    return f"{num(c.stored_value, criterion_unit(c.name))} {f'({word})' if paren else word}"


def agreement_text(rc: Recheck) -> str:
    if rc.mismatches:
        return f"DISAGREES with the run ({', '.join(rc.mismatches)})"
    if not rc.agrees:
        return "cannot confirm every criterion (log too coarse)"
    stored = _word(rc.stored_passed)
    if all(c.status == "agree" for c in rc.criterion_checks):
        return f"agrees exactly with the verdict stored at run time ({stored})"
    return (f"agrees with the verdict stored at run time ({stored}); some values from the log "
            "are lower bounds")


def rate_text(rc: Recheck) -> str:
    log = rc.log
    if log.full_rate:
        return f"full-rate log ({log.log_rate_hz:g} Hz, every step)"
    return f"decimated log ({log.log_rate_hz:g} Hz, every {log.log_every_steps} steps)"


# -- terminal --------------------------------------------------------------------------------

def terminal_lines(rc: Recheck, quiet: bool = False) -> list[str]:
    """What `dpctl report` prints for one log."""
    s = rc.scenario
    log = rc.log
    if quiet:
        extra = "" if rc.passed else f" ({', '.join(rc.verdict.failed + rc.mismatches)})"
        return [f"{_word(rc.passed)} {s.name}{extra} (margin {percent(rc.verdict.margin)} on "
                f"{rc.verdict.tightest})  [{log.path}]"]
    words = {"lower": " (lower bound)", "upper": " (upper bound)", "approx": " (estimate)"}
    bounds = {c.name: words.get(c.status, "") for c in rc.metric_checks}

    writer = log.info.get("dpctl_version", "?")
    lines = [f"{s.name}  ({log.path}; written by dpctl {writer}; {rate_text(rc)})",
             f"  scenario: {s.description or s.name}; {describe(s)}"]
    lines += metric_lines(rc.metrics, lambda key: bounds.get(key, ""))
    lines += [f"  {_word(c.passed)} {c.name:<16} log {num(c.value, criterion_unit(c.name))}"
              f" | run {_run_text(c, False)} | margin {margin_text(c)} | "
              f"{STATUS_WORDS[c.status]}" for c in rc.criterion_checks]
    n_eq = sum(c.status in ("equal", "close") for c in rc.metric_checks)
    lower = [c.name for c in rc.metric_checks if c.status in ("lower", "upper", "approx")]
    bad = [c.name for c in rc.metric_checks if c.status == "mismatch"]
    lines.append(f"  metrics vs run: {n_eq} equal"
                 + (f", bounds or estimates: {', '.join(lower)}" if lower else "")
                 + (f", MISMATCH: {', '.join(bad)}" if bad else ""))
    lines += [f"  note: {n}" for n in rc.verdict.notes]
    lines += [f"  log: {n}" for n in rc.notes]
    lines.append(f"{_word(rc.passed)} {s.name} (recomputed from the log; {agreement_text(rc)}; "
                 f"margin {percent(rc.verdict.margin)})")
    return lines


# -- JSON ------------------------------------------------------------------------------------

def json_safe(v: Any) -> Any:
    """`v` with every NaN and infinity as None (strict JSON has neither), tuples as lists."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_safe(x) for x in v]
    return v


def result_json(rc: Recheck) -> dict[str, Any]:
    """One log's entry: the fields of `dpctl run --json`, plus what the run stored and how the
    two compare."""
    d = rc.verdict.to_dict()
    log = rc.log
    return json_safe({
        "scenario": rc.scenario.name,
        "file": f"{log.path}#scenario.yaml",
        "passed": rc.passed,
        "margin": d["margin"],
        "criteria": d["criteria"],
        "notes": d["notes"],
        "metrics": rc.metrics,
        "log": str(log.path),
        "stored": {
            "passed": bool(log.stored_verdict.get("passed")),
            "margin": log.stored_verdict.get("margin"),
            "criteria": log.stored_verdict.get("criteria", []),
            "notes": log.stored_verdict.get("notes", []),
            "metrics": log.stored_metrics,
        },
        "agrees": rc.agrees,
        "mismatches": rc.mismatches,
        "full_rate": log.full_rate,
        "log_rate_hz": log.log_rate_hz,
        "criterion_checks": [asdict(c) for c in rc.criterion_checks],
        "metric_checks": [asdict(c) for c in rc.metric_checks],
        "report_notes": rc.notes,
        "written_by": log.info.get("dpctl_version"),
    })


def json_document(sections: list[Section]) -> dict[str, Any]:
    """The document `dpctl report --format json` writes (the shape of `dpctl run --json`)."""
    return {
        "dpctl_version": __version__,
        "passed": all(s.recheck.passed for s in sections),
        "results": [result_json(s.recheck) for s in sections],
    }


def json_text(sections: list[Section]) -> str:
    return json.dumps(json_document(sections), indent=2) + "\n"


# -- Markdown --------------------------------------------------------------------------------

_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+!|~>-])")


def md_text(v: Any) -> str:
    """Text from a file (a scenario's description, ...) as inert Markdown: HTML escaped (no
    <script> or onerror= reaches the page), Markdown punctuation backslashed, one line."""
    text = html.escape(str(v), quote=False).replace("\r", " ").replace("\n", " ")
    return _MD_SPECIAL.sub(r"\\\1", text)


def md_fence(text: str) -> str:
    """A fence longer than any run of backticks in text (the text cannot close it)."""
    runs = [len(r) for r in re.findall(r"`+", text)]
    return "`" * max(3, max(runs, default=0) + 1)


def _md_table(head: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(md_cell(html.escape(str(c), quote=False)) for c in r) + " |"
            for r in rows]
    return out + [""]


def criteria_rows(rc: Recheck) -> list[list[str]]:
    return [[c.name, num(c.limit, criterion_unit(c.name)), _run_text(c, True),
             f"{num(c.value, criterion_unit(c.name))} ({_word(c.passed)})", margin_text(c),
             STATUS_WORDS[c.status]] for c in rc.criterion_checks]


def metric_rows(rc: Recheck) -> list[list[str]]:
    return [[c.name, num(c.stored, metric_unit(c.name)), num(c.recomputed, metric_unit(c.name)),
             c.kind, METRIC_WORDS[c.status] + (f": {c.note}" if c.note and c.status not in (
                 "equal", "n/a") else "")] for c in rc.metric_checks]


CRIT_HEAD = ["criterion", "limit", "run (stored)", "from the log", "margin (from the log)",
             "agreement"]
METRIC_HEAD = ["metric", "run (stored)", "from the log", "kind", "agreement"]


def _rel(p: Path, base: Path) -> str:
    try:
        return p.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return p.resolve().as_posix()


def summary_rows(sections: list[Section]) -> list[list[str]]:
    return [[sec.id, _word(rc.passed), percent(rc.verdict.margin), "yes" if rc.agrees else "NO",
             num(rc.metrics["t_entry_s"], "s"), num(rc.metrics["eps_after_entry_m"], "m"),
             str(rc.metrics["switches"]),
             "full" if rc.log.full_rate else f"{rc.log.log_rate_hz:g} Hz"]
            for sec in sections for rc in (sec.recheck,)]


SUMMARY_HEAD = ["run", "verdict", "margin", "agrees with run", "entry", "eps after entry",
                "switches", "log rate"]


def _intro(sections: list[Section]) -> str:
    ok = sum(s.recheck.passed for s in sections)
    return (f"{len(sections)} log(s), {ok} pass (verdicts recomputed from the logged samples "
            f"by dpctl {__version__}).")


def _facts(rc: Recheck, code: Any, bold: Any, esc: Any) -> list[str]:
    """The log, the scenario and the verdict of a section, in the page's markup."""
    s = rc.scenario
    return [f"log: {code(rc.log.path)} (written by dpctl "
            f"{esc(rc.log.info.get('dpctl_version', '?'))}; {esc(rate_text(rc))})",
            f"scenario {code(s.name)}: {esc(describe(s))}, r0 = {s.controller.r0_m:g} m, "
            f"ε = {s.eps_m:g} m",
            f"verdict recomputed from the log: {bold(_word(rc.passed))}, "
            f"{esc(agreement_text(rc))}; margin {esc(percent(rc.verdict.margin))} "
            f"(on {esc(rc.verdict.tightest)})"]


def markdown_page(sections: list[Section], out_dir: Path,
                  overlay: dict[str, Path] | None = None) -> str:
    """The report as Markdown; figure links are relative to `out_dir`."""
    lines = ["# dpctl report", "", _intro(sections), ""]
    if len(sections) > 1:
        lines += _md_table(SUMMARY_HEAD, summary_rows(sections))
    if overlay:
        lines += [f"![position error of every run]({_rel(overlay['png'], out_dir)})", "",
                  "Position error e(t) of every run.", ""]
    for sec in sections:
        rc = sec.recheck
        s = rc.scenario
        lines += [f"## {sec.id}: {_word(rc.passed)}", ""]
        if s.description:
            lines += [f"*{md_text(s.description)}*", ""]
        lines += [f"- {f}" for f in _facts(rc, lambda v: f"`{v}`", lambda v: f"**{v}**",
                                             str)] + [""]
        lines += ["### Criteria", ""] + _md_table(CRIT_HEAD, criteria_rows(rc))
        notes = rc.verdict.notes + rc.notes
        if notes:
            lines += [f"- {n}" for n in notes] + [""]
        lines += ["### Figures", ""]
        for kind, paths in sec.figures.items():
            lines += [f"![{kind}]({_rel(paths['png'], out_dir)})", "",
                      f"{FIGURE_CAPTIONS.get(kind, kind)} ([SVG]({_rel(paths['svg'], out_dir)}))",
                      ""]
        lines += ["### Metrics", ""] + _md_table(METRIC_HEAD, metric_rows(rc))
        fence = md_fence(rc.log.scenario_text)
        lines += ["<details><summary>scenario.yaml (attached to the log)</summary>", "",
                  f"{fence}yaml", rc.log.scenario_text.rstrip("\n"), fence, "", "</details>",
                  ""]
    return "\n".join(lines)


# -- HTML ------------------------------------------------------------------------------------

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1180px;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1, h2, h3 { line-height: 1.2; } h2 { border-bottom: 1px solid #ddd; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: 0.92em; }
th, td { border: 1px solid #ddd; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f4f4f4; }
.pass { color: #1a7f37; font-weight: 600; } .fail { color: #cf222e; font-weight: 600; }
.bad { background: #ffebe9; } figure { margin: 1em 0 1.6em; }
figure img { width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: .9em; color: #555; } pre { background: #f6f8fa; padding: .8em;
overflow-x: auto; } code { font-size: .92em; }
"""


def _h(v: Any) -> str:
    return html.escape(str(v), quote=True)


def _cell_class(c: str) -> str:
    for word in ("PASS", "FAIL"):
        if c.endswith(f"({word})") or c == word:
            return f' class="{word.lower()}"'
    return ""


def _html_table(head: list[str], rows: list[list[Any]]) -> str:
    out = ["<table><thead><tr>" + "".join(f"<th>{_h(c)}</th>" for c in head) + "</tr></thead>",
           "<tbody>"]
    for r in rows:
        bad = any(("MISMATCH" in str(c) or "UNCONFIRMED" in str(c)) for c in r)
        cells = "".join(f"<td{_cell_class(str(c))}>{_h(c)}</td>" for c in r)
        out.append(('<tr class="bad">' if bad else "<tr>") + cells + "</tr>")
    return "\n".join(out + ["</tbody></table>"])


def figure_html(paths: dict[str, Path], alt: str, caption: str) -> str:
    """A `<figure>` holding the figure's SVG as data: vector (sharp at any zoom and on high-DPI
    screens) and self-contained (no file next to the page is needed)."""
    data = base64.b64encode(Path(paths["svg"]).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_h(alt)}" src="data:image/svg+xml;base64,{data}">'
            f"<figcaption>{_h(caption)}</figcaption></figure>")


def html_document(title: str, body: list[str]) -> str:
    """A self-contained page in the report's style: `title`, then the parts of `body`."""
    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_h(title)}</title><style>{CSS}</style></head><body>", f"<h1>{_h(title)}</h1>",
        *body, "</body></html>"]) + "\n"


def html_page(sections: list[Section], overlay: dict[str, Path] | None = None) -> str:
    """The report as one self-contained HTML page (figures embedded as SVG data)."""
    parts = [f"<p>{_h(_intro(sections))}</p>"]
    if len(sections) > 1:
        parts.append(_html_table(SUMMARY_HEAD, summary_rows(sections)))
    if overlay:
        parts.append(figure_html(overlay, "position error of every run",
                                 "Position error e(t) of every run."))
    for sec in sections:
        rc = sec.recheck
        s = rc.scenario
        word = _word(rc.passed)
        parts.append(f'<h2 id="{_h(sec.id)}">{_h(sec.id)}: <span class="{word.lower()}">'
                     f"{word}</span></h2>")
        if s.description:
            parts.append(f"<p><em>{_h(s.description)}</em></p>")
        parts.append("<ul>" + "".join(f"<li>{f}</li>" for f in _facts(
            rc, lambda v: f"<code>{_h(v)}</code>", lambda v: f"<strong>{v}</strong>", _h))
            + "</ul>")
        parts += ["<h3>Criteria</h3>", _html_table(CRIT_HEAD, criteria_rows(rc))]
        notes = rc.verdict.notes + rc.notes
        if notes:
            parts.append("<ul>" + "".join(f"<li>{_h(n)}</li>" for n in notes) + "</ul>")
        parts.append("<h3>Figures</h3>")
        for kind, paths in sec.figures.items():
            parts.append(figure_html(paths, kind, FIGURE_CAPTIONS.get(kind, kind)))
        parts += ["<h3>Metrics</h3>", _html_table(METRIC_HEAD, metric_rows(rc))]
        parts.append("<details><summary>scenario.yaml (attached to the log)</summary>"
                     f"<pre><code>{_h(rc.log.scenario_text)}</code></pre></details>")
    return html_document("dpctl report", parts)
