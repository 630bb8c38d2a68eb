"""Whale optimisation algorithm (Mirjalili and Lewis 2016), compiled over the population."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.kernels import compiled
from planner.optimizers.base import Move, StepContext, Swarm, contiguous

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
        X, rng = contiguous(swarm.X), ctx.rng
        n = len(X)
        a = 2.0 * (1.0 - ctx.progress)
        a2 = -1.0 - ctx.progress
        # The uniforms of A, C, l and p: one call draws the same stream as four draws of n.
        uniforms = rng.random((4, n))
        l = (a2 - 1.0) * uniforms[2] + 1.0  # l in [a2, 1], a2: -1 -> -2 linearly
        # The spiral's e^(b l) and cos(2 pi l) stay numpy's: its SIMD exp and cos may differ
        # from the libm ones a kernel calls in the last bit, and seeded runs must not move.
        grow, turn = np.exp(self.b * l), np.cos(2.0 * np.pi * l)
        if self.member == "whole":
            members = rng.integers(n, size=n)[:, None]
        else:
            members = rng.integers(n, size=X.shape)
        out = np.empty_like(X)
        _move(X, swarm.leaders(1)[0], a, uniforms, grow, turn, members, out)
        return Move(out)


@compiled
def _move(X, best, a, uniforms, grow, turn, members, out):
    """Every whale's encircling, search or spiral move into ``out``; ``members`` holds
    X_rand's whale per whale (one column) or per coordinate."""
    n, d = X.shape
    for i in range(n):
        A = 2.0 * a * uniforms[0, i] - a  # Eq. (6)
        C = 2.0 * uniforms[1, i]  # Eq. (7)
        for j in range(d):
            x = X[i, j]
            if uniforms[3, i] < 0.5:  # p
                if abs(A) >= 1.0:
                    target = X[members[i, j if members.shape[1] > 1 else 0], j]  # Eq. (12)
                else:
                    target = best[j]
                out[i, j] = target - A * abs(C * target - x)  # Eqs. (4)-(5) / (12)-(13)
            else:
                out[i, j] = abs(best[j] - x) * grow[i] * turn[i] + best[j]  # Eq. (10)


def warm_up() -> None:
    """Compile (or load from the cache) the step for the argument types ``step`` passes."""
    X = np.zeros((2, 1))
    _move(X, np.zeros(1), 1.0, np.zeros((4, 2)), np.ones(2), np.ones(2),
          np.zeros((2, 1), np.int64), np.empty((2, 1)))
