"""The compiled GWO-WOA step against the paper's equations written out in numpy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.optimizers import GWOWOA
from planner.optimizers.base import StepContext, Swarm
from planner.optimizers.gwo_woa import _SLOTS, DRAWS, EXPLORATIONS, MEMBERS, UPDATES


def numpy_step(alg: GWOWOA, X: np.ndarray, leaders: np.ndarray, a: float,
               uniforms: np.ndarray) -> np.ndarray:
    """Eqs. (4)-(13) over the whole population, from the same random numbers."""
    n, d = X.shape
    per_dim = np.arange(d)[None, :]
    agent = np.zeros((1, d), dtype=int)
    enc = per_dim if alg.draws == "dimension" else agent
    hunt_ac = per_dim if alg.draws in ("mixed", "dimension") else agent
    hunt_lp = per_dim if alg.draws == "dimension" else agent
    rows = np.arange(n)[:, None]

    def draw(slot: int, cols: np.ndarray) -> np.ndarray:
        return uniforms[slot][rows, cols]

    A, C = 2 * a * draw(0, enc) - a, 2 * draw(1, enc)  # Eqs. (6)-(7)
    explore = draw(2, enc) < 0.5
    total = np.zeros_like(X)
    for m in range(len(leaders)):
        slot = 4 if alg.draws == "agent" else 4 + 4 * m
        A_k, C_k = (A, C) if alg.draws == "agent" else (2 * a * draw(slot, hunt_ac) - a,
                                                        2 * draw(slot + 1, hunt_ac))
        l = alg.l_min + (1 - alg.l_min) * draw(slot + 2, hunt_lp)
        D = np.abs(C_k * leaders[m] - X)
        spiral = D * np.exp(alg.b * l) * np.cos(2 * np.pi * l) + leaders[m]  # Eq. (10)
        total += np.where(draw(slot + 3, hunt_lp) < alg.P, leaders[m] - A_k * D, spiral)
    hunted = total / len(leaders)  # Eq. (11)
    members = np.minimum((uniforms[3] * n).astype(int), n - 1)  # a uniform member index
    k = np.broadcast_to(members[:, :1] if alg.member == "whole" else members, (n, d))
    towards_member = (np.abs(A) >= 1) == (alg.exploration == "section")
    out = np.empty_like(X)
    for i in range(n):  # in-place: a member already moved this step is read moved
        source = out if alg.update == "in-place" else X
        member = np.where(k[i] < i, source[k[i], np.arange(d)], X[k[i], np.arange(d)])
        target = np.where(np.broadcast_to(towards_member[i], d), member, leaders[0])
        encircled = target - A[i] * np.abs(C[i] * target - X[i])  # Eqs. (4)-(5), (12)-(13)
        out[i] = np.where(np.broadcast_to(explore[i], d), encircled, hunted[i])
    return out


READINGS = [dict(exploration=e, draws=dr, member=m, update=u)
            for e, dr, m, u in itertools.product(EXPLORATIONS, DRAWS, MEMBERS, UPDATES)]


@pytest.mark.parametrize("options", READINGS, ids=lambda o: "-".join(o.values()))
@pytest.mark.parametrize(("t", "n"), [(0, 23), (500, 23), (999, 23), (0, 2), (500, 2)])
def test_compiled_step_is_the_equations(options, t, n):
    # n = 2: fewer wolves than leaders, so the hunt averages over the two there are.
    alg = GWOWOA(P=0.4, l_min=-1.0 if options["draws"] != "leader" else 0.0, **options)
    rng = np.random.default_rng(t)
    d, iterations = 5, 1000
    X = rng.uniform(-10, 10, (n, d))
    f = np.sum(X**2, axis=1)
    swarm = Swarm(X, f, X.copy(), f.copy(), np.zeros_like(X))
    got = alg.step(swarm, StepContext(np.random.default_rng(7), t, iterations,
                                      np.full(d, -10.0), np.full(d, 10.0))).X
    replay = np.random.default_rng(7)
    uniforms = replay.random((_SLOTS, n, d))
    want = numpy_step(alg, X, swarm.leaders(3), 2 * (1 - t / iterations), uniforms)
    assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
