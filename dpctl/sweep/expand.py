"""Expansion of a sweep's axes into rows (varied values, validated Scenario), on demand.

The order is part of the format: grid is the cartesian product in the order of `vary` (first
axis slowest), zip the i-th value of every axis, random draws row i from
`default_rng([seed, i])`. Row i is a pure function of the sweep and i, so a sweep of more than
`EAGER_ROWS` validates a sample at load time and each other row as its chunk is prepared.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.scenario.models import Scenario, clean_loc
from dpctl.sweep.models import MAX_ROWS, Axis, Range, Row, Sweep, _problems_at

Loc = tuple[Any, ...]
#: sweeps with at most this many rows are expanded and validated whole at load time
EAGER_ROWS = 10_000
#: a larger sweep validates this many leading rows at load time (plus every listed value once)
SAMPLE_ROWS = 500
#: ... and at most this many rows that cover the listed values of its axes
COVER_ROWS = 2_000
#: at most this many positioned problems are listed
MAX_PROBLEMS = 20


def range_values(r: Range) -> list[float | int]:
    """start + k*step up to stop (to 1e-9): integers for integer start and step, else rounded
    to 12 significant digits (0.3, not 0.30000000000000004)."""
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


@dataclass
class RowSpace:
    """Every row of a sweep without holding any: row i's values and where they come from."""

    combine: str
    axes: dict[str, Axis]
    seed: int | None
    lists: dict[str, list[Any]] = field(default_factory=dict)
    n: int = 0
    _strides: dict[str, int] = field(default_factory=dict)

    @classmethod
    def of(cls, sweep: Sweep) -> RowSpace:
        spec = sweep.spec
        lists = {p: vals for p, a in spec.vary.items() if (vals := axis_list(a)) is not None}
        space = cls(spec.combine, dict(spec.vary), spec.seed, lists)
        paths = list(spec.vary)
        if spec.combine == "random":
            assert spec.samples is not None and spec.seed is not None
            space.n = spec.samples
        elif spec.combine == "zip":
            space.n = _zip_length(sweep, lists)
        else:
            space.n = math.prod(len(lists[p]) for p in paths)
            stride = 1
            for p in reversed(paths):
                space._strides[p] = stride
                stride *= len(lists[p])
        return space

    def values(self, i: int) -> dict[str, Any]:
        """Row i's value of every axis, in the order of `vary`."""
        if self.combine == "random":
            assert self.seed is not None
            rng = np.random.default_rng([self.seed, i])
            return {p: self._draw(rng, p) for p in self.axes}
        if self.combine == "zip":
            return {p: self.lists[p][i] for p in self.axes}
        return {p: self.lists[p][(i // self._strides[p]) % len(self.lists[p])]
                for p in self.axes}

    def locs(self, i: int) -> dict[str, Loc]:
        """Per axis, the node of the sweep file row i's value comes from."""
        out: dict[str, Loc] = {}
        for p, ax in self.axes.items():
            if self.combine == "random":
                key = ("distribution" if ax.distribution is not None else
                       "values" if ax.values is not None else "range")
                out[p] = ("sweep", "vary", p, key)
            elif ax.values is not None:
                k = i if self.combine == "zip" else (i // self._strides[p]) % len(self.lists[p])
                out[p] = ("sweep", "vary", p, "values", k)
            else:
                out[p] = ("sweep", "vary", p, "range")
        return out

    def candidates(self, p: str) -> list[Any]:
        """Every value axis p can take (a representative float for a continuous distribution)."""
        d = self.axes[p].distribution
        if d is None:
            return self.lists[p]
        if d.choice is not None:
            return list(d.choice)
        return [0.0]

    def cover(self, limit: int) -> list[int]:
        """Rows in which each listed value of each axis appears at least once (grid and zip)."""
        if self.combine == "random":
            return []
        out: set[int] = set()
        for p in self.axes:
            step = 1 if self.combine == "zip" else self._strides[p]
            out.update(k * step for k in range(len(self.lists[p])))
            if len(out) >= limit:
                break
        return sorted(out)[:limit]

    def _draw(self, rng: Any, p: str) -> Any:
        d = self.axes[p].distribution
        if d is None:
            vals = self.lists[p]
            return vals[int(rng.integers(len(vals)))]
        if d.uniform is not None:
            return float(rng.uniform(d.uniform[0], d.uniform[1]))
        if d.normal is not None:
            return float(rng.normal(d.normal[0], d.normal[1]))
        assert d.choice is not None
        return d.choice[int(rng.integers(len(d.choice)))]


def _zip_length(sweep: Sweep, lists: dict[str, list[Any]]) -> int:
    paths = list(sweep.spec.vary)
    lengths = {p: len(lists[p]) for p in paths}
    first = paths[0]
    problems = []
    for p in paths[1:]:
        if lengths[p] != lengths[first]:
            problems.append(_problems_at(
                sweep.smap, ("sweep", "vary", p), f"sweep.vary.{p}",
                f"combine: zip needs axes of equal length: {p} has {lengths[p]} values, "
                f"{first} has {lengths[first]}", key=True))
    if problems:
        raise InputError(problems)
    return lengths[first]


def check_size(sweep: Sweep, space: RowSpace) -> None:
    """Refuse, at once, a sweep of more than MAX_ROWS rows, saying how many it has."""
    if space.n > MAX_ROWS:
        what = "grid" if space.combine == "grid" else "sweep"
        raise InputError([_problems_at(sweep.smap, ("sweep", "vary"), "sweep.vary",
                                       f"the {what} has {space.n:,} rows (limit {MAX_ROWS:,});"
                                       " use fewer values or combine: random", key=True)])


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
    """The base scenario's data with each dotted path set (mappings merged); `base` is never
    changed (the mappings on each path are copied, the rest shared)."""
    data = dict(base)
    for path, value in values.items():
        parts = path.split(".")
        node = data
        for part in parts[:-1]:
            child = node.get(part)
            node[part] = dict(child) if isinstance(child, dict) else {}
            node = node[part]
        last = parts[-1]
        if isinstance(value, dict) and isinstance(node.get(last), dict):
            node[last] = _copy(node[last])
            _merge(node[last], value)
        else:
            node[last] = _copy(value)
    return data


#: the canonical JSON of scenario data: sorted keys, compact, finite numbers only
_CANONICAL = json.JSONEncoder(sort_keys=True, separators=(",", ":"), allow_nan=False)


_dumps = _CANONICAL.encode


#: the top-level keys a scenario's id leaves out: they name it, they do not change what runs
_UNHASHED = ("name", "description")


def _id_and_json(full: dict[str, Any]) -> tuple[str, str]:
    """(id, canonical JSON) of a scenario's data: the id is the first 16 hex digits of the
    SHA-256 of the same JSON without `_UNHASHED`, each top-level value encoded once."""
    parts = {k: f"{_dumps(k)}:{_dumps(v)}" for k, v in sorted(full.items())}
    hashed = "{" + ",".join(v for k, v in parts.items() if k not in _UNHASHED) + "}"
    return hashlib.sha256(hashed.encode()).hexdigest()[:16], "{" + ",".join(parts.values()) + "}"


def scenario_id(scenario: Scenario) -> str:
    """Stable hash of what is simulated (name and description excluded)."""
    return _id_and_json(scenario.model_dump(mode="json"))[0]


def row_name(sweep_name: str, index: int, n_rows: int) -> str:
    return f"{sweep_name}-{index:0{max(4, len(str(max(n_rows - 1, 0))))}d}"


def _fmt_values(values: dict[str, Any]) -> str:
    return ", ".join(f"{p}={_value_text(v)}" for p, v in values.items())


def _value_text(v: Any) -> str:
    """A varied value as compact JSON (a finite float's repr is its JSON)."""
    if type(v) is float and math.isfinite(v):
        return repr(v)
    return json.dumps(v, separators=(",", ":"))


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


# -- rows ------------------------------------------------------------------------------------

RowErrors = list[tuple[Loc, str]]


def row_base(sweep: Sweep) -> dict[str, Any]:
    """The base scenario's data with the sweep's criteria overrides applied."""
    base = _copy(sweep.base_data)
    if sweep.spec.criteria is not None:
        over = sweep.spec.criteria.model_dump(mode="json", exclude_unset=True)
        crit = base.get("criteria")
        base["criteria"] = {**(crit if isinstance(crit, dict) else {}), **over}
    return base


def build_row(base: dict[str, Any], sweep_name: str, n_rows: int, i: int,
              values: dict[str, Any]) -> Row | RowErrors:
    """Row i of a sweep, validated with the scenario models, or its validation errors."""
    data = apply_values(base, values)
    data["name"] = row_name(sweep_name, i, n_rows)
    if "description" not in values:
        data["description"] = f"row {i} of sweep {sweep_name}: {_fmt_values(values)}"
    try:
        scen = Scenario.model_validate(data)
    except ValidationError as exc:
        return [(clean_loc(e["loc"]), e["msg"].removeprefix("Value error, "))
                for e in exc.errors(include_url=False)]
    return Row(i, values, scen, *_id_and_json(scen.model_dump(mode="json")))


def row_problems(sweep: Sweep, invalid: list[tuple[int, RowErrors]]) -> list[Problem]:
    """Positioned problems of invalid rows: identical errors of many rows once, with a count."""
    space: RowSpace = sweep.space
    smap = sweep.smap
    grouped: dict[tuple[int, int, str, str], list[int]] = {}
    for i, errs in invalid:
        locs = space.locs(i)
        for eloc, msg in errs:
            line, col = smap.position(_blame(eloc, locs, sweep.spec.criteria is not None))
            key = (line, col, ".".join(map(str, eloc)) or "scenario", msg)
            grouped.setdefault(key, []).append(i)
    problems = []
    for (line, col, fld, msg), hits in grouped.items():
        i = hits[0]
        more = f" (and {len(hits) - 1} more rows)" if len(hits) > 1 else ""
        problems.append(Problem(
            smap.file, line, col, "sweep.vary",
            f"row {i} ({_fmt_values(space.values(i))}) is not a valid scenario{more}: "
            f"{fld}: {msg}"))
    problems.sort(key=lambda p: (p.line, p.col))
    if len(problems) > MAX_PROBLEMS:
        problems = problems[:MAX_PROBLEMS] + [Problem(
            smap.file, 1, 1, "sweep",
            f"... and {len(problems) - MAX_PROBLEMS} more kinds of invalid rows")]
    return problems


class LazyRows(Sequence[Row]):
    """The rows of a large sweep, each built (and validated) when it is asked for."""

    def __init__(self, sweep: Sweep):
        self._sweep = sweep
        self._base = row_base(sweep)

    def __len__(self) -> int:
        return int(self._sweep.space.n)

    @overload
    def __getitem__(self, i: int) -> Row: ...

    @overload
    def __getitem__(self, i: slice) -> list[Row]: ...

    def __getitem__(self, i: int | slice) -> Row | list[Row]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(i)
        i %= n
        row = build_row(self._base, self._sweep.name, n, i, self._sweep.space.values(i))
        if not isinstance(row, Row):
            raise InputError(row_problems(self._sweep, [(i, row)]))
        return row


def build_rows(base: dict[str, Any], sweep_name: str, n_rows: int,
               values: Iterable[tuple[int, dict[str, Any]]]
               ) -> tuple[list[Row], list[tuple[int, RowErrors]]]:
    """The rows (index, values) that validate, and the others' errors."""
    rows: list[Row] = []
    invalid: list[tuple[int, RowErrors]] = []
    for i, vals in values:
        row = build_row(base, sweep_name, n_rows, i, vals)
        if isinstance(row, Row):
            rows.append(row)
        else:
            invalid.append((i, row))
    return rows, invalid


def _validate(sweep: Sweep, indices: Sequence[int]) -> list[Row]:
    space: RowSpace = sweep.space
    rows, invalid = build_rows(row_base(sweep), sweep.name, space.n,
                               ((i, space.values(i)) for i in indices))
    if invalid:
        raise InputError(row_problems(sweep, invalid))
    return rows


def fingerprint(sweep: Sweep, first: Row, last: Row) -> str:
    """What identifies a sweep's rows without making them: name, row count, definition and the
    full scenarios of the first and last rows (every default of this dpctl version)."""
    spec = sweep.spec.model_dump(mode="json", exclude={"report", "description"})
    spec["base"] = sweep.base_data
    h = hashlib.sha256(b"dpctl-sweep-rows/2\0")
    for part in (spec["name"], str(sweep.space.n), _dumps(spec), first.scenario_json,
                 last.scenario_json):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:20]


def expand(sweep: Sweep) -> None:
    """Fill sweep.space, sweep.rows and sweep.fingerprint, validating every row (up to
    EAGER_ROWS) or a sample; invalid rows are positioned on the value that caused them."""
    space = RowSpace.of(sweep)
    sweep.space = space
    check_size(sweep, space)
    n = space.n
    if n <= EAGER_ROWS:
        rows = _validate(sweep, range(n))
        sweep.rows = rows
        first, last = (rows[0], rows[-1]) if rows else (None, None)
    else:
        sample = sorted({*range(SAMPLE_ROWS), *space.cover(COVER_ROWS), n - 1})
        checked = _validate(sweep, sample)
        sweep.rows = LazyRows(sweep)
        first, last = checked[0], checked[-1]
    if first is None or last is None:  # pragma: no cover - vary has min_length=1
        raise InputError([Problem(sweep.smap.file, 1, 1, "sweep", "the sweep has no rows")])
    sweep.fingerprint = fingerprint(sweep, first, last)


__all__ = ["EAGER_ROWS", "LazyRows", "RowSpace", "apply_values", "axis_list", "build_row",
           "expand", "range_values", "row_base", "row_name", "row_problems", "scenario_id"]
