"""Grey wolf optimiser (Mirjalili, Mirjalili and Lewis 2014)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.base import Move, StepContext, Swarm


def encircle(leader: np.ndarray, X: np.ndarray, a: float,
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A and D of Eqs. (4), (6), (7) for every wolf and dimension against one leader."""
    A = 2.0 * a * rng.random(X.shape) - a  # Eq. (6)
    C = 2.0 * rng.random(X.shape)  # Eq. (7), read as 2 * r2 (reading R2)
    return A, np.abs(C * leader - X)  # Eq. (4)


@dataclass(frozen=True)
class GWO:
    name: str = "gwo"
    init: str = "uniform"

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        a = 2.0 * (1.0 - ctx.progress)  # a: 2 -> 0 linearly
        X = swarm.X
        moves = []
        for leader in swarm.leaders(3):
            A, D = encircle(leader, X, a, ctx.rng)
            moves.append(leader - A * D)  # Eq. (5)
        return Move(sum(moves) / 3.0)  # Eq. (11)
