"""The objective of a search: the smallest normalised margin over the targeted criteria.

Margins come from the verdict (`dpctl.verdict.evaluate`, criteria in `dpctl.criteria`): each
criterion's signed margin in its unit (positive passes) and its normalised margin (margin /
limit). A run that never enters has a finite negative entry margin from its closest approach,
so a search climbs towards failure instead of meeting a plateau.

Both a verdict and a results row (the sweep's `pass_<name>` / `margin_<name>` columns) give the
same judged-criteria map, name -> (passed, normalised margin), on which the objective and the
counterexample test are defined once.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from dpctl import criteria
from dpctl.scenario.models import Scenario
from dpctl.verdict import Verdict

Judged = dict[str, tuple[bool, float]]


def judged_of_verdict(verdict: Verdict) -> Judged:
    """Criterion name -> (passed, normalised margin), for the criteria the verdict judged."""
    return {c.name: (c.passed, float(c.margin_normalised)) for c in verdict.criteria}


def judged_of_row(row: Mapping[str, Any], scenario: Scenario) -> Judged:
    """The same map from a sweep results row (`dpctl.sweep.chunk.row_record`)."""
    out: Judged = {}
    for c in criteria.CRITERIA:
        passed = row.get(f"pass_{c.name}")
        if passed is None:
            continue
        limit = c.limit(scenario)
        assert limit is not None
        out[c.name] = (bool(passed), float(criteria.normalised(row[f"margin_{c.name}"], limit)))
    return out


def objective(judged: Judged, targets: list[str] | None) -> float:
    """The smallest normalised margin over `targets` (None: every judged criterion, i.e. the
    verdict's own margin); +inf if the scenario judges none of them."""
    vals = [n for name, (_, n) in judged.items() if targets is None or name in targets]
    return float(min(vals)) if vals else math.inf


def counterexample(judged: Judged, targets: list[str] | None) -> bool:
    """Whether a targeted criterion failed."""
    return any(not ok for name, (ok, _) in judged.items() if targets is None or name in targets)
