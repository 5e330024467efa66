"""The tuned parameters as a unit cube: u in [0, 1]^n -> dotted path -> value.

A range [lo, hi] maps linearly; a list of choices takes choice floor(u * k) (u = 1: the last).
The same mapping serves the optimiser, the tables and the files, so a set of values written
anywhere is the one that was simulated.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.scenario.loader import error_message
from dpctl.scenario.models import Scenario
from dpctl.sweep.expand import apply_values


def _is_range(rng: Any) -> bool:
    return isinstance(rng, tuple)


def decode(parameters: dict[str, Any], u: np.ndarray) -> dict[str, Any]:
    """Dotted path -> value for the point u of the unit cube (one coordinate a parameter)."""
    out: dict[str, Any] = {}
    for (path, rng), x in zip(parameters.items(), np.clip(u, 0.0, 1.0), strict=True):
        if _is_range(rng):
            lo, hi = rng
            out[path] = float(lo + float(x) * (hi - lo))
        else:
            k = len(rng.choices)
            out[path] = rng.choices[min(k - 1, int(math.floor(float(x) * k)))]
    return out


def current_values(parameters: dict[str, Any], data: dict[str, Any]) -> dict[str, Any]:
    """The values a scenario mapping holds at the tuned paths (validated: defaults filled)."""
    full = Scenario.model_validate(data).model_dump(mode="json")
    out = {}
    for path in parameters:
        node: Any = full
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        out[path] = node
    return out


def with_values(data: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A copy of the scenario mapping with the tuned paths set (`sweep.expand.apply_values`)."""
    return apply_values(data, values)


def check_parameters(loaded: Any) -> None:
    """Every corner of the parameters (all at lo, mid, hi) must make the base a valid
    scenario; else positioned problems."""
    params = loaded.spec.parameters
    smap = loaded.smap
    for corner in (0.0, 0.5, 1.0):
        values = decode(params, np.full(len(params), corner))
        try:
            Scenario.model_validate(with_values(loaded.base_data, values))
        except ValidationError as exc:
            problems = []
            for e in exc.errors(include_url=False):
                where = ".".join(str(p) for p in e["loc"] if "[" not in str(p))
                hit = next((p for p in params if where.startswith(p) or p.startswith(where)),
                           None)
                loc = ("tune", "parameters", hit) if hit else ("tune", "parameters")
                line, col = smap.position(loc, key=True)
                problems.append(Problem(loaded.file, line, col, ".".join(loc), (
                    f"with every parameter at {corner:g} of its range the scenario is invalid: "
                    f"{where}: {error_message(dict(e))}")))
            raise InputError(sorted(set(problems), key=lambda p: (p.line, p.col))) from None
