"""Figures as a reader sees them: legends beside the data, lines told apart, arrows spread out,
colour scales centred on the criterion's limit, sharp files, self-contained HTML pages."""

from __future__ import annotations

import base64
import itertools
import math
import struct
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import TwoSlopeNorm, to_rgba  # noqa: E402
from matplotlib.image import AxesImage  # noqa: E402
from matplotlib.quiver import Quiver  # noqa: E402

from dpctl.cli import main  # noqa: E402
from dpctl.log.reader import read_log  # noqa: E402
from dpctl.log.writer import write_log  # noqa: E402
from dpctl.report import plots  # noqa: E402
from dpctl.scenario.loader import load_scenario  # noqa: E402
from dpctl.simulate import simulate  # noqa: E402
from dpctl.sweep import report as sweep_report_mod  # noqa: E402
from dpctl.sweep.engine import run_sweep  # noqa: E402
from dpctl.sweep.load import load_sweep  # noqa: E402
from dpctl.verdict import evaluate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"

#: 2 Hz control never reaches the ball at 0.04 m/s and overshoots far beyond eps at 0.1 m/s
#: (as in scenarios/sweeps/sampled-control.yaml); 50 Hz passes
SWEEP = """\
sweep:
  name: plotcheck
  base:
    current: {speed_mps: 0.1, direction_deg: 90}
    controller: {knows_current: false, vmax_mps: 0.1, r0_m: 0.15}
    initial: {x: -1.0, y: -0.5}
    simulation: {duration_s: 20, dt_s: 0.001}
    criteria: {enter_within_s: 20, eps_m: 0.25, min_dwell_s: 0.05}
  vary:
    controller.sample_rate_hz: {values: [2, 3, 50]}
    current.speed_mps: {values: [0.02, 0.04, 0.1]}
  report:
    heatmaps:
      - {x: controller.sample_rate_hz, y: current.speed_mps, metric: eps_after_entry_m}
      - {x: controller.sample_rate_hz, y: current.speed_mps, metric: pass}
    lines: [{axis: controller.sample_rate_hz, metric: eps_after_entry_m}]
    worst: 4
"""


@pytest.fixture(scope="module")
def fig8_log(tmp_path_factory: pytest.TempPathFactory):
    s = load_scenario(PAPER / "fig8.yaml")
    traj = simulate(s)
    path = tmp_path_factory.mktemp("plots") / "fig8.mcap"
    return read_log(write_log(path, traj, evaluate(s, traj.metrics)))


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("plotsweep")
    (d / "s.yaml").write_text(SWEEP)
    out = d / "out"
    run_sweep(load_sweep(d / "s.yaml"), out, workers=1, progress=False)
    return out


def _legends(fig) -> list:
    return [*fig.legends, *(a.get_legend() for a in fig.axes if a.get_legend() is not None)]


def _data_axes(fig) -> list:
    """Axes that show data (not the colour bars, not the legend-only panels)."""
    return [a for a in fig.axes if a.axison and (a.lines or a.collections or a.images)]


