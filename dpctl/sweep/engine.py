"""Running a sweep: chunks of rows, one batch kernel call per chunk, in a process pool or on
Dask, each finished chunk stored as its own Parquet file, so that a killed sweep resumes.

Out dir layout::

    OUT/sweep.json                 what was run: fingerprint, rows, chunk size, axes, version
    OUT/sweep.yaml                 the sweep, self-contained (base inlined): rerun or resume it
    OUT/chunks/chunk-000123.parquet  rows of chunk 123, written atomically when it finishes
    OUT/results.parquet            every row, in index order (written at the end)
    OUT/replay/<row name>.yaml     scenario files of the worst rows: `dpctl run` replays them
    OUT/failures/<row name>.mcap   (--log-failures) a log of each failing row, and its .yaml

The results do not depend on the backend, the number of workers or the chunk size: every row
is computed by the same kernel call as `dpctl run` makes (`simulate_packed` is bit for bit
`simulate`), and the table is assembled in row order.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dpctl import __version__
from dpctl.scenario.loader import InputError, Problem
from dpctl.scenario.models import Scenario
from dpctl.sweep.models import Row, Sweep

FORMAT = "dpctl-sweep/1"
RESULTS = "results.parquet"
META = "sweep.json"
DEFINITION = "sweep.yaml"
CHUNKS = "chunks"
MAX_CHUNK = 200
CRITERIA = ("finite", "enter_within_s", "eps_m", "heading_tol_deg", "min_dwell_s", "max_tau_u",
            "max_tau_r")
TRANSITIONS = ("1->2", "1->3", "2->1", "2->3", "3->1", "3->2")


# -- one chunk (runs in a worker) -------------------------------------------------------------

@dataclass
class ChunkTask:
    """What a worker needs for one chunk: the rows' scenarios (already validated)."""

    chunk: int
    indices: list[int]
    scenario_ids: list[str]
    values: list[dict[str, Any]]
    scenarios: list[Scenario]
    scenario_jsons: list[str]
    log_failures: bool = False


@dataclass
class ChunkResult:
    chunk: int
    records: list[dict[str, Any]]
    logs: dict[str, bytes] = field(default_factory=dict)
    dpctl_version: str = __version__
    seconds: float = 0.0
    steps: int = 0


def flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """The metrics dict of `metrics_from_vector` as flat columns."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        if k == "transitions":
            for t in TRANSITIONS:
                out[f"transitions_{t.replace('->', '_')}"] = int(v.get(t, 0))
        elif isinstance(v, dict):
            for sub, x in v.items():
                out[f"{k}_{sub}"] = x
        else:
            out[k] = v
    return out


def axis_cell(value: Any, as_json: bool) -> Any:
    return json.dumps(value, sort_keys=True, separators=(",", ":")) if as_json else value


def row_record(index: int, sid: str, values: dict[str, Any], scenario: Scenario,
               mvec: Any, scenario_json: str, json_axes: Iterable[str] = ()) -> dict[str, Any]:
    """One results row: what `dpctl run` computes for this scenario, flattened."""
    from dpctl.simulate import metrics_from_vector
    from dpctl.verdict import evaluate

    metrics = metrics_from_vector(mvec)
    verdict = evaluate(scenario, metrics)
    js = set(json_axes)
    rec: dict[str, Any] = {"index": index, "name": scenario.name, "scenario_id": sid}
    for p, v in values.items():
        rec[p] = axis_cell(v, p in js)
    rec["passed"] = verdict.passed
    rec["failed"] = verdict.failed
    by_name = {c.name: c.passed for c in verdict.criteria}
    for c in CRITERIA:
        rec[f"pass_{c}"] = by_name.get(c)
    rec["eps_limit_m"] = float(scenario.eps_m)
    rec["enter_limit_s"] = float(scenario.enter_within_s)
    rec.update(flat_metrics(metrics))
    rec["notes"] = list(verdict.notes)
    rec["metrics_vector"] = [float(x) for x in mvec]
    rec["scenario_json"] = scenario_json
    return rec


def run_chunk(task: ChunkTask, json_axes: tuple[str, ...] = ()) -> ChunkResult:
    """Simulate one chunk in one batch call into the kernel; judge and flatten every row."""
    from dpctl.pack import pack
    from dpctl.simulate import simulate_packed

    t0 = time.perf_counter()
    mvecs = simulate_packed([pack(s) for s in task.scenarios])
    records = [
        row_record(i, sid, vals, s, m, sj, json_axes)
        for i, sid, vals, s, m, sj in zip(task.indices, task.scenario_ids, task.values,
                                          task.scenarios, mvecs, task.scenario_jsons,
                                          strict=True)
    ]
    logs = {}
    if task.log_failures:
        for rec, s in zip(records, task.scenarios, strict=True):
            if not rec["passed"]:
                logs[s.name] = failure_log_bytes(s)
    steps = int(sum(r["steps"] for r in records))
    return ChunkResult(task.chunk, records, logs, __version__, time.perf_counter() - t0, steps)


def failure_log_bytes(scenario: Scenario) -> bytes:
    """The MCAP log `dpctl run` would write for this scenario, as bytes."""
    from dpctl.run import run_loaded

    with tempfile.TemporaryDirectory(prefix="dpctl-sweep-") as d:
        res = run_loaded(scenario, d)
        assert res.log is not None
        return Path(res.log).read_bytes()


def _write_bytes_atomic(path: Path, blob: bytes) -> None:
    from dpctl.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_bytes(blob)


# -- worker processes -------------------------------------------------------------------------

def _watch_parent(main_pid: int, ppid: int) -> None:
    while True:
        time.sleep(0.5)
        gone = os.getppid() != ppid
        if not gone:
            try:
                os.kill(main_pid, 0)
            except ProcessLookupError:
                gone = True
            except PermissionError:  # pragma: no cover
                pass
        if gone:  # the sweep was killed: do not linger as an orphan
            os._exit(1)


def _worker_init(main_pid: int) -> None:
    """Per worker process, once: load the compiled kernel from numba's cache, watch the parent."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    import dpctl.sweep._warm  # noqa: F401  (no-op when preloaded by the forkserver)

    threading.Thread(target=_watch_parent, args=(main_pid, os.getppid()), daemon=True).start()


