"""The grid index answers exactly what checking every obstacle answers."""

import numpy as np
import pytest

from planner.kernels import (
    arcs_clear,
    arcs_clear_indexed,
    polyline_gaps,
    segment_capsule_distance,
    segment_capsule_distance_near,
    segments_clear,
    segments_clear_indexed,
)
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


def _capsules(rng: np.random.Generator, m: int) -> np.ndarray:
    """``m`` capsules over the unit square, a third of them discs (a = b)."""
    a = rng.uniform(0, 1, (m, 2))
    b = a + rng.normal(0, 0.05, (m, 2)) * (rng.random((m, 1)) < 2 / 3)
    return np.column_stack([a, b, rng.uniform(0.002, 0.02, m)])


def _tangent_segments(rng: np.random.Generator, capsules: np.ndarray,
                      off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments that pass at radius + ``off`` from the centre of a random disc: touching,
    grazing and just missing its rim."""
    discs = np.flatnonzero(np.all(capsules[:, :2] == capsules[:, 2:4], axis=1))
    pick = rng.choice(discs, len(off))
    centre = capsules[pick, :2]
    angle = rng.uniform(0, 2 * np.pi, len(off))
    normal = np.column_stack([np.cos(angle), np.sin(angle)])
    foot = centre + (capsules[pick, 4] + off)[:, None] * normal
    along = np.column_stack([-normal[:, 1], normal[:, 0]]) * rng.uniform(0.001, 0.03,
                                                                         (len(off), 1))
    return foot - along, foot + along * rng.uniform(0.0, 1.0, (len(off), 1))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.0, 1e-9])
def test_indexed_segment_test_is_the_brute_force_one(seed, tol):
    """The index's segment test answers what testing every capsule answers, bit for bit,
    on segments of every length and on ones that touch or just miss a rim."""
    rng = np.random.default_rng(seed)
    capsules = _capsules(rng, int(rng.integers(60, 600)))
    index = build_index(capsules, (0.0, 1.0, 0.0, 1.0), 0.0)
    assert isinstance(index, GridIndex) and len(index.columns) > 1
    a = rng.uniform(-0.05, 1.05, (3000, 2))
    b = a + rng.normal(0, 1, (3000, 2)) * rng.choice([0.002, 0.02, 0.3, 1.0], (3000, 1))
    off = rng.choice([-1e-9, -1e-12, 0.0, 1e-12, 1e-9, 1e-6], 3000)
    ta, tb = _tangent_segments(rng, capsules, off)
    a, b = np.concatenate([a, ta, b[:5]]), np.concatenate([b, tb, b[:5]])  # and points
    a[7], b[8] = np.nan, np.inf
    brute = segments_clear(a, b, capsules, tol)
    assert brute.sum() > 100 and (~brute).sum() > 100
    touching = brute[3000:6000]
    assert touching.sum() > 30 and (~touching).sum() > 30
    assert np.array_equal(segments_clear_indexed(a, b, index, tol), brute)
    few = AllObstacles(capsules[:20])
    assert np.array_equal(segments_clear_indexed(a, b, few, tol),
                          segments_clear(a, b, capsules[:20], tol))


@pytest.mark.parametrize("seed", range(4))
def test_polyline_gaps_are_the_distances_within_reach(seed):
    """Per capsule: the least distance to the polyline exactly where it is below radius +
    reach, and no less than that elsewhere."""
    rng = np.random.default_rng(seed)
    capsules = _capsules(rng, int(rng.integers(60, 2000)))
    reach = float(rng.choice([0.0, 0.01, 0.05]))
    index = build_index(capsules, (0.0, 1.0, 0.0, 1.0), 0.0, reach)
    assert isinstance(index, GridIndex)
    steps = rng.normal(0, 1, (200, 2)) * rng.choice([0.001, 0.01, 0.2], (200, 1))
    line = np.cumsum(np.concatenate([[[0.5, 0.5]], steps]), axis=0)
    exact = segment_capsule_distance(line[:-1], line[1:], capsules).min(axis=1)
    gaps = polyline_gaps(line, index)
    within = exact < capsules[:, 4] + reach
    assert within.sum() > 10
    assert np.array_equal(gaps[within], exact[within])
    assert np.all(gaps[~within] >= exact[~within])
    one = AllObstacles(capsules, reach)
    assert np.array_equal(polyline_gaps(line, one), exact)


@pytest.mark.parametrize("seed", range(4))
def test_distances_near_segments_are_the_distances_within_reach(seed):
    """Per capsule and segment: the distance exactly where it is below radius + reach, and
    no less than that elsewhere, the capsules' own segments among them."""
    rng = np.random.default_rng(seed)
    capsules = _capsules(rng, int(rng.integers(60, 2000)))
    reach = float(rng.choice([0.0, 0.01, 0.05]))
    index = build_index(capsules, (0.0, 1.0, 0.0, 1.0), 0.0, reach)
    a = np.concatenate([rng.uniform(-0.05, 1.05, (300, 2)), capsules[:100, :2]])
    b = np.concatenate([a[:300] + rng.normal(0, 0.05, (300, 2)), capsules[:100, 2:4]])
    exact = segment_capsule_distance(a, b, capsules)
    near = segment_capsule_distance_near(a, b, index)
    within = exact < capsules[:, 4:5] + reach
    assert near.shape == exact.shape and within.sum() > 100
    assert np.array_equal(near[within], exact[within])
    assert np.all(near[~within] >= exact[~within])


@pytest.mark.parametrize("seed", range(3))
def test_each_cell_lists_the_obstacles_whose_grown_box_covers_it_in_order(seed):
    """The CSR table: a cell of size g lists, in obstacle order, exactly the obstacles whose
    bounding box grown by r + g + reach reaches it (clipped to the grid)."""
    rng = np.random.default_rng(seed)
    capsules = _capsules(rng, 300)
    reach = 0.01
    index = build_index(capsules, (0.0, 1.0, 0.0, 0.8), 0.004, reach)
    lo = np.minimum(capsules[:, :2], capsules[:, 2:4])
    hi = np.maximum(capsules[:, :2], capsules[:, 2:4])
    size = index.cell0
    for cols, rows, base in zip(index.columns, index.rows_per_level, index.bases, strict=True):
        grow = (capsules[:, 4] + size + reach)[:, None]
        first = np.clip((lo - grow) // size, 0, [cols - 1, rows - 1]).astype(int)
        last = np.clip((hi + grow) // size, 0, [cols - 1, rows - 1]).astype(int)
        for cell in rng.integers(0, cols * rows, 50):
            x, y = cell % cols, cell // cols
            want = np.flatnonzero((first[:, 0] <= x) & (x <= last[:, 0])
                                  & (first[:, 1] <= y) & (y <= last[:, 1]))
            got = index.members[index.starts[base + cell]:index.starts[base + cell + 1]]
            np.testing.assert_array_equal(got, want)
        size *= 2.0


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.0, 1e-9])
def test_indexed_arc_test_is_the_brute_force_one(seed, tol):
    """Arcs of every size and sweep, some on the rim of a disc grown by just under, at and
    just over a capsule's radius (touching it from outside): the index's answer is the
    brute force's, bit for bit."""
    rng = np.random.default_rng(seed)
    capsules = _capsules(rng, int(rng.integers(60, 600)))
    index = build_index(capsules, (0.0, 1.0, 0.0, 1.0), 0.0)
    assert isinstance(index, GridIndex)
    free = np.column_stack([rng.uniform(0, 1, (2000, 2)),
                            rng.choice([0.001, 0.01, 0.1], 2000) * rng.random(2000)])
    discs = np.flatnonzero(np.all(capsules[:, :2] == capsules[:, 2:4], axis=1))
    pick = rng.choice(discs, 2000)
    hugging = np.column_stack([capsules[pick, :2], rng.uniform(0.001, 0.02, 2000)])
    # A circle round a point outside the disc, touching its rim: radius = gap to the rim.
    angle = rng.uniform(0, 2 * np.pi, 2000)
    off = rng.choice([-1e-9, 0.0, 1e-9], 2000)
    far = capsules[pick, 4] + hugging[:, 2] + off
    hugging[:, :2] += far[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    circles = np.concatenate([free, hugging])
    arcs = np.column_stack([circles, rng.uniform(0, 2 * np.pi, len(circles)),
                            rng.uniform(0, 2 * np.pi, len(circles))])
    brute = arcs_clear(arcs, capsules, tol)
    assert brute.sum() > 100 and (~brute).sum() > 100
    assert np.array_equal(arcs_clear_indexed(arcs, index, tol), brute)
    few = AllObstacles(capsules[:20])
    assert np.array_equal(arcs_clear_indexed(arcs, few, tol), arcs_clear(arcs, capsules[:20], tol))
