"""Where a sweep's chunks run: inline, a local process pool (forkserver, kernel preloaded), or
Dask. Each backend takes tasks (`ChunkTask`: built rows; `RowsTask`: values the worker builds
rows from) as it has room (a few per worker in flight) and yields results as chunks finish."""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dpctl.cache import Background
from dpctl.errors import InputError, Problem
from dpctl.sweep.chunk import ChunkResult, ChunkTask, run_chunk
from dpctl.sweep.columns import AxisLayout
from dpctl.sweep.expand import build_rows

#: chunks in flight per worker: enough to keep it busy, few enough that a kill loses little
IN_FLIGHT_PER_WORKER = 2


@dataclass
class RowsTask:
    """A chunk of a large sweep as its rows' values: the worker makes and validates the rows."""

    chunk: int
    start: int  # index of the first row
    values: list[dict[str, Any]]
    base: dict[str, Any]  # the base scenario's data, criteria overrides applied
    sweep_name: str
    n_rows: int
    log_failures: bool = False


@dataclass
class InvalidRows:
    """What a worker returns for a chunk with invalid rows: (row index, validation errors)."""

    chunk: int
    invalid: list[tuple[int, list[tuple[tuple[Any, ...], str]]]]


Task = ChunkTask | RowsTask
Result = ChunkResult | InvalidRows


def run_task(task: Task, layout: AxisLayout | None = None) -> Result:
    """Run one chunk (in a worker): make its rows if needed, then one batch kernel call."""
    if isinstance(task, RowsTask):
        rows, invalid = build_rows(task.base, task.sweep_name, task.n_rows,
                                   enumerate(task.values, task.start))
        if invalid:
            return InvalidRows(task.chunk, invalid)
        task = ChunkTask.of_rows(task.chunk, rows, task.log_failures)
    return run_chunk(task, layout)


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
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    import dpctl.sweep._warm  # noqa: F401  (no-op when preloaded by the forkserver)

    threading.Thread(target=_watch_parent, args=(main_pid, os.getppid()), daemon=True).start()


#: environment variables of the sweep backends: the worker start method, the Dask timeout
START_METHOD_ENV = "DPCTL_SWEEP_START_METHOD"
DASK_TIMEOUT_ENV = "DPCTL_DASK_TIMEOUT"
DASK_TIMEOUT_DEFAULT_S = 20.0


def check_environment() -> None:
    """The sweep's environment variables, checked before anything is written (exit 2)."""
    problems = []
    method = os.environ.get(START_METHOD_ENV)
    choices = mp.get_all_start_methods()
    if method is not None and method not in choices:
        problems.append(Problem.usage(START_METHOD_ENV, (
            f"(environment variable) = {method[:40]!r} is not a process start method here; "
            f"choose {', '.join(choices)}, or unset it")))
    try:
        dask_timeout_s()
    except InputError as exc:
        problems += exc.problems
    if problems:
        raise InputError(problems)


def dask_timeout_s() -> float:
    """DPCTL_DASK_TIMEOUT in seconds ("20", "20s", "1.5min"; default 20 s); InputError."""
    raw = os.environ.get(DASK_TIMEOUT_ENV)
    if raw is None:
        return DASK_TIMEOUT_DEFAULT_S
    text = raw.strip().lower()
    scale = {"ms": 1e-3, "s": 1.0, "min": 60.0, "m": 60.0}
    unit = next((u for u in ("ms", "min", "s", "m") if text.endswith(u)), "")
    try:
        value = float(text[:len(text) - len(unit)]) * scale.get(unit, 1.0)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 3600:
        raise InputError([Problem.usage(DASK_TIMEOUT_ENV, (
            f"(environment variable) = {raw[:40]!r} is not a timeout; give seconds in "
            "(0, 3600], e.g. 20 or 20s, or unset it"))])
    return value


def mp_context() -> Any:
    """forkserver with the kernel preloaded (workers start warm, fork-safe); spawn elsewhere."""
    check_environment()
    method = os.environ.get(START_METHOD_ENV)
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


Runner = Callable[[Iterable[Task], AxisLayout], Iterator[Result]]


def run_inline(tasks: Iterable[Task], layout: AxisLayout) -> Iterator[Result]:
    for t in tasks:
        yield run_task(t, layout)