def mp_context() -> Any:
    """forkserver with the kernel preloaded (workers start warm, fork-safe); spawn elsewhere."""
    import multiprocessing as mp

    method = os.environ.get("DPCTL_SWEEP_START_METHOD")
    if method is None:
        method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["dpctl.sweep._warm"])
    return ctx


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# -- backends ---------------------------------------------------------------------------------

Runner = Callable[[list[ChunkTask], tuple[str, ...]], Iterator[ChunkResult]]


def run_inline(tasks: list[ChunkTask], json_axes: tuple[str, ...]) -> Iterator[ChunkResult]:
    for t in tasks:
        yield run_chunk(t, json_axes)


def run_pool(tasks: list[ChunkTask], json_axes: tuple[str, ...], workers: int
             ) -> Iterator[ChunkResult]:
    """A local process pool; results as chunks finish."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp_context(),
                             initializer=_worker_init, initargs=(os.getpid(),))
    pending = set()
    ok = False
    try:
        queue = list(tasks)
        # keep a few chunks per worker queued, so that a kill loses little beyond those in flight
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(ex.submit(run_chunk, queue.pop(0), json_axes))
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
        ok = True
    finally:
        for fut in pending:
            fut.cancel()
        if not ok:
            procs = list(getattr(ex, "_processes", {}).values())
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
        ex.shutdown(wait=ok, cancel_futures=True)


def dask_client(address: str | None, scheduler_file: str | None, workers: int) -> tuple[Any, Any]:
    """A distributed Client (and the LocalCluster it started, if no address was given)."""
    try:
        import distributed
    except ImportError:
        raise InputError([Problem("--backend", 1, 1, "", "the dask backend needs the dask "
                                  "extra: pip install 'dpctl[dask]'")]) from None
    if address and scheduler_file:
        raise InputError([Problem("--address", 1, 1, "", "give --address or --scheduler-file, "
                                  "not both")])
    timeout = os.environ.get("DPCTL_DASK_TIMEOUT", "20s")
    try:
        if address:
            return distributed.Client(address, timeout=timeout), None
        if scheduler_file:
            return distributed.Client(scheduler_file=scheduler_file, timeout=timeout), None
    except (OSError, TimeoutError) as exc:
        raise InputError([Problem(address or scheduler_file or "", 1, 1, "",
                                  f"cannot reach the Dask scheduler: {exc}")]) from None
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    return distributed.Client(cluster), cluster


def run_dask(tasks: list[ChunkTask], json_axes: tuple[str, ...], client: Any, tag: str
             ) -> Iterator[ChunkResult]:
    """Chunks as Dask tasks (the kernel must be importable on the workers: install dpctl)."""
    import distributed

    futures = [client.submit(run_chunk, t, json_axes, key=f"dpctl-sweep-{tag}-{t.chunk}",
                             pure=False) for t in tasks]
    ok = False
    try:
        for fut in distributed.as_completed(futures):
            yield fut.result()
        ok = True
    finally:
        if not ok:
            with contextlib.suppress(Exception):
                client.cancel(futures)


# -- the Parquet store ------------------------------------------------------------------------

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


# -- progress ---------------------------------------------------------------------------------

class Progress:
    """done/total, pass rate, rate and ETA on stderr: one rewritten line on a terminal, a line
    every few seconds otherwise."""

    def __init__(self, name: str, total: int, done: int = 0, passed: int = 0,
                 enabled: bool = True, stream: Any = None):
        self.name, self.total, self.done, self.passed = name, total, done, passed
        self.start_done = done
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.shown = -1
        if enabled:
            self._emit(force=True)

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        new = self.done - self.start_done
        rate = new / el if el > 0 and new else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        pr = f"{100 * self.passed / self.done:.1f}%" if self.done else "-"
        pct = 100 * self.done / self.total if self.total else 100.0
        return (f"sweep {self.name}: {self.done}/{self.total} ({pct:.0f}%) | pass {pr} | "
                f"{rate:.1f} scenarios/s | ETA {eta if left else '0 s'}")

    def _emit(self, force: bool = False) -> None:
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r" + self.line().ljust(79))
        elif force or now - self.last >= 5.0:
            self.stream.write(self.line() + "\n")
        else:
            return
        self.last = now
        self.shown = self.done
        self.stream.flush()

    def update(self, rows: int, passed: int) -> None:
        self.done += rows
        self.passed += passed
        if self.enabled:
            self._emit()

    def close(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line().ljust(79) + "\n")
        elif self.shown != self.done:
            self.stream.write(self.line() + "\n")
        self.stream.flush()


# -- the sweep --------------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    """A finished sweep."""

    sweep: Sweep
    out_dir: Path
    table: Any  # pyarrow.Table of every row, index order
    n_rows: int
    n_passed: int
    seconds: float  # wall time of this invocation
    rows_run: int  # rows computed by this invocation (the rest were resumed)
    steps_run: int  # kernel steps of those rows
    workers: int
    backend: str
    worst: list[dict[str, Any]] = field(default_factory=list)

    @property
    def pass_rate(self) -> float:
        return self.n_passed / self.n_rows if self.n_rows else 1.0


def chunk_size_for(n_rows: int, workers: int) -> int:
    """Default chunk size: up to 200 rows, and at least 4 chunks per worker when possible."""
    return max(1, min(MAX_CHUNK, math.ceil(n_rows / (4 * max(1, workers)))))


def make_tasks(sweep: Sweep, chunk_size: int, todo: Iterable[int], log_failures: bool
               ) -> list[ChunkTask]:
    rows = sweep.rows
    tasks = []
    for k in todo:
        part: list[Row] = rows[k * chunk_size:(k + 1) * chunk_size]
        tasks.append(ChunkTask(k, [r.index for r in part], [r.scenario_id for r in part],
                               [r.values for r in part], [r.scenario for r in part],
                               [r.scenario_json for r in part], log_failures))
    return tasks


def _prepare_out(sweep: Sweep, out: Path, resume: bool, chunk_size: int | None, workers: int
                 ) -> int:
    """Check or create the out dir; return the chunk size to use."""
    from dpctl.atomic import write_text_atomic

    meta_path = out / META
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise InputError([Problem(str(meta_path), 1, 1, "", "unreadable sweep.json; "
                                      "choose another --out")]) from None
        if not resume:
            raise InputError([Problem(str(out), 1, 1, "--out", "already holds a sweep; pass "
                                      "--resume to continue it, or choose another --out")])
        if meta.get("fingerprint") != sweep.fingerprint:
            raise InputError([Problem(str(out), 1, 1, "--resume", (
                f"holds a different sweep ('{meta.get('name')}', {meta.get('rows')} rows, "
                f"fingerprint {meta.get('fingerprint')}; this one: '{sweep.name}', "
                f"{len(sweep.rows)} rows, {sweep.fingerprint}); choose another --out"))])
        return int(meta["chunk_size"])
    if out.exists() and not out.is_dir():
        raise InputError([Problem(str(out), 1, 1, "--out", "exists and is not a folder")])
    if out.exists() and any(out.iterdir()):
        raise InputError([Problem(str(out), 1, 1, "--out", "is not empty and holds no sweep;"
                                  " choose a new or empty folder")])
    cs = chunk_size or chunk_size_for(len(sweep.rows), workers)
    import yaml

    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / DEFINITION, (
        f"# {sweep.name}: the sweep run into this folder, self-contained (base inlined).\n"
        f"# From {sweep.file}. Resume: dpctl sweep {out / DEFINITION} --out {out} --resume\n"
        + yaml.safe_dump(sweep.definition(), sort_keys=False, allow_unicode=True)))
    meta = {
        "format": FORMAT, "dpctl_version": __version__, "name": sweep.name,
        "source": sweep.file, "fingerprint": sweep.fingerprint, "rows": len(sweep.rows),
        "chunk_size": cs, "chunks": math.ceil(len(sweep.rows) / cs), "axes": sweep.axes,
        "combine": sweep.spec.combine,
    }
    write_text_atomic(meta_path, json.dumps(meta, indent=2) + "\n")
    return cs


def scenario_yaml(scenario_json: str, header: str = "") -> str:
    """A row's scenario as a scenario file (`dpctl run` replays it bit for bit)."""
    import yaml

    data = Scenario.model_validate_json(scenario_json).model_dump(mode="json")
    return header + yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


