"""The Parquet store of a sweep: one file per finished chunk under OUT/chunks, merged into
OUT/results.parquet; the table's schema is fixed for the whole sweep."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from dpctl.atomic import atomic_path
from dpctl.criteria import CRITERIA as CRITERIA_DEFS
from dpctl.criteria import NAMES as CRITERIA
from dpctl.scenario.models import Scenario
from dpctl.scenario.schema import field_doc
from dpctl.sweep.columns import AxisLayout, column_name, leaf_paths, lookup, mapping_leaves
from dpctl.sweep.models import Sweep
from dpctl.trajectory import flat_metrics
from dpctl.units import unit_from_name

FORMAT = "dpctl-sweep/1"
RESULTS = "results.parquet"
CHUNKS = "chunks"


def read_parquet(path: Path, columns: list[str] | None = None) -> Any:
    """One Parquet file as a Table (not pq.read_table, which imports pandas: ~1 s)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as f:
        return f.read(columns=columns)


#: the most one row dpctl wrote can hold, uncompressed; a footer that says more is computed again
MAX_ROW_BYTES = 1 << 20


def footer_fits(path: Path, n_rows: int, fingerprint: str) -> bool:
    """True when the footer of `path` (no row is read) says `n_rows` rows of at most
    MAX_ROW_BYTES each, of the sweep with this fingerprint."""
    import pyarrow.parquet as pq

    try:
        md = pq.read_metadata(path)
        meta = json.loads(md.metadata[b"dpctl.sweep"])
        n_bytes = sum(md.row_group(g).total_byte_size for g in range(md.num_row_groups))
    except Exception:  # missing or unreadable: compute it again
        return False
    return bool(md.num_rows == n_rows and n_bytes <= max(1, n_rows) * MAX_ROW_BYTES
                and isinstance(meta, dict) and meta.get("fingerprint") == fingerprint)


def _arrow_type(values: list[Any]) -> tuple[Any, bool]:
    """Column type of an axis (None does not decide it) and whether its cells are JSON text."""
    import pyarrow as pa

    values = [v for v in values if v is not None]
    if all(isinstance(v, bool) for v in values):
        return pa.bool_(), False
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64(), False
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return pa.float64(), False
    if all(isinstance(v, str) for v in values):
        return pa.string(), False
    return pa.string(), True


def _field(name: str, typ: Any, unit: str | None, description: str,
           nullable: bool = True) -> Any:
    """A Parquet field with ``unit`` (empty: none) and ``description`` metadata."""
    import pyarrow as pa

    return pa.field(name, typ, nullable=nullable,
                    metadata={"unit": unit or "", "description": description})


def _axis_doc(path: str, as_json: bool = False) -> tuple[str | None, str]:
    """Unit and description of an axis column: the scenario field's own."""
    unit, desc = field_doc(path)
    what = f"varied: {path}" + (" (JSON text)" if as_json else "")
    return (None if as_json else unit or unit_from_name(path)), (
        f"{what}: {desc}" if desc else what)


def _axis_fields(sweep: Sweep) -> tuple[list[Any], AxisLayout, dict[str, list[str]]]:
    """Fields of the varied leaves, the layout workers need, and axis -> columns."""
    fields, leaves, json_axes, axis_columns = [], {}, [], {}
    for p in sweep.axes:
        values = sweep.space.candidates(p)  # every value the axis can take
        paths = mapping_leaves(values)
        if paths:
            leaves[p] = paths
            data = [r.scenario.model_dump() for r in sweep.rows[:1]]
            cols = []
            for leaf in paths:
                full = f"{p}.{leaf}"
                vals = [lookup(v, leaf) for v in values] + [lookup(d, full) for d in data]
                typ, _ = _arrow_type(vals)
                cols.append(column_name(full))
                fields.append(_field(column_name(full), typ, *_axis_doc(full)))
            axis_columns[p] = cols
            continue
        typ, as_json = _arrow_type(values)
        if as_json:
            json_axes.append(p)
        fields.append(_field(column_name(p), typ, *_axis_doc(p, as_json)))
        axis_columns[p] = [column_name(p)]
    return fields, AxisLayout(leaves, json_axes), axis_columns


