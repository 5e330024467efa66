"""Robustness maps of a finished sweep (`dpctl report SWEEP_DIR`): heatmaps, line plots, a
pass-rate table per axis value and the worst cases with their replay command, in the layout of
a run report. matplotlib (Agg) is imported here only."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from dpctl.errors import InputError, Problem
from dpctl.sweep.columns import axis_columns, axis_label, column_name, record_axis_value
from dpctl.sweep.stats import clopper_pearson, passed_text, rate_text
from dpctl.units import unit_from_name


def _unit(metric: str) -> str:
    return unit_from_name(metric) or ""


METRIC_LABELS = {
    "eps_after_entry_m": "ε after entry (max |r|) [m]",
    "t_entry_s": "entry time into B(0, r0) [s]",
    "final_error_m": "final position error [m]",
    "max_error_m": "max position error [m]",
    "switches": "mode switches",
    "pass": "pass rate",
}
#: the column holding each row's limit of a metric (the criterion the colour scale centres on)
METRIC_LIMITS = {"eps_after_entry_m": "eps_limit_m", "t_entry_s": "enter_limit_s"}
#: heatmaps are at most this wide [in]; cells print less when they get narrow
MAX_HEATMAP_WIDTH_IN = 14.0
#: a heatmap's colour scale ends at this many times the limit (cells beyond are marked)
OVER_LIMIT = 3.0
#: colours of the heatmaps: below the limit (good) to above it (bad), white at the limit
HEATMAP_COLORS = {"limit": "RdBu_r", "plain": "viridis", "pass": "RdYlGn",
                  "never": "#bbbbbb", "over": "#3d0016"}
#: what the interval after every pass rate is
CI_NOTE = ("Pass rates come with their exact (Clopper-Pearson) 95 % confidence interval: the "
           "rates of the sampled space that these rows cannot rule out.")
MAX_CATEGORIES = 40  # numeric axes with more distinct values are binned
N_BINS = 12


# -- loading ---------------------------------------------------------------------------------

def _load(sweep_dir: Path) -> tuple[Any, dict[str, Any], Any]:
    """The results table, its metadata and the sweep's report settings."""
    import pyarrow.parquet as pq

    from dpctl.sweep.models import ReportSpec, SweepFile

    path = sweep_dir / "results.parquet"
    if not path.exists():
        raise InputError([Problem.in_file(str(sweep_dir), (
            "holds no results.parquet (not a finished sweep; finish it with dpctl sweep FILE "
            "--out DIR --resume)"))])
    try:
        with pq.ParquetFile(path) as f:
            raw = (f.schema_arrow.metadata or {}).get(b"dpctl.sweep")
            try:
                meta = json.loads(raw) if raw is not None else None
            except ValueError:
                meta = None
            _check_size(path, f.metadata, meta)  # before a row is read
            table = f.read()
    except InputError:
        raise
    except Exception as exc:
        raise InputError([Problem.in_file(str(path), f"unreadable Parquet file: {exc}")]
                         ) from None
    if raw is None:
        raise InputError([Problem.in_file(str(path), "not a dpctl sweep table")])
    if not isinstance(meta, dict) or not all(
            isinstance(a, str) for a in [*meta.get("axes", []), *meta.get("json_axes", [])]):
        raise InputError([Problem.in_file(str(path), "corrupted: its dpctl.sweep metadata "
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


#: the most a results table may hold, uncompressed, for the report to read it [bytes]
MAX_TABLE_BYTES = 2 << 30


def _check_size(path: Path, md: Any, meta: Any) -> None:
    """Refuse a table whose footer (`md`, Parquet file metadata) claims too many rows or bytes,
    or other rows than its sweep's metadata."""
    from dpctl.sweep.models import MAX_ROWS

    n_rows = md.num_rows
    n_bytes = sum(md.row_group(g).total_byte_size for g in range(md.num_row_groups))
    claimed = meta.get("rows") if isinstance(meta, dict) else None
    why = None
    if n_rows > MAX_ROWS:
        why = f"holds {n_rows:,} rows, more than a sweep can have ({MAX_ROWS:,})"
    elif isinstance(claimed, int) and claimed != n_rows:
        why = f"holds {n_rows:,} rows where its sweep has {claimed:,}"
    elif n_bytes > MAX_TABLE_BYTES:
        why = (f"holds {n_bytes / 2**30:.1f} GiB of data uncompressed, more than the report "
               f"reads ({MAX_TABLE_BYTES / 2**30:.0f} GiB)")
    if why is not None:
        raise InputError([Problem.in_file(str(path), (
            f"{why}: not a table this sweep wrote; rerun the sweep (dpctl sweep FILE --out DIR"
            " --resume rewrites it from the chunk files)"))])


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


def _groups(keys: Any) -> dict[Any, list[int]]:
    """The row indices of each key (a cell, an axis code), in order."""
    out: dict[Any, list[int]] = {}
    for i, k in enumerate(keys):
        out.setdefault(k, []).append(i)
    return out


def _metric_values(cols: dict[str, list[Any]], metric: str) -> list[float]:
    if metric == "pass":
        return [1.0 if p else 0.0 for p in cols["passed"]]
    return [math.nan if v is None else float(v) for v in cols[metric]]


def _agg(vals: list[float], how: str) -> float:
    import numpy as np

    a = np.asarray([v for v in vals if not math.isnan(v)])
    if a.size == 0:
        return math.nan
    reduce: dict[str, Any] = {"max": np.max, "min": np.min, "mean": np.mean, "median": np.median}
    return float(reduce[how](a))


# -- plots ---------------------------------------------------------------------------------------

def heatmap_norm(limit: float | None, values: Any) -> Any:
    """The colour scale of a heatmap: with a limit, a `TwoSlopeNorm` from 0 to `OVER_LIMIT`
    times it, centred (white) on it, so closeness to failing reads at a glance and outliers do
    not stretch the scale; without, linear over the finite cell values (NaN: empty)."""
    import numpy as np
    from matplotlib.colors import Normalize, TwoSlopeNorm

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if limit is not None and limit > 0 and (finite.size == 0 or finite.min() >= 0):
        return TwoSlopeNorm(vcenter=limit, vmin=0.0, vmax=OVER_LIMIT * limit)
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)


def _cell_label(v: float, n_never: int, metric: str, limit: float | None,
                cell_in: tuple[float, float]) -> tuple[str, bool]:
    """What a cell of cell_in (width, height) inches prints, and whether it needs a corner
    mark for rows that never entered the ball."""
    full = cell_in[0] >= 0.42 and cell_in[1] >= 0.3
    if math.isnan(v):
        return ("never\nentered" if full else "×"), False
    near = limit is not None and limit > 0 and abs(v - limit) < 0.05 * limit
    value = (f"{100 * v:.0f}" + ("%" if full else "") if metric == "pass" else
             f"{v:.3g}" if near else f"{v:.2g}")
    if full:
        return value + (f"\n{n_never}×never" if n_never else ""), False
    return (value if cell_in[0] >= 0.25 else ""), n_never > 0


def _cell_text(ax: Any, cx: float, cy: float, text: str, rgba: Any, size: float) -> None:
    """A cell's value, black on light and white on dark colours."""
    r, g, b = rgba[:3]
    dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
    ax.text(cx, cy, text, ha="center", va="center", fontsize=size,
            color="white" if dark else "black")


def heatmap_figure(plt: Any, cols: dict[str, list[Any]], ax_x: AxisView, ax_y: AxisView,
                   metric: str, how: str, title: str, limit: float | None) -> Any:
    """`metric` (a key of `METRIC_LABELS`) aggregated by `how` (max, min, mean, median) over
    the cells of two axes, the colour scale centred on `limit` (`heatmap_norm`)."""
    import numpy as np
    from matplotlib.colors import Normalize, TwoSlopeNorm

    how = "mean" if metric == "pass" else how
    grid, never = _grid(cols, ax_x, ax_y, metric, how)
    width_in = min(MAX_HEATMAP_WIDTH_IN, max(6.0, 0.5 * ax_x.size + 3))
    height_in = max(3.0, 0.42 * ax_y.size + 2)
    fig, axp = plt.subplots(figsize=(width_in, height_in))
    norm = Normalize(0.0, 1.0) if metric == "pass" else heatmap_norm(limit, grid)
    centred = isinstance(norm, TwoSlopeNorm)
    cmap = plt.get_cmap(HEATMAP_COLORS["pass" if metric == "pass" else
                                       "limit" if centred else "plain"])
    cmap = cmap.with_extremes(bad=HEATMAP_COLORS["never"], over=HEATMAP_COLORS["over"])
    im = axp.imshow(np.ma.masked_invalid(grid), aspect="auto", origin="lower", cmap=cmap,
                    norm=norm, interpolation="nearest")
    over = np.nan_to_num(grid, nan=-np.inf) > norm.vmax
    if centred:  # a frame around every cell above the limit: the pass/fail edge stays crisp
        for cy, cx in np.argwhere(np.nan_to_num(grid, nan=-np.inf) > limit):
            axp.add_patch(plt.Rectangle((cx - 0.5, cy - 0.5), 1, 1, fill=False, ec="black",
                                        lw=1.0))
    cell_in = ((width_in - 3) / ax_x.size, (height_in - 2) / ax_y.size)
    _label_cells(axp, grid, never, over, cmap, norm, metric, limit if centred else None,
                 cell_in)
    notes = _heatmap_notes(metric, limit if centred else None, bool(over.any()), bool(never))
    if notes:
        fig.text(0.01, 0.005, "\n".join(notes), fontsize=7, color="#444444", va="bottom")
    _heatmap_axes(axp, ax_x, ax_y)
    lab = METRIC_LABELS.get(metric, metric)
    cb = fig.colorbar(im, ax=axp, extend="max" if over.any() else "neither",
                      pad=0.1 / width_in ** 0.5)
    cb.set_label(lab + " [%]" if metric == "pass" else f"{how} {lab}")
    if metric == "pass":
        from matplotlib.ticker import PercentFormatter

        cb.ax.yaxis.set_major_formatter(PercentFormatter(1.0, symbol=""))
    elif centred and limit is not None:
        cb.ax.axhline(limit, color="black", linewidth=1.2)
        ticks = [0.0, limit / 2, limit, 2 * limit, OVER_LIMIT * limit]
        cb.set_ticks(ticks, labels=[f"{t:.3g}" + (" limit" if t == limit else "")
                                    for t in ticks])
    axp.set_title(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.035 * len(notes), 1, 1))
    return fig


def _grid(cols: dict[str, list[Any]], ax_x: AxisView, ax_y: AxisView, metric: str,
          how: str) -> tuple[Any, dict[tuple[int, int], int]]:
    """Every cell's aggregate (NaN: no value) and, per cell, its rows without a value."""
    import numpy as np

    vals = _metric_values(cols, metric)
    grid = np.full((ax_y.size, ax_x.size), np.nan)
    never: dict[tuple[int, int], int] = {}
    for cell, idx in _groups(zip(ax_y.codes, ax_x.codes, strict=True)).items():
        grid[cell] = _agg([vals[i] for i in idx], how)
        if n_never := sum(math.isnan(vals[i]) for i in idx):
            never[cell] = n_never
    return grid, never


def _label_cells(axp: Any, grid: Any, never: dict[tuple[int, int], int], over: Any, cmap: Any,
                 norm: Any, metric: str, limit: float | None,
                 cell_in: tuple[float, float]) -> None:
    """Print each cell's label, readable on its colour."""
    from matplotlib.colors import to_rgba

    size = 7 if cell_in[0] >= 0.42 else 6
    for cy in range(grid.shape[0]):
        for cx in range(grid.shape[1]):
            v = grid[cy, cx]
            n_never = never.get((cy, cx), 0)
            if math.isnan(v) and not n_never:
                continue  # an empty cell
            rgba = (to_rgba(HEATMAP_COLORS["never"]) if math.isnan(v) else
                    to_rgba(HEATMAP_COLORS["over"]) if over[cy, cx] else cmap(norm(v)))
            text, corner = _cell_label(v, n_never, metric, limit, cell_in)
            if text:
                _cell_text(axp, cx, cy, text, rgba, size)
            if corner:
                _cell_text(axp, cx + 0.32, cy + 0.3, "×", rgba, size - 1)


def _heatmap_notes(metric: str, limit: float | None, over: bool, never: bool) -> list[str]:
    """The key under a heatmap."""
    notes = []
    if metric != "pass" and limit is not None:
        notes.append(f"white: the limit {limit:g} {_unit(metric)}; blue: below; "
                     "red, framed: above (fails)" + (
                         f"; darkest: beyond {OVER_LIMIT:g}× the limit (scale clipped)"
                         if over else ""))
    if never and metric != "pass":
        notes.append("grey: no row of the cell entered B(0, r0); n×never, ×: rows that never "
                     "entered it (not in the colour)")
    return notes


def _heatmap_axes(axp: Any, ax_x: AxisView, ax_y: AxisView) -> None:
    """Ticks, labels and a full frame."""
    step_x = max(1, ax_x.size // 18)
    axp.set_xticks(range(0, ax_x.size, step_x))
    axp.set_xticklabels(ax_x.labels[::step_x], rotation=60 if ax_x.size > 12 else 0,
                        fontsize=8, ha="right" if ax_x.size > 12 else "center")
    axp.set_yticks(range(ax_y.size))
    axp.set_yticklabels(ax_y.labels, fontsize=8)
    axp.set_xlabel(ax_x.name)
    axp.set_ylabel(ax_y.name)
    axp.grid(False)
    for side in ("top", "right"):
        axp.spines[side].set_visible(True)


def line_figure(plt: Any, cols: dict[str, list[Any]], ax: AxisView, metric: str, title: str,
                limit: float | None) -> Any:
    """A metric's spread over one axis (median, 10-90 % and min-max bands, the `limit` line)
    and the pass rate below it; the legend sits outside the panels."""
    import numpy as np

    xs, s, rate, never = _line_stats(cols, ax, metric)
    labels = [ax.labels[k] for k in sorted(set(ax.codes))]
    fig, (axp, axr) = plt.subplots(2, 1, figsize=(8.5, 4.8), sharex=True,
                                   height_ratios=[3, 1.2])
    axp.fill_between(xs, s[:, 0], s[:, 4], alpha=0.18, color="C0", label="min-max")
    axp.fill_between(xs, s[:, 1], s[:, 3], alpha=0.35, color="C0", label="10-90 %")
    axp.plot(xs, s[:, 2], "-o", color="C0", ms=3, label="median")
    if limit is not None:
        unit = _unit(metric)
        axp.axhline(limit, color="red", ls="--", lw=1, label=f"limit {limit:g} {unit}")
        top = np.nanmax(np.r_[s[:, 4], limit]) if np.isfinite(s).any() else limit
        axp.set_ylim(top=1.08 * top)
    if np.isfinite(s).any() and np.nanmin(s) >= 0:
        axp.set_ylim(bottom=0)  # distances and times: the scale starts at zero
    axp.set_ylabel(METRIC_LABELS.get(metric, metric))
    axr.plot(xs, rate, "-o", color="C2", lw=1.2, ms=3, label="pass rate")
    if any(never):
        axr.plot(xs, never, "--x", color="#555555", lw=1, ms=4,
                 label="never entered B(0, r0)\n(not in the bands)")
    axr.set_ylim(-0.08, 1.08)
    axr.set_yticks([0, 0.5, 1], ["0%", "50%", "100%"])
    axr.set_ylabel("share of rows")
    axr.set_xlabel(ax.name)
    if ax.numeric and min(xs) > 0 and max(xs) >= 20 * min(xs):
        axr.set_xscale("log")  # rates, gains...: spread the decades
        if len(xs) <= 16:
            axr.set_xticks(xs, labels, minor=False)
            axr.xaxis.set_minor_locator(plt.NullLocator())
    if not ax.numeric:
        axr.set_xticks(xs)
        axr.set_xticklabels(labels, fontsize=7, rotation=20, ha="right")
    h1, l1 = axp.get_legend_handles_labels()
    h2, l2 = axr.get_legend_handles_labels()
    axp.legend(h1 + h2, l1 + l2, fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0),
               borderaxespad=0)
    axp.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def _line_stats(cols: dict[str, list[Any]], ax: AxisView, metric: str
                ) -> tuple[list[Any], Any, list[float], list[float]]:
    """Per axis value: its x, the metric's min, 10 %, median, 90 % and max (an (n, 5) array),
    the pass rate and the share of rows without a value."""
    import numpy as np

    vals = _metric_values(cols, metric)
    groups = sorted(_groups(ax.codes).items())
    stats = []
    for _, idx in groups:
        a = np.asarray([vals[i] for i in idx if not math.isnan(vals[i])])
        stats.append(np.percentile(a, [0, 10, 50, 90, 100]) if a.size else np.full(5, np.nan))
    rate = [sum(bool(cols["passed"][i]) for i in idx) / len(idx) for _, idx in groups]
    never = [sum(math.isnan(vals[i]) for i in idx) / len(idx) for _, idx in groups]
    return [ax.centers[k] for k, _ in groups], np.asarray(stats), rate, never


# -- tables --------------------------------------------------------------------------------------

def per_axis_table(cols: dict[str, list[Any]], views: dict[str, AxisView]) -> list[dict[str, Any]]:
    """Pass rate and eps statistics per axis value (or bin)."""
    out = []
    eps = _metric_values(cols, "eps_after_entry_m")
    ent = _metric_values(cols, "t_entry_s")
    for name, v in views.items():
        for k, idx in sorted(_groups(v.codes).items()):
            n_pass = sum(bool(cols["passed"][i]) for i in idx)
            out.append({
                "axis": name, "value": v.labels[k], "rows": len(idx), "passed": n_pass,
                "pass_rate": n_pass / len(idx),
                "pass_rate_ci95": list(clopper_pearson(n_pass, len(idx))),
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
    """Write the robustness maps and a summary of a sweep folder into a report folder.

    Parameters
    ----------
    sweep_dir : Path
        A finished sweep's folder (holding results.parquet).
    out_dir : Path
        Where report.{md,html,json}, figures/ (PNG and SVG) and replay/ go.
    fmt : str
        md, html, json or several comma-separated ("md,html").

    Returns
    -------
    list of str
        The lines to print on the terminal.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpctl.atomic import write_text_atomic
    from dpctl.report.build import parse_formats
    from dpctl.report.render import json_safe
    from dpctl.sweep.replay import worst_rows, write_replays

    fmts = parse_formats(fmt)
    sweep_dir, out_dir = Path(sweep_dir), Path(out_dir)
    table, meta, spec = _load(sweep_dir)
    from dpctl.paths import safe_file_name

    # the name comes from the table: it names files only once made safe
    name = safe_file_name(meta.get("name", sweep_dir.name))
    axes = [a for a in meta.get("axes", [])
            if all(c in table.column_names for c in axis_columns(a, meta))]
    out_dir.mkdir(parents=True, exist_ok=True)

    from dpctl.report.plots import save_figure

    needed = ["passed", "eps_after_entry_m", "t_entry_s", "final_error_m", "max_error_m",
              "switches", *METRIC_LIMITS.values()]
    cols = {c: table[c].to_pylist() for c in needed}
    n = table.num_rows
    n_pass = sum(bool(p) for p in cols["passed"])
    views = {}
    for a in axes:
        cols[a], numeric = _axis_column(table, meta, a)
        views[a] = AxisView(a, cols[a], numeric)
    limits = {m: _shared_limit(cols[c]) for m, c in METRIC_LIMITS.items()}

    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    figures: list[tuple[str, str, str]] = []  # (file stem, title, caption)

    def save(fig: Any, stem: str, title: str, caption: str) -> None:
        save_figure(fig, fig_dir, stem)
        figures.append((stem, title.replace("\n", " "), caption))

    hms = ([(h.x, h.y, h.metric, h.aggregate) for h in spec.heatmaps]
           if spec.heatmaps is not None else _auto_heatmaps(views))
    for i, (x, y, metric, how) in enumerate(hms, 1):
        if x not in views or y not in views or n == 0:
            continue
        agg = "pass rate" if metric == "pass" else f"{how} {METRIC_LABELS[metric]}"
        title = f"{name}: {agg}"
        if len(axes) > 2:
            title += f"\n(each cell aggregates {', '.join(a for a in axes if a not in (x, y))})"
        save(heatmap_figure(plt, cols, views[x], views[y], metric, how, title,
                            limits.get(metric)), f"{name}-heatmap-{i}", title,
             heatmap_caption(metric, how, limits.get(metric)))
    lns = ([(ln.axis, ln.metric) for ln in spec.lines] if spec.lines is not None else
           [(a, "eps_after_entry_m") for a, v in views.items() if v.numeric])
    for i, (a, metric) in enumerate(lns, 1):
        if a not in views or n == 0:
            continue
        title = f"{name}: {METRIC_LABELS[metric]} vs {a}"
        save(line_figure(plt, cols, views[a], metric, title, limits.get(metric)),
             f"{name}-line-{i}", title, LINE_CAPTION)

    per_axis = per_axis_table(cols, views)
    worst = worst_rows(table, spec.worst)
    write_replays(out_dir, name, worst, axes, meta)
    replay = out_dir / "replay"
    worst_out = [{
        "index": r["index"], "name": r["name"], "scenario_id": r["scenario_id"],
        "values": {a: record_axis_value(r, a, meta) for a in axes}, "passed": r["passed"],
        "failed": r["failed"],
        "eps_after_entry_m": r["eps_after_entry_m"], "eps_limit_m": r["eps_limit_m"],
        "t_entry_s": r["t_entry_s"], "final_error_m": r["final_error_m"],
        "replay": f"dpctl run {replay / (safe_file_name(r['name']) + '.yaml')}",
    } for r in worst]
    summary = {
        "sweep": name, "dir": str(sweep_dir), "rows": n, "passed": n_pass,
        "pass_rate": n_pass / n if n else 1.0,
        "pass_rate_ci95": list(clopper_pearson(n_pass, n)), "axes": axes, "per_axis": per_axis,
        "worst": worst_out, "figures": [f"figures/{s}.png" for s, _, _ in figures],
    }

    written = []
    for f in fmts:
        text = (json.dumps(json_safe(summary), indent=2) + "\n" if f == "json" else
                _markdown(summary, figures) if f == "md" else _html(summary, figures, fig_dir))
        written.append(write_text_atomic(out_dir / f"report.{f}", text))

    lines = [f"{name}: {passed_text(n_pass, n)}"]
    for a in axes:
        rates = [r for r in per_axis if r["axis"] == a]
        if rates:
            lo = min(rates, key=lambda r: r["pass_rate"])
            lines.append(f"  {a}: {len(rates)} values, lowest pass rate "
                         f"{lo['passed']}/{lo['rows']} ({rate_text(lo['passed'], lo['rows'])})"
                         f" at {lo['value']}")
    if worst_out:
        lines.append(f"worst cases ({len(worst_out)}):")
        for w in worst_out:
            what = "failed " + ", ".join(w["failed"]) if w["failed"] else "passed"
            lines.append(f"  {'PASS' if w['passed'] else 'FAIL'} {w['name']} ({what}; "
                         f"{eps_text(w)}): {w['replay']}")
    lines.append(f"wrote {', '.join(str(w) for w in written)} and {len(figures)} figure(s) "
                 f"(PNG and SVG) in {fig_dir}")
    return lines


LINE_CAPTION = ("The median, 10-90 % and min-max band of the rows at each axis value, with "
                "the criterion's limit; below: the pass rate and the share of rows that never "
                "entered B(0, r0) (those have no value in the bands).")


def heatmap_caption(metric: str, how: str, limit: float | None) -> str:
    """What a heatmap's colours mean."""
    if metric == "pass":
        return "The share of passing rows in each cell (green: all pass, red: none)."
    what = METRIC_LABELS.get(metric, metric).split(" [")[0]
    text = f"The {how} of {what} over the rows in each cell"
    if limit is not None:
        text += (f"; the colour scale is centred on the limit {limit:g} "
                 f"{_unit(metric)} (white), blue below it, red and framed "
                 f"above it (fails), clipped at {OVER_LIMIT:g}× the limit")
    return text + "; grey: no row of the cell entered B(0, r0)."


def _axis_column(table: Any, meta: dict[str, Any], axis: str) -> tuple[list[Any], bool]:
    """One value per row of an axis (a mapping axis: compact JSON text); numeric or not."""
    import pyarrow.types as pt

    cols = axis_columns(axis, meta)
    if len(cols) == 1 and cols[0] == column_name(axis):
        values, typ = table[cols[0]].to_pylist(), table.schema.field(cols[0]).type
        numeric = (pt.is_integer(typ) or pt.is_floating(typ)) and axis not in set(
            meta.get("json_axes", []))
        return values, numeric
    rows = table.select(cols).to_pylist()
    return [axis_label(record_axis_value(r, axis, meta)) for r in rows], False


def _shared_limit(values: list[Any]) -> float | None:
    """The limit every row shares, or None (no limit, or rows with different limits)."""
    distinct = {v for v in values if v is not None}
    return float(distinct.pop()) if len(distinct) == 1 else None


def eps_text(w: dict[str, Any]) -> str:
    """A worst row's eps with its unit, or why it has none."""
    eps = w["eps_after_entry_m"]
    if eps is not None and math.isfinite(eps):
        return f"eps {eps:.4g} m"
    return "never entered B(0, r0)" if w["t_entry_s"] is None else "eps not measured"


def _eps_cell(w: dict[str, Any]) -> str:
    eps = w["eps_after_entry_m"]
    return _f(eps) if eps is not None else eps_text(w)


def _entry_cell(w: dict[str, Any]) -> str:
    return "never" if w["t_entry_s"] is None else _f(w["t_entry_s"], ".3f")


PER_AXIS_HEAD = ("axis", "value", "rows", "passed", "pass rate (95 % CI)", "median eps (m)",
                 "max eps (m)", "median entry (s)", "never entered")
WORST_HEAD = ("row", "values", "result", "eps (m)", "entry (s)", "replay")


def _per_axis_cells(r: dict[str, Any]) -> list[str]:
    return [r["axis"], str(r["value"]), str(r["rows"]), str(r["passed"]),
            rate_text(r["passed"], r["rows"]), _f(r["median_eps_m"]), _f(r["max_eps_m"]),
            _f(r["median_entry_s"], ".3f"), str(r["never_entered"])]


def _markdown(s: dict[str, Any], figures: list[tuple[str, str, str]]) -> str:
    out = [f"# Sweep {s['sweep']}", "",
           f"{passed_text(s['passed'], s['rows'])}. Axes: {', '.join(s['axes'])}.", "",
           CI_NOTE, ""]
    for stem, title, caption in figures:
        out += [f"![{title}](figures/{stem}.png)", "",
                f"{caption} ([SVG](figures/{stem}.svg))", ""]
    out += ["## Pass rate per axis value", "", "| " + " | ".join(PER_AXIS_HEAD) + " |",
            "|---|---|" + "---:|" * 7]
    out += ["| " + " | ".join(_per_axis_cells(r)) + " |" for r in s["per_axis"]]
    out += ["", "## Worst cases", ""]
    if s["worst"]:
        out += ["| " + " | ".join(WORST_HEAD) + " |", "|---|---|---|---:|---:|---|"]
        for w in s["worst"]:
            vals = "<br>".join(f"{a} = {v}" for a, v in w["values"].items())
            res = "PASS" if w["passed"] else "FAIL " + ", ".join(w["failed"])
            out.append(f"| {w['name']} | {vals} | {res} | {_eps_cell(w)} | "
                       f"{_entry_cell(w)} | `{w['replay']}` |")
    else:
        out.append("(none)")
    return "\n".join(out) + "\n"


def _html(s: dict[str, Any], figures: list[tuple[str, str, str]], fig_dir: Path) -> str:
    """The sweep report as one self-contained page (figures embedded as SVG)."""
    from dpctl.report.render import figure_html, html_document

    e = html.escape
    out = [f"<p>{e(passed_text(s['passed'], s['rows']))}. "
           f"Axes: {e(', '.join(s['axes']))}.</p>", f"<p>{e(CI_NOTE)}</p>"]
    for stem, title, caption in figures:
        out.append(figure_html({"svg": fig_dir / f"{stem}.svg"}, title, caption))
    def head(names: tuple[str, ...]) -> str:
        return "<table><thead><tr>" + "".join(f"<th>{n}</th>" for n in names) + \
            "</tr></thead><tbody>"

    out.append("<h2>Pass rate per axis value</h2>" + head(PER_AXIS_HEAD))
    for r in s["per_axis"]:
        cls = ' class="bad"' if r["pass_rate"] < 1 else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{e(c)}</td>" for c in _per_axis_cells(r))
                   + "</tr>")
    out.append("</tbody></table><h2>Worst cases</h2>")
    if s["worst"]:
        out.append(head(WORST_HEAD))
        for w in s["worst"]:
            vals = "<br>".join(e(f"{a} = {v}") for a, v in w["values"].items())
            word, cls = ("PASS", "pass") if w["passed"] else ("FAIL", "fail")
            res = f'<span class="{cls}">{word}</span> ' + e(", ".join(w["failed"]))
            out.append(f"<tr><td>{e(w['name'])}</td><td>{vals}</td><td>{res}</td>"
                       f"<td>{e(_eps_cell(w))}</td><td>{_entry_cell(w)}</td>"
                       f"<td><code>{e(w['replay'])}</code></td></tr>")
        out.append("</tbody></table>")
    else:
        out.append("<p>(none)</p>")
    return html_document(f"Sweep {s['sweep']}", out)