def replay_header(sweep_name: str, rec: dict[str, Any], axes: list[str]) -> str:
    vals = ", ".join(f"{a} = {rec.get(a)}" for a in axes)
    return (f"# Row {rec['index']} of sweep {sweep_name} (scenario_id {rec['scenario_id']}).\n"
            f"# Varied: {vals}\n# Replay: dpctl run <this file>\n")


def worst_rows(table: Any, k: int) -> list[dict[str, Any]]:
    """The k worst rows: failing first, then most failed criteria, then largest eps / limit
    (never entered counts as infinitely bad), then largest final error."""
    if k <= 0 or table.num_rows == 0:
        return []
    cols = ["index", "name", "scenario_id", "passed", "failed", "eps_after_entry_m",
            "eps_limit_m", "t_entry_s", "final_error_m", "diverged"]
    rows = table.select(cols).to_pylist()

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        eps = r["eps_after_entry_m"]
        ratio = math.inf if eps is None else eps / r["eps_limit_m"]
        return (r["passed"], not r["diverged"], -len(r["failed"]), -ratio,
                -(r["final_error_m"] or 0.0), r["index"])

    picked = sorted(rows, key=key)[:k]
    idx = {r["index"] for r in picked}
    full = {r["index"]: r for r in table.filter(_index_mask(table, idx)).to_pylist()}
    return [full[r["index"]] for r in picked]


