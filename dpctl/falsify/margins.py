"""The objective of a search: the smallest normalised margin over the targeted criteria.

Margins come from the verdict (`dpctl.verdict.evaluate`): each criterion's signed margin in its
unit (positive passes) and its normalised margin (margin / limit).
"""

from __future__ import annotations

import math
from typing import Any

from dpctl.verdict import Verdict

# -- TEMPORARY until the registry lands: margins computed from the criteria's values and limits
_UPPER = ("enter_within_s", "eps_m", "heading_tol_deg", "max_tau_u", "max_tau_r")
_FAIL_FINITE = -10.0


def _shim(c: Any, metrics: dict[str, Any], r0: float) -> tuple[float, float]:
    if c.name == "finite":
        return (1.0, 1.0) if c.passed else (_FAIL_FINITE * c.limit, _FAIL_FINITE)
    if c.value is None:
        if c.name == "min_dwell_s":
            return c.limit or 1.0, 1.0
        closest = metrics.get("min_error_m") or metrics.get("final_error_m") or 2 * r0
        norm = -(max(closest - r0, 0.0) / r0) - 1e-3
        return norm * (c.limit or 1.0), norm
    m = c.limit - c.value if c.name in _UPPER else c.value - c.limit
    return m, m / c.limit if c.limit else m
# -- end TEMPORARY


def criterion_margins(verdict: Verdict, metrics: dict[str, Any], r0_m: float
                      ) -> dict[str, tuple[float, float]]:
    """Criterion name -> (margin in its unit, normalised margin)."""
    out = {}
    for c in verdict.criteria:
        m = getattr(c, "margin", None)
        n = getattr(c, "margin_normalised", None)
        if m is None or n is None:
            m, n = _shim(c, metrics, r0_m)
        out[c.name] = (float(m), float(n))
    return out


def objective(margins: dict[str, tuple[float, float]], targets: list[str] | None) -> float:
    """The smallest normalised margin over `targets` (all criteria when None); +inf if none of
    them is judged for this scenario."""
    names = list(margins) if targets is None else [t for t in targets if t in margins]
    vals = [margins[n][1] for n in names]
    return min(vals) if vals else math.inf


def target_failed(verdict: Verdict, targets: list[str] | None) -> bool:
    """Whether a targeted criterion failed (a counterexample)."""
    return any(not c.passed for c in verdict.criteria if targets is None or c.name in targets)
