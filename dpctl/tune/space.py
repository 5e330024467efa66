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

from dpctl.errors import InputError
from dpctl.falsify.models import _at
from dpctl.scenario.loader import error_message, error_path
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


def check_points(parameters: dict[str, Any]) -> list[tuple[str, np.ndarray]]:
    """Where the parameters are checked: every range at lo, mid and hi together, and each
    choice of each choices parameter (the others at mid)."""
    n = len(parameters)
    points = [(f"every parameter at {c:g} of its range", np.full(n, c)) for c in (0.0, 0.5, 1.0)]
    for i, (path, rng) in enumerate(parameters.items()):
        if not _is_range(rng):
            k = len(rng.choices)
            for j, value in enumerate(rng.choices):
                u = np.full(n, 0.5)
                u[i] = (j + 0.5) / k
                points.append((f"{path} = {value!r}", u))
    return points


def _invalid(data: dict[str, Any], values: dict[str, Any]) -> ValidationError | None:
    try:
        Scenario.model_validate(with_values(data, values))
    except ValidationError as exc:
        return exc
    return None


def _blame(params: dict[str, Any], data: dict[str, Any], values: dict[str, Any],
           err: Any) -> str | None:
    """The parameter an error belongs to: the one its location names, else the first that
    alone (the others at the scenario's own values) makes the scenario invalid."""
    where = error_path(err)
    hit = next((p for p in params if where.startswith(p) or p.startswith(where)), None)
    if hit is not None:
        return hit
    own = current_values(params, data)
    return next((p for p in params if _invalid(data, {**own, p: values[p]}) is not None), None)


def check_parameters(loaded: Any, cases: list[tuple[str, dict[str, Any]]]) -> None:
    """The base and every fixed case (label, mapping) must stay valid scenarios with every
    range at lo, mid and hi, and the base with each choice; else positioned problems, at the
    parameter to blame."""
    params = loaded.spec.parameters
    for k, (what, u) in enumerate(check_points(params)):
        values = decode(params, u)
        # the corners on every case; each choice on the base only (at most 64 x 64 choices
        # on 2,000 cases would be minutes of checking; a run-time failure is still an
        # input error, positioned at the parameters)
        for label, data in [("the base", loaded.base_data), *(cases if k < 3 else [])]:
            exc = _invalid(data, values)
            if exc is None:
                continue
            problems = set()
            for e in exc.errors(include_url=False):
                hit = _blame(params, data, values, e)
                loc = ("tune", "parameters", hit) if hit else ("tune", "parameters")
                problems.add(_at(loaded.smap, loc, (
                    f"with {what}, {label} is not a valid scenario: {error_path(e)}: "
                    f"{error_message(dict(e))}; narrow the range"), key=True))
            raise InputError(sorted(problems, key=lambda p: (p.line, p.col)))