def assert_no_legend_over_data(fig) -> None:
    """Every legend's box lies outside every data panel's box (display coordinates)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = _legends(fig)
    assert legends, "the figure has no legend"
    for leg in legends:
        box = leg.get_window_extent(renderer)
        for ax in _data_axes(fig):
            inner = ax.get_window_extent(renderer)
            assert not box.overlaps(inner), (
                f"legend {[t.get_text() for t in leg.get_texts()]} covers the panel "
                f"'{ax.get_ylabel()}'")


# -- run figures ---------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["path", "error", "states", "torques"])
def test_run_figure_legends_cover_no_data(fig8_log, kind: str) -> None:
    fig = plots.FIGURES[kind](fig8_log)
    try:
        assert_no_legend_over_data(fig)
    finally:
        plt.close(fig)


def test_commanded_peaks_carry_units(fig8_log) -> None:
    from dpctl.report.recompute import recheck
    from dpctl.report.render import metric_rows

    rows = {r[0]: r for r in metric_rows(recheck(fig8_log))}
    assert rows["peak_tau_u_cmd"][1].endswith(" N") and rows["peak_tau_r_cmd"][1].endswith(" N m")
    assert rows["time_in_mode_s"][1].startswith("1: ") and " s," in rows["time_in_mode_s"][1]


def test_overlay_legend_covers_no_data(fig8_log) -> None:
    fig = plots.overlay_figure([("a", fig8_log), ("b", fig8_log)])
    try:
        assert_no_legend_over_data(fig)
    finally:
        plt.close(fig)


def test_error_and_r0_differ_in_colour_and_dash(fig8_log) -> None:
    fig = plots.error_figure(fig8_log)
    try:
        ax = fig.axes[0]
        by_label = {ln.get_label().split(" ")[0]: ln for ln in ax.lines}
        e, r0 = by_label["e(t)"], by_label["r0"]
        assert to_rgba(e.get_color()) != to_rgba(r0.get_color())
        assert e.get_linestyle() != r0.get_linestyle()
        eps = by_label["ε"]
        assert eps.get_linestyle() not in (e.get_linestyle(), r0.get_linestyle())
    finally:
        plt.close(fig)


def test_arrow_thinning_keeps_arrows_apart_on_a_winding_path() -> None:
    # 1 m straight, then 200 small loops of radius 0.05 m (a long arc in a tiny area)
    line = np.linspace(0.0, 1.0, 1000)
    ang = np.linspace(0.0, 200 * 2 * math.pi, 20000)
    x = np.r_[line - 1.0, 0.05 * np.cos(ang) - 0.05]
    y = np.r_[np.zeros_like(line), 0.05 * np.sin(ang)]
    idx = plots.heading_arrow_indices(x, y, 16, 0.125)
    pts = np.column_stack([x[idx], y[idx]])
    gaps = [np.hypot(*(a - b)) for a, b in itertools.combinations(pts, 2)]
    assert min(gaps) >= 0.125
    in_loops = np.hypot(pts[:, 0] + 0.05, pts[:, 1]) <= 0.051
    assert in_loops.sum() <= 1  # equal arc spacing alone would put 15 of 16 in the loops
    assert (~in_loops).sum() >= 5  # the straight part keeps its arrows
    assert list(idx) == sorted(idx)


def test_path_figure_heading_arrows_do_not_pile_up_in_the_ball(fig8_log) -> None:
    fig = plots.path_figure(fig8_log)
    try:
        r0 = fig8_log.scenario.controller.r0_m
        quivers = [(ax, c) for ax in fig.axes for c in ax.collections if isinstance(c, Quiver)]
        assert len(quivers) == 2  # the whole path and the zoom
        for ax, q in quivers:
            pts = np.column_stack([q.X, q.Y])
            view = max(np.diff(ax.get_xlim())[0], np.diff(ax.get_ylim())[0])
            gaps = [np.hypot(*(a - b)) for a, b in itertools.combinations(pts, 2)]
            assert len(pts) >= 3 and min(gaps) >= view / 10
        whole = np.column_stack([quivers[0][1].X, quivers[0][1].Y])
        assert (np.hypot(whole[:, 0], whole[:, 1]) <= r0).sum() <= 3
    finally:
        plt.close(fig)


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR"
    return struct.unpack(">II", head[16:24])


def _svg_width_in(path: Path) -> float:
    root = ET.parse(path).getroot()  # raises on a file that is not well-formed XML
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    width = root.get("width")
    assert width is not None and width.endswith("pt")
    return float(width[:-2]) / 72


def test_figure_files_are_valid_svg_and_png_at_twice_the_size(fig8_log, tmp_path: Path) -> None:
    written = plots.write_figures(fig8_log, tmp_path, "fig8")
    assert set(written) == set(plots.KINDS)
    for paths in written.values():
        inches = _svg_width_in(paths["svg"])
        w, h = _png_size(paths["png"])
        assert h > 100
        # same bounding box; PNG pixels per SVG inch: 2x the 100-dpi screen size
        assert w / inches == pytest.approx(2 * 100, rel=0.03)


# -- HTML ----------------------------------------------------------------------------------------

class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for k, v in attrs:
            if k in ("src", "href", "data", "srcset", "poster") and v is not None:
                self.refs.append((tag, k, v))


def assert_self_contained(page: str, n_figures: int) -> None:
    parser = _Refs()
    parser.feed(page)
    for tag, attr, ref in parser.refs:
        assert ref.startswith(("data:", "#")), f"<{tag} {attr}={ref[:60]!r}> points outside"
    assert "<link" not in page and "url(" not in page
    svgs = [r for _, a, r in parser.refs if a == "src" and r.startswith("data:image/svg+xml;")]
    assert len(svgs) == n_figures
    for ref in svgs:  # each embedded figure is a whole, well-formed SVG
        root = ET.fromstring(base64.b64decode(ref.split(",", 1)[1]))
        assert root.tag == "{http://www.w3.org/2000/svg}svg"


def test_run_report_html_is_self_contained_with_vector_figures(fig8_log, tmp_path: Path,
                                                               capsys) -> None:
    out = tmp_path / "rep"
    assert main(["report", str(fig8_log.path), "--out", str(out), "--format", "html"]) == 0
    capsys.readouterr()
    assert_self_contained((out / "report.html").read_text("utf-8"), len(plots.KINDS))


def test_sweep_report_layout_html_and_never_entered(sweep_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    lines = sweep_report_mod.sweep_report(sweep_dir, out, "md,html,json")
    assert {p.name for p in out.iterdir()} == {"report.md", "report.html", "report.json",
                                               "figures", "replay"}
    stems = ["plotcheck-heatmap-1", "plotcheck-heatmap-2", "plotcheck-line-1"]
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        f"{s}.{ext}" for s in stems for ext in ("png", "svg"))
    assert_self_contained((out / "report.html").read_text("utf-8"), 3)
    md = (out / "report.md").read_text("utf-8")
    assert all(f"](figures/{s}.png)" in md for s in stems)
    text = "\n".join(lines) + md + (out / "report.html").read_text("utf-8")
    assert "eps n/a" not in text and "n/a m" not in text
    never = [ln for ln in lines if ln.startswith("  FAIL") and "never entered B(0, r0)" in ln]
    assert never  # the 2-3 Hz rows that never reach the ball say so


def test_eps_text_of_rows_with_and_without_eps() -> None:
    assert sweep_report_mod.eps_text({"eps_after_entry_m": 0.21, "t_entry_s": 5.0}) == \
        "eps 0.21 m"
    assert sweep_report_mod.eps_text({"eps_after_entry_m": None, "t_entry_s": None}) == \
        "never entered B(0, r0)"


# -- sweep figures -------------------------------------------------------------------------------

def _view_cols(sweep_dir: Path):
    import pyarrow.parquet as pq

    t = pq.read_table(sweep_dir / "results.parquet")
    cols = {c: t[c].to_pylist() for c in t.column_names}
    rate = sweep_report_mod.AxisView("controller.sample_rate_hz",
                                     cols["controller__sample_rate_hz"], True)
    speed = sweep_report_mod.AxisView("current.speed_mps", cols["current__speed_mps"], True)
    return cols, rate, speed


def test_heatmap_scale_is_centred_on_the_limit_and_clipped(sweep_dir: Path) -> None:
    cols, rate, speed = _view_cols(sweep_dir)
    eps = [v for v in cols["eps_after_entry_m"] if v is not None]
    assert max(eps) > 3 * 0.25  # an outlier far beyond the limit (the 2-3 Hz rows)
    fig = sweep_report_mod.heatmap_figure(plt, cols, rate, speed, "eps_after_entry_m", "max",
                                          "t", 0.25)
    try:
        (im,) = [i for a in fig.axes for i in a.images if isinstance(i, AxesImage)]
        norm = im.norm
        assert isinstance(norm, TwoSlopeNorm)
        assert norm.vcenter == 0.25 and norm(0.25) == pytest.approx(0.5)
        assert norm.vmin == 0.0 and norm.vmax == pytest.approx(3 * 0.25)  # not the outlier
        # a cell just below and one just above the limit get clearly different colours
        below, above = im.cmap(norm(0.2)), im.cmap(norm(0.3))
        assert below[2] > below[0] and above[0] > above[2]  # blue side, red side
        framed = [p for p in fig.axes[0].patches if not p.get_fill()]
        grid_max = {}
        for cx, cy, v in zip(rate.codes, speed.codes, cols["eps_after_entry_m"], strict=True):
            if v is not None:
                grid_max[(cx, cy)] = max(grid_max.get((cx, cy), 0.0), v)
        assert len(framed) == sum(v > 0.25 for v in grid_max.values()) > 0
    finally:
        plt.close(fig)


def test_heatmap_scale_reaches_the_limit_when_every_cell_passes() -> None:
    norm = sweep_report_mod.heatmap_norm(0.2, np.array([0.16, 0.17, 0.19, np.nan]))
    assert isinstance(norm, TwoSlopeNorm)
    assert norm.vmin <= 0.16 and norm.vmax > 0.2 and norm(0.2) == pytest.approx(0.5)
    plain = sweep_report_mod.heatmap_norm(None, np.array([3.0, 5.0]))
    assert not isinstance(plain, TwoSlopeNorm) and (plain.vmin, plain.vmax) == (3.0, 5.0)


def test_sweep_line_plot_legend_covers_no_data(sweep_dir: Path) -> None:
    cols, rate, _ = _view_cols(sweep_dir)
    fig = sweep_report_mod.line_figure(plt, cols, rate, "eps_after_entry_m", "t", 0.25)
    try:
        assert_no_legend_over_data(fig)
        labels = [t.get_text() for t in _legends(fig)[0].get_texts()]
        assert "limit 0.25 m" in labels and "pass rate" in labels
    finally:
        plt.close(fig)


@pytest.mark.slow  # several seconds: the suite's time budget
def test_figures_take_a_simulated_trajectory_as_a_log(tmp_path: Path, fig8_log) -> None:
    """One result type: the figures of a simulated run and of its log read back are the same
    drawing (the log's Trajectory carries the same samples, switches and peaks)."""
    traj = simulate(fig8_log.scenario)
    for kind, make in plots.FIGURES.items():
        a, b = make(traj), make(fig8_log)
        lines_a = [ln.get_xydata().tolist() for ax in a.axes for ln in ax.get_lines()]
        lines_b = [ln.get_xydata().tolist() for ax in b.axes for ln in ax.get_lines()]
        assert lines_a == lines_b and lines_a, kind
        plt.close(a)
        plt.close(b)
    paths = plots.write_figures(traj, tmp_path, "run")
    assert set(paths) == set(plots.FIGURES) and all(p["png"].stat().st_size for p in paths.values())


def test_figures_of_an_extreme_run_are_drawn(tmp_path: Path) -> None:
    """A start at x = -1e308 (issue 25): matplotlib's ticks overflow near the float maximum;
    the time plots clip to +-PLOT_LIMIT and every figure is written."""
    text = (PAPER / "fig7.yaml").read_text().replace("  x: -1.0\n", "  x: -1.0e308\n")
    from dpctl.scenario.loader import scenario_from_text

    traj = simulate(scenario_from_text(text, "extreme.yaml"))
    assert traj.diverged and traj["x"][0] == -1e308
    paths = plots.write_figures(traj, tmp_path, "extreme")
    assert set(paths) == set(plots.FIGURES)
