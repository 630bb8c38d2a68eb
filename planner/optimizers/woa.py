"""Whale optimisation algorithm (Mirjalili and Lewis 2016), vectorised over the population."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.base import Move, StepContext, Swarm


def spiral(distance: np.ndarray, target: np.ndarray, b: float, l: np.ndarray) -> np.ndarray:
    """The logarithmic spiral towards ``target``: D * e^(b l) * cos(2 pi l) + target."""
    return distance * np.exp(b * l) * np.cos(2.0 * np.pi * l) + target


MEMBERS = ("whole", "coordinate")


@dataclass(frozen=True)
class WOA:
    """As published: A, C, l and p are drawn once per whale; positions update synchronously.

    ``member``: X_rand of Eq. (12). "whole" takes one random whale, as the WOA paper's text
    has it; "coordinate" takes each coordinate from its own random whale, as its MATLAB
    code does (it draws the member inside its loop over coordinates).
    """

    b: float = 1.0
    member: str = "whole"
    name: str = "woa"
    init: str = "uniform"

    def __post_init__(self) -> None:
        if self.member not in MEMBERS:
            raise ValueError(f"member must be one of {MEMBERS}, not {self.member!r}")

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        X, rng = swarm.X, ctx.rng
        n = len(X)
        a = 2.0 * (1.0 - ctx.progress)
        a2 = -1.0 - ctx.progress
        A = (2.0 * a * rng.random(n) - a)[:, None]
        C = (2.0 * rng.random(n))[:, None]
        l = ((a2 - 1.0) * rng.random(n) + 1.0)[:, None]
        p = rng.random(n)[:, None]
        best = swarm.leaders(1)[0]
        if self.member == "whole":
            rand = X[rng.integers(n, size=n)]
        else:
            rand = X[rng.integers(n, size=X.shape), np.arange(X.shape[1])]
        target = np.where(np.abs(A) >= 1.0, rand, best)
        encircled = target - A * np.abs(C * target - X)
        spiralled = spiral(np.abs(best - X), best, self.b, l)
        return Move(np.where(p < 0.5, encircled, spiralled))
