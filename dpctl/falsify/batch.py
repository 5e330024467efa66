"""Evaluating batches of scenarios with the sweep's kernel entry and backends.

Every batch goes through the sweep's `run_chunk` (one `simulate_packed` call per chunk,
bit for bit what `dpctl run` computes), inline, in a persistent process pool started like the
sweep's (warm forkserver workers), or on Dask. This module is the only place the falsification
and envelope commands touch the sweep's chunk runner and backends.
"""

from __future__ import annotations

import contextlib
import math
import os
from typing import Any

import numpy as np

from dpctl.errors import InputError, Problem
from dpctl.scenario.models import Scenario
from dpctl.sweep import backends
from dpctl.sweep.chunk import ChunkTask, run_chunk
from dpctl.sweep.replay import scenario_yaml

__all__ = ["BatchEvaluator", "scenario_yaml"]


class BatchEvaluator:
    """Metrics vectors of scenario batches, in input order whatever the backend.

    Use as a context manager (the pool or Dask client is closed on exit).
    """

    def __init__(self, workers: int | None = None, backend: str = "local",
                 address: str | None = None, scheduler_file: str | None = None,
                 client: Any = None):
        self.workers = workers if workers is not None else backends.default_workers()
        if self.workers < 1:
            raise InputError([Problem("--workers", 1, 1, "", "must be at least 1")])
        if backend not in ("local", "dask"):
            raise InputError([Problem("--backend", 1, 1, "", f"unknown backend '{backend}'; "
                                      "choose local or dask")])
        self.backend = backend
        self._address, self._scheduler_file = address, scheduler_file
        self.client = client
        self._own: list[Any] = []
        self._pool: Any = None
        self._batches = 0

    def __enter__(self) -> BatchEvaluator:
        if self.backend == "dask" and self.client is None:
            self.client, cluster = backends.dask_client(self._address, self._scheduler_file,
                                                      self.workers)
            self._own = [self.client, cluster]
        elif self.backend == "local" and self.workers > 1:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=backends.mp_context(),
                initializer=backends._worker_init, initargs=(os.getpid(),))
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)
        for obj in self._own:
            if obj is not None:
                with contextlib.suppress(Exception):
                    obj.close()

    def _tasks(self, scenarios: list[Scenario]) -> list[ChunkTask]:
        n = len(scenarios)
        size = max(1, math.ceil(n / self.workers))
        tasks = []
        for k, start in enumerate(range(0, n, size)):
            part = scenarios[start:start + size]
            idx = list(range(start, start + len(part)))
            tasks.append(ChunkTask(k, idx, [""] * len(part), [{}] * len(part), part,
                                          [""] * len(part)))
        return tasks

    def __call__(self, scenarios: list[Scenario]) -> np.ndarray:
        """Metrics vectors (rows, in the order of `scenarios`)."""
        tasks = self._tasks(scenarios)
        self._batches += 1
        if self._pool is not None and len(tasks) > 1:
            futures = [self._pool.submit(run_chunk, t) for t in tasks]
            results = [f.result() for f in futures]
        elif self.client is not None:
            futures = [self.client.submit(run_chunk, t, pure=False,
                                          key=f"dpctl-batch-{os.getpid()}-{self._batches}-"
                                          f"{t.chunk}") for t in tasks]
            results = self.client.gather(futures)
        else:
            results = [run_chunk(t) for t in tasks]
        out = np.zeros((len(scenarios), 0))
        rows: dict[int, list[float]] = {}
        for res in results:
            for rec in res.records:
                rows[rec["index"]] = rec["metrics_vector"]
        if rows:
            out = np.array([rows[i] for i in range(len(scenarios))], dtype=float)
        return out
