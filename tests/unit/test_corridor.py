"""The route search's frame (planner/corridor.py): stations, node ranges, lifted ends, the
margin route and string pulling, each against a brute-force check of its promise."""

from __future__ import annotations

import numpy as np
import pytest

from planner.corridor import (
    ARC_SAG,
    LIFT_STEPS,
    clearances,
    distinct,
    free_offsets,
    initial_stations,
    lifted,
    margin_route,
    pulled,
    turns,
)
from planner.guidance import guide
from planner.kernels import ray_entries, segment_capsule_distance, segments_clear
from planner.maps import Map
from planner.scene import build_scene
from tests.generated_maps import generate

REACH_TOL = 1e-9


def scene_of(m: dict) -> tuple[Map, object]:
    local = Map.from_dict(m).normalized()
    return local, build_scene(local)


def discs_map(rng: np.random.Generator, n: int = 25) -> dict:
    discs = [{"x": float(x), "y": float(y), "r": float(r)}
             for x, y, r in zip(rng.uniform(15, 85, n), rng.uniform(15, 85, n),
                                rng.uniform(1, 5, n), strict=True)]
    return {"bounds": {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100},
            "start": [3, 3], "goal": [97, 97], "robot_radius": 0.5,
            "obstacles": [d for d in discs if np.hypot(d["x"] - 3, d["y"] - 3) > d["r"] + 2
                          and np.hypot(d["x"] - 97, d["y"] - 97) > d["r"] + 2]}


def test_stations_run_from_start_to_end_closer_where_the_line_turns():
    straight = np.array([[0.0, 0.0], [10.0, 0.0]])
    bent = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 0.2], [10.0, 0.2]])  # two sharp turns
    s = initial_stations(straight)
    assert s[0] == 0.0 and s[-1] == pytest.approx(10.0)
    assert np.all(np.diff(s) > 0)
    b = initial_stations(bent)
    assert len(b) > len(s)
    assert len(initial_stations(straight, count=7)) == 7 + 2


def test_distinct_drops_near_duplicates_and_keeps_both_ends():
    out = distinct(np.array([0.0, 1.0, 1.0 + 1e-12, 2.0, 3.0 - 1e-13, 3.0]))
    assert out[0] == 0.0 and out[-1] == 3.0
    assert np.all(np.diff(out) > 1e-9)
    assert len(out) == 4


@pytest.mark.parametrize("seed", range(3))
def test_node_ranges_end_where_the_ray_first_meets_an_obstacle_or_a_wall(seed):
    rng = np.random.default_rng(seed)
    local, scene = scene_of(discs_map(rng))
    capsules = scene.capsules
    points = rng.uniform(0.05, 0.95, (200, 2))
    points = points[(segment_capsule_distance(points, points, capsules)
                     - capsules[:, 4:5]).min(axis=0) > 1e-3]  # those in free space
    assert len(points) > 50
    angle = rng.uniform(-np.pi, np.pi, len(points))
    normals = np.column_stack([np.cos(angle), np.sin(angle)])
    cap = 0.3
    lo, hi = free_offsets(points, normals, capsules, local.bounds, cap)
    assert np.all(lo <= 0) and np.all(hi >= 0) and np.all(hi <= cap) and np.all(-lo <= cap)
    x_min, x_max, y_min, y_max = local.bounds
    for sign, reach in ((-1.0, -lo), (1.0, hi)):
        d = sign * normals
        end = points + (reach - REACH_TOL)[:, None] * d
        # Up to the reach the move is clear and inside ...
        assert np.all(segments_clear(points, end, capsules))
        assert np.all((end[:, 0] >= x_min - 1e-12) & (end[:, 0] <= x_max + 1e-12))
        assert np.all((end[:, 1] >= y_min - 1e-12) & (end[:, 1] <= y_max + 1e-12))
        # ... and a little past it (unless the cap stopped it) it is not.
        short = reach < cap - 1e-6
        past = points[short] + (reach[short] + 1e-6)[:, None] * d[short]
        outside = ((past[:, 0] < x_min) | (past[:, 0] > x_max) | (past[:, 1] < y_min)
                   | (past[:, 1] > y_max))
        assert np.all(outside | ~segments_clear(points[short], past, capsules))


def test_an_end_point_on_a_rim_is_lifted_clear_of_the_margin_and_a_clear_one_stays():
    m = {"bounds": {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100},
         "start": [20.5, 50], "goal": [90, 50], "robot_radius": 0.5,
         "obstacles": [{"x": 10, "y": 50, "r": 10}]}  # the start on the inflated rim
    local, scene = scene_of(m)
    margin = 1e-3
    q = lifted(local, local.start, scene.capsules, margin)
    assert q is not None and q is not local.start
    gap = segment_capsule_distance(q[None], q[None], scene.capsules)[:, 0] - scene.capsules[:, 4]
    assert gap.min() >= margin
    assert np.linalg.norm(q - local.start) <= LIFT_STEPS[-1] * margin + 1e-12
    assert lifted(local, local.goal, scene.capsules, margin) is local.goal


