"""Running a sweep: chunks of rows, one batch kernel call per chunk, in a process pool or on
Dask, each finished chunk stored as its own Parquet file, so that a killed sweep resumes.

OUT holds sweep.json (fingerprint, rows, chunk size, axes, version), sweep.yaml (the sweep,
self-contained), chunks/chunk-NNNNNN.parquet, results.parquet (every row in index order),
replay/<row>.yaml (the worst rows) and, with --log-failures, failures/<row>.mcap and .yaml.
The results do not depend on the backend, the workers or the chunk size.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

from dpctl import __version__
from dpctl.atomic import LockedError, exclusive_lock, is_no_space, write_text_atomic
from dpctl.criteria import NAMES
from dpctl.errors import InputError, OutputError, Problem
from dpctl.paths import check_output_dir, output_under
from dpctl.scenario.models import Scenario
from dpctl.sweep.backends import (
    InvalidRows,
    Result,
    RowsTask,
    Task,
    check_environment,
    dask_client,
    default_workers,
    run_dask,
    run_inline,
    run_pool,
)
from dpctl.sweep.chunk import ChunkTask, failure_log_bytes
from dpctl.sweep.columns import axis_columns
from dpctl.sweep.expand import row_base, row_problems
from dpctl.sweep.models import Sweep
from dpctl.sweep.progress import Progress
from dpctl.sweep.replay import WORST_COLUMNS, WorstRows, write_replays
from dpctl.sweep.store import (
    FORMAT,
    RESULTS,
    Store,
    footer_fits,
    read_parquet,
    sweep_meta,
    table_schema,
)

META = "sweep.json"
DEFINITION = "sweep.yaml"
#: the lock file a running sweep holds (``fcntl.flock``) for as long as it writes into OUT
LOCK = ".dpctl-sweep.lock"
MAX_CHUNK = 200
#: the largest --chunk-size: a chunk's rows (validated scenarios) are in memory at once
MAX_CHUNK_SIZE = 10_000


def max_workers() -> int:
    """The most --workers a sweep starts here: 4 per CPU (~100 MB each)."""
    return 4 * max(1, os.cpu_count() or 1)


@dataclass
class SweepOutcome:
    """A finished sweep (`table` reads OUT/results.parquet when first asked for)."""

    sweep: Sweep
    out_dir: Path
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

    @property
    def pass_rate_ci95(self) -> tuple[float, float]:
        """The exact (Clopper-Pearson) 95 % confidence interval of the pass rate."""
        from dpctl.sweep.stats import clopper_pearson

        return clopper_pearson(self.n_passed, self.n_rows)

    @cached_property
    def table(self) -> Any:
        """Every row, in index order, as a pyarrow Table (read from results.parquet)."""
        return read_parquet(self.out_dir / RESULTS)


def chunk_size_for(n_rows: int, workers: int) -> int:
    """Default chunk size: up to 200 rows, and at least 4 chunks per worker when possible."""
    return max(1, min(MAX_CHUNK, math.ceil(n_rows / (4 * max(1, workers)))))


def make_tasks(sweep: Sweep, chunk_size: int, todo: Iterable[int], log_failures: bool,
               in_process: bool = False) -> Iterator[Task]:
    """The tasks of the chunks in `todo`, made lazily: in this process the validated rows
    (`ChunkTask`); for workers only the rows' values (`RowsTask`), since pickling validated
    scenarios halved a 2-worker pool's speed (`benchmarks/bench_sweep.py`)."""
    rows = sweep.rows
    n = len(rows)
    base = row_base(sweep) if not (in_process and isinstance(rows, list)) else None
    for k in todo:
        lo, hi = k * chunk_size, min(n, (k + 1) * chunk_size)
        if base is None:
            yield ChunkTask.of_rows(k, list(rows[lo:hi]), log_failures)
        else:
            yield RowsTask(k, lo, [sweep.space.values(i) for i in range(lo, hi)], base,
                           sweep.name, n, log_failures)


