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
from typing import Protocol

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


EXTRA_OPTS: dict = {}  # EXPERIMENT


class CMAES:
    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        import cma

        self.dim = dim
        self.pad = max(0, 2 - dim)  # cma needs at least two dimensions
        opts = {"bounds": [0.0, 1.0], "seed": seed + 1, "verbose": -9, "verb_log": 0,
                "verb_disp": 0}
        if population is not None:
            opts["popsize"] = population
        opts.update(EXTRA_OPTS)
        self.es = cma.CMAEvolutionStrategy(np.full(dim + self.pad, 0.5), sigma0, opts)
        self.population = int(self.es.popsize)
        self._asked: list[np.ndarray] = []

    def ask(self) -> np.ndarray:
        self._asked = self.es.ask()
        return np.clip(np.array(self._asked)[:, :self.dim], 0.0, 1.0)

    def tell(self, x: np.ndarray, f: np.ndarray) -> None:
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


def default_population(name: str, dim: int) -> int:
    """The generation size a method uses when none is given."""
    if name == "cmaes":
        return 4 + int(3 * math.log(max(dim, 2)))
    return make_method(name, dim, 0).population
