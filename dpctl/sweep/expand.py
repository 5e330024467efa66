"""Expansion of a sweep's axes into rows: (varied values, validated Scenario).

Order is part of the format, so that a row index always means the same scenario:
- grid: the cartesian product in the order of `vary`, the first axis varying slowest;
- zip: the i-th value of every axis;
- random: row i draws each axis, in the order of `vary`, from numpy's
  `default_rng([seed, i])`: a row depends on (seed, i) only, not on `samples`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from typing import Any

from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.scenario.models import Scenario
from dpctl.sweep.models import MAX_ROWS, Axis, Range, Row, Sweep

Loc = tuple[Any, ...]


def range_values(r: Range) -> list[float | int]:
    """start + k*step for k = 0.. while within stop (stop included when on the grid, to 1e-9).

    Integer start and step give integers; other values are rounded to 12 significant digits,
    so that 0.1-steps give 0.3, not 0.30000000000000004.
    """
    n = int(math.floor((r.stop - r.start) / r.step + 1e-9))
    if float(r.start).is_integer() and float(r.step).is_integer():
        return [int(r.start) + k * int(r.step) for k in range(n + 1)]
    return [float(f"{r.start + k * r.step:.12g}") for k in range(n + 1)]


def axis_list(axis: Axis) -> list[Any] | None:
    """The explicit values of an axis (values or range), None for a distribution."""
    if axis.values is not None:
        return list(axis.values)
    if axis.range is not None:
        return range_values(axis.range)
    return None


def _draw(rng: Any, axis: Axis) -> tuple[Any, str]:
    """One random value of an axis and the key of its node in the file."""
    d = axis.distribution
    if d is None:
        vals = axis_list(axis)
        assert vals is not None
        return vals[int(rng.integers(len(vals)))], "values" if axis.values is not None else "range"
    if d.uniform is not None:
        return float(rng.uniform(d.uniform[0], d.uniform[1])), "distribution"
    if d.normal is not None:
        return float(rng.normal(d.normal[0], d.normal[1])), "distribution"
    assert d.choice is not None
    return d.choice[int(rng.integers(len(d.choice)))], "distribution"


def combinations(sweep: Sweep) -> list[tuple[dict[str, Any], dict[str, Loc]]]:
    """Every row's values and, per axis, where in the sweep file that value comes from."""
    spec = sweep.spec
    paths = list(spec.vary)
    smap = sweep.smap
    if spec.combine == "random":
        import numpy as np

        out = []
        assert spec.samples is not None and spec.seed is not None
        for i in range(spec.samples):
            rng = np.random.default_rng([spec.seed, i])
            vals, locs = {}, {}
            for p in paths:
                vals[p], key = _draw(rng, spec.vary[p])
                locs[p] = ("sweep", "vary", p, key)
            out.append((vals, locs))
        return out

    lists = {p: axis_list(spec.vary[p]) or [] for p in paths}

    def loc(p: str, k: int) -> Loc:
        ax = spec.vary[p]
        return ("sweep", "vary", p, "values", k) if ax.values is not None else (
            "sweep", "vary", p, "range")

    if spec.combine == "zip":
        lengths = {p: len(v) for p, v in lists.items()}
        if len(set(lengths.values())) > 1:
            first = paths[0]
            problems = []
            for p in paths[1:]:
                if lengths[p] != lengths[first]:
                    line, col = smap.position(("sweep", "vary", p), key=True)
                    problems.append(Problem(
                        smap.file, line, col, f"sweep.vary.{p}",
                        f"combine: zip needs axes of equal length: {p} has {lengths[p]} values, "
                        f"{first} has {lengths[first]}"))
            raise InputError(problems)
        n = lengths[paths[0]]
        return [({p: lists[p][k] for p in paths}, {p: loc(p, k) for p in paths})
                for k in range(n)]

    total = math.prod(len(v) for v in lists.values())
    if total > MAX_ROWS:
        line, col = smap.position(("sweep", "vary"), key=True)
        raise InputError([Problem(smap.file, line, col, "sweep.vary",
                                  f"the grid has {total:,} rows (limit {MAX_ROWS:,}); use fewer "
                                  "values or combine: random")])
    out = []
    for ks in itertools.product(*(range(len(lists[p])) for p in paths)):
        out.append(({p: lists[p][k] for p, k in zip(paths, ks, strict=True)},
                    {p: loc(p, k) for p, k in zip(paths, ks, strict=True)}))
    return out


def _clean_loc(loc: Any) -> Loc:
    """A pydantic error location without union-branch tags such as 'function-after[...]'."""
    return tuple(p for p in loc if isinstance(p, int) or "[" not in str(p))