@pytest.mark.parametrize("seed", range(4))
def test_the_margin_route_keeps_its_margin_and_the_exact_route_s_way(seed):
    rng = np.random.default_rng(seed)
    local, scene = scene_of(discs_map(rng))
    guidance = guide(local, scene, 400, warm=False)
    assert guidance.route is not None
    margin = 4e-4
    line, lifts = margin_route(local, scene, guidance.considered, margin, 400)
    assert np.allclose(line[0], local.start) and np.allclose(line[-1], local.goal)
    assert len(lifts) == 0  # both ends in the open
    gaps = (segment_capsule_distance(line[:-1], line[1:], scene.capsules)
            - scene.capsules[:, 4:5]).min(axis=1)
    # Each capsule keeps its share of the margin (less only beside a narrow gap), less
    # what the route's chords cut off the grown circles' arcs.
    kept = clearances(local, scene, guidance.considered, margin).kept
    assert np.all(gaps >= kept * (1 - ARC_SAG) - 1e-12)
    assert np.all(kept <= margin)
    length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
    assert guidance.route.length <= length <= guidance.route.length + margin * (
        turns(line).sum() + 4.0)


@pytest.mark.parametrize("index", range(3))
def test_string_pulling_keeps_the_margin_ends_and_never_lengthens(index):
    local, scene = scene_of(generate("clutter", index))
    guidance = guide(local, scene, 400, warm=False)
    line, _ = margin_route(local, scene, guidance.considered, 4e-4, 400)
    # The route cut into many short steps along its own legs: what a grid route looks like
    # to the pulling, clear by construction.
    dense = np.concatenate([np.linspace(a, b, 8, endpoint=False) for a, b in
                            zip(line[:-1], line[1:], strict=True)] + [line[-1:]])
    margin = 1e-4
    grown = scene.capsules.copy()
    grown[:, 4] += margin
    assert np.all(segments_clear(dense[:-1], dense[1:], grown))
    out = pulled(dense, scene.capsules, margin)
    assert np.array_equal(out[0], dense[0]) and np.array_equal(out[-1], dense[-1])
    assert np.all(segments_clear(out[:-1], out[1:], grown))
    assert np.linalg.norm(np.diff(out, axis=0), axis=1).sum() <= \
        np.linalg.norm(np.diff(dense, axis=0), axis=1).sum() + 1e-12
    assert len(out) < len(dense) / 4


def numpy_offsets(points, normals, capsules, bounds, cap):
    """free_offsets in numpy, as the corridor had it before its bounds pass was compiled:
    the oracle, to the bit."""
    ranges = []
    for sign in (-1.0, 1.0):
        d = sign * normals
        reach = np.full(len(points), cap)
        x_min, x_max, y_min, y_max = bounds
        for axis, (lo, hi) in enumerate(((x_min, x_max), (y_min, y_max))):
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(d[:, axis] > 0, (hi - points[:, axis]) / d[:, axis],
                             np.where(d[:, axis] < 0, (lo - points[:, axis]) / d[:, axis],
                                      np.inf))
            reach = np.minimum(reach, np.maximum(t, 0.0))
        if len(capsules):
            reach = np.minimum(reach, ray_entries(points, d, capsules, cap))
        ranges.append(reach)
    return -ranges[0], ranges[1]


@pytest.mark.parametrize("seed", range(3))
def test_node_ranges_are_the_numpy_ones_to_the_bit(seed):
    """Directions along an axis (a zero component), points on a wall and past it, and no
    capsules at all: the same bits, signed zeros included."""
    rng = np.random.default_rng(seed)
    local, scene = scene_of(discs_map(rng))
    points = rng.uniform(-0.1, 1.1, (300, 2))
    points[:40, 0] = np.asarray(local.bounds)[rng.integers(0, 2, 40)]
    angle = rng.uniform(-np.pi, np.pi, len(points))
    angle[::7] = rng.integers(-2, 3, len(angle[::7])) * np.pi / 2
    normals = np.column_stack([np.cos(angle), np.sin(angle)])
    normals[::11] = np.round(normals[::11])
    for capsules in (scene.capsules, scene.capsules[:0]):
        got = free_offsets(points, normals, capsules, local.bounds, 0.3)
        want = numpy_offsets(points, normals, capsules, local.bounds, 0.3)
        for g, w in zip(got, want, strict=True):
            assert np.array_equal(g.view(np.int64), w.view(np.int64))
