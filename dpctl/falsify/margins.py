"""The objective of a search: the smallest normalised margin over the targeted criteria.

Margins come from the verdict (`dpctl.verdict.evaluate`, criteria in `dpctl.criteria`): each
criterion's signed margin in its unit (positive passes) and its normalised margin (margin /
limit). A run that never enters has a finite negative entry margin from its closest approach,
so a search climbs towards failure instead of meeting a plateau.
"""

from __future__ import annotations

import math

from dpctl.verdict import Verdict


def criterion_margins(verdict: Verdict) -> dict[str, tuple[float, float]]:
    """Criterion name -> (margin in its unit, normalised margin)."""
    return {c.name: (float(c.margin), float(c.margin_normalised)) for c in verdict.criteria}


def objective(verdict: Verdict, targets: list[str] | None) -> float:
    """The smallest normalised margin over `targets` (None: the verdict's own margin, over
    every criterion); +inf if the scenario judges none of them."""
    if targets is None:
        return float(verdict.margin)
    vals = [c.margin_normalised for c in verdict.criteria if c.name in targets]
    return float(min(vals)) if vals else math.inf


def target_failed(verdict: Verdict, targets: list[str] | None) -> bool:
    """Whether a targeted criterion failed (a counterexample)."""
    return any(not c.passed for c in verdict.criteria if targets is None or c.name in targets)
