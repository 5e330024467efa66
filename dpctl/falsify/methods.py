"""Search methods over the unit cube [0, 1]^dim: a registry of optimisers that minimise.

A method drives the search itself: it calls ``evaluate(x)`` with a whole generation at once
(shape (n, dim), one kernel batch) and gets the values to minimise back; ``evaluate`` raises
`Stop` when the budget is spent or (``--until-first``) after the generation holding the first
counterexample. Every random draw derives from the search's seed alone, never from how many
workers evaluate the batches, so the same seed gives the same search on any number of workers.

- ``cmaes``: an initial design, then IPOP-CMA-ES. The design (`initial_design`) is
  `DESIGN_GENERATIONS` generations of points drawn coordinate-wise from Beta(a, a) with
  a = `DESIGN_BETA` (mass near both bounds, every interior value possible), the first
  generation opening with the corner where every variable is at its upper bound, then the
  lower one. Bounded disturbances tend to be worst near their bounds, and exact corners
  collapse the search (on fig7's adversary every corner has the same first direction):
  per simulation, such points failed 3 times as often as uniform ones at 45 deg/s (2.4 %
  against 0.8 %) and were the only ones of the two to fail at 30-35 deg/s (see
  docs/falsify.md). The upper corner comes first because an adversary's ranges are mostly
  magnitudes (speeds, distances, errors) whose upper bound is the stronger disturbance.
  CMA-ES (``cma.fmin2`` with ``restarts`` and ``incpopsize=2``, the ``cma`` package's own
  restart strategy) starts from the design's best point; each restart starts from a fresh
  uniform point of the cube with twice the population, not from the best point so far;
  bounds [0, 1] by cma's BoundTransform. Restarts are seeded ``seed', seed' + 1, ...`` (cma
  increments its seed).
- ``bipop``: the same with cma's BIPOP regime (``bipop=True``): large-population restarts
  interleaved with small, local ones.
- ``de``: scipy's ``differential_evolution`` (``vectorized=True``, ``updating='deferred'``:
  each generation is one batch), Latin-hypercube start, no polishing; restarted with the next
  seed if it converges before the budget is spent.
- ``random``: uniform sampling, generation g drawn from ``default_rng([seed, g])``: the baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

#: evaluates one generation (n, dim) in [0, 1]; returns the n values to minimise
BatchObjective = Callable[[np.ndarray], np.ndarray]


class Stop(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by the batch objective when the search must end (budget, first counterexample)."""


class Method(Protocol):
    """An optimiser over [0, 1]^dim that calls the batch objective until it raises `Stop`."""

    population: int  # size of the first generation

    def run(self, evaluate: BatchObjective) -> None:
        """Search: call `evaluate` with generations until it raises `Stop`."""


def _seed32(seed: int, salt: int) -> int:
    """A positive 31-bit seed for libraries that want one (cma: 0 means "from the clock")."""
    return int(np.random.SeedSequence([seed, salt]).generate_state(1)[0] % (2**31 - 2**20)) + 1


#: generations of the initial design before CMA-ES starts
DESIGN_GENERATIONS = 2
#: the design's Beta(a, a) shape: a < 1 puts the mass near both bounds
DESIGN_BETA = 0.2


def initial_design(dim: int, n: int, seed: int, generation: int = 0) -> np.ndarray:
    """Generation `generation` of the initial design: n points of [0, 1]^dim drawn from
    Beta(`DESIGN_BETA`, `DESIGN_BETA`) (``default_rng([seed, 0, generation])``); generation 0
    opens with the upper corner (every variable 1), then the lower one (every variable 0)."""
    x = np.random.default_rng([seed, 0, generation]).beta(DESIGN_BETA, DESIGN_BETA, (n, dim))
    if generation == 0:
        x[:2] = [[1.0] * dim, [0.0] * dim][: min(n, 2)]
    return x


