"""The compiled kernels give what the numpy code they replaced gave (tests/fitness_oracle.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner import encoding, kernels, plan, shortest, spatial
from planner.maps import Map
from planner.objectives import INFEASIBLE_OFFSET, PathCost, path_metrics
from planner.optimizers import base, gwo_woa, init
from planner.problem import build_problem
from planner.runtime import prepare_process
from planner.settings import PlanSettings
from planner.spatial import AllObstacles, GridIndex, build_index
from tests import fitness_oracle as oracle
from tests.generated_poses import generate_pose

BOUNDS = (0.0, 1.0, 0.0, 0.7)


def of_paths(cost: PathCost, paths: np.ndarray, threads: int = 1) -> np.ndarray:
    """The kernel's cost of given polylines (n, S, 2): scored as the positions whose
    decoder is the identity, so each path reaches the kernel exactly as given."""
    n, s, _ = paths.shape
    return kernels.fitness_function(
        np.eye(2 * s), np.zeros(2 * s), cost.index.grid, cost.bounds, cost.penalty == "flat",
        cost.penalty_weight, cost.smoothness_weight, cost.safety_weight,
        cost.safety_margin, threads)(paths.reshape(n, -1))


def random_discs(rng: np.random.Generator, count: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-0.05, 1.05, (count, 2)),
                            rng.uniform(0.002, 0.04, count) * rng.choice([1, 4], count)])


def random_paths(rng: np.random.Generator, n: int, samples: int) -> np.ndarray:
    """Wiggly polylines from near (0, 0.35) to near (1, 0.35), some leaving the bounds, with
    a repeated vertex now and then (a degenerate segment)."""
    t = np.linspace(0.0, 1.0, samples)
    wiggle = rng.normal(0, 0.15, (n, 1)) * np.sin(np.pi * t * rng.integers(1, 4, (n, 1)))
    paths = np.stack([np.broadcast_to(t, (n, samples)), 0.35 + wiggle], axis=-1)
    paths += rng.normal(0, 0.002, paths.shape)
    paths[:, samples // 2] = paths[:, samples // 2 - 1]
    return paths


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.sampled_from([0, 1, 7, 47, 48, 300]),
       grid=st.booleans(), flat=st.booleans(),
       penalty_weight=st.sampled_from([0.0, 1.0, 100.0]),
       smoothness_weight=st.sampled_from([0.0, 0.01, 3.0]),
       safety_weight=st.sampled_from([0.0, 0.5]), safety_margin=st.sampled_from([0.0, 0.03]))
def test_fitness_matches_oracle(seed, count, grid, flat, penalty_weight, smoothness_weight,
                                safety_weight, safety_margin):
    rng = np.random.default_rng(seed)
    obstacles = random_discs(rng, count)
    index = (build_index(obstacles, BOUNDS, 0.005, safety_margin) if grid
             else AllObstacles(obstacles, safety_margin))
    m = Map.from_dict({"bounds": dict(zip(("x_min", "x_max", "y_min", "y_max"), BOUNDS,
                                          strict=True)),
                       "start": [0.0, 0.35], "goal": [1.0, 0.35], "obstacles": []})
    encoding = build_problem(m, PlanSettings(search="1d", nodes=3), "1d", 3).encoding
    cost = PathCost(encoding, index, BOUNDS, "flat" if flat else "graded", penalty_weight,
                    smoothness_weight, safety_weight, safety_margin)
    paths = random_paths(rng, 40, int(rng.integers(3, 90)))
    got, want = of_paths(cost, paths), oracle.path_cost(cost, paths)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
    assert ((got >= INFEASIBLE_OFFSET) == (want >= INFEASIBLE_OFFSET)).all()
    X = encoding.lower + rng.random((30, 3)) * (encoding.upper - encoding.lower)
    decoded = encoding.decode(X)
    assert cost(X) == pytest.approx(oracle.path_cost(cost, decoded), rel=1e-9, abs=1e-12)
    # Scoring positions decodes each path as decode() does, to the last bit.
    assert np.array_equal(cost(X), of_paths(cost, decoded))
    W, b = encoding.affine
    assert decoded.reshape(30, -1) == pytest.approx(X @ W + b, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_fitness_sees_both_verdicts_and_every_term(seed):
    """On these maps the population holds feasible and infeasible paths, and each term moves
    the cost, so the comparison with the oracle above compares something."""
    rng = np.random.default_rng(seed)
    obstacles = random_discs(rng, 60)
    obstacles[:, 2] *= 0.3
    ends = np.array([[0.0, 0.35], [1.0, 0.35]])
    obstacles = obstacles[np.hypot(*(obstacles[:, None, :2] - ends).T).min(axis=0) > 0.1]
    index = build_index(obstacles, BOUNDS, 0.005, 0.03)
    assert isinstance(index, GridIndex) and len(index.columns) > 1

    paths = random_paths(rng, 200, 60)
    plain = of_paths(PathCost(None, index, BOUNDS), paths)
    assert (plain < INFEASIBLE_OFFSET).any() and (plain >= INFEASIBLE_OFFSET).any()
    for change in ({"smoothness_weight": 1.0}, {"safety_weight": 1.0, "safety_margin": 0.03},
                   {"penalty": "flat"}):
        other = PathCost(None, index, BOUNDS, **change)
        got = of_paths(other, paths)
        assert not np.array_equal(got, plain)
        assert got == pytest.approx(oracle.path_cost(other, paths), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("grid", [False, True])
@pytest.mark.parametrize("terms", [{}, {"smoothness_weight": 1.0, "safety_weight": 0.5,
                                        "safety_margin": 0.03}, {"penalty": "flat"}])
def test_threaded_fitness_is_the_serial_one_to_the_bit(grid, terms):
    """A population split into runs of agents, however many, costs to the last bit what it
    costs whole, on discs and on capsules; the split needs THREADED_SEGMENTS of work, more
    than one thread and the main thread (workqueue must not be entered twice at once)."""
    rng = np.random.default_rng(5)
    discs = random_discs(rng, 16)
    discs[:, 2] *= 0.3
    obstacles = np.column_stack([discs[:, :2], discs[:, :2] + 0.02 * rng.normal(size=(16, 2)),
                                 discs[:, 2]])  # capsules: ax, ay, bx, by, r
    for rows in (discs, obstacles):
        margin = terms.get("safety_margin", 0.0)
        index = (build_index(rows, BOUNDS, 0.005, margin) if grid
                 else AllObstacles(rows, margin))
        cost = PathCost(None, index, BOUNDS, **terms)
        paths = random_paths(rng, 300, 60)
        X = paths.reshape(300, -1)
        W, b = np.eye(X.shape[1]), np.zeros(X.shape[1])
        fixed = (W, b, *kernels._scoring(index.grid, BOUNDS, cost.penalty == "flat",
                                         cost.penalty_weight, cost.smoothness_weight,
                                         cost.safety_weight, cost.safety_margin))
        whole = np.empty(300)
        kernels._fitness_of_positions(X, *fixed, whole)
        assert (whole < INFEASIBLE_OFFSET).any() and (whole >= INFEASIBLE_OFFSET).any()
        for chunks in (2, 3, 7, 301):
            split = np.full(300, np.nan)
            kernels._fitness_threaded(X, *fixed, split, chunks)
            assert np.array_equal(split, whole), chunks
        assert np.array_equal(of_paths(cost, paths, threads=2), whole)
    work = 300 * 59
    assert work >= kernels.THREADED_SEGMENTS > 100 * 59
    assert kernels._chunks(2, work) == 2
    assert kernels._chunks(1, work) == kernels._chunks(2, 100 * 59) == 1
    with ThreadPoolExecutor(1) as pool:
        assert pool.submit(kernels._chunks, 2, work).result() == 1


@pytest.mark.parametrize("seed", range(10))
def test_kernels_add_in_numpys_order(seed):
    """Not only within 1e-9: the kernels sum pairwise as numpy does, so they give the numpy
    code's numbers to the last bit, and a seed gives the path it gave before."""
    rng = np.random.default_rng(seed)
    obstacles = random_discs(rng, int(rng.choice([5, 100])))
    index = build_index(obstacles, BOUNDS, 0.005, 0.03)
    for change in ({}, {"smoothness_weight": 0.7, "safety_weight": 0.4, "safety_margin": 0.03}):
        cost = PathCost(None, index, BOUNDS, **change)
        paths = random_paths(rng, 20, int(rng.choice([9, 81, 129, 700])))
        assert np.array_equal(of_paths(cost, paths), oracle.path_cost(cost, paths))
        assert path_metrics(paths[0], obstacles, BOUNDS) == oracle.path_metrics(
            paths[0], obstacles, BOUNDS)


