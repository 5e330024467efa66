"""The Parquet store of a sweep: one file per finished chunk under OUT/chunks, merged into
OUT/results.parquet; the table's schema is fixed for the whole sweep."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Any

from dpctl.sweep.chunk import CRITERIA, flat_metrics
from dpctl.sweep.models import Sweep

FORMAT = "dpctl-sweep/1"
RESULTS = "results.parquet"
CHUNKS = "chunks"


def _write_bytes_atomic(path: Path, blob: bytes) -> None:
    from dpctl.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_bytes(blob)



def _arrow_type(values: list[Any]) -> tuple[Any, bool]:
    """Column type of an axis and whether its cells are JSON text (mixed or nested values)."""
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

    from dpctl.core import layout as L
    from dpctl.simulate import metrics_from_vector

    fields = [pa.field("index", pa.int64(), nullable=False), pa.field("name", pa.string()),
              pa.field("scenario_id", pa.string())]
    json_axes = []
    for p in sweep.axes:
        typ, as_json = _arrow_type([r.values[p] for r in sweep.rows])
        fields.append(pa.field(p, typ))
        if as_json:
            json_axes.append(p)
    fields += [pa.field("passed", pa.bool_()), pa.field("failed", pa.list_(pa.string()))]
    fields += [pa.field(f"pass_{c}", pa.bool_()) for c in CRITERIA]
    fields += [pa.field(f"margin_{c}", pa.float64()) for c in CRITERIA]
    fields.append(pa.field("margin", pa.float64()))
    fields += [pa.field("eps_limit_m", pa.float64()), pa.field("enter_limit_s", pa.float64())]
    sample = metrics_from_vector(np.zeros(L.N_METRICS))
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
        try:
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

    def merge(self, n_chunks: int) -> Any:
        import pyarrow as pa
        import pyarrow.parquet as pq

        from dpctl.atomic import atomic_path

        tables = [pq.read_table(self.chunk_path(k), schema=self.schema) for k in range(n_chunks)]
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        table = table.replace_schema_metadata(self.schema.metadata)
        with atomic_path(self.out / RESULTS) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return table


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