def _copy(v: Any) -> Any:
    """Copy plain YAML data (dicts, lists, scalars): much faster than copy.deepcopy."""
    if isinstance(v, dict):
        return {k: _copy(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_copy(x) for x in v]
    return v


def _merge(dst: dict[str, Any], src: dict[str, Any]) -> None:
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = _copy(v)


def apply_values(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """A copy of the base scenario's data with each dotted path set (mappings are merged)."""
    data = _copy(base)
    for path, value in values.items():
        parts = path.split(".")
        node = data
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        last = parts[-1]
        if isinstance(value, dict) and isinstance(node.get(last), dict):
            _merge(node[last], value)
        else:
            node[last] = _copy(value)
    return data


def _dumps(d: dict[str, Any]) -> str:
    return json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _hash_of(full: dict[str, Any]) -> str:
    d = {k: v for k, v in full.items() if k not in ("name", "description")}
    return hashlib.sha256(_dumps(d).encode()).hexdigest()[:16]


def scenario_id(scenario: Scenario) -> str:
    """Stable hash of what is simulated (name and description excluded): the first 16 hex
    digits of the SHA-256 of its canonical JSON."""
    return _hash_of(scenario.model_dump(mode="json"))


def row_name(sweep_name: str, index: int, n_rows: int) -> str:
    return f"{sweep_name}-{index:0{max(4, len(str(max(n_rows - 1, 0))))}d}"


def _fmt_values(values: dict[str, Any]) -> str:
    return ", ".join(f"{p}={json.dumps(v, separators=(',', ':'))}" for p, v in values.items())


def _blame(err_loc: Loc, locs: dict[str, Loc], spec_criteria: bool) -> Loc:
    """The sweep file node a validation error of a row belongs to."""
    if err_loc:
        for p, loc in locs.items():
            parts = tuple(p.split("."))
            n = min(len(parts), len(err_loc))
            if parts[:n] == tuple(map(str, err_loc[:n])):
                return loc
        if spec_criteria and err_loc[0] == "criteria":
            return ("sweep", "criteria")
    return ("sweep", "vary")


def expand(sweep: Sweep) -> None:
    """Fill sweep.rows (every row validated with the scenario models) and sweep.fingerprint.

    Invalid rows are load-time errors positioned on the value that caused them; identical
    errors of many rows are reported once, with a count.
    """
    spec = sweep.spec
    smap = sweep.smap
    combos = combinations(sweep)
    n = len(combos)
    base = _copy(sweep.base_data)
    if spec.criteria is not None:
        over = spec.criteria.model_dump(mode="json", exclude_unset=True)
        crit = base.get("criteria")
        base["criteria"] = {**(crit if isinstance(crit, dict) else {}), **over}

    rows: list[Row] = []
    grouped: dict[tuple[int, int, str, str], list[Any]] = {}
    for i, (values, locs) in enumerate(combos):
        data = apply_values(base, values)
        data["name"] = row_name(spec.name, i, n)
        if "description" not in values:
            data["description"] = f"row {i} of sweep {spec.name}: {_fmt_values(values)}"
        try:
            scen = Scenario.model_validate(data)
        except ValidationError as exc:
            for e in exc.errors(include_url=False):
                eloc = _clean_loc(e["loc"])
                node = _blame(eloc, locs, spec.criteria is not None)
                line, col = smap.position(node)
                msg = e["msg"].removeprefix("Value error, ")
                key = (line, col, ".".join(map(str, eloc)) or "scenario", msg)
                grouped.setdefault(key, []).append((i, values))
            continue
        full = scen.model_dump(mode="json")
        rows.append(Row(i, values, scen, _hash_of(full), _dumps(full)))

    if grouped:
        problems = []
        for (line, col, fld, msg), hits in grouped.items():
            i, values = hits[0]
            more = f" (and {len(hits) - 1} more rows)" if len(hits) > 1 else ""
            problems.append(Problem(
                smap.file, line, col, "sweep.vary",
                f"row {i} ({_fmt_values(values)}) is not a valid scenario{more}: {fld}: {msg}"))
        problems.sort(key=lambda p: (p.line, p.col))
        raise InputError(problems[:20] + ([Problem(
            smap.file, 1, 1, "sweep", f"... and {len(problems) - 20} more kinds of invalid rows")]
            if len(problems) > 20 else []))

    h = hashlib.sha256(spec.name.encode())
    for r in rows:
        h.update(b"\0")
        h.update(r.scenario_json.encode())
    sweep.rows = rows
    sweep.fingerprint = h.hexdigest()[:20]
