"""Particle swarm optimisation, inertia weight 0.9 -> 0.2 (Shi and Eberhart 1998)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.base import Move, StepContext, Swarm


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
        X, rng = swarm.X, ctx.rng
        w = self.w_max - (self.w_max - self.w_min) * ctx.progress
        gbest = swarm.leaders(1)[0]
        v = (w * swarm.velocity
             + self.c1 * rng.random(X.shape) * (swarm.best_X - X)
             + self.c2 * rng.random(X.shape) * (gbest - X))
        limit = self.v_max * (ctx.upper - ctx.lower)
        v = np.clip(v, -limit, limit)
        return Move(X + v, v)