def run_pool(tasks: Iterable[Task], layout: AxisLayout, workers: int
             ) -> Iterator[Result]:
    """A local process pool; results as chunks finish."""
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp_context(),
                             initializer=_worker_init, initargs=(os.getpid(),))
    pending: set[Any] = set()
    ok = False
    try:
        queue = iter(tasks)
        more = True
        while more or pending:
            while more and len(pending) < IN_FLIGHT_PER_WORKER * workers:
                task = next(queue, None)
                if task is None:
                    more = False
                else:
                    with _sigint_deferred():  # a submit may start a worker
                        pending.add(ex.submit(run_task, task, layout))
            if not pending:
                break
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
        with _sigint_deferred():  # a second Ctrl-C must not leave workers or semaphores behind
            ex.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[None]:
    """Ctrl-C held back while a worker process starts or the pool stops, raised on exit.

    Interrupted while it waits for the forkserver, the parent would lose the worker's pid (a
    traceback, leaked semaphores). A noting handler holds the interrupt back; SIGINT is also
    blocked in this thread, as the standard library does for its resource tracker, so the
    processes started here inherit the mask and their start-up cannot be interrupted either.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    mask = getattr(signal, "pthread_sigmask", None)
    blocked = mask(signal.SIG_BLOCK, {signal.SIGINT}) if mask is not None else None
    try:
        yield
    finally:
        if mask is not None:
            mask(signal.SIG_SETMASK, blocked)  # a pending SIGINT is noted here
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
    if caught:
        raise KeyboardInterrupt


#: the largest scheduler file read (Dask's own are a few hundred bytes)
MAX_SCHEDULER_FILE_BYTES = 1 << 20


def scheduler_file_address(path: str) -> str:
    """The address in a Dask scheduler file (``{"address": "tcp://..."}``), checked before any
    connection; InputError, without echoing the content, otherwise."""
    p = Path(path)
    opt = "--scheduler-file"
    if not p.is_file():
        why = ("is a folder; give the scheduler file" if p.is_dir() else
               "does not exist (start the scheduler with --scheduler-file first, or give "
               "--address)")
        raise InputError([Problem.in_file(path, why, opt)])
    try:
        if p.stat().st_size > MAX_SCHEDULER_FILE_BYTES:
            raise ValueError(f"is {p.stat().st_size:,} bytes, not a Dask scheduler file")
        data = json.loads(p.read_bytes())
    except (OSError, ValueError) as exc:
        why = str(exc) if str(exc).startswith("is ") else (
            "is not readable JSON, so not a Dask scheduler file")
        raise InputError([Problem.in_file(path, why, opt)]) from None
    address = data.get("address") if isinstance(data, dict) else None
    if not isinstance(address, str) or "://" not in address:
        raise InputError([Problem.in_file(path, (
            'holds no scheduler address (a Dask scheduler file is a JSON object with '
            '"address": "tcp://host:port"); give the file the scheduler wrote'), opt)])
    return address


def dask_client(address: str | None, scheduler_file: str | None, workers: int) -> tuple[Any, Any]:
    """A distributed Client and the LocalCluster it started (None for an address); a scheduler
    that does not answer within DPCTL_DASK_TIMEOUT is an InputError naming the address."""
    try:
        import distributed
    except ImportError:
        raise InputError([Problem.usage("--backend", "dask needs the dask "
                                        "extra: pip install 'dpctl[dask]'")]) from None
    if address and scheduler_file:
        raise InputError([Problem.usage("--address", "and --scheduler-file exclude each "
                                        "other; give one")])
    timeout_s = dask_timeout_s()
    if scheduler_file:
        target, opt = scheduler_file_address(scheduler_file), "--scheduler-file"
        what = f"{scheduler_file} (scheduler {target[:200]})"
    elif address:
        target, opt, what = address, "--address", address[:200]
    else:
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None)
        return distributed.Client(cluster), cluster
    # in a thread, given up after a deadline: a silent server holds Dask's handshake without end
    job = Background("dpctl-dask-connect",
                     lambda: distributed.Client(target, timeout=f"{timeout_s}s"))
    try:
        if not job.wait(timeout_s + 5):
            raise TimeoutError(f"no answer within {timeout_s + 5:g} s")
        client = job.result()
    except (OSError, TimeoutError) as exc:
        raise InputError([Problem.usage(opt, f"{what} is unreachable: cannot reach the Dask "
                                        f"scheduler ({str(exc)[:200]})")]) from None
    except Exception as exc:  # the server answered, not as a Dask scheduler does
        raise InputError([Problem.usage(opt, (
            f"{what} did not answer as a Dask scheduler ({type(exc).__name__} in Dask's "
            "handshake); check the address and port (the scheduler's, e.g. tcp://host:8786)"))]
                         ) from None
    return client, None


def _warm_dask_worker() -> None:
    import dpctl.sweep._warm  # noqa: F401  (loads the kernel from numba's cache, once)


def run_dask(tasks: Iterable[Task], layout: AxisLayout, client: Any, tag: str
             ) -> Iterator[Result]:
    """Chunks as Dask tasks (dpctl installed on the workers, the kernel loaded first), at most
    IN_FLIGHT_PER_WORKER per worker thread at a time."""
    import distributed

    with contextlib.suppress(Exception):
        client.run(_warm_dask_worker)
    try:
        slots = max(1, sum(client.nthreads().values())) * IN_FLIGHT_PER_WORKER
    except Exception:  # pragma: no cover - a scheduler that cannot say
        slots = 2 * IN_FLIGHT_PER_WORKER
    queue = iter(tasks)
    running = distributed.as_completed()
    live: set[Any] = set()

    def submit() -> None:
        t = next(queue, None)
        if t is not None:
            fut = client.submit(run_task, t, layout, key=f"dpctl-sweep-{tag}-{t.chunk}",
                                pure=False)
            live.add(fut)
            running.add(fut)

    ok = False
    try:
        for _ in range(slots):
            submit()
        for fut in running:
            live.discard(fut)
            res = fut.result()
            submit()
            yield res
        ok = True
    finally:
        if not ok:
            with contextlib.suppress(Exception):
                client.cancel(list(live))
