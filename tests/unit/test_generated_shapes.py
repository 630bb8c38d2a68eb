"""The polygon and grid map classes are seeded and valid, the shapely yardstick agrees with
hand-made cases, and the planner's plans on them are clear, near the shortest, and its
exact yardstick agrees with this independent one."""

import base64
import json

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from planner import plan
from tests.generated_maps import CLASSES, generate
from tests.generated_shapes import SHAPES, grid, moved, rect
from tests.shape_yardstick import (
    QUAD_SEGS,
    TOL,
    collides,
    estimate,
    grid_cells,
    region,
    scene,
)

SQUARE = rect(-5, -5, 5, 5)


def square_map(robot: float = 1.0, **extra) -> dict:
    return {"bounds": {"x_min": -30, "x_max": 30, "y_min": -30, "y_max": 30},
            "start": [-20.0, 0.0], "goal": [20.0, 0.0], "robot_radius": robot,
            "obstacles": [SQUARE], **extra}


def test_shape_classes_are_registered_apart_from_the_disc_classes():
    assert len(SHAPES) >= 8 and not set(SHAPES) & set(CLASSES)


@pytest.mark.parametrize("name", list(SHAPES))
def test_maps_are_seeded_and_valid(name):
    assert json.dumps(generate(name, 0)) == json.dumps(generate(name, 0))
    assert json.dumps(generate(name, 0)) != json.dumps(generate(name, 1))
    for index in range(20):
        m = generate(name, index)
        r = m["robot_radius"]
        assert r > 0
        for o in m["obstacles"]:
            if o.get("type") == "polygon":
                p = Polygon(o["points"])
                assert len(o["points"]) >= 3 and p.is_valid and p.area > 0, (name, index)
        if "grid" in m:
            g = m["grid"]
            data = g["data"]
            values = (np.frombuffer(base64.b64decode(data), np.int8) if isinstance(data, str)
                      else np.asarray(data))
            assert len(values) == g["width"] * g["height"]
            assert values.min() >= -1 and values.max() <= 100
        s = scene(m)
        x0, x1, y0, y1 = s.box
        for p in (s.start, s.goal):
            assert x0 <= p[0] <= x1 and y0 <= p[1] <= y1, (name, index)
            # Independently of clearance(): the exact distance to each obstacle piece.
            point = Point(p)
            far = [point.distance(piece) for piece in s.pieces]
            far += list(np.hypot(*(s.discs[:, :2] - p).T) - s.discs[:, 2])
            assert min(far, default=np.inf) >= r * (1 + 1e-3) - 1e-9 * s.scale, (name, index)


def test_the_grid_follows_ros_conventions():
    """Row 0 is the bottom row, -1 is unknown and goes by "unknown", the threshold counts."""
    cells = np.zeros((4, 5), np.int8)
    cells[0, 1], cells[3, 4], cells[2, 2], cells[1, 3] = 100, 65, -1, 64
    for as_list in (False, True):
        g = grid(cells, 0.5, (10.0, 20.0), as_list=as_list)
        occupied = grid_cells(g)
        assert occupied[0, 1] and occupied[3, 4] and occupied[2, 2] and not occupied[1, 3]
        assert not grid_cells({**g, "unknown": "free"})[2, 2]
        m = {"start": [10.1, 21.9], "goal": [12.4, 20.1], "robot_radius": 0.05,
             "obstacles": [], "grid": g}
        assert scene(m).box == (-1.25, 1.25, -1.0, 1.0)  # the grid's extent, centred
        # Cell (0, 1) covers x 10.5..11, y 20..20.5: a path across it collides.
        assert collides(m, [[10.2, 20.2], [11.3, 20.2]])
        assert not collides(m, [[10.2, 20.7], [11.3, 20.7]])


def test_a_path_through_a_polygon_collides_and_one_round_it_does_not():
    m = square_map()
    assert collides(m, [[-20, 0], [20, 0]])
    assert not collides(m, [[-20, 0], [-20, 10], [20, 10], [20, 0]])
    assert collides(m, [[-20, 0], [-20, 5.9], [20, 5.9], [20, 0]])  # 0.9 from the top edge
    assert not collides(m, [[-20, 0], [-20, 6], [20, 6], [20, 0]])  # exactly 1
    assert collides(m, [[-20, 0], [-31, 0], [20, 0]])  # out of the bounds


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_touching_a_rounded_corner_within_the_tolerance(offset):
    """A segment tangent to the corner (5, 5)'s arc, then moved in by half and by twice the
    checker's tolerance, also a million metres off the origin."""
    m = moved(square_map(), (offset, offset))
    size = 60.0
    u = np.array([1.0, 1.0]) / np.sqrt(2)
    along = np.array([1.0, -1.0]) / np.sqrt(2)

    def tangent(depth: float) -> list:
        foot = np.array([5.0, 5.0]) + (1.0 - depth) * u + offset
        return [foot - 3 * along, foot + 3 * along]

    assert not collides(m, tangent(0.0))
    assert not collides(m, tangent(0.5 * TOL * size))
    assert collides(m, tangent(2 * TOL * size))


