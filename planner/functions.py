"""The benchmark functions F1-F5 of the paper's Table 1, vectorised over a population."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np


def sphere(X: np.ndarray) -> np.ndarray:
    return np.sum(X**2, axis=-1)


def schwefel_2_22(X: np.ndarray) -> np.ndarray:
    """sum|x| + prod|x| (the standard form; Table 1 prints x^2 in the sum, reading R12)."""
    a = np.abs(X)
    return a.sum(axis=-1) + a.prod(axis=-1)


def schwefel_2_21(X: np.ndarray) -> np.ndarray:
    return np.abs(X).max(axis=-1)


_SHEKEL_A = np.array([
    [4, 4, 4, 4], [1, 1, 1, 1], [8, 8, 8, 8], [6, 6, 6, 6], [3, 7, 3, 7],
    [2, 9, 2, 9], [5, 5, 3, 3], [8, 1, 8, 1], [6, 2, 6, 2], [7, 3.6, 7, 3.6],
], float)
_SHEKEL_C = np.array([0.1, 0.2, 0.2, 0.4, 0.4, 0.6, 0.3, 0.7, 0.5, 0.5])


def shekel_10(X: np.ndarray) -> np.ndarray:
    """Shekel's foxholes in 4-D with m = 10; minimum -10.5363 near (4, 4, 4, 4)."""
    diff = X[..., None, :] - _SHEKEL_A
    return -np.sum(1.0 / (np.einsum("...mk,...mk->...m", diff, diff) + _SHEKEL_C), axis=-1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    return np.sum(100.0 * (X[..., 1:] - X[..., :-1] ** 2) ** 2 + (X[..., :-1] - 1.0) ** 2, axis=-1)


@dataclass(frozen=True)
class Benchmark:
    name: str
    f: Callable[[np.ndarray], np.ndarray]
    low: float
    high: float
    dim: int
    f_min: float

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return np.full(self.dim, self.low), np.full(self.dim, self.high)


BENCHMARKS: Mapping[str, Benchmark] = MappingProxyType({
    "F1": Benchmark("F1", sphere, -100.0, 100.0, 30, 0.0),
    "F2": Benchmark("F2", schwefel_2_22, -10.0, 10.0, 30, 0.0),
    "F3": Benchmark("F3", schwefel_2_21, -100.0, 100.0, 30, 0.0),
    "F4": Benchmark("F4", shekel_10, 0.0, 10.0, 4, -10.5363),
    "F5": Benchmark("F5", rosenbrock, -30.0, 30.0, 30, 0.0),
})
