"""The one population loop every optimiser runs; an algorithm supplies only its position update."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from planner.kernels import compiled
from planner.optimizers.init import initial_population

Objective = Callable[[np.ndarray], np.ndarray]


@dataclass
class Swarm:
    """The population the loop owns: current positions and fitness, personal bests, velocity."""

    X: np.ndarray
    fitness: np.ndarray
    best_X: np.ndarray
    best_f: np.ndarray
    velocity: np.ndarray

    def leaders(self, k: int) -> np.ndarray:
        """The k best positions found so far, best first (alpha, beta, delta for k = 3)."""
        return _first_k(self.best_f, self.best_X, k)


@dataclass(frozen=True)
class Move:
    """An algorithm's answer for one iteration: new positions and, for PSO, new velocities."""

    X: np.ndarray
    velocity: np.ndarray | None = None


@dataclass(frozen=True)
class StepContext:
    rng: np.random.Generator
    t: int
    iterations: int
    lower: np.ndarray
    upper: np.ndarray

    @property
    def progress(self) -> float:
        """Fraction of the budget used before this step, in [0, 1)."""
        return self.t / self.iterations


class Algorithm(Protocol):
    name: str
    init: str

    def step(self, swarm: Swarm, ctx: StepContext) -> Move: ...


@dataclass(frozen=True)
class Iteration:
    """What the loop reports after each iteration."""

    iteration: int
    iterations: int
    best_fitness: float
    best_position: np.ndarray
    evaluations: int


@dataclass(frozen=True)
class OptimizeResult:
    x: np.ndarray
    fun: float
    convergence: list[float]
    evaluations: int
    iterations: int
    stopped: bool


def minimize(
    objective: Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    algorithm: Algorithm,
    population: int,
    iterations: int,
    rng: np.random.Generator,
    initial: np.ndarray | None = None,
    init: str | None = None,
    tent_q: float = 0.7,
    on_progress: Callable[[Iteration], bool | None] | None = None,
) -> OptimizeResult:
    """Minimise a vectorised ``objective(X) -> (n,)`` over the box [lower, upper].

    ``initial`` lets several algorithms start from the same wolves; otherwise ``init``
    ('uniform' or 'tent', default the algorithm's own) draws them. ``on_progress`` is called
    after every iteration; returning True stops the run early with the best found so far.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if initial is None:
        X = initial_population(init or algorithm.init, population, lower, upper, rng, tent_q)
    else:
        X = np.clip(np.array(initial, float), lower, upper)
    fitness = objective(X)
    evaluations = len(X)
    swarm = Swarm(X, fitness, X.copy(), fitness.copy(), np.zeros_like(X))
    convergence: list[float] = []
    stopped = False
    for t in range(iterations):
        move = algorithm.step(swarm, StepContext(rng, t, iterations, lower, upper))
        X = contiguous(move.X)
        _clip(X, lower, upper)  # the step's own array, so clipped in place
        fitness = objective(X)
        evaluations += len(X)
        best = _keep_best(X, fitness, swarm.best_X, swarm.best_f)
        swarm.X, swarm.fitness = X, fitness
        if move.velocity is not None:
            swarm.velocity = move.velocity
        convergence.append(float(swarm.best_f[best]))
        if on_progress is not None and on_progress(
            Iteration(t + 1, iterations, convergence[-1], swarm.best_X[best], evaluations)
        ):
            stopped = True
            break
    best = int(np.argmin(swarm.best_f))
    return OptimizeResult(swarm.best_X[best].copy(), float(swarm.best_f[best]), convergence,
                          evaluations, len(convergence), stopped)


def contiguous(a: np.ndarray) -> np.ndarray:
    """``a`` as the C-contiguous float64 array the compiled steps were warmed up for (itself
    if it is one already)."""
    if a.flags.c_contiguous and a.dtype == np.float64:
        return a
    return np.ascontiguousarray(a, np.float64)


@compiled
def _clip(X, lower, upper):
    """np.clip(X, lower, upper, out=X) without a ufunc call's overhead (NaN stays NaN)."""
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            if X[i, j] < lower[j]:
                X[i, j] = lower[j]
            elif X[i, j] > upper[j]:
                X[i, j] = upper[j]


@compiled
def _keep_best(X, fitness, best_X, best_f):
    """Each agent's personal best updated where it strictly improved; the index of the best
    of them (the first on a tie; a NaN best is never chosen, where argmin would take it)."""
    best = 0
    for i in range(X.shape[0]):
        if fitness[i] < best_f[i]:
            best_f[i] = fitness[i]
            best_X[i] = X[i]
        if best_f[i] < best_f[best]:
            best = i
    return best


@compiled
def _first_k(values, rows, k):
    """rows[np.argsort(values, kind="stable")[:k]] (NaN last), by insertion: for the three
    leaders a sort of the whole swarm cost more than the step that uses them, and taking
    the rows here rather than by fancy indexing halves the call."""
    n = values.shape[0]
    k = min(k, n)
    order = np.empty(k, np.int64)
    count = 0
    for i in range(n):
        v = values[i]
        p = count
        while p > 0 and (v < values[order[p - 1]]
                         or (values[order[p - 1]] != values[order[p - 1]] and v == v)):
            p -= 1
        if p < k:
            for q in range(min(count, k - 1), p, -1):
                order[q] = order[q - 1]
            order[p] = i
            count = min(count + 1, k)
    out = np.empty((count, rows.shape[1]))
    for q in range(count):
        out[q] = rows[order[q]]
    return out


def warm_up() -> None:
    """Compile (or load from the cache) the loop's kernels for the types minimize passes."""
    X = np.zeros((2, 1))
    _clip(X, np.zeros(1), np.ones(1))
    _keep_best(X, np.zeros(2), X.copy(), np.ones(2))
    _first_k(np.zeros(2), X, 3)
