"""The fillet encoding: compiled against numpy, and drivable by construction."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from planner import kernels
from planner.fillets import MAX_TURN, FilletEncoding
from planner.geometry import menger_curvature
from planner.kernels import INFEASIBLE_OFFSET
from planner.spatial import AllObstacles
from tests import fitness_oracle as oracle


def encoding(rng: np.random.Generator, k: int = 6, reserve=(0.0, 0.0)) -> FilletEncoding:
    base = np.cumsum(rng.uniform(0.05, 0.2, (k, 2)) * [1, rng.choice([-1, 1])], axis=0)
    return FilletEncoding(np.full(2 * k, -0.05), np.full(2 * k, 0.05), base, np.eye(2 * k),
                          rng.uniform(0.01, 0.05, k), np.zeros(2), base[-1] + 0.1, 0.03,
                          reserve)


@pytest.mark.parametrize("seed", range(5))
def test_compiled_corners_match_numpy(seed):
    rng = np.random.default_rng(seed)
    enc = encoding(rng, reserve=(0.001, 0.002))
    X = rng.uniform(-0.05, 0.05, (30, len(enc.lower)))
    fast, slow = enc.corners(X), enc.corners_reference(X)
    np.testing.assert_allclose(fast.paths, slow.paths, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.excess, slow.excess, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.radius, slow.radius, rtol=1e-12)
    np.testing.assert_allclose(fast.length, slow.length, rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("moves", ["axes", "rays"])
def test_the_one_pass_cost_is_the_corners_then_the_fitness(seed, moves):
    """kernels.fillet_fitness (corners, arcs and fitness per wolf in one compiled pass)
    against the same steps taken one at a time: the knots summed variable by variable as
    the kernel sums them, kernels.fillets (itself checked against numpy above), then the
    numpy fitness the kernels replaced (tests/fitness_oracle.py), among discs the paths
    cross. Each variable moves one corner, along an axis or, as the drivable seed's
    encoding does, along a drawn direction. (Knots from X @ moves may differ in the last
    bit, and the cost of a path grazing a rim can jump on that.)"""
    rng = np.random.default_rng(seed)
    enc = encoding(rng, reserve=(0.001, 0.002))
    if moves == "rays":
        k = enc.nodes
        angle = rng.uniform(-np.pi, np.pi, 2 * k)
        rows = np.zeros((2 * k, 2 * k))
        rows[np.arange(2 * k), 2 * (np.arange(2 * k) // 2)] = np.cos(angle)
        rows[np.arange(2 * k), 2 * (np.arange(2 * k) // 2) + 1] = np.sin(angle)
        enc = dataclasses.replace(enc, moves=rows)
    X = rng.uniform(-0.05, 0.05, (40, len(enc.lower)))
    near = enc.base[rng.integers(0, enc.nodes, 8)] + rng.normal(0, 0.03, (8, 2))
    discs = np.column_stack([near, rng.uniform(0.01, 0.03, 8)])
    index = AllObstacles(discs, 0.05)
    grid = index.grid
    bounds = (-0.2, 1.5, -1.5, 1.5)
    weights = (100.0, 0.5, 0.5, 0.02)
    knots = enc.knots(X)
    knots[:, 1:-1] = enc.base
    for j in range(X.shape[1]):
        knots[:, 1:-1] += X[:, j, None, None] * enc.moves[j].reshape(-1, 2)
    paths, slow_excess, _, _, slow_length = kernels.fillets(
        knots, enc.radii, enc.min_radius, enc.reserve, enc.tau, MAX_TURN)
    terms = dict(zip(("penalty_weight", "smoothness_weight", "safety_weight", "safety_margin"),
                     weights, strict=True))
    slow = oracle.path_cost(SimpleNamespace(index=index, bounds=bounds, penalty="graded",
                                            **terms), paths)
    cost, excess, length = kernels.fillet_fitness(
        enc.base, enc.moves, enc.start, enc.goal, enc.radii, enc.min_radius, enc.reserve,
        enc.tau, MAX_TURN, grid, bounds, False, *weights)(X)
    assert (slow >= INFEASIBLE_OFFSET).any()  # some wolves cross a disc
    np.testing.assert_allclose(cost, slow, rtol=1e-9)
    np.testing.assert_allclose(excess, slow_excess, rtol=1e-12)
    np.testing.assert_allclose(length, slow_length, rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_paths_without_excess_bend_no_tighter_than_their_radii(seed):
    """Where every arc fits its legs, the samples' Menger curvature never exceeds the
    tightest arc's (the straight legs join the arcs tangentially)."""
    rng = np.random.default_rng(seed)
    enc = encoding(rng)
    X = rng.uniform(-0.05, 0.05, (200, len(enc.lower)))
    c = enc.corners(X)
    fits = np.all(c.radius >= enc.radii * (1 - 1e-12), axis=1)
    assert fits.sum() > 10
    for i in np.flatnonzero(fits):
        path = enc.path(X[i])
        assert menger_curvature(path).max() <= 1.0 / enc.radii.min() * (1 + 1e-6)


def test_shortfall_is_reported_when_arcs_overlap():
    """Two sharp corners close together cannot both keep their radius: the shortfall says
    by how much the tighter falls short."""
    base = np.array([[1.0, 0.0], [1.0, 0.05]])
    enc = FilletEncoding(np.zeros(4), np.zeros(4), base, np.eye(4), np.full(2, 0.1),
                         np.zeros(2), np.array([0.0, 0.05]), 0.1)
    c = enc.corners(np.zeros((1, 4)))
    assert c.excess[0] > 1.0
    assert np.all(c.radius[0] < 0.1)


def test_a_heading_stub_keeps_the_first_segment_on_the_heading():
    base = np.array([[0.3, 0.0], [0.3, 0.5]])
    enc = FilletEncoding(np.zeros(4), np.zeros(4), base, np.eye(4), np.full(2, 0.1),
                         np.zeros(2), np.array([0.8, 0.5]), 0.1, (0.001, 0.0))
    path = enc.path(np.zeros(4))
    first = path[1] - path[0]
    assert abs(np.arctan2(first[1], first[0])) < 1e-12
    assert first[0] >= 0.001 - 1e-12
