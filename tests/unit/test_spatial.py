"""The grid index answers exactly what checking every obstacle answers."""

import numpy as np
import pytest

from planner.spatial import AllObstacles, GridIndex, build_index
from tests import fitness_oracle as oracle


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("reach", [0.0, 0.02])
def test_grid_matches_brute_force(seed, reach):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(60, 3000))
    obstacles = np.column_stack([rng.uniform(0, 1, (m, 2)),
                                 rng.uniform(0.001, 0.03, m) * rng.choice([1, 5], m)])
    bounds = (0.0, 1.0, 0.0, 0.7)
    index = build_index(obstacles, bounds, typical_half=0.004, reach=reach)
    assert isinstance(index, GridIndex) and len(index.columns) > 1
    # Segments of every length, some leaving the bounds.
    a = rng.uniform(-0.1, 1.1, (40, 30, 2))
    b = a + rng.normal(0, 1, (40, 30, 2)) * rng.choice([0.002, 0.02, 0.3], (40, 30, 1))
    grid = index.stats(a, b)
    brute = oracle.all_stats(obstacles, reach, a, b)
    assert grid.depth.shape == grid.rim.shape == (40, 30)
    assert grid.depth == pytest.approx(brute.depth, rel=1e-9, abs=1e-12)
    assert (grid.depth > 0).sum() > 50  # the check would mean nothing without collisions
    assert grid.rim == pytest.approx(brute.rim, rel=1e-9, abs=1e-12)
    assert AllObstacles(obstacles, reach).stats(a, b).depth == pytest.approx(
        brute.depth, rel=1e-9, abs=1e-12)
    numpy_grid = oracle.grid_stats(index, a, b)
    assert grid.depth == pytest.approx(numpy_grid.depth, rel=1e-9, abs=1e-12)


def test_no_obstacles():
    a = np.zeros((3, 2))
    for reach in (0.0, 0.5):
        for index in (AllObstacles(np.empty((0, 3)), reach),
                      build_index(np.empty((0, 3)), (0, 1, 0, 1), 0.01, reach)):
            s = index.stats(a, a + 1)
            assert (s.depth == 0).all() and (s.rim == reach).all()
