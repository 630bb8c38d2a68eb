"""The paper's improved GWO-WOA: tent-chaos start, GWO hunting hybridised with WOA's spiral."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner.kernels import compiled
from planner.optimizers.base import Move, StepContext, Swarm, contiguous

EXPLORATIONS = ("section", "algorithm")
DRAWS = ("mixed", "agent", "dimension", "leader")
UPDATES = ("synchronous", "in-place")
MEMBERS = ("whole", "coordinate")


@dataclass(frozen=True)
class GWOWOA:
    """Section 3 with readings R2-R5 (docs/design.md, "Reading the paper"); every other reading
    is a field.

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
    - ``member``: X_rand of Eq. (12). "whole" takes one random individual, as the text
      says ("a randomly selected individual"); "coordinate" takes each coordinate from its
      own random member, as the original WOA MATLAB code does (it draws the member inside
      its loop over coordinates).
    - ``update``: "synchronous" moves every agent from this iteration's positions;
      "in-place" moves agent by agent, as the original GWO and WOA MATLAB codes do, so a
      random member may be an agent already moved this iteration (unclipped, as there).

    The tent map's q and its re-seeding belong to the initial population: ``init`` is
    "tent" (re-seeded, reading R1), "tent-unguarded" or "uniform", and q is
    ``minimize``'s ``tent_q``.
    """

    P: float = 0.5
    b: float = 1.0
    l_min: float = -1.0
    exploration: str = "section"
    draws: str = "mixed"
    member: str = "whole"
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
        X = swarm.X
        n, d = X.shape
        # Every random number of the step in one draw (slots below); a reading that draws
        # per agent reads coordinate 0 of its slot.
        uniforms = ctx.rng.random((_SLOTS, n, d))
        out = np.empty((n, d))
        a = 2.0 * (1.0 - ctx.progress)  # Eq. (6)
        _move(contiguous(X), swarm.leaders(3), a, uniforms, *self._readings, out)
        return Move(out)

    @cached_property
    def _readings(self) -> tuple:
        """The kernel's arguments for this instance's readings, converted once."""
        return (float(self.P), float(self.b), float(self.l_min), self.exploration == "section",
                self.member == "whole", self.update == "in-place", DRAWS.index(self.draws))


# Slots of the step's uniform draw: the encircle branch's A, C, branch choice and random
# member, then A, C, l and p for each of the three leaders.
_ENCIRCLE_A, _ENCIRCLE_C, _EXPLORE, _MEMBER, _HUNT = range(5)
_SLOTS = _HUNT + 3 * 4
_MIXED, _AGENT, _DIMENSION, _LEADER = range(len(DRAWS))


@compiled
def _move(X, leaders, a, uniforms, P, b, l_min, section, whole, in_place, draws, out):
    """One GWO-WOA step of every wolf into ``out`` (see GWOWOA for the readings)."""
    n, d = X.shape
    hunters = leaders.shape[0]  # three, or fewer in a swarm smaller than that
    # The spiral's factors e^(b l) and cos(2 pi l) per leader, for the readings that draw
    # l per agent: computed once per wolf instead of once per coordinate.
    grow, turn = np.empty(hunters), np.empty(hunters)
    for i in range(n):
        if draws != _DIMENSION:
            for m in range(hunters):
                slot = _HUNT if draws == _AGENT else _HUNT + 4 * m
                l = l_min + (1.0 - l_min) * uniforms[slot + 2, i, 0]
                grow[m], turn[m] = math.exp(b * l), math.cos(2.0 * math.pi * l)
        for j in range(d):
            # Per agent or per coordinate, as the reading draws them.
            e = j if draws == _DIMENSION else 0
            h = j if draws in (_MIXED, _DIMENSION) else 0
            q = j if draws == _DIMENSION else 0
            x = X[i, j]
            if uniforms[_EXPLORE, i, e] < 0.5:  # Algorithm 1, line 12: encircle
                A = 2.0 * a * uniforms[_ENCIRCLE_A, i, e] - a  # Eq. (6)
                C = 2.0 * uniforms[_ENCIRCLE_C, i, e]  # Eq. (7), read as 2 * r2 (R2)
                if (abs(A) >= 1.0) == section:
                    # X_rand of Eq. (12): a random member, its coordinate j or all of it.
                    k = min(int(uniforms[_MEMBER, i, 0 if whole else j] * n), n - 1)
                    target = out[k, j] if in_place and k < i else X[k, j]
                else:
                    target = leaders[0, j]
                out[i, j] = target - A * abs(C * target - x)  # Eqs. (4)-(5) / (12)-(13)
                continue
            total = 0.0
            for m in range(hunters):  # Eqs. (8)-(11): each leader's GWO step or spiral
                slot = _HUNT + 4 * m
                if draws == _AGENT:  # one A, C, l, p per wolf for everything
                    A = 2.0 * a * uniforms[_ENCIRCLE_A, i, 0] - a
                    C = 2.0 * uniforms[_ENCIRCLE_C, i, 0]
                    slot, q = _HUNT, 0
                else:
                    A = 2.0 * a * uniforms[slot, i, h] - a  # Eq. (6)
                    C = 2.0 * uniforms[slot + 1, i, h]  # Eq. (7)
                leader = leaders[m, j]
                D = abs(C * leader - x)  # D_alpha, D_beta, D_delta
                if uniforms[slot + 3, i, q] < P:
                    total += leader - A * D
                elif draws == _DIMENSION:
                    l = l_min + (1.0 - l_min) * uniforms[slot + 2, i, q]
                    total += D * math.exp(b * l) * math.cos(2.0 * math.pi * l) + leader
                else:
                    total += D * grow[m] * turn[m] + leader
            out[i, j] = total / hunters  # Eq. (11)


def warm_up() -> None:
    """Compile (or load from the cache) the step for the argument types ``step`` passes."""
    swarm_X = np.zeros((2, 1))
    _move(swarm_X, np.zeros((3, 1)), 1.0, np.zeros((_SLOTS, 2, 1)), 0.5, 1.0, -1.0, True,
          False, False, 0, np.empty((2, 1)))