def test_pairwise_sum_is_numpys():
    rng = np.random.default_rng(0)
    for n in [*range(0, 300), 1000, 4097, 10_201]:
        a = rng.normal(size=n + 3) * 10 ** rng.uniform(-5, 5, n + 3)
        assert kernels._sum(a, 2, n) == a[2:2 + n].sum()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("count", [0, 5, 200])
def test_path_metrics_matches_oracle(seed, count):
    rng = np.random.default_rng(seed)
    obstacles = random_discs(rng, count) * 50
    path = random_paths(rng, 1, int(rng.integers(2, 300)))[0] * 50
    bounds = tuple(50 * b for b in BOUNDS)
    got = path_metrics(path, obstacles, bounds)
    want = oracle.path_metrics(path, obstacles, bounds)
    assert got.keys() == want.keys()
    assert got["feasible"] == want["feasible"]
    assert (got["min_clearance"] is None) == (want["min_clearance"] is None) == (count == 0)
    keys = ("length", "max_curvature", "bending_energy") + (("min_clearance",) if count else ())
    for key in keys:
        assert got[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("tol", [0.0, 1e-9, 0.05])
def test_segments_clear_is_the_distance_test(seed, tol):
    """The early-exit scan gives (distance - r >= -tol) for every disc, NaN counted as
    blocked; with no disc every segment is clear."""
    rng = np.random.default_rng(seed)
    discs = random_discs(rng, 40)
    a, b = rng.uniform(0, 1, (500, 2)), rng.uniform(0, 1, (500, 2))
    b[:50] = a[:50]  # points
    a[-3] = np.nan
    want = (kernels.segment_point_distance(a, b, discs[:, :2]) - discs[:, 2:3]
            >= -tol).all(axis=0)
    got = kernels.segments_clear(a, b, discs, tol)
    assert 50 < want.sum() < 450 and not got[-3]
    np.testing.assert_array_equal(got, want)
    assert kernels.segments_clear(a, b, np.zeros((0, 3)), tol).all()


def test_path_metrics_is_bounded_in_memory():
    """10,000 discs against a 10,201-point path (50 nodes x 200 samples): the numpy version
    held every (disc, segment) pair at once (800 MB per array here); the kernel keeps two
    per-segment arrays."""
    rng = np.random.default_rng(0)
    obstacles = random_discs(rng, 10_000)
    path = random_paths(rng, 1, 10_201)[0]
    path_metrics(path[:10], obstacles, BOUNDS)
    tracemalloc.start()
    metrics = path_metrics(path, obstacles, BOUNDS)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 1 << 20
    assert metrics["min_clearance"] < 0.0 and not metrics["feasible"]


def test_no_compilation_after_prepare_process(case1_map):
    """prepare_process compiles every signature a plan uses: plans of every kind add none."""
    prepare_process()
    # The kernels the wrappers call; the helpers they call are compiled into them.
    scoring = [kernels._fitness_of_positions, kernels._fitness_threaded, kernels._fillet_costs]
    dispatchers = [*scoring, kernels._decode, base._first_k, kernels._segment_stats,
                   kernels._path_metrics, kernels._segment_point_distance,
                   kernels._segment_capsule_distance, kernels._segments_clear,
                   kernels._segments_clear_indexed, kernels._polyline_gaps,
                   kernels._segment_capsule_distance_near,
                   kernels._arcs_clear_indexed,
                   spatial._cell_table,
                   kernels._ray_entries, kernels._bounds_reach,
                   kernels._points_clear_of,
                   kernels._pair_tangents, gwo_woa._move, init._tent,
                   shortest._end_tangents, shortest._arcs_inside_kernel, shortest._arc_steps,
                   encoding._spline_basis]
    before = {d: list(d.signatures) for d in dispatchers}
    assert all(before.values())
    crowded = dict(case1_map, obstacles=[{"x": 10 + 1.3 * k, "y": 5 + 0.9 * (k % 50),
                                          "r": 0.2} for k in range(60)])
    shapes = dict(case1_map, obstacles=[{"type": "polygon", "points": [[40, 40], [60, 40],
                                                                       [60, 60], [40, 60]]}],
                  grid={"resolution": 1.0, "origin": [0, 0], "width": 4, "height": 4,
                        "data": [0] * 5 + [100] + [0] * 10})
    for m, s in ((case1_map, {"penalty": "flat", "search": "2d"}),
                 (shapes, {}), (shapes, {"search": "1d"}),
                 (case1_map, {"smoothness_weight": 1.0, "safety_weight": 1.0,
                              "safety_margin": 2.0}),
                 (crowded, {"safety_weight": 0.5, "safety_margin": 1})):
        plan(m, {"population": 10, "iterations": 3, "seed": 1, **s})
    # 120 agents x 80 segments, on two threads: the threaded kernel's signature.
    plan(case1_map, {"population": 120, "iterations": 3, "seed": 1, "search": "1d", "nodes": 3},
         threads=2)
    plan(generate_pose("turn-at-end", 0).map, {"population": 10, "iterations": 3, "seed": 1})
    assert {d: list(d.signatures) for d in dispatchers} == before
    # The scoring terms cross as plain tuples, which numba types in C: a named tuple is
    # typed in Python on every call, 2-4 us, as long as scoring a few agents.
    assert not [t for d in scoring for sig in d.signatures for t in sig
                if isinstance(t, numba.types.BaseNamedTuple)]


def test_kernels_free_what_they_allocate():
    """numba's runtime counts its allocations (when NUMBA_NRT_STATS is set before import):
    after many calls of every kernel, every buffer they made has been freed."""
    probe = """
import numpy as np
from numba.core.runtime import rtsys
from planner import kernels
from planner.spatial import AllObstacles, build_index
kernels.warm_up(AllObstacles(np.array([[0.5, 0.5, 0.1]]), 0.01).grid)
rng = np.random.default_rng(0)
discs = np.column_stack([rng.uniform(0, 1, (80, 2)), rng.uniform(0.01, 0.03, 80)])
paths = rng.uniform(0, 1, (20, 300, 2))
W, b = rng.uniform(0, 0.01, (60, 600)), paths[0].reshape(-1).copy()
# Built first: the index's cell table is numba's too, and lives on in the index.
indexes = (AllObstacles(discs[:5], 0.01), build_index(discs, (0, 1, 0, 1), 0.01, 0.01))
before = rtsys.get_allocation_stats()
for index in indexes:
    for _ in range(50):
        X = paths.reshape(20, -1)
        kernels.fitness_function(W, b, index.grid, (0, 1, 0, 1), False, 1.0, 1.0, 1.0,
                                 0.01)(X[:, :60])
        kernels.decode(X[:, :60], W, b)
        kernels.segment_stats(paths[:, :-1], paths[:, 1:], index.grid)
        kernels.path_metrics(paths[0], discs, (0, 1, 0, 1))
        kernels.segment_point_distance(paths[0, :-1], paths[0, 1:], discs[:, :2])
after = rtsys.get_allocation_stats()
print(after.alloc - before.alloc, after.free - before.free)
"""
    env = {**os.environ, "NUMBA_NRT_STATS": "1"}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    allocated, freed = map(int, out.stdout.split())
    assert allocated >= 100 and allocated == freed


def test_a_path_with_a_nan_vertex_is_never_feasible():
    # The segment (0, 0) -> (1, 1) runs through the disc; a NaN between must not hide it.
    path = np.array([[0.0, 0.0], [np.nan, np.nan], [1.0, 1.0]])
    metrics = path_metrics(path, np.array([[0.5, 0.5, 0.2]]), (0.0, 1.0, 0.0, 1.0))
    assert metrics["feasible"] is False


def test_touching_a_rim_is_clear_and_entering_it_is_not():
    # A start placed on an inflated rim is a valid map: leaving it straight away is clear
    # (to TOUCH of the map: rounding), going in by a billionth of the map is not.
    disc = np.array([[50.0, 50.0, 10.0]])
    bounds = (0.0, 100.0, 0.0, 100.0)
    start = np.array([50.0 - 10.0 / np.sqrt(2), 50.0 - 10.0 / np.sqrt(2)])
    away = np.array([start, start - [5.0, 5.0]])
    assert path_metrics(away, disc, bounds)["feasible"]
    towards = np.array([[30.0, 50.0 - 10.0 + 1e-7], [70.0, 50.0 - 10.0 + 1e-7]])
    assert not path_metrics(towards, disc, bounds)["feasible"]
    grazing = np.array([[30.0, 40.0], [70.0, 40.0]])  # tangent: the rim, exactly
    assert path_metrics(grazing, disc, bounds)["feasible"]


def random_capsules(rng: np.random.Generator, count: int) -> np.ndarray:
    """Edges of random length and direction (a third of them discs), radii as the discs'."""
    a = rng.uniform(-0.05, 1.05, (count, 2))
    length = rng.uniform(0.0, 0.2, count) * (rng.random(count) > 1 / 3)
    angle = rng.uniform(0, 2 * np.pi, count)
    b = a + length[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return np.column_stack([a, b, rng.uniform(0.002, 0.04, count)])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.sampled_from([1, 7, 47, 48, 300]),
       grid=st.booleans(), units=st.sampled_from([None, 1, 5]),
       safety_margin=st.sampled_from([0.0, 0.03]))
def test_fitness_matches_oracle_on_capsules(seed, count, grid, units, safety_margin):
    rng = np.random.default_rng(seed)
    obstacles = random_capsules(rng, count)
    index = (build_index(obstacles, BOUNDS, 0.005, safety_margin, units) if grid
             else AllObstacles(obstacles, safety_margin, units))
    m = Map.from_dict({"bounds": dict(zip(("x_min", "x_max", "y_min", "y_max"), BOUNDS,
                                          strict=True)),
                       "start": [0.0, 0.35], "goal": [1.0, 0.35], "obstacles": []})
    encoding = build_problem(m, PlanSettings(search="1d", nodes=3), "1d", 3).encoding
    cost = PathCost(encoding, index, BOUNDS, "graded", 100.0, 0.01, 0.5, safety_margin)
    paths = random_paths(rng, 40, int(rng.integers(3, 90)))
    got, want = of_paths(cost, paths), oracle.path_cost(cost, paths)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
    assert ((got >= INFEASIBLE_OFFSET) == (want >= INFEASIBLE_OFFSET)).all()
    metrics = path_metrics(paths[0], obstacles, BOUNDS)
    expected = oracle.path_metrics(paths[0], obstacles, BOUNDS)
    assert metrics["feasible"] == expected["feasible"]
    assert metrics["min_clearance"] == pytest.approx(expected["min_clearance"], abs=1e-12)


@pytest.mark.parametrize("discs_only", [True, False])
def test_kernel_rows_of_capsules_are_the_numpy_formula(discs_only):
    rng = np.random.default_rng(3)
    capsules = rng.uniform(0, 1, (40, 5))
    if discs_only:
        capsules[:, 2:4] = capsules[:, :2]
    else:
        capsules[::3, 2:4] = capsules[::3, :2]  # a few discs among the segments
    rows = kernels.kernel_rows(capsules)
    if discs_only:
        assert np.array_equal(rows, capsules[:, [0, 1, 4]])
        return
    e = capsules[:, 2:4] - capsules[:, :2]
    len2 = e[:, 0] ** 2 + e[:, 1] ** 2
    inverse = np.divide(1.0, len2, out=np.zeros(len(len2)), where=len2 > 0.0)
    assert np.array_equal(rows, np.column_stack([capsules[:, :2], e, inverse, capsules[:, 4]]))


def test_the_box_test_never_skips_a_point_robots_edge_a_segment_grazes():
    """A point robot's polygon and grid edges are capsules of radius 1e-7 of the map. The
    bounding-box gap in front of the exact test skipped this edge, which the segment enters
    by rounding (9e-11 of its radius): the relative slack alone is below the exact test's
    absolute rounding at that radius, and the contact was lost."""
    r = 1e-7
    edge = [0.15257909091493463, 0.19148927009491026, 0.41267483843504715,
            0.4904294789323138, r]
    far = np.column_stack([np.linspace(0.9, 0.99, 60), np.full(60, 0.95),
                           np.linspace(0.9, 0.99, 60), np.full(60, 0.96), np.full(60, r)])
    capsules = np.vstack([[edge], far])
    index = build_index(capsules, (0.0, 1.0, 0.0, 1.0), 0.02, 0.0)
    assert isinstance(index, GridIndex)
    a = np.array([[0.41267488313952755, 0.49042956838347057]])
    b = np.array([[0.4300322618107159, 0.5292481186572129]])
    depth, _ = kernels.segment_stats(a, b, index.grid)
    exact = kernels.segment_capsule_distance(a, b, capsules[:1]).ravel()[0]
    assert depth[0] == max(0.0, (r - exact) / r) > 0.0