class RandomSearch:
    """Uniform sampling: generation g from ``default_rng([seed, g])``."""

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed = dim, seed
        self.population = population or 20

    def run(self, evaluate: BatchObjective) -> None:
        g = 0
        while True:
            evaluate(np.random.default_rng([self.seed, g]).random((self.population, self.dim)))
            g += 1


class CMAES:
    """IPOP-CMA-ES (or BIPOP with ``bipop=True``) through ``cma.fmin2``'s restarts."""

    BIPOP = False
    #: cma.fmin2 restarts per call (a call that ends before the budget is called again)
    RESTARTS = 9

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed, self.sigma0 = dim, seed, sigma0
        self.pad = max(0, 2 - dim)  # cma needs at least two dimensions
        n = dim + self.pad
        self.population = population or 4 + int(3 * math.log(n))

    def _design_best(self, evaluate: BatchObjective) -> np.ndarray:
        """Evaluate the initial design; its best point (the first of equals)."""
        points = [initial_design(self.dim, self.population, self.seed, g)
                  for g in range(DESIGN_GENERATIONS)]
        values = [evaluate(x) for x in points]
        best = int(np.argmin(np.concatenate(values)))
        return np.concatenate(points)[best]

    def run(self, evaluate: BatchObjective) -> None:
        import cma

        n = self.dim + self.pad
        best = self._design_best(evaluate)
        first = [np.concatenate([np.clip(best, 0.05, 0.95), np.full(self.pad, 0.5)])]
        calls = 0
        while True:
            starts = np.random.default_rng([self.seed, 1 + calls])

            def x0(starts: np.random.Generator = starts) -> np.ndarray:
                if first:  # the first start: the initial design's best point
                    return first.pop()
                return starts.uniform(0.05, 0.95, n)  # a fresh start for every restart

            def batch(xs: list[np.ndarray]) -> list[float]:
                x = np.clip(np.array(xs, dtype=float)[:, : self.dim], 0.0, 1.0)
                return [float(v) for v in evaluate(x)]

            opts: dict[str, Any] = {
                "bounds": [0.0, 1.0], "popsize": self.population, "verbose": -9,
                "verb_log": 0, "verb_disp": 0, "tolx": 1e-4,
                "seed": _seed32(self.seed, 1000 + calls * (self.RESTARTS + 2))}
            cma.fmin2(None, x0, self.sigma0, opts, parallel_objective=batch,
                      restarts=self.RESTARTS, incpopsize=2, bipop=self.BIPOP)
            calls += 1


class BIPOP(CMAES):
    """BIPOP-CMA-ES: cma's interleaved large- and small-population restarts."""

    BIPOP = True


class DifferentialEvolution:
    """scipy's differential_evolution, one generation per batch."""

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float):
        self.dim, self.seed = dim, seed
        # scipy's popsize is a multiplier of the dimension (at least 5 individuals in all)
        self.multiplier = max(1, math.ceil((population or max(10, 2 * dim)) / dim))
        self.population = max(5, self.multiplier * dim)

    def run(self, evaluate: BatchObjective) -> None:
        from scipy.optimize import differential_evolution

        def batch(x: np.ndarray) -> np.ndarray:  # x: (dim, S)
            return evaluate(np.clip(np.asarray(x, dtype=float).T, 0.0, 1.0))

        calls = 0
        while True:
            differential_evolution(
                batch, [(0.0, 1.0)] * self.dim, maxiter=1_000_000, popsize=self.multiplier,
                tol=0.0, atol=0.0, polish=False, init="latinhypercube", updating="deferred",
                vectorized=True, rng=np.random.default_rng([self.seed, 1 + calls]))
            calls += 1


METHODS: dict[str, Callable[[int, int, int | None, float], Method]] = {
    "cmaes": CMAES, "bipop": BIPOP, "de": DifferentialEvolution, "random": RandomSearch,
}


def make_method(name: str, dim: int, seed: int, population: int | None = None,
                sigma0: float = 0.5) -> Method:
    """An optimiser from the registry (names: `METHODS`)."""
    return METHODS[name](dim, seed, population, sigma0)