def _pandas_metadata(fields: list[Any]) -> bytes:
    """pandas' schema metadata, so that `pandas.read_parquet` gives a nullable column a nullable
    dtype (``boolean``, ``Int64``) even when every cell is null."""
    import pyarrow as pa

    cols = []
    for f in fields:
        if f.type == pa.bool_():
            np_type, pd_type = "boolean", "bool"
        elif f.type == pa.int64():
            np_type, pd_type = "Int64", "int64"
        else:
            continue
        cols.append({"name": f.name, "field_name": f.name, "pandas_type": pd_type,
                     "numpy_type": np_type, "metadata": None})
    return json.dumps({"index_columns": [], "column_indexes": [], "columns": cols,
                       "creator": {"library": "dpctl"}, "pandas_version": "2.0.0"}).encode()


def base_json(sweep: Sweep) -> str:
    """The base scenario with every default filled in, as JSON (the fixed parameters)."""
    data = {"name": sweep.name, **sweep.base_data}
    try:
        return Scenario.model_validate(data).model_dump_json()
    except Exception:  # a base valid only once the axes are applied: keep it as written
        return json.dumps(sweep.base_data, sort_keys=True)


def table_schema(sweep: Sweep) -> tuple[Any, AxisLayout]:
    """The results table's schema (fixed for the sweep, every field with its unit) and the
    axes' column layout; the schema's metadata holds ``dpctl.sweep`` (axes, columns) and
    ``dpctl.base`` (the parameters no axis varies: `base_parameters`)."""
    import pyarrow as pa

    from dpctl import metrics as MX
    from dpctl import units as U
    from dpctl.simulate import N_METRICS, metrics_from_vector

    fields = [_field("index", pa.int64(), None, "row number", nullable=False),
              _field("name", pa.string(), None, "row name (<sweep>-<index>)"),
              _field("scenario_id", pa.string(), None, "hash of the row's scenario")]
    axis_fields, layout, axis_columns = _axis_fields(sweep)
    fields += axis_fields
    fields += [_field("passed", pa.bool_(), None, "every criterion passed"),
               _field("failed", pa.list_(pa.string()), None, "the criteria that failed")]
    fields += [_field(f"pass_{c}", pa.bool_(), None, f"criterion {c} passed (null: not set)")
               for c in CRITERIA]
    fields += [_field(f"margin_{c.name}", pa.float64(), c.unit or None,
                      f"signed margin of {c.name}, positive passes (null: not set)")
               for c in CRITERIA_DEFS]
    fields.append(_field("margin", pa.float64(), "1", "the row's margin: the smallest "
                         "normalised margin of its criteria (> 0 passes)"))
    fields += [_field("eps_limit_m", pa.float64(), "m", "the row's eps"),
               _field("enter_limit_s", pa.float64(), "s", "the row's entry deadline")]
    units = U.flat_metric_units()
    sample = metrics_from_vector(np.zeros(N_METRICS))
    for k, v in flat_metrics(sample).items():
        base = next((m for m in MX.BY_NAME if k == m or k.startswith(m + "_")), None)
        desc = MX.BY_NAME[base].description if base else f"metric {k}"
        fields.append(_field(k, _arrow_type([v])[0], units.get(k) or None, desc))
    fields += [_field("notes", pa.list_(pa.string()), None, "why the paper's guarantees may "
                      "not apply"),
               _field("scenario_json", pa.string(), None, "the row's full scenario (JSON)")]
    meta = {
        "dpctl.sweep": json.dumps({
            "format": FORMAT, "name": sweep.name, "fingerprint": sweep.fingerprint,
            "axes": sweep.axes, "axis_columns": axis_columns,
            "json_axes": list(layout.json_axes), "rows": len(sweep.rows),
            "column_names": "dotted paths with __ for each dot (dpctl.sweep.columns)",
        }),
        "dpctl.base": base_json(sweep),
        # criterion outcomes are null where unset: pandas reads them as nullable booleans
        "pandas": _pandas_metadata([f for f in fields if f.name.startswith("pass_")]),
    }
    return pa.schema(fields, metadata=meta), layout


def sweep_meta(schema: Any) -> dict[str, Any]:
    """The ``dpctl.sweep`` metadata of a table's schema (axes, their columns, ...)."""
    return json.loads((schema.metadata or {})[b"dpctl.sweep"])


