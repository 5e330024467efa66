"""Search methods over the unit cube: a registry of ask/tell optimisers that minimise.

Each method proposes a whole generation at once (one kernel batch) and is seeded per
generation or from one seed, so that a search depends on its seed only, never on how many
workers evaluate its batches.

- ``cmaes``: CMA-ES (the ``cma`` package), bounds [0, 1] by its BoundTransform;
- ``random``: uniform sampling, generation g drawn from ``default_rng([seed, g])``: the baseline;
- ``de``: differential evolution DE/rand/1/bin (F = 0.7, CR = 0.9), written here so that it needs
  no scipy; generation g draws from ``default_rng([seed, g])``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


class Method(Protocol):
    """An optimiser that proposes candidates in [0, 1]^dim and learns from their values."""

    population: int

    def ask(self) -> np.ndarray:
        """The next generation, shape (population, dim), values in [0, 1]."""

    def tell(self, x: np.ndarray, f: np.ndarray) -> None:
        """The objective values (to minimise) of the generation `ask` returned."""


class RandomSearch:
    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed = dim, seed
        self.population = population or 20
        self.gen = 0

    def ask(self) -> np.ndarray:
        x = np.random.default_rng([self.seed, self.gen]).random((self.population, self.dim))
        self.gen += 1
        return x

    def tell(self, x: np.ndarray, f: np.ndarray) -> None:
        pass


class CMAES:
    """CMA-ES started from the best of a uniform sample, restarted there when it converges.

    Generations 0..WARM-1 are uniform draws (`default_rng([seed, g])`); CMA-ES then starts with
    its mean at the best point so far and step `sigma0`, and starts again from the best point
    so far whenever it stops (its step below 1e-3, or cma's own stopping rules).
    """

    WARM = 4

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed, self.sigma0 = dim, seed, sigma0
        self.pad = max(0, 2 - dim)  # cma needs at least two dimensions
        self.population = population or 4 + int(3 * math.log(max(dim + self.pad, 2)))
        self.gen = 0
        self.restarts = 0
        self.es: Any = None
        self.best_x: np.ndarray | None = None
        self.best_f = math.inf
        self._asked: list[np.ndarray] = []

    def _start(self) -> None:
        import cma

        assert self.best_x is not None
        opts = {"bounds": [0.0, 1.0], "seed": self.seed * 1000 + self.restarts + 1,
                "popsize": self.population, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "tolx": 1e-3}
        x0 = np.r_[self.best_x, np.full(self.pad, 0.5)]
        self.es = cma.CMAEvolutionStrategy(np.clip(x0, 1e-3, 1 - 1e-3), self.sigma0, opts)
        self.restarts += 1

    def ask(self) -> np.ndarray:
        g = self.gen
        self.gen += 1
        if g < self.WARM:
            return np.random.default_rng([self.seed, g]).random((self.population, self.dim))
        if self.es is None or self.es.stop():
            self._start()
        self._asked = self.es.ask()
        return np.clip(np.array(self._asked)[:, :self.dim], 0.0, 1.0)

    def tell(self, x: np.ndarray, f: np.ndarray) -> None:
        i = int(np.argmin(f))
        if f[i] < self.best_f:
            self.best_f, self.best_x = float(f[i]), x[i].copy()
        if self.gen > self.WARM:
            self.es.tell(self._asked, [float(v) for v in f])


class DifferentialEvolution:
    F, CR = 0.7, 0.9

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed = dim, seed
        self.population = population or max(10, 2 * dim)
        self.gen = 0
        self.pop: np.ndarray | None = None
        self.fit: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        rng = np.random.default_rng([self.seed, self.gen])
        self.gen += 1
        n, d = self.population, self.dim
        if self.pop is None:
            return rng.random((n, d))
        assert self.fit is not None
        idx = np.array([rng.choice([j for j in range(n) if j != i], 3, replace=False)
                        for i in range(n)])
        a, b, c = self.pop[idx[:, 0]], self.pop[idx[:, 1]], self.pop[idx[:, 2]]
        mutant = a + self.F * (b - c)
        mutant = np.where(mutant < 0, -mutant, mutant)  # reflect into the cube
        mutant = np.where(mutant > 1, 2 - mutant, mutant)
        cross = rng.random((n, d)) < self.CR
        cross[np.arange(n), rng.integers(d, size=n)] = True
        return np.clip(np.where(cross, mutant, self.pop), 0.0, 1.0)

    def tell(self, x: np.ndarray, f: np.ndarray) -> None:
        if self.pop is None or self.fit is None:
            self.pop, self.fit = x.copy(), f.copy()
            return
        better = f <= self.fit
        self.pop[better], self.fit[better] = x[better], f[better]


METHODS: dict[str, Callable[[int, int, int | None, float], Method]] = {
    "cmaes": CMAES, "random": RandomSearch, "de": DifferentialEvolution,
}


def make_method(name: str, dim: int, seed: int, population: int | None = None,
                sigma0: float = 0.3) -> Method:
    """An optimiser from the registry (names: cmaes, random, de)."""
    return METHODS[name](dim, seed, population, sigma0)

