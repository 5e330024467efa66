"""Robustness maps of a finished sweep: heatmaps over two axes, line plots over one, a pass-rate
table per axis value and the worst cases with the command that replays each.

`sweep_report(sweep_dir, out_dir, fmt)` is what `dpctl report SWEEP_DIR` calls for a folder
holding `results.parquet`. matplotlib (Agg) is imported here only.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem

METRIC_LABELS = {
    "eps_after_entry_m": "eps (max |r| after entry), m",
    "t_entry_s": "entry time into B(0, r0), s",
    "final_error_m": "final position error, m",
    "max_error_m": "max position error, m",
    "switches": "mode switches",
    "pass": "pass rate",
}
MAX_CATEGORIES = 40  # numeric axes with more distinct values are binned
N_BINS = 12


# -- loading ---------------------------------------------------------------------------------

def _load(sweep_dir: Path) -> tuple[Any, dict[str, Any], Any]:
    """The results table, its metadata and the sweep's report settings."""
    import pyarrow.parquet as pq

    from dpctl.sweep.models import ReportSpec, SweepFile

    path = sweep_dir / "results.parquet"
    if not path.exists():
        raise InputError([Problem(str(sweep_dir), 1, 1, "", (
            "holds no results.parquet (not a finished sweep; finish it with dpctl sweep FILE "
            "--out DIR --resume)"))])
    try:
        table = pq.read_table(path)
    except Exception as exc:
        raise InputError([Problem(str(path), 1, 1, "", f"unreadable Parquet file: {exc}")]
                         ) from None
    raw = (table.schema.metadata or {}).get(b"dpctl.sweep")
    if raw is None:
        raise InputError([Problem(str(path), 1, 1, "", "not a dpctl sweep table")])
    try:
        meta = json.loads(raw)
    except ValueError:
        meta = None
    if not isinstance(meta, dict) or not all(
            isinstance(a, str) for a in [*meta.get("axes", []), *meta.get("json_axes", [])]):
        raise InputError([Problem(str(path), 1, 1, "", "corrupted: its dpctl.sweep metadata "
                                  "is not a mapping with a list of axis names")])
    _check_columns(path, table)
    spec = ReportSpec()
    defn = sweep_dir / "sweep.yaml"
    if defn.exists():
        import yaml

        try:
            spec = SweepFile.model_validate(yaml.safe_load(defn.read_text("utf-8"))).sweep.report
        except Exception:  # an edited definition: fall back to automatic choices
            spec = ReportSpec()
    return table, meta, spec


#: columns the report reads, and the Arrow type test each must pass
REQUIRED_COLUMNS = {
    "index": "integer", "name": "string", "scenario_id": "string", "passed": "boolean",
    "failed": "list", "eps_after_entry_m": "floating", "eps_limit_m": "floating",
    "t_entry_s": "floating", "final_error_m": "floating", "max_error_m": "floating",
    "switches": "integer", "diverged": "boolean", "scenario_json": "string",
}


def _check_columns(path: Path, table: Any) -> None:
    """Every column the report reads is there with its type (an edited table: exit 2)."""
    import pyarrow.types as pt

    tests = {"integer": pt.is_integer, "string": pt.is_string, "boolean": pt.is_boolean,
             "list": pt.is_list, "floating": pt.is_floating}
    problems = []
    for col, kind in REQUIRED_COLUMNS.items():
        if col not in table.column_names:
            problems.append(f"lacks the column '{col}'")
        elif not tests[kind](table.schema.field(col).type):
            problems.append(f"column '{col}' is {table.schema.field(col).type}, not {kind}")
    if problems:
        raise InputError([Problem(str(path), 1, 1, "", f"not a dpctl sweep table: {p}")
                          for p in problems])


# -- axes and aggregation ------------------------------------------------------------------------

class AxisView:
    """An axis as plot categories: its distinct values, or bins of a continuous axis."""

    def __init__(self, name: str, column: list[Any], numeric: bool):
        self.name = name
        self.numeric = numeric
        distinct = sorted(set(column), key=_sort_key)
        self.binned = numeric and len(distinct) > MAX_CATEGORIES
        if self.binned:
            lo, hi = min(column), max(column)
            width = (hi - lo) / N_BINS or 1.0
            self.edges = [lo + k * width for k in range(N_BINS + 1)]
            self.codes = [min(int((v - lo) / width), N_BINS - 1) for v in column]
            self.labels = [f"{self.edges[k]:.3g}..{self.edges[k + 1]:.3g}"
                           for k in range(N_BINS)]
            self.centers = [(self.edges[k] + self.edges[k + 1]) / 2 for k in range(N_BINS)]
        else:
            pos = {v: i for i, v in enumerate(distinct)}
            self.codes = [pos[v] for v in column]
            self.labels = [_label(v) for v in distinct]
            self.centers = distinct if numeric else list(range(len(distinct)))

    @property
    def size(self) -> int:
        return len(self.labels)


