"""The figure of a tuning: worst margin over the hard set per round."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402


def rounds_figure(res: Any, title: str) -> Any:
    """Per round: the tuned parameters' worst margin over the set they were tuned on, and the
    best (smallest) margin each falsifier search reached against them."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    xs = [r.index for r in res.rounds]
    ax.plot(xs, [r.score.worst for r in res.rounds], "o-", color="tab:blue", lw=1.6,
            label="tuned: worst margin over the hard set")
    for r in res.rounds:
        for k, s in enumerate(r.searches):
            best = s.best
            if best is not None:
                ax.plot(r.index, best["margin"], "x", color="tab:red" if
                        s.first_counterexample else "tab:green", ms=7,
                        label=None if (r.index, k) != (0, 0) else
                        "falsifier: best margin found (red: a counterexample)")
    if res.start_score is not None:
        ax.axhline(res.start_score.worst, color="tab:gray", ls=":", lw=1.2,
                   label="start parameters on the final set")
    ax.axhline(0.0, color="tab:red", lw=1, ls="--", label="pass / fail (margin 0)")
    ax.set_xlabel("round")
    ax.set_ylabel("normalised margin")
    ax.set_xticks(xs)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
