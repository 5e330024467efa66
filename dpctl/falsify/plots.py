"""Figures of a falsification (convergence) and of an envelope (polar or line)."""

from __future__ import annotations

import math
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLOURS = {"cmaes": "tab:blue", "random": "tab:gray", "de": "tab:green"}


def convergence_figure(runs: list[Any], title: str) -> Any:
    """Best margin so far against simulations, one curve per search run."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for run in runs:
        best = run.best_so_far()
        if best.size == 0:
            continue
        x = np.arange(1, best.size + 1)
        ax.step(x, best, where="post", color=COLOURS.get(run.method), lw=1.6,
                label=f"{run.method} (seed {run.seed}): best {best[-1]:+.3f}")
        first = run.first_counterexample
        if first is not None:
            ax.plot(first["eval"] + 1, best[first["eval"]], "o", color=COLOURS.get(run.method),
                    ms=5)
    ax.axhline(0.0, color="tab:red", lw=1, ls="--", label="pass / fail (margin 0)")
    ax.set_xlabel("simulations")
    ax.set_ylabel("best normalised margin so far")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def envelope_figure(rows: list[dict[str, Any]], points: list[dict[str, Any]], axis_path: str,
                    limit_path: str, paper_bound: float | None, bound_label: str,
                    title: str) -> Any:
    """The envelope: polar when the axis is a direction in degrees, else a line plot.

    Evaluated points are drawn as passing (green) and failing (red) dots; the paper's bound (if
    any) as a dashed line.
    """
    polar = axis_path.endswith("direction_deg")
    fig = plt.figure(figsize=(6.6, 7.2) if polar else (7.5, 4.5))
    ax = fig.add_subplot(111, projection="polar" if polar else None)

    def th(v: float) -> float:
        return math.radians(v) if polar else v

    xs = [th(r["axis_value"]) for r in rows]
    ys = [r["bound"] if r["bound"] is not None else np.nan for r in rows]
    if polar and rows:
        xs, ys = [*xs, xs[0]], [*ys, ys[0]]
    ax.plot(xs, ys, "-", color="tab:blue", lw=2, label="envelope (largest passing value)")
    for passed, colour, label in ((True, "tab:green", "pass"), (False, "tab:red", "fail")):
        pts = [p for p in points if p["passed"] == passed]
        ax.scatter([th(p["axis_value"]) for p in pts], [p["limit_value"] for p in pts], s=8,
                   color=colour, alpha=0.6, label=f"evaluated: {label}")
    odd = [r for r in rows if r["non_monotone"]]
    if odd:
        ax.scatter([th(r["axis_value"]) for r in odd], [r["bound"] or 0 for r in odd], s=60,
                   facecolors="none", edgecolors="black", label="non-monotone bracket")
    if paper_bound is not None:
        grid = np.linspace(0, 2 * math.pi, 361) if polar else [min(xs), max(xs)]
        ax.plot(grid, np.full(len(grid), paper_bound), "--", color="tab:orange", lw=1.5,
                label=bound_label)
    if not polar:
        ax.set_xlabel(axis_path)
        ax.set_ylabel(limit_path)
        ax.grid(alpha=0.3)
    note = f"\n{bound_label}" if paper_bound is None and bound_label else ""
    ax.set_title(title + ("" if not polar else f"\nradius: {limit_path}") + note, fontsize=9)
    if polar:
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2)
    else:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
