"""Initial populations: uniform random, and tent-chaos (Eqs. 2-3) guarded against collapse."""

from __future__ import annotations

import numpy as np

from planner.kernels import compiled

# Values the tent map sends to 0 in a few steps in binary floating point (reading R1).
_TRAPS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


def uniform_population(n: int, lower: np.ndarray, upper: np.ndarray,
                       rng: np.random.Generator) -> np.ndarray:
    return lower + rng.random((n, len(lower))) * (upper - lower)


def tent_sequence(n: int, dim: int, q: float, rng: np.random.Generator,
                  reseed: bool = True) -> np.ndarray:
    """n successive tent-map iterates of a random start in (0, 1)^dim, shape (n, dim).

    Eq. (2) with the second branch (1 - r)/(1 - q), the usual tent map (reading R1).
    With ``reseed`` an iterate that lands on or next to a trap value is re-seeded from
    ``rng``; without it (the paper's plain map, kept for the ablation) q = 0.5 collapses.
    """
    if not 0.0 < q < 1.0:
        raise ValueError("tent parameter q must lie in (0, 1)")
    start = rng.random(dim)
    # With reseed, one row of fresh numbers per iterate, drawn whether used or not: the same
    # stream as drawing a row at each step.
    fresh = rng.random((n if reseed else 0, dim))
    out = np.empty((n, dim))
    _tent(start, float(q), fresh, bool(reseed), _TRAPS, out)
    return out


@compiled
def _tent(r, q, fresh, reseed, traps, out):
    n, dim = out.shape
    r = r.copy()
    for i in range(n):
        for j in range(dim):
            v = r[j] / q if r[j] < q else (1.0 - r[j]) / (1.0 - q)  # Eq. (2)
            if reseed:
                for trap in traps:
                    if abs(v - trap) <= 1e-9:
                        v = fresh[i, j]
                        break
            r[j] = v
            out[i, j] = v


def tent_population(n: int, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator,
                    q: float = 0.7, reseed: bool = True) -> np.ndarray:
    return lower + tent_sequence(n, len(lower), q, rng, reseed) * (upper - lower)  # Eq. (3)


def initial_population(kind: str, n: int, lower: np.ndarray, upper: np.ndarray,
                       rng: np.random.Generator, q: float = 0.7) -> np.ndarray:
    """``kind``: "uniform", "tent" (re-seeded at traps) or "tent-unguarded" (ablation only)."""
    if kind == "uniform":
        return uniform_population(n, lower, upper, rng)
    if kind in ("tent", "tent-unguarded"):
        return tent_population(n, lower, upper, rng, q, reseed=kind == "tent")
    raise ValueError(f"unknown initialisation {kind!r}")


def warm_up() -> None:
    """Compile (or load from the cache) the tent map for the types ``tent_sequence`` passes."""
    tent_sequence(2, 1, 0.7, np.random.default_rng(0))