def test_discs_and_cells_are_checked_exactly_too():
    disc = {**square_map(), "obstacles": [{"x": 0.0, "y": 0.0, "r": 5.0}]}
    assert not collides(disc, [[-20, 6.0], [20, 6.0]])
    assert collides(disc, [[-20, 6.0 - 2 * TOL * 60], [20, 6.0 - 2 * TOL * 60]])
    cells = np.zeros((60, 60), np.int8)
    cells[25:35, 25:35] = 100  # the square -5..5 as cells of 1 m from the origin -30, -30
    gridded = {**square_map(), "obstacles": [], "grid": grid(cells, 1.0, (-30.0, -30.0))}
    assert not collides(gridded, [[-20, 6.0], [20, 6.0]])
    assert collides(gridded, [[-20, 6.0 - 2 * TOL * 60], [20, 6.0 - 2 * TOL * 60]])
    corner = np.array([5.0, 5.0]) + np.array([1.0, 1.0]) / np.sqrt(2)
    assert not collides(gridded, [corner + [-3, 3], corner + [3, -3]])


def test_a_point_robot_keeps_a_sliver_from_cells_but_none_from_discs():
    """docs/maps.md: at robot_radius 0 a path keeps 1e-7 of the map's size from polygons and
    cells, so two cells touching at a corner shut the way between them."""
    cells = np.zeros((10, 10), np.int8)
    cells[4, 4] = cells[5, 5] = 100  # touching at (5, 5)
    m = {"start": [1.0, 9.0], "goal": [9.0, 1.0], "robot_radius": 0.0, "obstacles": [],
         "grid": grid(cells, 1.0, (0.0, 0.0))}
    assert collides(m, [[1, 9], [9, 1]])  # through the shared corner
    assert not collides(m, [[0.5, 6 + 1e-5], [9.5, 6 + 1e-5]])  # over the top, 10 x 1e-7 off
    assert collides(m, [[0.5, 6 + 5e-7], [9.5, 6 + 5e-7]])
    assert estimate(m).lower > np.hypot(8, 8) + 0.05  # round the pair, not between
    disc = {**square_map(0.0), "obstacles": [{"x": 0.0, "y": 0.0, "r": 5.0}]}
    assert not collides(disc, [[-20, 5.0], [20, 5.0]])


def around_the_square(robot: float, half: float = 5.0, start=(-20.0, 0.0)) -> float:
    """By hand: start -> tangent to the corner arc (-half, half) -> the arc -> along the
    top edge -> the mirrored arc and tangent -> goal at (20, 0)."""
    centre = np.array([-half, half])
    d = np.linalg.norm(centre - start)
    leg = np.sqrt(d * d - robot * robot)
    arc = np.arctan2(centre[1] - start[1], centre[0] - start[0]) + np.arcsin(robot / d)
    return 2 * (leg + robot * arc) + 2 * half


def around_the_disc(radius: float, d: float = 20.0) -> float:
    """Start and goal d from a disc's centre on opposite sides: two tangents and an arc."""
    leg = np.sqrt(d * d - radius * radius)
    return 2 * leg + radius * (np.pi - 2 * np.arccos(radius / d))


DEPTH = 1 - np.cos(0.75 * np.pi / 2 / QUAD_SEGS)  # of a chord, over R, at most


def within_bracket(e, exact: float, robot: float) -> bool:
    """lower <= exact <= upper, and the bracket no wider than the chords' depth on both
    sides per radian the route turns."""
    steps = np.diff(e.path, axis=0)
    heading = np.unwrap(np.arctan2(steps[:, 1], steps[:, 0]))
    turn = np.abs(np.diff(heading)).sum()
    return e.lower <= exact <= e.upper and e.upper - e.lower <= 2 * DEPTH * robot * turn


@pytest.mark.parametrize("robot", [0.5, 1.0, 3.0])
def test_the_estimate_brackets_hand_computed_lengths(robot):
    exact = around_the_square(robot)
    e = estimate(square_map(robot))
    assert e.status == "path" and within_bracket(e, exact, robot)
    cells = np.zeros((60, 60), np.int8)
    cells[25:35, 25:35] = 100
    e = estimate({**square_map(robot), "obstacles": [], "grid": grid(cells, 1.0, (-30, -30))})
    assert within_bracket(e, exact, robot)
    disc = {**square_map(robot), "obstacles": [{"x": 0.0, "y": 0.0, "r": 5.0}]}
    assert within_bracket(estimate(disc), around_the_disc(5.0 + robot), 5.0 + robot)


