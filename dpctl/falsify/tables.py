"""The tables `dpctl falsify` and `dpctl envelope` write, typed like the sweep's results.

The convention is the sweep's (`dpctl.sweep.columns`, `dpctl.sweep.store`): a dotted scenario
path becomes a column name with ``__`` for each dot (``current.direction_deg`` ->
``current__direction_deg``); every column has one Arrow type (never ``null``-typed: a column
that no row fills is still typed), lists are Arrow lists, and every field carries a ``unit``
(``"1"`` for a dimensionless number, ``""`` for text and flags) and a ``description`` in its
metadata. The schema's metadata (``dpctl.falsify`` / ``dpctl.envelope``) records the
decision variables, the targets and the objective, or the envelope's axis and limit paths and
the columns that hold them.

``evaluations.parquet`` (one row per simulation of a falsification): ``eval``, ``method``,
``seed``, ``generation``, ``name``, ``u`` (the decision variables in [0, 1]), the physical
values the adversary chose (``current__t_s``, ``current__speed_mps``,
``current__direction_deg`` as lists per piece, ``initial__x`` ..., parameters by path),
``margin`` (the criteria's: smallest normalised margin of the targets), ``rank`` (what the
optimiser ranked by), ``counterexample``, ``passed``, ``failed``, ``margin_<criterion>`` and
``margin_normalised_<criterion>``, key metrics, ``scenario_json`` (replay any row with it).

``points.parquet`` (one row per simulation of an envelope): the axis column and the limit
column (named after their paths), ``passed``, ``margin``, ``phase``, ``iteration``,
``failed``, ``eps_after_entry_m``.
"""

from __future__ import annotations

import json
from typing import Any

from dpctl import criteria
from dpctl import metrics as MX
from dpctl.sweep.columns import column_name
from dpctl.units import unit_from_name

#: metrics copied into the evaluations table (their facts are the registry's, `dpctl.metrics`)
METRIC_COLUMNS = ("eps_after_entry_m", "t_entry_s", "final_error_m", "max_error_m",
                  "min_error_m", "rms_error_m", "switches", "steps", "diverged")
#: a registry kind's Arrow type
ARROW_TYPE = {"float_or_none": "float64", "float": "float64", "count": "int64", "flag": "bool"}


def _unit(u: str | None, type_name: str) -> str:
    """A field's unit: dimensionless numbers "1", text and flags ""."""
    if type_name in ("bool", "string", "list<string>"):
        return ""
    return u or "1"


def variable_columns(space: Any) -> list[tuple[str, str, str, str]]:
    """The columns of the physical values a search space chooses (`SearchSpace.physical`)."""
    cols = []
    if space.current is not None:
        cols += [("current__t_s", "list<float64>", "s", "start time of each current piece"),
                 ("current__speed_mps", "list<float64>", "m/s",
                  "current speed of each piece (adversary's choice)"),
                 ("current__direction_deg", "list<float64>", "deg",
                  "current direction of each piece (adversary's choice)")]
    ini = space.spec.adversary.initial
    if ini is not None:
        if ini.annulus is not None or ini.box is not None:
            cols += [("initial__x", "float64", "m", "start position x (adversary's choice)"),
                     ("initial__y", "float64", "m", "start position y (adversary's choice)")]
        if ini.psi_deg is not None:
            cols.append(("initial__psi_deg", "float64", "deg",
                         "start heading (adversary's choice)"))
    for p in space.spec.adversary.parameters:
        cols.append((column_name(p), "float64", _unit(unit_from_name(p), "float64"),
                     f"{p} (adversary's choice)"))
    return cols


def evaluation_cells(phys: dict[str, Any]) -> dict[str, Any]:
    """A candidate's physical values (`SearchSpace.physical`) as evaluation-table cells."""
    out: dict[str, Any] = {}
    for path, v in phys.items():
        if path == "current":
            out["current__t_s"] = [r[0] for r in v]
            out["current__speed_mps"] = [r[1] for r in v]
            out["current__direction_deg"] = [r[2] for r in v]
        else:
            out[column_name(path)] = float(v)
    return out


