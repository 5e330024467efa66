"""Column names of results.parquet: ``current.direction_deg`` -> ``current__direction_deg`` (a
Python identifier for ``df.query``, polars' ``pl.col``); a mapping axis gets one column per leaf
(``initial__x``, holding the effective value); list-valued or mixed axes one JSON text column
(``json_axes`` in the table's metadata)."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

SEP = "__"


def column_name(path: str) -> str:
    """``current.direction_deg`` -> ``current__direction_deg``."""
    return path.replace(".", SEP)


def leaf_paths(value: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted paths of the scalar leaves of a mapping, in order."""
    out = []
    for k, v in value.items():
        p = f"{prefix}{k}"
        out.extend(leaf_paths(v, p + ".") if isinstance(v, Mapping) else [p])
    return out


def mapping_leaves(values: Iterable[Any]) -> list[str] | None:
    """The union of leaf paths when every value of an axis is a mapping, else None."""
    vals = list(values)
    if not vals or not all(isinstance(v, Mapping) for v in vals):
        return None
    seen: dict[str, None] = {}
    for v in vals:
        seen.update(dict.fromkeys(leaf_paths(v)))
    return list(seen)


def lookup(data: Any, path: str) -> Any:
    """The value at a dotted path of nested mappings (None if absent)."""
    for part in path.split("."):
        if not isinstance(data, Mapping) or part not in data:
            return None
        data = data[part]
    return data


def axis_cells(values: Mapping[str, Any], layout: Mapping[str, list[str]],
               json_axes: Iterable[str], scenario_data: Callable[[], Any] | None = None
               ) -> dict[str, Any]:
    """A row's axis columns from its axis values; `layout` gives a mapping axis's leaves, and
    `scenario_data()` (called only if needed) the full scenario for a leaf a value left out."""
    js = set(json_axes)
    out: dict[str, Any] = {}
    full: list[Any] = []
    for axis, v in values.items():
        leaves = layout.get(axis) or []
        if axis in js:
            out[column_name(axis)] = json.dumps(v, sort_keys=True, separators=(",", ":"))
        elif leaves:
            for leaf in leaves:
                cell = lookup(v, leaf)
                if cell is None and scenario_data is not None:
                    if not full:
                        full.append(scenario_data())
                    cell = lookup(full[0], f"{axis}.{leaf}")
                out[column_name(f"{axis}.{leaf}")] = cell
        else:
            out[column_name(axis)] = v
    return out


def axis_columns(axis: str, meta: Mapping[str, Any]) -> list[str]:
    """The columns of one axis, from the table's ``dpctl.sweep`` metadata."""
    layout = meta.get("axis_columns", {})
    return list(layout.get(axis, [column_name(axis)]))


def record_axis_value(rec: Mapping[str, Any], axis: str, meta: Mapping[str, Any]) -> Any:
    """An axis's value in a table row: the scalar, or a mapping axis's leaves as a dict."""
    cols = axis_columns(axis, meta)
    prefix = column_name(axis) + SEP
    if cols == [column_name(axis)]:
        return rec.get(cols[0])
    return {c[len(prefix):].replace(SEP, "."): rec.get(c) for c in cols}


def axis_label(value: Any) -> Any:
    """A value fit for a plot axis or a table cell: mappings as compact JSON text."""
    if isinstance(value, Mapping | list):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return value


@dataclass
class AxisLayout:
    """How a sweep's axes map to columns: `leaves` of each mapping axis, `json_axes`."""

    leaves: dict[str, list[str]] = field(default_factory=dict)
    json_axes: Sequence[str] = ()

    def cells(self, values: Mapping[str, Any], scenario: Any = None) -> dict[str, Any]:
        """A row's axis columns (`axis_cells`); `scenario` fills leaves a value left out."""
        data = scenario.model_dump if scenario is not None else None
        return axis_cells(values, self.leaves, self.json_axes, data)
