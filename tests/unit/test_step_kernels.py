"""The compiled GWO, WOA and PSO steps against the numpy steps they replaced, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from planner.optimizers import GWO, PSO, WOA
from planner.optimizers.base import Move, StepContext, Swarm


def numpy_gwo_step(alg: GWO, swarm: Swarm, ctx: StepContext) -> Move:
    a = 2.0 * (1.0 - ctx.progress)  # a: 2 -> 0 linearly
    X = swarm.X
    moves = []
    for leader in swarm.leaders(3):
        A = 2.0 * a * ctx.rng.random(X.shape) - a  # Eq. (6)
        C = 2.0 * ctx.rng.random(X.shape)  # Eq. (7), read as 2 * r2 (reading R2)
        D = np.abs(C * leader - X)  # Eq. (4)
        moves.append(leader - A * D)  # Eq. (5)
    return Move(sum(moves) / 3.0)  # Eq. (11)


def spiral(distance: np.ndarray, target: np.ndarray, b: float, l: np.ndarray) -> np.ndarray:
    """The logarithmic spiral towards ``target``: D * e^(b l) * cos(2 pi l) + target."""
    return distance * np.exp(b * l) * np.cos(2.0 * np.pi * l) + target


def numpy_woa_step(alg: WOA, swarm: Swarm, ctx: StepContext) -> Move:
    X, rng = swarm.X, ctx.rng
    n = len(X)
    a = 2.0 * (1.0 - ctx.progress)
    a2 = -1.0 - ctx.progress
    A = (2.0 * a * rng.random(n) - a)[:, None]
    C = (2.0 * rng.random(n))[:, None]
    l = ((a2 - 1.0) * rng.random(n) + 1.0)[:, None]
    p = rng.random(n)[:, None]
    best = swarm.leaders(1)[0]
    if alg.member == "whole":
        rand = X[rng.integers(n, size=n)]
    else:
        rand = X[rng.integers(n, size=X.shape), np.arange(X.shape[1])]
    target = np.where(np.abs(A) >= 1.0, rand, best)
    encircled = target - A * np.abs(C * target - X)
    spiralled = spiral(np.abs(best - X), best, alg.b, l)
    return Move(np.where(p < 0.5, encircled, spiralled))


def numpy_pso_step(alg: PSO, swarm: Swarm, ctx: StepContext) -> Move:
    X, rng = swarm.X, ctx.rng
    w = alg.w_max - (alg.w_max - alg.w_min) * ctx.progress
    gbest = swarm.leaders(1)[0]
    v = (w * swarm.velocity
         + alg.c1 * rng.random(X.shape) * (swarm.best_X - X)
         + alg.c2 * rng.random(X.shape) * (gbest - X))
    limit = alg.v_max * (ctx.upper - ctx.lower)
    v = np.clip(v, -limit, limit)
    return Move(X + v, v)


CASES = [(GWO(), numpy_gwo_step), (WOA(), numpy_woa_step),
         (WOA(member="coordinate"), numpy_woa_step), (PSO(), numpy_pso_step)]
IDS = ["gwo", "woa-whole", "woa-coordinate", "pso"]
SHAPES = [(1, 1), (2, 1), (3, 1), (1, 4), (2, 3), (3, 11), (7, 1), (30, 11), (300, 3)]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the last bit, the sign of a zero included (np.array_equal is not)."""
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def scene(n: int, d: int, seed: int, order: str = "C") -> Swarm:
    """A swarm with personal bests apart from the positions, ties in the fitness, a velocity
    that PSO's limit clips on both sides and zeros of both signs."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-5.0, 5.0, (n, d))
    X[rng.random((n, d)) < 0.2] = 0.0
    X[rng.random((n, d)) < 0.1] = -0.0
    best_X = np.where(rng.random((n, d)) < 0.5, X, rng.uniform(-5.0, 5.0, (n, d)))
    best_f = rng.integers(0, max(n // 2, 1), n).astype(float)
    velocity = rng.uniform(-1.0, 1.0, (n, d))
    return Swarm(np.asarray(X, order=order), best_f.copy(), best_X, best_f,
                 np.asarray(velocity, order=order))


def context(seed: int, d: int) -> StepContext:
    """Iteration 0, 37 or 99 of 100 (|A| >= 1 is possible early only), a generator of its own."""
    return StepContext(np.random.default_rng(seed + 100), [0, 37, 99][seed % 3], 100,
                       np.full(d, -5.0), np.full(d, 5.0))


@pytest.mark.parametrize(("alg", "reference"), CASES, ids=IDS)
@pytest.mark.parametrize(("n", "d"), SHAPES, ids=[f"{n}x{d}" for n, d in SHAPES])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_step_is_the_numpy_step(alg, reference, n, d, seed):
    swarm, ctx, replay = scene(n, d, seed), context(seed, d), context(seed, d)
    got, want = alg.step(swarm, ctx), reference(alg, swarm, replay)
    assert same_bits(got.X, want.X)
    assert (got.velocity is None) == (want.velocity is None)
    if want.velocity is not None:
        assert same_bits(got.velocity, want.velocity)
    # The same stream, consumed as far: the next step's draws are the same too.
    assert ctx.rng.bit_generator.state == replay.rng.bit_generator.state


@pytest.mark.parametrize(("alg", "reference"), CASES, ids=IDS)
def test_a_swarm_not_in_c_order_steps_the_same(alg, reference):
    swarm = scene(6, 4, 0, order="F")
    assert same_bits(alg.step(swarm, context(0, 4)).X, reference(alg, swarm, context(0, 4)).X)


@pytest.mark.parametrize(("n", "d"), [(1, 2), (3, 4), (30, 11)])
def test_a_zero_velocity_limit_pins_to_the_zero_np_clip_gives(n, d):
    """The sign of a clipped zero velocity is np.clip's elementwise rule's. (With d = 1
    numpy broadcasts the bounds as scalars and takes another loop, which keeps the sign of
    the velocity instead; only a zero limit tells them apart.)"""
    swarm = scene(n, d, 0)
    got = PSO(v_max=0.0).step(swarm, context(0, d))
    want = numpy_pso_step(PSO(v_max=0.0), swarm, context(0, d))
    assert same_bits(got.velocity, want.velocity) and same_bits(got.X, want.X)
