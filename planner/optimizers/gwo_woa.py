"""The paper's improved GWO-WOA: tent-chaos start, GWO hunting hybridised with WOA's spiral."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.base import Move, StepContext, Swarm
from planner.optimizers.gwo import encircle
from planner.optimizers.woa import random_members, spiral


@dataclass(frozen=True)
class GWOWOA:
    """Section 3 with the readings of NOTES.md (items 2-5).

    Per wolf, with probability 1/2 it encircles (Eqs. 4-5 towards alpha when |A| < 1,
    Eqs. 12-13 towards a random member when |A| >= 1, as Section 3.4 says); otherwise it
    hunts with the three leaders, each leader's move chosen between the GWO step (with
    probability ``P``) and the WOA spiral (Eqs. 8-10), and averaged (Eq. 11).
    """

    P: float = 0.5
    b: float = 1.0
    l_min: float = -1.0
    name: str = "gwo-woa"
    init: str = "tent"

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        X, rng = swarm.X, ctx.rng
        n, d = X.shape
        a = 2.0 * (1.0 - ctx.progress)
        leaders = swarm.leaders(3)

        A = (2.0 * a * rng.random(n) - a)[:, None]
        C = (2.0 * rng.random(n))[:, None]
        target = np.where(np.abs(A) >= 1.0, random_members(X, rng), leaders[0])
        encircled = target - A * np.abs(C * target - X)  # Eqs. (4)-(5) / (12)-(13)

        hunted = np.zeros_like(X)
        for leader in leaders:
            A_k, D_k = encircle(leader, X, a, rng)
            l = rng.uniform(self.l_min, 1.0, size=(n, 1))
            gwo_move = leader - A_k * D_k
            spiral_move = spiral(D_k, leader, self.b, l)
            hunted += np.where(rng.random((n, 1)) < self.P, gwo_move, spiral_move)  # Eqs. (8)-(10)
        hunted /= len(leaders)  # Eq. (11)

        explore = rng.random((n, 1)) < 0.5
        return Move(np.where(explore, encircled, hunted))