def base_parameters(source: Any) -> dict[str, Any]:
    """The base scenario's parameters of results.parquet (a path, Table or Schema), flat:
    ``{"vehicle__m11": 5.5404, ...}``."""
    import pyarrow.parquet as pq

    schema = getattr(source, "schema", source)
    if isinstance(source, str | Path):
        schema = pq.read_schema(source)
    data = json.loads(schema.metadata[b"dpctl.base"])
    return {column_name(p): lookup(data, p) for p in leaf_paths(data)}


class Store:
    """Chunk files under OUT/chunks, merged into OUT/results.parquet."""

    def __init__(self, out_dir: Path, schema: Any):
        self.out = out_dir
        self.schema = schema

    def chunk_path(self, k: int) -> Path:
        return self.out / CHUNKS / f"chunk-{k:06d}.parquet"

    def write_chunk(self, k: int, records: list[dict[str, Any]]) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(records, schema=self.schema)
        path = self.chunk_path(k)
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return path

    def clean_temporaries(self) -> None:
        for d in (self.out / CHUNKS, self.out, self.out / "replay", self.out / "failures"):
            if d.is_dir():
                for tmp in d.glob(".*.tmp"):
                    with contextlib.suppress(OSError):
                        tmp.unlink()

    def chunk_tables(self, n_chunks: int, columns: list[str] | None = None) -> Iterator[Any]:
        """Each chunk file's table, in order (one chunk in memory at a time)."""
        for k in range(n_chunks):
            yield read_parquet(self.chunk_path(k), columns)

    def merged(self, n_chunks: int, n_rows: int, fingerprint: str) -> bool:
        """True when results.parquet already holds every row of these chunk files."""
        path = self.out / RESULTS
        try:
            newest = max((self.chunk_path(k).stat().st_mtime for k in range(n_chunks)),
                         default=0.0)
            return footer_fits(path, n_rows, fingerprint) and path.stat().st_mtime >= newest
        except OSError:  # missing: merge again
            return False

    def results_batches(self, columns: list[str]) -> Iterator[Any]:
        """results.parquet, row group by row group, these columns only."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        for batch in pq.ParquetFile(self.out / RESULTS).iter_batches(columns=columns):
            yield pa.Table.from_batches([batch])

    def results_rows(self, indices: set[int]) -> list[dict[str, Any]]:
        """Full records of these row indices, from results.parquet (the row groups that hold
        them, one at a time)."""
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        wanted = pa.array(sorted(indices), pa.int64())
        out: list[dict[str, Any]] = []
        with pq.ParquetFile(self.out / RESULTS) as f:
            for g in range(f.num_row_groups):
                st = f.metadata.row_group(g).column(0).statistics  # the index column
                if st is not None and st.has_min_max and (st.max < wanted[0].as_py()
                                                          or st.min > wanted[-1].as_py()):
                    continue
                table = f.read_row_group(g)
                out += table.filter(pc.is_in(table["index"], value_set=wanted)).to_pylist()
        return out

    def merge(self, n_chunks: int, visit: Callable[[Any], None] | None = None) -> int:
        """Stream the chunk files, in order, into results.parquet (a row group per chunk);
        `visit` sees each chunk's table on the way. Returns the number of rows."""
        import pyarrow.parquet as pq

        n = 0
        with atomic_path(self.out / RESULTS) as tmp, pq.ParquetWriter(
                tmp, self.schema, compression="zstd") as writer:
            for table in self.chunk_tables(n_chunks):
                table = table.replace_schema_metadata(self.schema.metadata)
                if visit is not None:
                    visit(table)
                writer.write_table(table)
                n += table.num_rows
        return n


def _nan_safe(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, list):
        return [_nan_safe(x) for x in v]
    return v


def tables_equal(a: Any, b: Any) -> bool:
    """Same schema, same rows, same values (NaN equal to NaN, chunk layout ignored)."""
    if a.schema != b.schema or a.num_rows != b.num_rows:
        return False
    return all(
        [_nan_safe(x) for x in a[c].to_pylist()] == [_nan_safe(x) for x in b[c].to_pylist()]
        for c in a.column_names)