def _index_mask(table: Any, idx: set[int]) -> Any:
    import pyarrow as pa
    import pyarrow.compute as pc

    return pc.is_in(table["index"], value_set=pa.array(sorted(idx), pa.int64()))


def write_replays(out: Path, sweep_name: str, recs: list[dict[str, Any]], axes: list[str],
                  folder: str = "replay") -> list[Path]:
    from dpctl.atomic import write_text_atomic

    paths = []
    for rec in recs:
        p = out / folder / f"{rec['name']}.yaml"
        write_text_atomic(p, scenario_yaml(rec["scenario_json"],
                                           replay_header(sweep_name, rec, axes)))
        paths.append(p)
    return paths


def run_sweep(
    sweep: Sweep, out_dir: str | Path, *, workers: int | None = None, backend: str = "local",
    address: str | None = None, scheduler_file: str | None = None, resume: bool = False,
    chunk_size: int | None = None, log_failures: bool = False, progress: bool = True,
    worst: int | None = None, client: Any = None, stream: Any = None,
) -> SweepOutcome:
    """Run (or resume) a sweep into out_dir. See the module docstring for the layout."""
    import pyarrow.parquet as pq

    out = Path(out_dir)
    n_workers = workers if workers is not None else default_workers()
    if n_workers < 1:
        raise InputError([Problem("--workers", 1, 1, "", "must be at least 1")])
    if chunk_size is not None and chunk_size < 1:
        raise InputError([Problem("--chunk-size", 1, 1, "", "must be at least 1")])
    if backend not in ("local", "dask"):
        raise InputError([Problem("--backend", 1, 1, "", f"unknown backend '{backend}'; "
                                  "choose local or dask")])
    t0 = time.perf_counter()
    cs = _prepare_out(sweep, out, resume, chunk_size, n_workers)
    schema, json_axes = table_schema(sweep)
    store = Store(out, schema)
    store.clean_temporaries()
    n = len(sweep.rows)
    n_chunks = math.ceil(n / cs)
    sizes = [min(cs, n - k * cs) for k in range(n_chunks)]
    todo = [k for k in range(n_chunks) if not store.valid_chunk(k, sizes[k], sweep.fingerprint)]
    done_rows = n - sum(sizes[k] for k in todo)
    done_pass = 0
    if done_rows:
        for k in set(range(n_chunks)) - set(todo):
            done_pass += sum(pq.read_table(store.chunk_path(k), columns=["passed"])
                             ["passed"].to_pylist())

    prog = Progress(sweep.name, n, done_rows, done_pass, enabled=progress, stream=stream)
    tasks = make_tasks(sweep, cs, todo, log_failures)
    own_client = cluster = None
    if not tasks:
        results: Iterator[ChunkResult] = iter(())
    elif backend == "dask":
        if client is None:
            own_client, cluster = dask_client(address, scheduler_file, n_workers)
            client = own_client
        results = run_dask(tasks, json_axes, client, sweep.fingerprint[:10])
    elif n_workers == 1 or len(tasks) == 1:
        results = run_inline(tasks, json_axes)
    else:
        results = run_pool(tasks, json_axes, min(n_workers, len(tasks)))

    rows_run = steps_run = 0
    try:
        for res in results:
            if res.dpctl_version != __version__:
                raise InputError([Problem("--backend", 1, 1, "", (
                    f"a worker runs dpctl {res.dpctl_version}, this is {__version__}; install "
                    "the same version everywhere"))])
            for name, blob in res.logs.items():  # logs first: a chunk file implies its logs
                _write_bytes_atomic(out / "failures" / f"{name}.mcap", blob)
            if res.logs:
                write_replays(out, sweep.name, [r for r in res.records if not r["passed"]],
                              sweep.axes, folder="failures")
            store.write_chunk(res.chunk, res.records)
            rows_run += len(res.records)
            steps_run += res.steps
            prog.update(len(res.records), sum(r["passed"] for r in res.records))
    finally:
        if isinstance(results, Iterator) and hasattr(results, "close"):
            results.close()
        if own_client is not None:
            with contextlib.suppress(Exception):
                own_client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
        prog.close()

    table = store.merge(n_chunks)
    n_pass = sum(table["passed"].to_pylist())
    k = sweep.spec.report.worst if worst is None else worst
    worst_recs = worst_rows(table, k)
    write_replays(out, sweep.name, worst_recs, sweep.axes)
    if log_failures:
        _log_missing_failures(out, sweep, table)
    return SweepOutcome(sweep, out, table, n, n_pass, time.perf_counter() - t0, rows_run,
                        steps_run, n_workers, backend, worst_recs)


def _log_missing_failures(out: Path, sweep: Sweep, table: Any) -> None:
    """Logs of failing rows computed by an earlier run without --log-failures."""
    import pyarrow.compute as pc

    failing = table.filter(pc.invert(table["passed"])).select(
        ["index", "name", "scenario_id", "scenario_json", *sweep.axes]).to_pylist()
    missing = [r for r in failing if not (out / "failures" / f"{r['name']}.mcap").exists()]
    for r in missing:
        s = Scenario.model_validate_json(r["scenario_json"])
        _write_bytes_atomic(out / "failures" / f"{r['name']}.mcap", failure_log_bytes(s))
    write_replays(out, sweep.name, missing, sweep.axes, folder="failures")