def _prepare_out(sweep: Sweep, out: Path, resume: bool, chunk_size: int | None, workers: int
                 ) -> int:
    """Check or create the out dir; return the chunk size to use."""
    meta_path = out / META
    if meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise InputError([Problem.in_file(str(meta_path), "unreadable sweep.json; "
                                      "choose another --out")]) from None
        if not resume:
            raise InputError([Problem.usage("--out", f"{out} already holds a sweep; pass "
                                      "--resume to continue it, or choose another --out")])
        if not isinstance(meta, dict):
            raise InputError([Problem(str(meta_path), 1, 1, "", "corrupted: not a JSON "
                                      "object; choose another --out")])
        if meta.get("fingerprint") != sweep.fingerprint:
            raise InputError([Problem.usage("--resume", (
                f"{out} holds a different sweep ('{meta.get('name')}', {meta.get('rows')} rows, "
                f"fingerprint {meta.get('fingerprint')}; this one: '{sweep.name}', "
                f"{len(sweep.rows)} rows, {sweep.fingerprint}); choose another --out"))])
        return _resumed_chunk_size(meta_path, meta, len(sweep.rows))
    cs = chunk_size or chunk_size_for(len(sweep.rows), workers)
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


def _refuse_foreign_folder(out: Path) -> None:
    """A folder holding anything but a sweep (or the lock file of one) is not ours to fill."""
    if out.is_dir() and not (out / META).exists() and any(
            p.name != LOCK for p in out.iterdir()):
        raise InputError([Problem.usage("--out", f"{out} is not empty and holds no sweep;"
                                  " choose a new or empty folder")])


@contextlib.contextmanager
def _locked_out(out: Path) -> Iterator[None]:
    """Check OUT and hold its lock file for the whole sweep: a second sweep into OUT stops at
    once instead of mixing its rows into this one's table."""
    unusable = check_output_dir(out, "--out")
    if unusable:
        raise InputError(unusable)
    _refuse_foreign_folder(out)  # before anything is created in a folder that is not ours
    out.mkdir(parents=True, exist_ok=True)
    try:
        with exclusive_lock(out / LOCK):
            yield
    except LockedError:  # raised only by taking the lock, before the block runs
        raise InputError([Problem.usage("--out", (
            f"{out}: another dpctl sweep is writing there (it holds {out / LOCK}); wait for "
            "it to finish, or choose another --out"))]) from None


def _no_space(out: Path, exc: OSError) -> OutputError:
    """The error of a sweep that ran out of disk space: what was kept, how to go on."""
    chunks = out / "chunks"
    n = len(list(chunks.glob("chunk-*.parquet"))) if chunks.is_dir() else 0
    where = exc.filename or out
    return OutputError([Problem.in_file(str(out), (
        f"cannot write {where}: {exc.strerror or exc} (the disk, a quota or the file-size "
        f"limit is full); the {n} finished chunk{'s' if n != 1 else ''} {'are' if n != 1 else 'is'}"
        f" kept: free some space, then rerun the same command with --resume"), "--out")])


