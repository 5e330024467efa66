"""Search methods over the unit cube [0, 1]^dim: a registry of optimisers that minimise.

A method drives the search itself: it calls ``evaluate(x)`` with a whole generation at once
(shape (n, dim), one kernel batch) and gets the values to minimise back; ``evaluate`` raises
`Stop` when the budget is spent or (``--until-first``) after the generation holding the first
counterexample. Every random draw derives from the search's seed alone, never from how many
workers evaluate the batches, so the same seed gives the same search on any number of workers.

- ``cmaes``: an initial design, then IPOP-CMA-ES with exploration (`FALSIFY`). The design
  (`bound_design`) is two generations of points drawn coordinate-wise from Beta(0.2, 0.2)
  (mass near both bounds, every interior value possible), the first generation opening with
  the corner where every variable is at its upper bound, then the lower one: bounded
  disturbances tend to be worst near their bounds (exact corners collapse the search: on
  fig7's adversary every corner has the same first direction), and an adversary's ranges
  are mostly magnitudes whose upper bound is the stronger disturbance. CMA-ES (``cma.fmin2``
  with ``restarts`` and ``incpopsize=2``, the ``cma`` package's own restart strategy) starts
  from the design's best point; each restart starts from a fresh uniform point of the cube
  with twice the population, not from the best point so far; bounds [0, 1] by cma's
  BoundTransform; restarts are seeded ``seed', seed' + 1, ...`` (cma increments its seed).
  After every CMA-ES generation one exploration generation of Beta points (`exploration`,
  the first population's size) is evaluated too; when it holds a point better than every
  point the running ``fmin2`` call has evaluated (and than the point it started from, if an
  exploration point), that call is abandoned and a new one starts from the point with step
  `LOCAL_SIGMA` (its own restarts too). CMA-ES converges on plateaus where the rare
  counterexample lies elsewhere; the exploration finds the basin, the local start climbs it.
  Measured on the suite in docs/falsify.md. ``dpctl tune`` uses `TUNE` instead: the
  corner design (`corner_design`), no exploration.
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
from dataclasses import dataclass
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


#: Beta(a, a) shape of the falsifier's design and exploration points (a < 1: near the bounds)
DESIGN_BETA = 0.2
#: step of a CMA-ES call started from an exploration point
LOCAL_SIGMA = 0.1


def _beta_points(key: list[int], n: int, dim: int) -> np.ndarray:
    """n points of [0, 1]^dim from Beta(`DESIGN_BETA`, `DESIGN_BETA`), ``default_rng(key)``."""
    return np.random.default_rng(key).beta(DESIGN_BETA, DESIGN_BETA, (n, dim))


def bound_design(dim: int, n: int, seed: int, generation: int) -> np.ndarray:
    """The falsifier's design generation: n points of [0, 1]^dim from Beta(`DESIGN_BETA`,
    `DESIGN_BETA`) (``default_rng([seed, 0, generation])``); generation 0 opens with the
    upper corner (every variable 1), then the lower one (every variable 0)."""
    x = _beta_points([seed, 0, generation], n, dim)
    if generation == 0:
        x[:2] = [[1.0] * dim, [0.0] * dim][: min(n, 2)]
    return x


def exploration(dim: int, n: int, seed: int, generation: int) -> np.ndarray:
    """The exploration generation after CMA-ES generation `generation` (1, 2, ...): n points
    from Beta(`DESIGN_BETA`, `DESIGN_BETA`) (``default_rng([seed, 2, generation])``)."""
    return _beta_points([seed, 2, generation], n, dim)


def corner_design(dim: int, n: int, seed: int, generation: int) -> np.ndarray:
    """The tuner's design (one generation): the corners 0 and 1, then a random corner and a
    uniform point alternately (``default_rng([seed, 0])``)."""
    rng = np.random.default_rng([seed, 0])
    corners = (rng.random((n, dim)) < 0.5).astype(float)
    uniform = rng.random((n, dim))
    x = np.where((np.arange(n) % 2 == 0)[:, None], corners, uniform)
    x[:2] = [[0.0] * dim, [1.0] * dim][: min(n, 2)]
    return x


@dataclass(frozen=True)
class Strategy:
    """How `CMAES` opens and whether it explores: what a purpose needs of it."""

    design: Callable[[int, int, int, int], np.ndarray]
    design_generations: int
    explore: bool


#: falsification: rare failures near the bounds, past plateaus
FALSIFY = Strategy(bound_design, 2, explore=True)
#: tuning (`dpctl tune`): a smooth search for good parameters, inside the bounds as often
TUNE = Strategy(corner_design, 1, explore=False)
STRATEGIES = {"falsify": FALSIFY, "tune": TUNE}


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


class _BetterPoint(Exception):  # noqa: N818 - a control-flow signal, not an error
    """An exploration point beat the running CMA-ES call: restart from it."""

    def __init__(self, x: np.ndarray, value: float):
        self.x, self.value = x, value


@dataclass
class _Start:
    """Where a ``cma.fmin2`` call starts, its step, and the value it has to beat."""

    x: np.ndarray
    sigma: float
    value: float = math.inf


class CMAES:
    """IPOP-CMA-ES (or BIPOP with ``bipop=True``) through ``cma.fmin2``'s restarts."""

    BIPOP = False
    #: cma.fmin2 restarts per call (a call that ends before the budget is called again)
    RESTARTS = 9

    def __init__(self, dim: int, seed: int, population: int | None, sigma0: float,
                 strategy: Strategy = FALSIFY):
        self.dim, self.seed, self.sigma0, self.strategy = dim, seed, sigma0, strategy
        self.pad = max(0, 2 - dim)  # cma needs at least two dimensions
        n = dim + self.pad
        self.population = population or 4 + int(3 * math.log(n))
        self.generations = 0  # CMA-ES generations so far
        self.call_best = math.inf  # the running fmin2 call's best value

    def _design_best(self, evaluate: BatchObjective) -> np.ndarray:
        """Evaluate the initial design; its best point (the first of equals)."""
        s = self.strategy
        points = [s.design(self.dim, self.population, self.seed, g)
                  for g in range(s.design_generations)]
        values = [evaluate(x) for x in points]
        return np.concatenate(points)[int(np.argmin(np.concatenate(values)))]

    def _explore(self, evaluate: BatchObjective) -> None:
        """One exploration generation; `_BetterPoint` if it beat the running call."""
        x = exploration(self.dim, self.population, self.seed, self.generations)
        values = evaluate(x)
        if values.min() < self.call_best:
            raise _BetterPoint(x[int(np.argmin(values))], float(values.min()))

    def _padded(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([np.clip(x, 0.05, 0.95), np.full(self.pad, 0.5)])

    def _batch(self, evaluate: BatchObjective, xs: list[np.ndarray]) -> list[float]:
        """One CMA-ES generation, then (exploring) one exploration generation."""
        values = evaluate(np.clip(np.array(xs, dtype=float)[:, : self.dim], 0.0, 1.0))
        self.call_best = min(self.call_best, float(values.min()))
        self.generations += 1
        if self.strategy.explore:
            self._explore(evaluate)
        return [float(v) for v in values]

    def run(self, evaluate: BatchObjective) -> None:
        import cma

        n = self.dim + self.pad
        start: _Start | None = _Start(self._padded(self._design_best(evaluate)), self.sigma0)
        calls = 0
        while True:
            starts = np.random.default_rng([self.seed, 1 + calls])
            first = [start] if start is not None else []
            sigma = start.sigma if start is not None else self.sigma0
            self.call_best = start.value if start is not None else math.inf

            def x0(starts: np.random.Generator = starts, first: list = first) -> np.ndarray:
                if first:  # the call's start: the design's best or an exploration point
                    return first.pop().x
                return starts.uniform(0.05, 0.95, n)  # a fresh start for every restart

            opts: dict[str, Any] = {
                "bounds": [0.0, 1.0], "popsize": self.population, "verbose": -9,
                "verb_log": 0, "verb_disp": 0, "tolx": 1e-4,
                "seed": _seed32(self.seed, 1000 + calls * (self.RESTARTS + 2))}
            start = None
            try:
                cma.fmin2(None, x0, sigma, opts,
                          parallel_objective=lambda xs: self._batch(evaluate, xs),
                          restarts=self.RESTARTS, incpopsize=2, bipop=self.BIPOP)
            except _BetterPoint as better:
                start = _Start(self._padded(better.x), LOCAL_SIGMA, better.value)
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


#: the methods a `Strategy` applies to
CMA_METHODS: dict[str, type[CMAES]] = {"cmaes": CMAES, "bipop": BIPOP}
METHODS: dict[str, Callable[[int, int, int | None, float], Method]] = {
    **CMA_METHODS, "de": DifferentialEvolution, "random": RandomSearch,
}


def make_method(name: str, dim: int, seed: int, population: int | None = None,
                sigma0: float = 0.5, purpose: str = "falsify") -> Method:
    """An optimiser from the registry (names: `METHODS`); `purpose` (`STRATEGIES`: falsify,
    tune) sets how ``cmaes`` and ``bipop`` open and whether they explore."""
    if name in CMA_METHODS:
        return CMA_METHODS[name](dim, seed, population, sigma0, STRATEGIES[purpose])
    return METHODS[name](dim, seed, population, sigma0)
