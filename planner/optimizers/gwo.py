"""Grey wolf optimiser (Mirjalili, Mirjalili and Lewis 2014)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.kernels import compiled
from planner.optimizers.base import Move, StepContext, Swarm, contiguous


@dataclass(frozen=True)
class GWO:
    name: str = "gwo"
    init: str = "uniform"

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        X = contiguous(swarm.X)
        leaders = swarm.leaders(3)
        # r1 and r2 of Eqs. (6)-(7) for each leader in turn: one call draws the same stream
        # as two draws of X.shape per leader, in leader order.
        uniforms = ctx.rng.random((len(leaders), 2, *X.shape))
        out = np.empty_like(X)
        _move(X, leaders, 2.0 * (1.0 - ctx.progress), uniforms, out)  # a: 2 -> 0 linearly
        return Move(out)


@compiled
def _move(X, leaders, a, uniforms, out):
    """Every wolf's step towards each leader (Eqs. 4-7), averaged (Eq. 11), into ``out``."""
    n, d = X.shape
    for i in range(n):
        for j in range(d):
            x = X[i, j]
            total = 0.0  # as numpy's sum(moves), from 0 (so -0.0 becomes +0.0)
            for m in range(leaders.shape[0]):
                A = 2.0 * a * uniforms[m, 0, i, j] - a  # Eq. (6)
                C = 2.0 * uniforms[m, 1, i, j]  # Eq. (7), read as 2 * r2 (reading R2)
                leader = leaders[m, j]
                total += leader - A * abs(C * leader - x)  # Eqs. (4)-(5)
            # Eq. (11); a pack of fewer than three has fewer leaders and is still divided
            # by three, as the numpy step was, so seeded runs stay what they were.
            out[i, j] = total / 3.0


def warm_up() -> None:
    """Compile (or load from the cache) the step for the argument types ``step`` passes."""
    _move(np.zeros((2, 1)), np.zeros((2, 1)), 1.0, np.zeros((2, 2, 2, 1)), np.empty((2, 1)))