def chunk_passes(path: Path, schema: Any, sweep: Sweep, lo: int, n_rows: int) -> int | None:
    """How many rows of a finished chunk file passed, or None when it is not what this sweep
    computes for rows lo .. lo + n_rows (schema, indices, names and ids, consistent verdicts)."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path, columns=["index", "name", "scenario_id", "passed",
                                              "failed", *(f"pass_{c}" for c in NAMES)])
        if pq.read_schema(path).remove_metadata() != schema.remove_metadata():
            return None
        cols = table.to_pylist()
    except Exception:  # unreadable: compute it again
        return None
    if len(cols) != n_rows:
        return None
    built = sweep.rows[lo:lo + n_rows] if isinstance(sweep.rows, list) else None
    n_pass = 0
    for i, rec in enumerate(cols):
        if rec["index"] != lo + i:
            return None
        if built is not None and (rec["name"], rec["scenario_id"]) != (built[i].name,
                                                                      built[i].scenario_id):
            return None
        verdicts = [rec[f"pass_{c}"] for c in NAMES if rec[f"pass_{c}"] is not None]
        failed = rec["failed"]
        if not isinstance(rec["passed"], bool) or failed is None or rec["passed"] != (
                not failed) or rec["passed"] != all(verdicts) or len(failed) != sum(
                not v for v in verdicts):
            return None
        n_pass += rec["passed"]
    return n_pass


def _resumed_chunk_size(meta_path: Path, meta: dict[str, Any], n_rows: int) -> int:
    """The chunk size sweep.json records, checked against its row and chunk counts."""
    cs: Any = meta.get("chunk_size")
    rows: Any = meta.get("rows")
    chunks: Any = meta.get("chunks")

    def whole(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if not (whole(cs) and cs >= 1):
        why = f"chunk_size = {str(cs)[:24]!r} is not a whole number >= 1"
    elif not (whole(rows) and rows == n_rows):
        why = f"rows = {str(rows)[:24]!r} does not match the sweep's {n_rows} rows"
    elif not (whole(chunks) and chunks == math.ceil(n_rows / cs)):
        why = f"chunks = {str(chunks)[:24]!r} does not match {n_rows} rows of {cs}"
    else:
        return cs
    raise InputError([Problem(str(meta_path), 1, 1, "", f"corrupted: {why}; restore the file "
                              "or choose another --out")])


def run_sweep(
    sweep: Sweep, out_dir: str | Path, *, workers: int | None = None, backend: str = "local",
    address: str | None = None, scheduler_file: str | None = None, resume: bool = False,
    chunk_size: int | None = None, log_failures: bool = False, progress: bool = True,
    worst: int | None = None, client: Any = None, stream: Any = None,
) -> SweepOutcome:
    """Run (or resume) a sweep into out_dir.

    Parameters
    ----------
    sweep : Sweep
        From `load_sweep`.
    out_dir : str or Path
        The sweep's folder (layout: the module docstring).
    workers, chunk_size, worst : int, optional
        Worker processes, rows per chunk, worst rows kept (default: the sweep's report.worst).
    backend : str
        local or dask; Dask connects to `client`, else `address`, `scheduler_file` or a new
        LocalCluster, before anything is written.
    resume, log_failures, progress : bool
        Continue a sweep in out_dir; write a log of each failing row; print progress to
        `stream`.

    Returns
    -------
    SweepOutcome
    """
    out = Path(out_dir)
    n_workers = workers if workers is not None else default_workers()
    most = max_workers()
    if not 1 <= n_workers <= most:
        raise InputError([Problem.usage("--workers", (
            f"must be between 1 and {most} (4 per CPU of this machine), got {n_workers}"))])
    if chunk_size is not None and not 1 <= chunk_size <= MAX_CHUNK_SIZE:
        raise InputError([Problem.usage("--chunk-size", (
            f"must be between 1 and {MAX_CHUNK_SIZE:,} rows (a chunk's rows are built in "
            f"memory at once), got {chunk_size:,}"))])
    if backend not in ("local", "dask"):
        raise InputError([Problem.usage("--backend", f"got an unknown backend '{backend}'; "
                                  "choose local or dask")])
    check_environment()
    t0 = time.perf_counter()
    own_client = cluster = None
    if backend == "dask" and client is None:
        own_client, cluster = dask_client(address, scheduler_file, n_workers)
        client = own_client
    try:
        with _locked_out(out):
            try:
                cs = _prepare_out(sweep, out, resume, chunk_size, n_workers)
                return _run_prepared(sweep, out, cs, n_workers, backend, client, log_failures,
                                     progress, worst, stream, t0)
            except OSError as exc:
                if is_no_space(exc):
                    raise _no_space(out, exc) from None
                raise
    finally:
        for opened in (own_client, cluster):
            if opened is not None:
                with contextlib.suppress(Exception):
                    opened.close()


def _run_prepared(sweep: Sweep, out: Path, cs: int, n_workers: int, backend: str, client: Any,
                  log_failures: bool, progress: bool, worst: int | None, stream: Any,
                  t0: float) -> SweepOutcome:
    """The body of `run_sweep` once the out dir is ready (and the Dask client connected)."""
    schema, layout = table_schema(sweep)
    meta = sweep_meta(schema)
    store = Store(out, schema)
    store.clean_temporaries()
    n = len(sweep.rows)
    n_chunks = math.ceil(n / cs)
    sizes = [min(cs, n - k * cs) for k in range(n_chunks)]
    done_pass = 0
    todo = []
    for k in range(n_chunks):
        passed = None
        if footer_fits(store.chunk_path(k), sizes[k], sweep.fingerprint):
            passed = chunk_passes(store.chunk_path(k), schema, sweep, k * cs, sizes[k])
        if passed is None:
            todo.append(k)  # missing, unreadable or not what this sweep computes: again
        else:
            done_pass += passed
    done_rows = n - sum(sizes[k] for k in todo)

    prog = Progress(sweep.name, n, done_rows, done_pass, enabled=progress, stream=stream)
    inline = backend != "dask" and (n_workers == 1 or len(todo) == 1)
    tasks = make_tasks(sweep, cs, todo, log_failures, in_process=inline)
    used = 0  # the workers that actually ran chunks (what the summary line reports)
    if not todo:
        results: Iterator[Result] = iter(())
    elif backend == "dask":
        results = run_dask(tasks, layout, client, sweep.fingerprint[:10])
        with contextlib.suppress(Exception):
            used = min(len(client.scheduler_info()["workers"]), len(todo)) or n_workers
    elif inline:
        results = run_inline(tasks, layout)
        used = 1
    else:
        used = min(n_workers, len(todo))
        results = run_pool(tasks, layout, used)

    rows_run = steps_run = 0
    try:
        for res in results:
            if isinstance(res, InvalidRows):
                raise InputError(row_problems(sweep, res.invalid))
            if res.dpctl_version != __version__:
                raise InputError([Problem.usage("--backend", (
                    f"dask: a worker runs dpctl {res.dpctl_version}, this is {__version__}; "
                    "install the same version everywhere"))])
            for name, blob in res.logs.items():  # logs first: a chunk file implies its logs
                write_text_atomic(output_under(out, name, ".mcap", "failures"), blob)
            if res.logs:
                write_replays(out, sweep.name, [r for r in res.records if not r["passed"]],
                              sweep.axes, meta, folder="failures")
            store.write_chunk(res.chunk, res.records)
            rows_run += len(res.records)
            steps_run += res.steps
            prog.update(len(res.records), sum(r["passed"] for r in res.records))
    finally:
        if isinstance(results, Iterator) and hasattr(results, "close"):
            results.close()
        prog.close()

    k = sweep.spec.report.worst if worst is None else worst
    tracker = WorstRows(k)
    pass_count = [0]

    def visit(table: Any) -> None:
        pass_count[0] += sum(table["passed"].to_pylist())
        tracker.add(table)

    if rows_run == 0 and store.merged(n_chunks, n, sweep.fingerprint):
        for table in store.results_batches(WORST_COLUMNS):  # resumed, nothing new: read back
            visit(table)                                     # the few columns it needs
    else:
        store.merge(n_chunks, visit)
    worst_recs = tracker.rows(store.results_rows)
    write_replays(out, sweep.name, worst_recs, sweep.axes, meta)
    if log_failures:
        _log_missing_failures(out, sweep, store, n_chunks)
    return SweepOutcome(sweep, out, n, pass_count[0], time.perf_counter() - t0, rows_run,
                        steps_run, used or n_workers, backend, worst_recs)


def _log_missing_failures(out: Path, sweep: Sweep, store: Store, n_chunks: int) -> None:
    """Logs of failing rows computed by an earlier run without --log-failures."""
    import pyarrow.compute as pc

    meta = sweep_meta(store.schema)
    cols = ["index", "name", "scenario_id", "scenario_json", "passed",
            *(c for a in sweep.axes for c in axis_columns(a, meta))]
    for table in store.chunk_tables(n_chunks, columns=cols):
        failing = table.filter(pc.invert(table["passed"])).to_pylist()
        missing = [r for r in failing
                   if not output_under(out, r["name"], ".mcap", "failures").exists()]
        for r in missing:
            s = Scenario.model_validate_json(r["scenario_json"])
            write_text_atomic(output_under(out, r["name"], ".mcap", "failures"),
                                failure_log_bytes(s))
        write_replays(out, sweep.name, missing, sweep.axes, meta, folder="failures")
