"""Replay files: the scenario of a sweep row as a plain scenario YAML that `dpctl run` replays bit
for bit, for the worst rows (OUT/replay) and failing rows (OUT/failures)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from dpctl.atomic import write_text_atomic
from dpctl.errors import InputError, Problem
from dpctl.paths import output_under
from dpctl.scenario.models import Scenario
from dpctl.sweep.columns import axis_label, record_axis_value


def scenario_yaml(scenario_json: str, header: str = "") -> str:
    """A row's scenario as a scenario file (`dpctl run` replays it bit for bit)."""
    data = Scenario.model_validate_json(scenario_json).model_dump(mode="json")
    return header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def replay_header(sweep_name: str, rec: dict[str, Any], axes: list[str],
                  meta: dict[str, Any] | None = None) -> str:
    """The comment block of a replay file. `rec` is a table row (`meta`: the table's
    ``dpctl.sweep`` metadata, for the axis columns) or a mapping axis -> value (no `meta`)."""
    vals = ", ".join(f"{a} = {_axis_value(rec, a, meta)}" for a in axes)
    return (f"# Row {rec['index']} of sweep {sweep_name} (scenario_id {rec['scenario_id']}).\n"
            f"# Varied: {vals}\n# Replay: dpctl run <this file>\n")


def _axis_value(rec: dict[str, Any], axis: str, meta: dict[str, Any] | None) -> Any:
    if meta is None:
        return rec.get(axis)
    return axis_label(record_axis_value(rec, axis, meta))


WORST_COLUMNS = ["index", "name", "scenario_id", "passed", "failed", "eps_after_entry_m",
                 "eps_limit_m", "t_entry_s", "final_error_m", "diverged"]


def _badness(r: dict[str, Any]) -> tuple[Any, ...]:
    """Sort key, worst first: failing, diverged, most failed criteria, largest eps / limit
    (never entered counts as infinitely bad), largest final error, then the row index."""
    eps = r["eps_after_entry_m"]
    ratio = math.inf if eps is None else eps / r["eps_limit_m"]
    return (r["passed"], not r["diverged"], -len(r["failed"]), -ratio,
            -(r["final_error_m"] or 0.0), r["index"])


class WorstRows:
    """The k worst rows of a table seen chunk by chunk: memory bounded by k and one chunk."""

    def __init__(self, k: int):
        self.k = max(0, k)
        self._best: list[tuple[tuple[Any, ...], int]] = []
        self._full: dict[int, dict[str, Any]] = {}

    def add(self, table: Any) -> None:
        """Consider one chunk's table (all columns, or WORST_COLUMNS only: `rows` fetches)."""
        if self.k == 0 or table.num_rows == 0:
            return
        keys = [(_badness(r), r["index"]) for r in table.select(WORST_COLUMNS).to_pylist()]
        self._best = heapq.nsmallest(self.k, self._best + keys)
        keep = {i for _, i in self._best}
        new = keep - self._full.keys()
        if new and table.num_columns > len(WORST_COLUMNS):
            for r in table.filter(_index_mask(table, new)).to_pylist():
                self._full[r["index"]] = r
        self._full = {i: r for i, r in self._full.items() if i in keep}

    def rows(self, fetch: Callable[[set[int]], list[dict[str, Any]]] | None = None
             ) -> list[dict[str, Any]]:
        """The full records of the k worst rows, worst first (`fetch`: records by index)."""
        missing = {i for _, i in self._best} - self._full.keys()
        if missing:
            assert fetch is not None, "rows seen by their WORST_COLUMNS only need a fetch"
            self._full.update((r["index"], r) for r in fetch(missing))
        return [self._full[i] for _, i in self._best]


def worst_rows(table: Any, k: int) -> list[dict[str, Any]]:
    """The k worst rows of a table (`_badness`)."""
    tracker = WorstRows(k)
    tracker.add(table)
    return tracker.rows()


def _index_mask(table: Any, idx: set[int]) -> Any:
    import pyarrow as pa
    import pyarrow.compute as pc

    return pc.is_in(table["index"], value_set=pa.array(sorted(idx), pa.int64()))


def write_replays(out: Path, sweep_name: str, recs: list[dict[str, Any]], axes: list[str],
                  meta: dict[str, Any], folder: str = "replay") -> list[Path]:
    """Scenario files of table rows `recs` under OUT/`folder` (`meta`: the table's
    ``dpctl.sweep`` metadata), named after the row (made safe, kept under out)."""
    paths = []
    for rec in recs:
        p = output_under(out, rec["name"], ".yaml", folder)
        try:
            text = scenario_yaml(rec["scenario_json"], replay_header(sweep_name, rec, axes,
                                                                     meta))
        except (ValidationError, ValueError, TypeError):
            raise InputError([Problem(str(out), 1, 1, "", f"row {rec.get('index')!r} holds a "
                                      "scenario_json that is not a valid scenario (an edited "
                                      "table?)")]) from None
        write_text_atomic(p, text)
        paths.append(p)
    return paths
