"""Evaluating batches of candidate scenarios with the sweep's kernel entry and backends.

A batch is a list of scenario mappings. Each worker validates its chunk's scenarios, runs them
through the sweep's `run_chunk` (one `simulate_packed` call, bit for bit what `dpctl run`
computes; the verdict with its margins judged there too) and returns the sweep's results rows
plus the normalised margins, the objective and the counterexample flag of the targets. So the
parent only proposes candidates and reads rows: the expensive steps run in parallel.
Backends: inline, a persistent process pool started like the sweep's (warm forkserver
workers), or Dask. This module is the only place falsify and envelope touch the sweep's chunk
runner and backends.
"""

from __future__ import annotations

import contextlib
import math
import os
from typing import Any

from pydantic import ValidationError

from dpctl.errors import InputError, Problem
from dpctl.falsify.margins import counterexample, judged_of_row, objective
from dpctl.scenario.loader import error_message, error_path
from dpctl.scenario.models import Scenario
from dpctl.sweep import backends
from dpctl.sweep.chunk import ChunkTask, run_chunk
from dpctl.sweep.replay import scenario_yaml

__all__ = ["BatchEvaluator", "InvalidCandidateError", "evaluate_chunk", "scenario_yaml"]


class InvalidCandidateError(ValueError):
    """A candidate that is not a valid scenario: `index` in its batch, and why."""

    def __init__(self, index: int, message: str):
        super().__init__(f"candidate {index}: {message}")
        self.index, self.message = index, message


def evaluate_chunk(chunk: int, start: int, datas: list[dict[str, Any]],
                   targets: list[str] | None) -> list[dict[str, Any]]:
    """Validate, simulate and judge one chunk (in a worker); rows in input order."""
    scens = []
    for i, d in enumerate(datas):
        try:
            scens.append(Scenario.model_validate(d))
        except ValidationError as exc:
            e = exc.errors(include_url=False)[0]
            where = error_path(e)
            raise InvalidCandidateError(start + i, f"{where}: {error_message(dict(e))}") from None
    n = len(scens)
    task = ChunkTask(chunk, list(range(start, start + n)), [""] * n, [{}] * n, scens,
                     [s.model_dump_json() for s in scens])
    rows = run_chunk(task).records
    for row, s in zip(rows, scens, strict=True):
        judged = judged_of_row(row, s)
        for name, (_, norm) in judged.items():
            row[f"margin_normalised_{name}"] = norm
        row["objective"] = objective(judged, targets)
        row["counterexample"] = counterexample(judged, targets)
    return rows


class BatchEvaluator:
    """Results rows of candidate batches, in input order whatever the backend.

    Use as a context manager (the pool or Dask client is closed on exit).
    """

    def __init__(self, workers: int | None = None, backend: str = "local",
                 address: str | None = None, scheduler_file: str | None = None,
                 client: Any = None):
        self.workers = workers if workers is not None else backends.default_workers()
        if self.workers < 1:
            raise InputError([Problem.usage("--workers", "must be at least 1")])
        if backend not in ("local", "dask"):
            raise InputError([Problem.usage("--backend", f"got an unknown backend '{backend}'; "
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

    def __call__(self, datas: list[dict[str, Any]], targets: list[str] | None = None
                 ) -> list[dict[str, Any]]:
        """Results rows of the candidates `datas` (scenario mappings), in their order.

        Raises InvalidCandidateError for a mapping that is not a valid scenario.
        """
        n = len(datas)
        size = max(1, math.ceil(n / self.workers))
        parts = [(k, start, datas[start:start + size], targets)
                 for k, start in enumerate(range(0, n, size))]
        self._batches += 1
        if self._pool is not None and len(parts) > 1:
            futures = [self._pool.submit(evaluate_chunk, *p) for p in parts]
            chunks = [f.result() for f in futures]
        elif self.client is not None:
            futures = [self.client.submit(evaluate_chunk, *p, pure=False,
                                          key=f"dpctl-batch-{os.getpid()}-{self._batches}-{p[0]}")
                       for p in parts]
            chunks = self.client.gather(futures)
        else:
            chunks = [evaluate_chunk(*p) for p in parts]
        return [row for chunk in chunks for row in chunk]