def _sort_key(v: Any) -> tuple[int, Any]:
    if isinstance(v, bool):
        return (0, int(v))
    if isinstance(v, int | float):
        return (1, v)
    return (2, str(v))


def _label(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, str) and v.startswith("{"):
        try:
            d = json.loads(v)
            return ", ".join(f"{k}={x}" for k, x in d.items())
        except ValueError:
            return v
    return str(v)


def _metric_values(cols: dict[str, list[Any]], metric: str) -> list[float]:
    if metric == "pass":
        return [1.0 if p else 0.0 for p in cols["passed"]]
    return [math.nan if v is None else float(v) for v in cols[metric]]


def _agg(vals: list[float], how: str) -> float:
    import numpy as np

    a = np.asarray([v for v in vals if not math.isnan(v)])
    if a.size == 0:
        return math.nan
    return float({"max": np.max, "min": np.min, "mean": np.mean, "median": np.median}[how](a))


# -- plots ---------------------------------------------------------------------------------------

def _heatmap(plt: Any, cols: dict[str, list[Any]], ax_x: AxisView, ax_y: AxisView, metric: str,
             how: str, title: str, eps_limit: float | None) -> Any:
    import numpy as np

    vals = _metric_values(cols, metric)
    how = "mean" if metric == "pass" else how
    cells: dict[tuple[int, int], list[float]] = {}
    never: dict[tuple[int, int], int] = {}
    for cx, cy, v in zip(ax_x.codes, ax_y.codes, vals, strict=True):
        cells.setdefault((cy, cx), []).append(v)
        if math.isnan(v):
            never[(cy, cx)] = never.get((cy, cx), 0) + 1
    grid = np.full((ax_y.size, ax_x.size), np.nan)
    for (cy, cx), vs in cells.items():
        grid[cy, cx] = _agg(vs, how)
    fig, axp = plt.subplots(figsize=(max(6.0, 0.28 * ax_x.size + 3), max(3.0, 0.45 * ax_y.size
                                                                         + 2)))
    cmap = plt.get_cmap("RdYlGn" if metric == "pass" else "viridis").with_extremes(
        bad="#bbbbbb")
    kw = {"vmin": 0.0, "vmax": 1.0} if metric == "pass" else {}
    im = axp.imshow(np.ma.masked_invalid(grid), aspect="auto", origin="lower", cmap=cmap,
                    interpolation="nearest", **kw)
    if metric == "eps_after_entry_m" and eps_limit is not None and np.isfinite(grid).any():
        bad = np.argwhere(np.nan_to_num(grid, nan=0.0) > eps_limit)
        for cy, cx in bad:
            axp.add_patch(plt.Rectangle((cx - 0.5, cy - 0.5), 1, 1, fill=False, ec="red", lw=1.2))
    for cy, cx in never:
        axp.text(cx, cy, "x", ha="center", va="center", fontsize=7, color="black")
    notes = []
    if never and metric != "pass":
        notes.append("x: some rows never entered B(0, r0) (not in the colour)")
    if metric == "eps_after_entry_m" and eps_limit is not None:
        notes.append(f"red frame: above the eps limit {eps_limit:g} m")
    if notes:
        fig.text(0.01, 0.01, "; ".join(notes), fontsize=7, color="#444444")
    step_x = max(1, ax_x.size // 18)
    axp.set_xticks(range(0, ax_x.size, step_x))
    axp.set_xticklabels(ax_x.labels[::step_x], rotation=60 if ax_x.size > 8 else 0,
                        fontsize=8, ha="right" if ax_x.size > 8 else "center")
    axp.set_yticks(range(ax_y.size))
    axp.set_yticklabels(ax_y.labels, fontsize=8)
    axp.set_xlabel(ax_x.name)
    axp.set_ylabel(ax_y.name)
    lab = METRIC_LABELS.get(metric, metric)
    cb = fig.colorbar(im, ax=axp)
    cb.set_label(lab if metric == "pass" else f"{how} {lab}")
    axp.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def _line(plt: Any, cols: dict[str, list[Any]], ax: AxisView, metric: str, title: str,
          eps_limit: float | None) -> Any:
    import numpy as np

    vals = _metric_values(cols, metric)
    groups: dict[int, list[float]] = {}
    passed: dict[int, list[bool]] = {}
    for c, v, p in zip(ax.codes, vals, cols["passed"], strict=True):
        groups.setdefault(c, []).append(v)
        passed.setdefault(c, []).append(bool(p))
    ks = sorted(groups)
    xs = [ax.centers[k] for k in ks]
    stats = []
    for k in ks:
        a = np.asarray([v for v in groups[k] if not math.isnan(v)])
        stats.append(np.percentile(a, [0, 10, 50, 90, 100]) if a.size else np.full(5, np.nan))
    s = np.asarray(stats)
    fig, axp = plt.subplots(figsize=(7.5, 4.0))
    axp.fill_between(xs, s[:, 0], s[:, 4], alpha=0.18, color="C0", label="min-max")
    axp.fill_between(xs, s[:, 1], s[:, 3], alpha=0.35, color="C0", label="10-90 %")
    axp.plot(xs, s[:, 2], "-o", color="C0", ms=3, label="median")
    if metric == "eps_after_entry_m" and eps_limit is not None:
        axp.axhline(eps_limit, color="red", ls="--", lw=1, label=f"eps limit {eps_limit:g} m")
    axp.set_xlabel(ax.name)
    axp.set_ylabel(METRIC_LABELS.get(metric, metric))
    if not ax.numeric:
        axp.set_xticks(xs)
        axp.set_xticklabels([ax.labels[k] for k in ks], fontsize=7, rotation=20, ha="right")
    tw = axp.twinx()
    tw.plot(xs, [sum(passed[k]) / len(passed[k]) for k in ks], ":", color="C2", lw=1.2,
            label="pass rate")
    tw.set_ylim(-0.02, 1.02)
    tw.set_ylabel("pass rate", color="C2")
    h1, l1 = axp.get_legend_handles_labels()
    h2, l2 = tw.get_legend_handles_labels()
    axp.legend(h1 + h2, l1 + l2, fontsize=7, loc="best")
    axp.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


# -- tables --------------------------------------------------------------------------------------

def per_axis_table(cols: dict[str, list[Any]], views: dict[str, AxisView]) -> list[dict[str, Any]]:
    """Pass rate and eps statistics per axis value (or bin)."""
    out = []
    eps = _metric_values(cols, "eps_after_entry_m")
    ent = _metric_values(cols, "t_entry_s")
    for name, v in views.items():
        for k in range(v.size):
            idx = [i for i, c in enumerate(v.codes) if c == k]
            if not idx:
                continue
            n_pass = sum(bool(cols["passed"][i]) for i in idx)
            out.append({
                "axis": name, "value": v.labels[k], "rows": len(idx), "passed": n_pass,
                "pass_rate": n_pass / len(idx),
                "median_eps_m": _agg([eps[i] for i in idx], "median"),
                "max_eps_m": _agg([eps[i] for i in idx], "max"),
                "median_entry_s": _agg([ent[i] for i in idx], "median"),
                "never_entered": sum(math.isnan(ent[i]) for i in idx),
            })
    return out


def _f(v: Any, fmt: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:{fmt}}"


def _auto_heatmaps(views: dict[str, AxisView]) -> list[tuple[str, str, str, str]]:
    ranked = sorted(views, key=lambda a: -views[a].size)
    if len(ranked) < 2:
        return []
    x, y = ranked[0], ranked[1]
    return [(x, y, "eps_after_entry_m", "max"), (x, y, "pass", "mean")]


# -- the report ----------------------------------------------------------------------------------

def sweep_report(sweep_dir: Path, out_dir: Path, fmt: str) -> list[str]:
    """Write robustness maps (PNG and SVG) and a summary into out_dir: `fmt` is md, html, json
    or several of them comma-separated ("md,html").

    Returns the lines to print on the terminal.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpctl.atomic import write_text_atomic
    from dpctl.sweep.replay import worst_rows, write_replays

    fmts = []
    for part in fmt.split(","):
        f = {"markdown": "md", "htm": "html"}.get(part.strip().lower(), part.strip().lower())
        if f not in ("md", "html", "json"):
            raise InputError([Problem("--format", 1, 1, "", f"unknown format '{part}' for a "
                                      "sweep report; choose md, html, json or several, "
                                      "comma-separated")])
        if f not in fmts:
            fmts.append(f)
    sweep_dir, out_dir = Path(sweep_dir), Path(out_dir)
    table, meta, spec = _load(sweep_dir)
    from dpctl.paths import safe_file_name

    # the name comes from the table: it names files only once made safe
    name = safe_file_name(meta.get("name", sweep_dir.name))
    axes = [a for a in meta.get("axes", []) if a in table.column_names]
    json_axes = set(meta.get("json_axes", []))
    out_dir.mkdir(parents=True, exist_ok=True)

    import pyarrow.types as pt

    needed = [*axes, "passed", "eps_after_entry_m", "t_entry_s", "final_error_m",
              "max_error_m", "switches", "eps_limit_m"]
    cols = {c: table[c].to_pylist() for c in needed}
    n = table.num_rows
    n_pass = sum(bool(p) for p in cols["passed"])
    views = {}
    for a in axes:
        typ = table.schema.field(a).type
        numeric = (pt.is_integer(typ) or pt.is_floating(typ)) and a not in json_axes
        views[a] = AxisView(a, cols[a], numeric)
    limits = {v for v in cols["eps_limit_m"] if v is not None}
    eps_limit = limits.pop() if len(limits) == 1 else None

    figures: list[tuple[str, str, str]] = []  # (file stem, title, kind)

    def save(fig: Any, stem: str, title: str) -> None:
        for ext in ("png", "svg"):
            fig.savefig(out_dir / f"{stem}.{ext}", dpi=130)
        plt.close(fig)
        figures.append((stem, title.replace("\n", " "), "figure"))

    hms = ([(h.x, h.y, h.metric, h.aggregate) for h in spec.heatmaps]
           if spec.heatmaps is not None else _auto_heatmaps(views))
    for i, (x, y, metric, how) in enumerate(hms, 1):
        if x not in views or y not in views or n == 0:
            continue
        agg = "pass rate" if metric == "pass" else f"{how} of {METRIC_LABELS[metric]}"
        title = f"{name}: {agg}"
        if len(axes) > 2:
            title += f"\n(each cell aggregates {', '.join(a for a in axes if a not in (x, y))})"
        save(_heatmap(plt, cols, views[x], views[y], metric, how, title, eps_limit),
             f"{name}-heatmap-{i}", title)
    lns = ([(ln.axis, ln.metric) for ln in spec.lines] if spec.lines is not None else
           [(a, "eps_after_entry_m") for a, v in views.items() if v.numeric])
    for i, (a, metric) in enumerate(lns, 1):
        if a not in views or n == 0:
            continue
        title = f"{name}: {METRIC_LABELS[metric]} vs {a}"
        save(_line(plt, cols, views[a], metric, title, eps_limit), f"{name}-line-{i}", title)

    per_axis = per_axis_table(cols, views)
    worst = worst_rows(table, spec.worst)
    write_replays(out_dir, name, worst, axes)
    replay = out_dir / "replay"
    worst_out = [{
        "index": r["index"], "name": r["name"], "scenario_id": r["scenario_id"],
        "values": {a: r[a] for a in axes}, "passed": r["passed"], "failed": r["failed"],
        "eps_after_entry_m": r["eps_after_entry_m"], "eps_limit_m": r["eps_limit_m"],
        "t_entry_s": r["t_entry_s"], "final_error_m": r["final_error_m"],
        "replay": f"dpctl run {replay / (safe_file_name(r['name']) + '.yaml')}",
    } for r in worst]
    summary = {
        "sweep": name, "dir": str(sweep_dir), "rows": n, "passed": n_pass,
        "pass_rate": n_pass / n if n else 1.0, "axes": axes, "per_axis": per_axis,
        "worst": worst_out, "figures": [f"{s}.png" for s, _, _ in figures],
    }

    written = []
    for f in fmts:
        text = (json.dumps(_no_nan(summary), indent=2) + "\n" if f == "json" else
                _markdown(summary, figures) if f == "md" else _html(summary, figures))
        written.append(write_text_atomic(out_dir / f"{name}-summary.{f}", text))

    lines = [f"{name}: {n_pass}/{n} scenarios passed ({100 * summary['pass_rate']:.1f}%)"]
    for a in axes:
        rates = [r for r in per_axis if r["axis"] == a]
        lo = min(rates, key=lambda r: r["pass_rate"]) if rates else None
        if lo is not None:
            lines.append(f"  {a}: {len(rates)} values, lowest pass rate "
                         f"{100 * lo['pass_rate']:.0f}% at {lo['value']}")
    if worst_out:
        lines.append(f"worst cases ({len(worst_out)}):")
        for w in worst_out:
            what = "failed " + ", ".join(w["failed"]) if w["failed"] else "passed"
            lines.append(f"  {'PASS' if w['passed'] else 'FAIL'} {w['name']} ({what}; eps "
                         f"{_f(w['eps_after_entry_m'])} m): {w['replay']}")
    lines.append(f"wrote {', '.join(str(w) for w in written)} and {len(figures)} figure(s) "
                 f"(PNG and SVG) in {out_dir}")
    return lines


def _no_nan(o: Any) -> Any:
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _no_nan(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_no_nan(v) for v in o]
    return o


def _markdown(s: dict[str, Any], figures: list[tuple[str, str, str]]) -> str:
    out = [f"# Sweep {s['sweep']}", "",
           f"{s['passed']}/{s['rows']} scenarios passed ({100 * s['pass_rate']:.1f}%). "
           f"Axes: {', '.join(s['axes'])}.", ""]
    for stem, title, _ in figures:
        out += [f"![{title}]({stem}.png)", ""]
    out += ["## Pass rate per axis value", "",
            "| axis | value | rows | passed | pass rate | median eps (m) | max eps (m) | "
            "median entry (s) | never entered |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in s["per_axis"]:
        out.append(f"| {r['axis']} | {r['value']} | {r['rows']} | {r['passed']} | "
                   f"{100 * r['pass_rate']:.1f}% | {_f(r['median_eps_m'])} | "
                   f"{_f(r['max_eps_m'])} | {_f(r['median_entry_s'], '.3f')} | "
                   f"{r['never_entered']} |")
    out += ["", "## Worst cases", ""]
    if s["worst"]:
        out += ["| row | values | result | eps (m) | entry (s) | replay |",
                "|---|---|---|---:|---:|---|"]
        for w in s["worst"]:
            vals = "<br>".join(f"{a} = {v}" for a, v in w["values"].items())
            res = "PASS" if w["passed"] else "FAIL " + ", ".join(w["failed"])
            out.append(f"| {w['name']} | {vals} | {res} | {_f(w['eps_after_entry_m'])} | "
                       f"{_f(w['t_entry_s'], '.3f')} | `{w['replay']}` |")
    else:
        out.append("(none)")
    return "\n".join(out) + "\n"


def _html(s: dict[str, Any], figures: list[tuple[str, str, str]]) -> str:
    e = html.escape
    out = ["<!doctype html><html><head><meta charset='utf-8'>",
           f"<title>Sweep {e(s['sweep'])}</title><style>body{{font-family:sans-serif;"
           "max-width:1100px;margin:auto}table{border-collapse:collapse}td,th{border:1px solid "
           "#ccc;padding:2px 6px;font-size:13px}code{font-size:12px}</style></head><body>",
           f"<h1>Sweep {e(s['sweep'])}</h1>",
           f"<p>{s['passed']}/{s['rows']} scenarios passed ({100 * s['pass_rate']:.1f}%). "
           f"Axes: {e(', '.join(s['axes']))}.</p>"]
    for stem, title, _ in figures:
        out.append(f"<figure><img src='{e(stem)}.svg' alt='{e(title)}' style='max-width:100%'>"
                   f"<figcaption>{e(title)}</figcaption></figure>")
    out.append("<h2>Pass rate per axis value</h2><table><tr><th>axis</th><th>value</th>"
               "<th>rows</th><th>passed</th><th>pass rate</th><th>median eps (m)</th>"
               "<th>max eps (m)</th><th>median entry (s)</th><th>never entered</th></tr>")
    for r in s["per_axis"]:
        out.append(f"<tr><td>{e(r['axis'])}</td><td>{e(str(r['value']))}</td><td>{r['rows']}"
                   f"</td><td>{r['passed']}</td><td>{100 * r['pass_rate']:.1f}%</td><td>"
                   f"{_f(r['median_eps_m'])}</td><td>{_f(r['max_eps_m'])}</td><td>"
                   f"{_f(r['median_entry_s'], '.3f')}</td><td>{r['never_entered']}</td></tr>")
    out.append("</table><h2>Worst cases</h2><table><tr><th>row</th><th>values</th>"
               "<th>result</th><th>eps (m)</th><th>entry (s)</th><th>replay</th></tr>")
    for w in s["worst"]:
        vals = "<br>".join(e(f"{a} = {v}") for a, v in w["values"].items())
        res = "PASS" if w["passed"] else "FAIL " + ", ".join(w["failed"])
        out.append(f"<tr><td>{e(w['name'])}</td><td>{vals}</td><td>{e(res)}</td><td>"
                   f"{_f(w['eps_after_entry_m'])}</td><td>{_f(w['t_entry_s'], '.3f')}</td>"
                   f"<td><code>{e(w['replay'])}</code></td></tr>")
    out.append("</table></body></html>")
    return "\n".join(out) + "\n"
