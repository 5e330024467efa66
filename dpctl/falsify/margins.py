"""The objective of a search: the smallest normalised margin over the targeted criteria.

Margins come from the verdict (`dpctl.verdict.evaluate`, criteria in `dpctl.criteria`): each
criterion's signed margin in its unit (positive passes) and its normalised margin (margin /
limit). A run that never enters has a finite negative entry margin from its closest approach,
so a search climbs towards failure instead of meeting a plateau.

What an optimiser ranks by is a separate, named choice (`OBJECTIVES`, the file's
`search.objective`): verdicts, counterexamples and every reported margin stay the criteria's
own. The default, ``averaged`` (averaged robustness, after Akazaki & Hasuo, CAV 2015), ranks
the eps criterion by its time-averaged counterpart: the eps margin is decided by the largest
error after entry, which on most candidates is the overshoot just after entering and so flat
across them, while the margin of the RMS error after entry against the same limit falls with
every later excursion; see `search_value`.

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


#: what a search may rank candidates by (the file's `search.objective`)
OBJECTIVES = ("averaged", "margin")


def averaged_margin(name: str, row: Mapping[str, Any]) -> float | None:
    """The averaged (time-mean) counterpart of criterion `name`'s normalised margin, or None.

    eps_m: (limit - RMS of |r| after the first entry) / limit, the margin of the RMS error
    against the same limit: it falls with every later excursion, while the eps margin only
    moves once an excursion beats the overshoot just after entry. Other criteria: None.
    """
    if name != "eps_m":
        return None
    rms, limit = row.get("rms_error_m"), row.get("eps_limit_m")
    if rms is None or limit is None or not math.isfinite(rms) or not limit > 0:
        return None
    return float((limit - rms) / limit)


def search_value(name: str, row: Mapping[str, Any], targets: list[str] | None) -> float:
    """What objective `name` ranks a results row by (smaller: closer to failing).

    ``margin``: the row's objective (the smallest normalised margin over the targets).
    ``averaged``: the smallest over the targets of each criterion's averaged margin
    (`averaged_margin`), or of its normalised margin where it has none.
    """
    if name == "margin":
        return float(row["objective"])
    vals = []
    for c in criteria.CRITERIA:
        norm = row.get(f"margin_normalised_{c.name}")
        if norm is None or row.get(f"pass_{c.name}") is None or (
                targets is not None and c.name not in targets):
            continue
        avg = averaged_margin(c.name, row)
        vals.append(float(norm) if avg is None else avg)
    return float(min(vals)) if vals else math.inf
