"""Paper-style figures of a run (matplotlib, Agg backend; PNG and SVG), one function each.

Only the report imports this module. Every figure takes a `dpctl.Trajectory`: a simulated run
or a log read back (`dpctl.log.data.LogData`), its samples and events read by name.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Wedge  # noqa: E402

from dpctl.atomic import atomic_path  # noqa: E402
from dpctl.metrics import BY_NAME as METRIC  # noqa: E402
from dpctl.modes import APPROACH, MODES  # noqa: E402
from dpctl.trajectory import Trajectory  # noqa: E402

MODE_COLORS = {m.number: m.colour for m in MODES}
MODE_LABELS = {m.number: m.label for m in MODES}
BALL_COLOR = "#555555"
EPS_COLOR = "#D55E00"
CURRENT_COLOR = "#56B4E9"
#: line styles of the time plots, one entry per plotted quantity (colour and dash differ, so
#: lines stay apart in colour and in greyscale prints)
LINE_STYLES: dict[str, dict[str, Any]] = {
    "e": {"color": "black", "linewidth": 1.3, "linestyle": "-"},
    "r0": {"color": "#7F7F7F", "linewidth": 1.4, "linestyle": "-."},
    "eps": {"color": EPS_COLOR, "linewidth": 1.3, "linestyle": "--"},
    "entry": {"color": "#444444", "linewidth": 1.1, "linestyle": ":"},
    "state": {"color": "black", "linewidth": 1.0, "linestyle": "-"},
    "desired": {"color": "#CC79A7", "linewidth": 0.9, "linestyle": "--"},
    "applied": {"color": "black", "linewidth": 0.9, "linestyle": "-"},
    "commanded": {"color": "#D55E00", "linewidth": 0.8, "linestyle": "--"},
    "peak": {"color": "#7F7F7F", "linewidth": 1.0, "linestyle": ":"},
}
#: PNG resolution: twice the figure's 100 dpi, sharp on high-DPI screens
PNG_DPI = 200
#: at most this many points per plotted line (min/max envelope beyond it)
MAX_POINTS = 4000
#: heading arrows: at most this many candidate points along the path
MAX_ARROW_CANDIDATES = 4000
#: largest |value| a time plot shows: matplotlib's tick computation overflows near the float
#: maximum (a start at x = -1e308 made `dpctl report` fail)
PLOT_LIMIT = 1e300

plt.rcParams.update({
    "figure.dpi": 100, "savefig.dpi": PNG_DPI, "font.size": 10, "axes.grid": True,
    "grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False,
    "legend.framealpha": 0.85, "legend.fontsize": 8.5, "svg.hashsalt": "dpctl",
})


# -- helpers ---------------------------------------------------------------------------------

def switches(traj: Trajectory, name: str) -> np.ndarray:
    """One column of the mode switches by name (`layout.EVENT_FIELDS`: t, from, to, x, ...)."""
    return traj.event_column(name, traj.mode_switches)


def mode_intervals(traj: Trajectory) -> list[tuple[float, float, int]]:
    """(start, end, sigma) of every interval between switches, from the exact switch times."""
    starts = [float(traj.t[0]), *map(float, switches(traj, "t"))]
    sigmas = [int(traj["sigma"][0]), *map(int, switches(traj, "to"))]
    return list(zip(starts, [*starts[1:], float(traj.t[-1])], sigmas, strict=True))


def envelope(t: np.ndarray, *ys: np.ndarray, limit: int = MAX_POINTS) -> tuple[np.ndarray, ...]:
    """Decimate for plotting, keeping each bucket's min and max of the first signal; values
    clipped to +-`PLOT_LIMIT` (an extreme run's state must not break the axis ticks)."""
    ys = tuple(np.clip(y, -PLOT_LIMIT, PLOT_LIMIT) for y in ys)
    n, y0 = len(t), ys[0]
    if n <= limit:
        return (t, *ys)
    edges = np.linspace(0, n, limit // 2 + 1).astype(int)
    idx = [a + int(pick(y0[a:b])) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a
           for pick in (np.argmin, np.argmax)]
    keep = np.unique(np.array([0, *idx, n - 1]))
    return (t[keep], *(y[keep] for y in ys))


def shade_modes(ax: Any, intervals: list[tuple[float, float, int]], alpha: float = 0.13) -> None:
    """Mode shading behind a time axis (one collection per mode, so thousands of switches are
    cheap)."""
    for sig in MODE_COLORS:
        spans = [(a, b - a) for a, b, s in intervals if s == sig and b > a]
        if spans:
            ax.broken_barh(spans, (0, 1), transform=ax.get_xaxis_transform(),
                           facecolors=MODE_COLORS[sig], alpha=alpha, linewidth=0, zorder=0)


def mode_legend_handles(present: set[int]) -> list[Any]:
    return [Patch(facecolor=MODE_COLORS[s], alpha=0.5, label=MODE_LABELS[s])
            for s in MODE_COLORS if s in present]


def _with_mode_legend(fig: Figure, traj: Trajectory, iv: list[tuple[float, float, int]],
                      what: str, title_y: float, lines: list[Any] | None = None) -> Figure:
    """Finish a figure of time panels: one legend (the lines, then the modes present) above
    the panels, where it covers no data; the title."""
    present = {sg for _, _, sg in iv}
    handles = [*(lines or []), *mode_legend_handles(present)]
    fig.legend(handles=handles, loc="upper center", ncol=min(len(handles), 5),
               bbox_to_anchor=(0.5, 1.0), frameon=False)
    fig.suptitle(_title(traj, what), y=title_y)
    fig.tight_layout()
    return fig


def _title(traj: Trajectory, what: str) -> str:
    return f"{traj.scenario.name}: {what}"


def save_figure(fig: Figure, out_dir: str | Path, stem: str) -> dict[str, Path]:
    """Write `stem.png` and `stem.svg` into out_dir atomically; close the figure."""
    out_dir = Path(out_dir)
    paths = {}
    for fmt, meta in (("png", {"Software": None}), ("svg", {"Date": None})):
        final = out_dir / f"{stem}.{fmt}"
        with atomic_path(final) as tmp:
            fig.savefig(tmp, format=fmt, bbox_inches="tight", metadata=meta)
        paths[fmt] = final
    plt.close(fig)
    return paths


# -- the figures -----------------------------------------------------------------------------

def _path_points(traj: Trajectory, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """x, y of the samples inside [t0, t1] plus the exact switch points at both ends."""
    t, ts = traj.t, switches(traj, "t")
    sel = (t >= t0) & (t <= t1)
    first, last = np.flatnonzero(ts == t0)[:1], np.flatnonzero(ts == t1)[:1]
    return tuple(np.r_[switches(traj, c)[first], traj[c][sel], switches(traj, c)[last]]
                 for c in ("x", "y"))


def heading_arrow_indices(x: np.ndarray, y: np.ndarray, count: int,
                          min_sep_m: float) -> np.ndarray:
    """Indices of the samples that get a heading arrow: evenly spread in space.

    Candidates lie densely along the arc length; one is kept if it is at least the separation
    from every arrow kept before it, and the separation grows from `min_sep_m` until at most
    `count` remain (no pile-up where the path winds inside the ball).

    Parameters
    ----------
    x, y : numpy.ndarray
        The path's points [m], in time order.
    count : int
        At most this many arrows.
    min_sep_m : float
        Smallest distance between two arrows [m] (> 0).

    Returns
    -------
    numpy.ndarray
        Increasing indices into x and y.
    """
    if len(x) == 0 or count <= 0:
        return np.zeros(0, dtype=int)
    arc = np.r_[0.0, np.cumsum(np.hypot(np.diff(x), np.diff(y)))]
    n_cand = int(min(arc[-1] / (0.5 * min_sep_m), MAX_ARROW_CANDIDATES)) + 1
    marks = (np.arange(n_cand) + 0.5) * arc[-1] / n_cand
    cand = np.unique(np.searchsorted(arc, marks).clip(0, len(x) - 1))
    cx, cy = x[cand], y[cand]
    sep = min_sep_m
    while True:
        kept: list[int] = []
        for k in range(len(cand)):
            if all(math.hypot(cx[k] - cx[j], cy[k] - cy[j]) >= sep for j in kept):
                kept.append(k)
                if len(kept) > count:
                    break
        if len(kept) <= count:
            return cand[np.array(kept, dtype=int)]
        sep *= 1.2


def _draw_path(ax: Any, traj: Trajectory, arrows: int, zoom: bool) -> None:
    s = traj.scenario
    r0, eps = s.controller.r0_m, s.eps_m
    ax.add_patch(Circle((0, 0), r0, facecolor=BALL_COLOR, alpha=0.18, edgecolor=BALL_COLOR,
                        linewidth=1.2, zorder=1))
    ax.add_patch(Circle((0, 0), eps, fill=False, edgecolor=EPS_COLOR, linestyle="--",
                        linewidth=1.2, zorder=1))
    ax.plot([0], [0], marker="+", color=BALL_COLOR, markersize=8, zorder=2)
    segs, colors = [], []
    for a, b, sig in mode_intervals(traj):
        x, y = _path_points(traj, a, b)
        if len(x) > 2 * MAX_POINTS:
            step = len(x) // MAX_POINTS
            keep = np.r_[np.arange(0, len(x) - 1, step), len(x) - 1]
            x, y = x[keep], y[keep]
        if len(x) >= 2:
            segs.append(np.column_stack([x, y]))
            colors.append(MODE_COLORS[sig])
    ax.add_collection(LineCollection(segs, colors=colors, linewidths=1.6, zorder=3))
    if len(traj.mode_switches):
        ax.plot(switches(traj, "x"), switches(traj, "y"), linestyle="none", marker="o",
                markersize=3, markerfacecolor="white", markeredgecolor="black",
                markeredgewidth=0.7, zorder=4)
    x, y, psi, sigmas = traj["x"], traj["y"], traj["psi"], traj["sigma"]
    lim = 1.6 * eps
    idx = np.flatnonzero((np.abs(x) <= lim) & (np.abs(y) <= lim)) if zoom else np.arange(len(x))
    if len(idx) > 1 and arrows:
        view = 2 * lim if zoom else max(np.ptp(x), np.ptp(y), 2 * eps)
        pick = idx[heading_arrow_indices(x[idx], y[idx], arrows, view / 8)]
        size = view * 0.05
        ax.quiver(x[pick], y[pick], size * np.cos(psi[pick]), size * np.sin(psi[pick]),
                  color=[MODE_COLORS[int(k)] for k in sigmas[pick]], angles="xy",
                  scale_units="xy", scale=1, width=0.005, headwidth=3.5, headlength=4,
                  headaxislength=3.5, zorder=5)
    ax.set_aspect("equal", adjustable="box")
    ax.set(xlabel="x [m]", ylabel="y [m]")


def _current_panel(ax: Any, traj: Trajectory) -> None:
    """The current's direction (and its deviation range) as an arrow in a small panel."""
    s = traj.scenario
    cur = s.current
    ax.set(aspect="equal", xlim=(-1.3, 1.3), ylim=(-1.3, 1.3))
    ax.axis("off")
    if cur is None or cur.speed_mps == 0:
        ax.set_title("calm water (no current)", fontsize=8.5)
        return
    b = math.radians(cur.direction_deg)
    ax.add_patch(Circle((0, 0), 1.0, fill=False, edgecolor="#cccccc", linewidth=0.8))
    if cur.variation.kind == "uniform_deviation" and cur.variation.half_width_deg > 0:
        hw = cur.variation.half_width_deg
        ax.add_patch(Wedge((0, 0), 1.0, cur.direction_deg - hw, cur.direction_deg + hw,
                           facecolor=CURRENT_COLOR, alpha=0.25, linewidth=0))
    ax.annotate("", xy=(math.cos(b), math.sin(b)), xytext=(-0.8 * math.cos(b),
                                                             -0.8 * math.sin(b)),
                arrowprops={"arrowstyle": "-|>", "color": CURRENT_COLOR, "lw": 2.5,
                            "mutation_scale": 18})
    known = "known" if s.controller.knows_current else "unknown to\nthe controller"
    dev = (f" ± {cur.variation.half_width_deg:g}°" if cur.variation.kind == "uniform_deviation"
           else "")
    ax.set_title(f"current {cur.speed_mps:g} m/s\nβc = {cur.direction_deg:g}°{dev}\n({known})",
                 fontsize=8.5)


def path_figure(traj: Trajectory) -> Figure:
    """The x-y path coloured by mode, goal ball, eps ring, start pose, headings, current."""
    s = traj.scenario
    eps = s.eps_m
    fig = plt.figure(figsize=(12.5, 5.0))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.3, 1, 0.36])
    ax, az, side = (fig.add_subplot(gs[0, k]) for k in range(3))
    _draw_path(ax, traj, arrows=16, zoom=False)
    x0, y0, p0 = traj["x"][0], traj["y"][0], traj["psi"][0]
    xs = np.r_[traj["x"], -eps, eps]
    ys = np.r_[traj["y"], -eps, eps]
    span = max(np.ptp(xs), np.ptp(ys))
    ax.plot([x0], [y0], marker="s", color="black", markersize=6, zorder=6)
    ax.annotate("", xy=(x0 + 0.12 * span * math.cos(p0), y0 + 0.12 * span * math.sin(p0)),
                xytext=(x0, y0), arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5},
                zorder=6)
    right = x0 > 0.5 * (xs.min() + xs.max())  # keep the label inside the panel
    ax.annotate(f"start ({x0:g}, {y0:g}), ψ0 = {math.degrees(p0):.0f}°", (x0, y0),
                textcoords="offset points", xytext=(-6 if right else 6, -14), fontsize=8.5,
                ha="right" if right else "left", zorder=7,
                bbox={"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 1})
    pad = 0.08 * span
    ax.set(xlim=(xs.min() - pad, xs.max() + pad), ylim=(ys.min() - pad, ys.max() + pad),
           title=_title(traj, "path in the x-y plane"))

    _draw_path(az, traj, arrows=16, zoom=True)
    lim = 1.6 * eps
    az.set(xlim=(-lim, lim), ylim=(-lim, lim), title=f"near the goal (|x|, |y| ≤ {lim:.2g} m)")

    present = {int(v) for v in np.unique(traj["sigma"])} | {int(v) for v in switches(traj, "to")}
    handles = [*mode_legend_handles(present),
               Patch(facecolor=BALL_COLOR, alpha=0.3, edgecolor=BALL_COLOR,
                     label=f"B(0, r0), r0 = {s.controller.r0_m:g} m"),
               Line2D([], [], color=EPS_COLOR, linestyle="--", label=f"ε = {eps:g} m"),
               Line2D([], [], linestyle="none", marker="o", markerfacecolor="white",
                      markeredgecolor="black", label="mode switch"),
               Line2D([], [], linestyle="none", marker="s", color="black", label="start"),
               Line2D([], [], linestyle="none", marker=r"$\rightarrow$", color="grey",
                      markersize=12, label="heading ψ")]
    _current_panel(side, traj)
    fig.tight_layout()
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=4,
               frameon=False)  # below the panels, where it covers nothing
    return fig


def _error_lines(ax: Any, t: np.ndarray, e: np.ndarray, r0: float, eps: float,
                 labels: bool) -> None:
    """e(t), r0 and eps on one axis, each in its own style."""
    ax.plot(t, e, **LINE_STYLES["e"], label="e(t) = |r|" if labels else None)
    ax.axhline(r0, **LINE_STYLES["r0"], label=f"r0 = {r0:g} m" if labels else None)
    ax.axhline(eps, **LINE_STYLES["eps"], label=f"ε = {eps:g} m" if labels else None)


def error_figure(traj: Trajectory) -> Figure:
    """Position error e(t) = |r| with r0, eps and the entry time (the paper's figures (c));
    a side panel zooms on the time after the entry."""
    s = traj.scenario
    r0, eps = s.controller.r0_m, s.eps_m
    fig, (ax, side) = plt.subplots(1, 2, figsize=(11, 3.8), width_ratios=[2.3, 1])
    iv = mode_intervals(traj)
    shade_modes(ax, iv)
    t, e = envelope(traj.t, traj["pos_err"])
    _error_lines(ax, t, e, r0, eps, labels=True)
    entry = switches(traj, "t")[switches(traj, "from") == APPROACH]
    if int(traj["sigma"][0]) == APPROACH and len(entry):
        ax.axvline(entry[0], **LINE_STYLES["entry"], label=f"entry t = {entry[0]:.3f} s")
    ax.set(xlabel="t [s]", ylabel="position error |r| [m]", xlim=(traj.t[0], traj.t[-1]),
           ylim=(0, None), title=_title(traj, "position error"))
    entered = len(entry) > 0 or int(traj["sigma"][0]) != APPROACH
    after = traj.t >= (entry[0] if len(entry) else traj.t[0])
    if entered and after.any():
        ti, ei = envelope(traj.t[after], traj["pos_err"][after])
        shade_modes(side, [(a, b, sg) for a, b, sg in iv if b >= ti[0]])
        _error_lines(side, ti, ei, r0, eps, labels=False)
        side.set(xlim=(ti[0], ti[-1]), ylim=(0, 1.15 * max(eps, float(ei.max()))),
                 xlabel="t [s]")
        side.set_title("after entry", fontsize=9)
    else:
        side.axis("off")
        side.text(0.5, 0.5, "never entered B(0, r0):\nno time after entry", ha="center",
                  va="center", transform=side.transAxes, fontsize=9, color="#444444")
    h, _ = ax.get_legend_handles_labels()
    fig.legend(handles=h + mode_legend_handles({sg for _, _, sg in iv}), loc="upper center",
               bbox_to_anchor=(0.5, 0.0), ncol=4, borderaxespad=0, frameon=False)
    fig.tight_layout()
    return fig


STATE_PANELS = (
    ("x", "x [m]", 1.0, None), ("y", "y [m]", 1.0, None),
    ("psi", "ψ [deg]", 180 / math.pi, None), ("u_r", "u_r [m/s]", 1.0, "u_rd"),
    ("v_r", "v_r [m/s]", 1.0, None), ("r", "r [deg/s]", 180 / math.pi, "r_d"),
)


def states_figure(traj: Trajectory) -> Figure:
    """The six states against time with mode shading (the paper's figures (a))."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 7.2), sharex=True)
    iv = mode_intervals(traj)
    t = traj.t
    for ax, (name, label, scale, ref) in zip(axes.flat, STATE_PANELS, strict=True):
        shade_modes(ax, iv)
        ax.plot(*envelope(t, traj[name] * scale), **LINE_STYLES["state"])
        if ref is not None:
            ax.plot(*envelope(t, traj[ref] * scale), **LINE_STYLES["desired"])
        ax.set(ylabel=label, xlim=(t[0], t[-1]))
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    lines = [Line2D([], [], **LINE_STYLES["state"], label="state"),
             Line2D([], [], **LINE_STYLES["desired"], label="desired u_rd, r_d")]
    return _with_mode_legend(fig, traj, iv, "states", 1.04, lines)


def modes_figure(traj: Trajectory) -> Figure:
    """The mode timeline sigma(t) with every switch."""
    iv = mode_intervals(traj)
    fig, ax = plt.subplots(figsize=(11, 2.8))
    for a, b, sg in iv:
        ax.broken_barh([(a, max(b - a, 0))], (sg - 0.35, 0.7), facecolors=MODE_COLORS[sg],
                       alpha=0.85, linewidth=0)
    ts = [iv[0][0]] + [b for _, b, _ in iv]
    ss = [sg for _, _, sg in iv] + [iv[-1][2]]
    ax.step(ts, ss, where="post", color="black", linewidth=0.7)
    ax.set_yticks(list(MODE_LABELS), list(MODE_LABELS.values()))
    ax.set(ylim=(min(MODE_LABELS) - 0.5, max(MODE_LABELS) + 0.5), xlim=(traj.t[0], traj.t[-1]),
           xlabel="t [s]", ylabel="mode σ")
    n = len(traj.mode_switches)
    dwell = np.diff(switches(traj, "t")).min() if n > 1 else None
    extra = f", shortest dwell {dwell:.3g} s" if dwell is not None else ""
    ax.set_title(_title(traj, f"mode timeline ({n} switches{extra})"))
    ax.grid(axis="y", alpha=0)
    fig.tight_layout()
    return fig


def torques_figure(traj: Trajectory) -> Figure:
    """tau_u and tau_r against time with mode shading and the peaks."""
    iv = mode_intervals(traj)
    t = traj.t
    fig, axes = plt.subplots(2, 1, figsize=(11, 5), sharex=True)
    limited = False
    for ax, (name, label) in zip(axes, (("tau_u", "τ_u"), ("tau_r", "τ_r")), strict=True):
        key = f"peak_{name}"
        unit = METRIC[key].unit
        shade_modes(ax, iv)
        applied, commanded = traj[name], traj[name + "_cmd"]
        if not np.array_equal(applied, commanded):  # actuator limits acted: show both
            limited = True
            ax.plot(*envelope(t, commanded), **LINE_STYLES["commanded"])
        ax.plot(*envelope(t, applied), **LINE_STYLES["applied"])
        peak = traj.metrics.get(key)
        if isinstance(peak, int | float):
            ax.axhline(peak, **LINE_STYLES["peak"])
            ax.axhline(-peak, **LINE_STYLES["peak"])
            ax.set_title(f"peak |{label}| in the run: {peak:.3g} {unit}", loc="right",
                         fontsize=8.5, pad=2)
        ax.set(ylabel=f"{label} [{unit}]", xlim=(t[0], t[-1]))
    axes[-1].set_xlabel("t [s]")
    lines = [Line2D([], [], **LINE_STYLES["applied"],
                    label="applied" if limited else "τ_u, τ_r"),
             *([Line2D([], [], **LINE_STYLES["commanded"], label="commanded")] if limited
               else []),
             Line2D([], [], **LINE_STYLES["peak"], label="± peak in the run")]
    return _with_mode_legend(fig, traj, iv, "control inputs", 1.07, lines)


def overlay_figure(logs: list[tuple[str, Trajectory]]) -> Figure:
    """e(t) of several logs on one axis, with each distinct r0 and eps."""
    fig, ax = plt.subplots(figsize=(11, 4))
    cmap = plt.get_cmap("tab10")
    bounds: dict[tuple[float, float], None] = {}
    for k, (label, traj) in enumerate(logs):
        t, e = envelope(traj.t, traj["pos_err"])
        ax.plot(t, e, color=cmap(k % 10), linewidth=1.1, label=label)
        bounds[(traj.scenario.controller.r0_m, traj.scenario.eps_m)] = None
    for r0, eps in bounds:
        ax.axhline(r0, **LINE_STYLES["r0"])
        ax.axhline(eps, **LINE_STYLES["eps"])
    (r0, eps), one = next(iter(bounds), (0.0, 0.0)), len(bounds) == 1
    ax.plot([], [], **LINE_STYLES["r0"], label=f"r0 = {r0:g} m" if one else "r0 of each run")
    ax.plot([], [], **LINE_STYLES["eps"], label=f"ε = {eps:g} m" if one else "ε of each run")
    ax.set(xlabel="t [s]", ylabel="position error |r| [m]", ylim=(0, None),
           title=f"position error of {len(logs)} runs")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0,
              ncol=2 if len(logs) > 12 else 1)
    fig.tight_layout()
    return fig


FIGURES = {
    "path": path_figure, "error": error_figure, "states": states_figure,
    "modes": modes_figure, "torques": torques_figure,
}
#: the figure kinds of a log, in the report's order
KINDS = tuple(FIGURES)


def write_figures(traj: Trajectory, out_dir: str | Path, prefix: str) -> dict[str, dict[str, Path]]:
    """Every figure of one log as `<prefix>-<kind>.png/.svg`; kind -> {"png", "svg"} paths."""
    return {kind: save_figure(make(traj), out_dir, f"{prefix}-{kind}")
            for kind, make in FIGURES.items()}