def evaluation_columns(space: Any) -> list[tuple[str, str, str, str]]:
    """Every column of ``evaluations.parquet``, in order: (name, type, unit, description)."""
    cols = [("eval", "int64", "1", "evaluation number within the falsification (0-based)"),
            ("method", "string", "", "search method"),
            ("seed", "int64", "1", "seed of the search"),
            ("generation", "int64", "1", "generation (one kernel batch) of the search"),
            ("name", "string", "", "scenario name of the evaluation"),
            ("u", "list<float64>", "1", "decision variables in [0, 1] (see the table's "
             "dpctl.falsify metadata for their names)")]
    cols += variable_columns(space)
    cols += [("margin", "float64", "1", "smallest normalised margin of the targeted criteria "
              "(> 0 passes): the criteria's own"),
             ("rank", "float64", "1", "what the optimiser ranked the candidate by (the "
              "search's objective; smaller is closer to failing)"),
             ("counterexample", "bool", "", "a targeted criterion failed"),
             ("passed", "bool", "", "every criterion of the scenario passed"),
             ("failed", "list<string>", "", "the criteria that failed")]
    for c in criteria.CRITERIA:
        cols.append((f"margin_{c.name}", "float64", _unit(c.unit, "float64"),
                     f"signed margin of {c.name}, positive passes (null: not judged)"))
        cols.append((f"margin_normalised_{c.name}", "float64", "1",
                     f"margin of {c.name} / its limit (null: not judged)"))
    for k in METRIC_COLUMNS:
        m, t = MX.get(k), ARROW_TYPE[MX.get(k).kind]
        cols.append((k, t, _unit(m.unit, t), m.description))
    cols.append(("scenario_json", "string", "", "the evaluation's full scenario (JSON): "
                 "`dpctl run` on it replays the row bit for bit"))
    return cols


def evaluation_meta(space: Any, objective: str) -> dict[str, str]:
    spec = space.spec
    return {"dpctl.falsify": json.dumps({
        "format": "dpctl-falsify-evaluations/1", "name": spec.name,
        "variables": [v.name for v in space.variables],
        "variable_meaning": [v.what for v in space.variables],
        "targets": spec.targets, "objective": objective,
        "column_names": "dotted paths with __ for each dot (dpctl.sweep.columns)"})}


def _value_type(values: list[Any]) -> str:
    vals = [v for v in values if v is not None]
    if vals and all(isinstance(v, bool) for v in vals):
        return "bool"
    if vals and all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
        return "float64"
    return "string"


def axis_cell(value: Any, type_name: str) -> Any:
    """An axis value as a cell: numbers and flags as they are, anything else as JSON text."""
    if type_name == "string" and not isinstance(value, str):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return value


def point_columns(axis_path: str, axis_values: list[Any], limit_path: str
                  ) -> list[tuple[str, str, str, str]]:
    """Every column of ``points.parquet``: the axis and limit columns are named after their
    paths (``current__direction_deg``, ``current__speed_mps``)."""
    at = _value_type(axis_values)
    eps = MX.get("eps_after_entry_m")
    return [(column_name(axis_path), at, _unit(unit_from_name(axis_path), at),
             f"envelope axis: {axis_path}"),
            (column_name(limit_path), "float64",
             _unit(unit_from_name(limit_path), "float64"), f"envelope limit: {limit_path}"),
            ("passed", "bool", "", "every targeted criterion passed"),
            ("margin", "float64", "1", "smallest normalised margin of the targeted criteria"),
            ("phase", "string", "", "prescan or bisect"),
            ("iteration", "int64", "1", "bisection step (0: the pre-scan)"),
            ("failed", "list<string>", "", "the criteria that failed"),
            ("eps_after_entry_m", "float64", eps.unit, eps.description)]


def envelope_meta(axis_path: str, limit_path: str, tolerance: float) -> dict[str, str]:
    return {"dpctl.envelope": json.dumps({
        "format": "dpctl-envelope-points/1", "axis": axis_path, "limit": limit_path,
        "axis_column": column_name(axis_path), "limit_column": column_name(limit_path),
        "tolerance": tolerance,
        "column_names": "dotted paths with __ for each dot (dpctl.sweep.columns)"})}


def point_record(p: dict[str, Any], axis_path: str, limit_path: str, axis_type: str
                 ) -> dict[str, Any]:
    """An envelope point (`envelope.run_envelope`) as a points-table row."""
    rec = {k: v for k, v in p.items() if k not in ("axis_value", "limit_value")}
    rec[column_name(axis_path)] = axis_cell(p["axis_value"], axis_type)
    rec[column_name(limit_path)] = p["limit_value"]
    return rec


def csv_header(axis_path: str, limit_path: str) -> list[str]:
    """envelope.csv's columns: the axis, the largest passing and the first failing limit
    value (named after the limit's path), the status and the non-monotone flag."""
    lim = column_name(limit_path)
    return [column_name(axis_path), f"largest_pass__{lim}", f"first_fail__{lim}", "status",
            "non_monotone"]
