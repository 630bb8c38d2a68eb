"""Particle swarm optimisation, inertia weight 0.9 -> 0.2 (Shi and Eberhart 1998)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.kernels import compiled
from planner.optimizers.base import Move, StepContext, Swarm, contiguous


@dataclass(frozen=True)
class PSO:
    w_max: float = 0.9
    w_min: float = 0.2
    c1: float = 2.0
    c2: float = 2.0
    v_max: float = 0.03  # fraction of each range: Vmax = 6 on [-100, 100], as in the GWO paper
    name: str = "pso"
    init: str = "uniform"

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        X = contiguous(swarm.X)
        w = self.w_max - (self.w_max - self.w_min) * ctx.progress
        # r1 and r2: one call draws the same stream as two draws of X.shape.
        uniforms = ctx.rng.random((2, *X.shape))
        limit = self.v_max * (ctx.upper - ctx.lower)
        out, v = np.empty_like(X), np.empty_like(X)
        _move(X, contiguous(swarm.velocity), contiguous(swarm.best_X), swarm.leaders(1)[0],
              w, self.c1, self.c2, uniforms, limit, out, v)
        return Move(out, v)


@compiled
def _move(X, velocity, best_X, gbest, w, c1, c2, uniforms, limit, out, v):
    """Every particle's new velocity into ``v``, clipped to +-limit, and position into ``out``."""
    n, d = X.shape
    for i in range(n):
        for j in range(d):
            x = X[i, j]
            s = (w * velocity[i, j] + c1 * uniforms[0, i, j] * (best_X[i, j] - x)
                 + c2 * uniforms[1, i, j] * (gbest[j] - x))
            # np.clip's order: the lower bound, then the upper; a bound equal to s is taken
            # (a signed zero included) and NaN stays NaN.
            if s <= -limit[j]:
                s = -limit[j]
            if s >= limit[j]:
                s = limit[j]
            v[i, j] = s
            out[i, j] = x + s


def warm_up() -> None:
    """Compile (or load from the cache) the step for the argument types ``step`` passes."""
    X = np.zeros((2, 1))
    _move(X, X, X, np.zeros(1), 0.9, 2.0, 2.0, np.zeros((2, 2, 1)), np.ones(1),
          np.empty((2, 1)), np.empty((2, 1)))
