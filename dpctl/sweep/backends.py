"""Where a sweep's chunks run: inline, a local process pool (forkserver, kernel preloaded), or
Dask. Each backend yields `ChunkResult`s as chunks finish."""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from dpctl.errors import InputError, Problem
from dpctl.sweep.chunk import ChunkResult, ChunkTask, run_chunk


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
