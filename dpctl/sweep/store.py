"""The Parquet store of a sweep: one file per finished chunk under OUT/chunks, merged into
OUT/results.parquet; the table's schema is fixed for the whole sweep."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from dpctl.sweep.chunk import CRITERIA, flat_metrics
from dpctl.sweep.models import Sweep

FORMAT = "dpctl-sweep/1"
RESULTS = "results.parquet"
CHUNKS = "chunks"


def read_parquet(path: Path, columns: list[str] | None = None) -> Any:
    """One Parquet file as a Table. Through ParquetFile, not pq.read_table: the latter imports
    pyarrow.dataset, and with it pandas (about a second on a loaded machine)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path) as f:
        return f.read(columns=columns)


def _write_bytes_atomic(path: Path, blob: bytes) -> None:
    from dpctl.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_bytes(blob)



def _arrow_type(values: list[Any]) -> tuple[Any, bool]:
    """Column type of an axis from the values it can take, and whether its cells are JSON text
    (mixed or nested values)."""
    import pyarrow as pa

    if all(isinstance(v, bool) for v in values):
        return pa.bool_(), False
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64(), False
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return pa.float64(), False
    if all(isinstance(v, str) for v in values):
        return pa.string(), False
    return pa.string(), True


def table_schema(sweep: Sweep) -> tuple[Any, tuple[str, ...]]:
    """The results table's schema (fixed for the whole sweep) and the JSON-valued axes."""
    import numpy as np
    import pyarrow as pa

    from dpctl.simulate import N_METRICS, metrics_from_vector

    fields = [pa.field("index", pa.int64(), nullable=False), pa.field("name", pa.string()),
              pa.field("scenario_id", pa.string())]
    json_axes = []
    for p in sweep.axes:
        typ, as_json = _arrow_type(sweep.space.candidates(p))
        fields.append(pa.field(p, typ))
        if as_json:
            json_axes.append(p)
    fields += [pa.field("passed", pa.bool_()), pa.field("failed", pa.list_(pa.string()))]
    fields += [pa.field(f"pass_{c}", pa.bool_()) for c in CRITERIA]
    fields += [pa.field(f"margin_{c}", pa.float64()) for c in CRITERIA]
    fields.append(pa.field("margin", pa.float64()))
    fields += [pa.field("eps_limit_m", pa.float64()), pa.field("enter_limit_s", pa.float64())]
    sample = metrics_from_vector(np.zeros(N_METRICS))
    for k, v in flat_metrics(sample).items():
        typ = (pa.bool_() if isinstance(v, bool) else pa.int64() if isinstance(v, int)
               else pa.float64() if isinstance(v, float) else pa.string())
        fields.append(pa.field(k, typ))
    fields += [pa.field("notes", pa.list_(pa.string())),
               pa.field("metrics_vector", pa.list_(pa.float64())),
               pa.field("scenario_json", pa.string())]
    meta = {"dpctl.sweep": json.dumps({
        "format": FORMAT, "name": sweep.name, "fingerprint": sweep.fingerprint,
        "axes": sweep.axes, "json_axes": json_axes, "rows": len(sweep.rows),
    })}
    return pa.schema(fields, metadata=meta), tuple(json_axes)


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

        from dpctl.atomic import atomic_path

        table = pa.Table.from_pylist(records, schema=self.schema)
        path = self.chunk_path(k)
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return path

    def valid_chunk(self, k: int, n_rows: int, fingerprint: str) -> bool:
        import pyarrow.parquet as pq

        path = self.chunk_path(k)
        if not path.exists():
            return False
        try:  # the footer only: no row is read
            md = pq.read_metadata(path)
            meta = json.loads(md.metadata[b"dpctl.sweep"])
            return md.num_rows == n_rows and meta["fingerprint"] == fingerprint
        except Exception:  # unreadable: compute it again
            return False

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
        """True when results.parquet already holds every row of these chunk files (a resumed
        sweep with nothing left to compute need not write it again)."""
        import pyarrow.parquet as pq

        path = self.out / RESULTS
        try:
            md = pq.read_metadata(path)
            meta = json.loads(md.metadata[b"dpctl.sweep"])
            newest = max((self.chunk_path(k).stat().st_mtime for k in range(n_chunks)),
                         default=0.0)
            return (md.num_rows == n_rows and meta["fingerprint"] == fingerprint
                    and path.stat().st_mtime >= newest)
        except Exception:  # missing or unreadable: merge again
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

        from dpctl.atomic import atomic_path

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