def test_the_estimate_sees_no_path_through_a_sealed_wall():
    wall = {**square_map(), "obstacles": [rect(-1, -31, 1, 31)]}
    assert estimate(wall).status == "no_path"
    # A door 1e-3 of the robot's diameter too narrow stays shut; one as much too wide opens.
    for spare, status in ((-1e-3, "no_path"), (1e-3, "path")):
        gap = 2.0 * (1 + spare)
        door = {**square_map(),
                "obstacles": [rect(-1, -31, 1, -gap / 2), rect(-1, gap / 2, 1, 31)]}
        assert estimate(door).status == status


def _outline_distances(m: dict, upper: bool) -> tuple[float, float]:
    """A disc-free map's lower or upper region outline against the exact obstacles: the
    largest vertex distance and the smallest edge distance, minus R."""
    s = scene(m)
    area = region(s, QUAD_SEGS, upper)
    rings = [r for p in getattr(area, "geoms", [area])
             for r in (p.exterior, *p.interiors)]
    pts = np.concatenate([np.asarray(r.coords) for r in rings])
    ends = np.concatenate([np.stack([np.asarray(r.coords)[:-1], np.asarray(r.coords)[1:]],
                                    axis=1) for r in rings])
    x0, x1, y0, y1 = s.box

    def inside(p: np.ndarray) -> np.ndarray:  # not on the clip a little outside the bounds
        return (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)

    union = shapely.unary_union(s.pieces)
    lo = shapely.distance(shapely.points(pts[inside(pts)]), union).max() - s.keep
    edges = shapely.linestrings(ends[inside(ends.mean(axis=1))])
    hi = shapely.distance(edges, union).min() - s.keep
    return lo, hi


@pytest.mark.parametrize("name", ["door-walls", "traps", "concave", "office"])
def test_the_regions_lie_inside_and_outside_the_true_inflation(name):
    """Measured: the lower region's vertices lie on or inside the rounded corners (by up to
    1.2e-4 R), every edge of the upper region keeps R from the obstacles."""
    m = generate(name, 0)
    r = m["robot_radius"]
    lo, _ = _outline_distances(m, False)
    assert -DEPTH * r <= lo <= 1e-9 * r
    _, hi = _outline_distances(m, True)
    assert hi >= -1e-9 * r


FIRST_MAPS = [(name, index) for name in SHAPES for index in range(3)]
# Maps past the first three that failed: grid-maze 6 raised IndexError in the route
# search's arc building (planner/shortest.py _arcs, at main 0b082bf); at main 0abefef it and
# grid-maze 9, 11 and 15 plan infeasible ("search": "2d", about half the shortest length)
# though the exact route exists.
ONCE_FAILED = [("grid-maze", 6), ("grid-maze", 9), ("grid-maze", 11), ("grid-maze", 15)]


@pytest.mark.parametrize("name, index", FIRST_MAPS + ONCE_FAILED)
def test_the_planner_agrees_with_the_yardstick(name, index):
    m = generate(name, index)
    e = estimate(m)
    r = plan(m, {"seed": 0})
    slack = TOL * scene(m).scale
    if e.status == "no_path":
        assert r.optimality.status == "no_path" and not r.feasible, (name, index)
        return
    assert e.status == "path", (name, index, e.reason)
    assert r.feasible and not collides(m, r.path), (name, index)
    shortest = r.optimality.shortest_length
    assert e.lower - slack <= shortest <= e.upper + slack, (name, index, shortest, e)
    assert r.length <= 1.05 * e.lower, (name, index, r.length / e.lower)


# Found by the yardstick among maps 0-19 (tests/bench/bench_quality.py --shapes): the last
# wall's only door a little too narrow (by 1e-3 to 0.1 of the robot's diameter), an unknown
# gap taken as occupied with no door round it.
SEALED = [("door-walls", 4), ("door-walls", 5), ("unknown", 16)]


@pytest.mark.parametrize("name, index", SEALED)
def test_sealed_maps_are_recognised_by_both(name, index):
    m = generate(name, index)
    assert estimate(m).status == "no_path"
    r = plan(m, {"seed": 0})
    assert r.optimality.status == "no_path" and not r.feasible


def test_unknown_cells_close_or_open_the_short_way():
    """Unknown-class maps taken with "unknown" occupied, then free: the short way through
    the unknown gap opens, so the free one's shortest is shorter (or the only route)."""
    shorter = 0
    for index in range(6):
        m = generate("unknown", index)
        closed = estimate({**m, "grid": {**m["grid"], "unknown": "occupied"}})
        opened = estimate({**m, "grid": {**m["grid"], "unknown": "free"}})
        assert opened.status == "path"
        if closed.status == "path":
            assert opened.lower <= closed.upper
            shorter += opened.upper < closed.lower
        else:
            shorter += 1
    assert shorter == 6
