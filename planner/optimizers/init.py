"""Initial populations: uniform random, and tent-chaos (Eqs. 2-3) guarded against collapse."""

from __future__ import annotations

import numpy as np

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
    out = np.empty((n, dim))
    r = rng.random(dim)
    for i in range(n):
        r = np.where(r < q, r / q, (1.0 - r) / (1.0 - q))
        if reseed:
            trapped = np.isclose(r[:, None], _TRAPS, rtol=0.0, atol=1e-9).any(axis=1)
            r = np.where(trapped, rng.random(dim), r)
        out[i] = r
    return out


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
