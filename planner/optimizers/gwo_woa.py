"""The paper's improved GWO-WOA: tent-chaos start, GWO hunting hybridised with WOA's spiral."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.base import Move, StepContext, Swarm
from planner.optimizers.woa import spiral

EXPLORATIONS = ("section", "algorithm")
DRAWS = ("mixed", "agent", "dimension", "leader")
UPDATES = ("synchronous", "in-place")
MEMBERS = ("coordinate", "whole")


@dataclass(frozen=True)
class GWOWOA:
    """Section 3 with readings R2-R5 (README, "Reading the paper"); every other reading is a field.

    Per wolf, with probability 1/2 it encircles (Eqs. 4-5 towards alpha when |A| < 1,
    Eqs. 12-13 towards a random member when |A| >= 1, as Section 3.4 says); otherwise it
    hunts with the three leaders, each leader's move chosen between the GWO step (with
    probability ``P``) and the WOA spiral (Eqs. 8-10), and averaged (Eq. 11).

    The readings where the paper allows more than one (defaults first):

    - ``exploration``: "section" moves towards a random member when |A| >= 1 (Section 3.4,
      the original WOA); "algorithm" takes Algorithm 1's printed branches (lines 13-17),
      a random member when |A| < 1 and alpha when |A| >= 1.
    - ``l_min``: the spiral's l is drawn from [l_min, 1]: -1 as the original WOA, 0 as
      the text under Eq. (10) prints.
    - ``draws``: how A, C, p and l are drawn. "mixed": the encircle branch draws A, C and
      the branch choice once per agent (as WOA), the hunt draws A, C per leader and
      dimension (as GWO) and l, p once per agent and leader. "agent": one A, C, l and p
      per agent for everything. "dimension": all of them per agent and dimension, afresh
      for each leader. "leader": one A, C, l, p per agent and leader.
    - ``member``: X_rand of Eq. (12). "coordinate" takes each coordinate from its own
      random member (as this project's WOA does); "whole" takes one random individual, as
      the text ("a randomly selected individual") and the original WOA code do.
    - ``update``: "synchronous" moves every agent from this iteration's positions;
      "in-place" moves agent by agent, as the original GWO and WOA MATLAB codes do, so a
      random member may be an agent already moved this iteration (unclipped, as there).
      In-place is an ablation option only: it is the one place with a Python loop over
      agents, which the synchronous default does not have.

    The tent map's q and its re-seeding belong to the initial population: ``init`` is
    "tent" (re-seeded, reading R1), "tent-unguarded" or "uniform", and q is
    ``minimize``'s ``tent_q``.
    """

    P: float = 0.5
    b: float = 1.0
    l_min: float = -1.0
    exploration: str = "section"
    draws: str = "mixed"
    member: str = "coordinate"
    update: str = "synchronous"
    name: str = "gwo-woa"
    init: str = "tent"

    def __post_init__(self) -> None:
        for field, allowed in (("exploration", EXPLORATIONS), ("draws", DRAWS),
                               ("member", MEMBERS), ("update", UPDATES)):
            if getattr(self, field) not in allowed:
                raise ValueError(f"{field} must be one of {allowed}, "
                                 f"not {getattr(self, field)!r}")
        if not 0.0 <= self.P <= 1.0 or not -1.0 <= self.l_min < 1.0:
            raise ValueError("P must lie in [0, 1] and l_min in [-1, 1)")

    def step(self, swarm: Swarm, ctx: StepContext) -> Move:
        X, rng = swarm.X, ctx.rng
        n, d = X.shape
        a = 2.0 * (1.0 - ctx.progress)  # Eq. (6): a from 2 to 0 linearly
        leaders = swarm.leaders(3)
        shape = (n, d) if self.draws == "dimension" else (n, 1)

        A = 2.0 * a * rng.random(shape) - a  # Eq. (6)
        C = 2.0 * rng.random(shape)  # Eq. (7), read as 2 * r2 (reading R2)
        members = rng.integers(n, size=(n, d) if self.member == "coordinate" else (n, 1))
        far = np.abs(A) >= 1.0
        towards_member = far if self.exploration == "section" else ~far
        hunted = self._hunt(X, leaders, a, A, C, rng)
        explore = rng.random(shape) < 0.5  # Algorithm 1, line 12

        if self.update == "in-place":
            return Move(self._in_place(X, leaders[0], members, towards_member, A, C,
                                       explore, hunted))
        target = np.where(towards_member, X[members, np.arange(d)], leaders[0])  # X_rand
        encircled = target - A * np.abs(C * target - X)  # Eqs. (4)-(5) / (12)-(13)
        return Move(np.where(explore, encircled, hunted))

    def _hunt(self, X: np.ndarray, leaders: np.ndarray, a: float, A: np.ndarray,
              C: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Eqs. (8)-(11): each leader's GWO step or spiral, averaged over the three.

        ``A`` and ``C`` are the encircle branch's, shared with the hunt when drawn per agent.
        """
        n, d = X.shape
        per_leader = (n, 1) if self.draws in ("mixed", "leader") else (n, d)
        A_k, C_k = A, C
        if self.draws == "agent":
            l = rng.uniform(self.l_min, 1.0, size=(n, 1))
            p = rng.random((n, 1))
        total = np.zeros_like(X)
        for leader in leaders:
            if self.draws != "agent":
                ac_shape = (n, 1) if self.draws == "leader" else (n, d)
                A_k = 2.0 * a * rng.random(ac_shape) - a  # Eq. (6)
                C_k = 2.0 * rng.random(ac_shape)  # Eq. (7)
                l = rng.uniform(self.l_min, 1.0, size=per_leader)
                p = rng.random(per_leader)
            D = np.abs(C_k * leader - X)  # D_alpha, D_beta, D_delta
            total += np.where(p < self.P, leader - A_k * D, spiral(D, leader, self.b, l))
        return total / len(leaders)  # Eq. (11)

    def _in_place(self, X: np.ndarray, alpha: np.ndarray, members: np.ndarray,
                  towards_member: np.ndarray, A: np.ndarray, C: np.ndarray,
                  explore: np.ndarray, hunted: np.ndarray) -> np.ndarray:
        """Agent by agent over one copy of the population (a Python loop: ablation only)."""
        new = X.copy()
        columns = np.arange(X.shape[1])
        for i in range(len(X)):
            target = np.where(towards_member[i], new[members[i], columns], alpha)
            encircled = target - A[i] * np.abs(C[i] * target - X[i])  # Eqs. (4)-(5), (12)-(13)
            new[i] = np.where(explore[i], encircled, hunted[i])
        return new
