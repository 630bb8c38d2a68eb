"""Seeded pose maps: headings and a minimum turning radius on generated maps.

``generate_pose(name, index)`` draws case ``index`` of class ``name`` from a seed fixed by
both (like tests/generated_maps.py's ``generate``). A case's ``map`` is a request map with
``start_heading``, ``goal_heading`` and ``min_turning_radius``; ``without_pose`` and
``headings_only`` give the same map with no pose and with headings but radius 0, for the
timing comparison.

The promises of the classes that admit a path (checked by tests/unit/test_generated_poses.py):

- Room to turn: the disc of radius 2R round the start and round the goal is free (the
  robot's centre keeps 2R from every inflated obstacle and from the bounds). A circle of
  radius R tangent to any heading then fits, so the robot can turn round on the spot.
- The radius rule: R is at most a third of the route's narrowest chord. The route is the
  exact shortest one (planner.guidance.guide, the planner's own yardstick); at each of its
  vertices (and points every 0.5 % of the map along its straight legs) the chord is the
  free length of the line through the point across the route (along the normal, and the
  normal turned by 22.5 and 45 degrees either way), between inflated obstacles or the
  bounds, so a door passed at a slant counts with its width along the slant. That is the
  aisle width the route uses, in the robot centre's free space.
- Headings: ``aligned`` (the route's first and last directions), ``random`` (uniform),
  ``mixed`` (one of each), ``start-only`` or ``goal-only`` (one heading, random, the other
  free), drawn from the case's numpy Generator.

The ``turn-at-end`` class breaks the radius rule on purpose: rows of racks whose aisles
are narrower than 2R, the start facing along its aisle and the goal facing back along
another, each case built round a drivable path (``PoseCase.witness``: to the end of the
rows, a U-turn there, back), so a path exists that follows neither the exact route nor one
among obstacles grown by R. The ``adjacent-aisles`` class is built the same way round
rows without gaps, the goal in the aisle next to the start's, aisles narrower and wider
than 2R. The ``same-aisle`` class puts start and goal in one aisle narrower than 2R, facing
opposite ways, the start towards the open end of the rows and the goal behind it or
ahead: the vehicle drives out of the aisle, turns round beyond the rows' end (a loop of
3/2 pi and a quarter turn back, the witness) and drives back in. The ``stray-cells`` class
is same-aisle's trip on an occupancy grid whose yard beyond the rows has stray occupied
cells kept off the witness: few points there have R of room all round.

The ``unreachable`` class has no path, for a known reason (``PoseCase.reason``): a U-turn
demanded in a dead-end corridor narrower than 2R (a forward curve whose heading turns by
pi spans at least 2R across it); the start heading straight into a wall closer than R
(turning 90 degrees takes R of travel); the goal heading straight away from a wall closer
than R behind it (the same, driven backwards).
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planner.guidance import guide
from planner.kernels import ray_entries, segment_capsule_distance
from planner.maps import Map
from planner.scene import build_scene
from tests.generated_maps import clutter as disc_clutter
from tests.generated_shapes import _turned as turned
from tests.generated_shapes import (
    floor_plan,
    grid,
    maze_cells,
    polygon,
    racks,
    rect,
    shape_map,
    u_shape,
)
from tests.maps import field_map

POSE_MAPS_PER_CLASS = 10
# What the turn-at-end witnesses keep, as a share of R, off the racks' ends and between
# their two quarter turns.
TURN_SLACK = 0.05
# Chord directions tried at each route point: the normal turned by these angles.
CHORD_ANGLES = np.deg2rad([-45.0, -22.5, 0.0, 22.5, 45.0])
# Route points along straight legs, at most this fraction of the map apart.
ROUTE_STEP = 5e-3
# Rays start outside the rims they touch: radii shrink by this fraction of the map.
RIM_EPS = 1e-9
# A drawn radius may shrink under the route's rule to this fraction of it, or the case is
# drawn again (so that the radius matters on every class).
MIN_SHRINK = 0.2
END_CANDIDATES = 4096
HEADING_MODES = ("aligned", "random", "mixed", "start-only", "goal-only")
HEADING_ODDS = (0.35, 0.35, 0.15, 0.075, 0.075)


@dataclass(frozen=True)
class PoseCase:
    """One generated pose map and what the generator promises about it."""

    name: str
    index: int
    map: dict  # the request's map, with start_heading, goal_heading, min_turning_radius
    headings: str  # one of HEADING_MODES; for unreachable cases, the reason's kind
    radius: float
    reason: str | None = None  # why no path exists (the unreachable class), else None
    narrowest: float | None = None  # the route's narrowest chord (free space of the centre)
    pinch: tuple[tuple[float, float], tuple[float, float]] | None = None  # its point, direction
    room: tuple[float, float] = (np.inf, np.inf)  # free radius round start and goal
    route: np.ndarray | None = field(default=None, repr=False)  # the exact route, world units
    # A drivable path the map is built round (the turn-at-end class), world units.
    witness: np.ndarray | None = field(default=None, repr=False)

    @property
    def reachable(self) -> bool:
        return self.reason is None


def without_pose(m: dict) -> dict:
    """``m`` with no headings and no turning radius (today's request)."""
    return {k: v for k, v in m.items()
            if k not in ("start_heading", "goal_heading", "min_turning_radius")}


def headings_only(m: dict) -> dict:
    """``m`` with its headings but turning on the spot (radius 0)."""
    return {**m, "min_turning_radius": 0.0}


def _bound_gap(points: np.ndarray, bounds) -> np.ndarray:
    x0, x1, y0, y1 = bounds
    return np.minimum.reduce([points[:, 0] - x0, x1 - points[:, 0], points[:, 1] - y0,
                              y1 - points[:, 1]])


def room(capsules: np.ndarray, bounds, points) -> np.ndarray:
    """Per point: how far the robot's centre is from every inflated obstacle and the bounds
    (negative inside one), in chunks so that big grids stay in memory."""
    points = np.asarray(points, float).reshape(-1, 2)
    out = _bound_gap(points, bounds)
    if not len(capsules):
        return out
    chunk = max(1, 4_000_000 // len(capsules))
    for k in range(0, len(points), chunk):
        p = points[k:k + chunk]
        d = segment_capsule_distance(p, p, capsules) - capsules[:, 4:5]
        out[k:k + chunk] = np.minimum(out[k:k + chunk], d.min(axis=0))
    return out


def _bound_ray(points: np.ndarray, dirs: np.ndarray, bounds) -> np.ndarray:
    """How far each point may move along its unit direction before it leaves the bounds."""
    x0, x1, y0, y1 = bounds
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dirs[:, 0] > 0, (x1 - points[:, 0]) / dirs[:, 0],
                      np.where(dirs[:, 0] < 0, (x0 - points[:, 0]) / dirs[:, 0], np.inf))
        ty = np.where(dirs[:, 1] > 0, (y1 - points[:, 1]) / dirs[:, 1],
                      np.where(dirs[:, 1] < 0, (y0 - points[:, 1]) / dirs[:, 1], np.inf))
    return np.maximum(np.minimum(tx, ty), 0.0)


def chords(capsules: np.ndarray, bounds, points: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Free length of the line through each point along its unit direction, both ways,
    among the inflated ``capsules`` (radii shrunk by RIM_EPS of the map, so that a point on
    a rim measures the chord beside it) and the bounds."""
    scale = max(bounds[1] - bounds[0], bounds[3] - bounds[2])
    shrunk = capsules.copy()
    shrunk[:, 4] = np.maximum(shrunk[:, 4] - RIM_EPS * scale, 0.0)
    cap = 2.0 * scale
    total = np.zeros(len(points))
    for sign in (1.0, -1.0):
        d = sign * dirs
        reach = _bound_ray(points, d, bounds)
        if len(shrunk):
            reach = np.minimum(reach, ray_entries(points, d, shrunk, cap))
        total += reach
    return total


def route_points(route: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points along the route (its vertices, and every ``step`` along longer legs) and the
    route's unit direction at each."""
    points, dirs = [], []
    for a, b in zip(route[:-1], route[1:], strict=True):
        leg = b - a
        length = float(np.hypot(*leg))
        if length == 0.0:
            continue
        count = max(1, int(np.ceil(length / step)))
        t = np.arange(count) / count
        points.append(a + t[:, None] * leg)
        dirs.append(np.repeat((leg / length)[None], count, axis=0))
    points.append(route[-1:])
    dirs.append(dirs[-1][-1:])
    return np.concatenate(points), np.concatenate(dirs)


def narrowest_chord(capsules: np.ndarray, bounds, route: np.ndarray
                    ) -> tuple[float, tuple[tuple[float, float], tuple[float, float]]]:
    """The route's narrowest chord (see the module's docstring), and where: point, direction."""
    scale = max(bounds[1] - bounds[0], bounds[3] - bounds[2])
    points, dirs = route_points(route, ROUTE_STEP * scale)
    normal = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    best, where = np.inf, None
    for angle in CHORD_ANGLES:
        c, s = np.cos(angle), np.sin(angle)
        d = np.stack([c * normal[:, 0] - s * normal[:, 1], s * normal[:, 0] + c * normal[:, 1]],
                     axis=1)
        lengths = chords(capsules, bounds, points, d)
        k = int(np.argmin(lengths))
        if lengths[k] < best:
            best, where = float(lengths[k]), (tuple(points[k].tolist()), tuple(d[k].tolist()))
    return best, where


def exact_route(m: dict) -> np.ndarray | None:
    """The exact shortest route of ``m`` (world units), or None when the planner's exact
    search finds none or skips it."""
    world = Map.from_dict(m)
    local = world.normalized()
    g = guide(local, build_scene(local), 400, warm=False)
    if g.status != "exact" or g.route is None:
        return None
    line = g.route.polyline * world.scale + world.origin
    line[0], line[-1] = world.start, world.goal
    return line


def _heading(v: np.ndarray) -> float:
    return float(np.arctan2(v[1], v[0]))


def _first_direction(route: np.ndarray, end: int) -> np.ndarray:
    """The route's direction of travel leaving the start (end 0) or reaching the goal (-1)."""
    legs = np.diff(route, axis=0)
    legs = legs[np.hypot(legs[:, 0], legs[:, 1]) > 0]
    return legs[0] if end == 0 else legs[-1]


def _headings(rng: np.random.Generator, route: np.ndarray) -> tuple[str, float | None,
                                                                      float | None]:
    mode = HEADING_MODES[int(rng.choice(len(HEADING_MODES), p=HEADING_ODDS))]
    aligned = _heading(_first_direction(route, 0)), _heading(_first_direction(route, -1))
    drawn = float(rng.uniform(-np.pi, np.pi)), float(rng.uniform(-np.pi, np.pi))
    if mode == "aligned":
        return mode, aligned[0], aligned[1]
    if mode == "random":
        return mode, drawn[0], drawn[1]
    if mode == "mixed":
        return (mode, aligned[0], drawn[1]) if rng.random() < 0.5 else \
            (mode, drawn[0], aligned[1])
    if mode == "start-only":
        return mode, drawn[0], None
    return mode, None, drawn[1]


def _ends_with_room(rng: np.random.Generator, m: dict, capsules: np.ndarray, bounds,
                    need: float) -> dict | None:
    """``m`` with start and goal kept where they have ``need`` of room, else moved to drawn
    points that have it (mostly the tighter ones, in aisles rather than in the open), at
    least a quarter of the map apart."""
    x0, x1, y0, y1 = bounds
    scale = max(x1 - x0, y1 - y0)
    ends = np.array([m["start"], m["goal"]], float)
    have = room(capsules, bounds, ends)
    if np.all(have >= need):
        return m
    cand = np.column_stack([rng.uniform(x0, x1, END_CANDIDATES),
                            rng.uniform(y0, y1, END_CANDIDATES)])
    free = room(capsules, bounds, cand)
    ok = free >= need
    tight = ok & (free <= 2.0 * need)
    pool = np.flatnonzero(tight if tight.sum() >= 8 and rng.random() < 0.7 else ok)
    if not len(pool):
        return None
    out = dict(m)
    for which, k in (("start", 0), ("goal", 1)):
        if have[k] >= need:
            continue
        other = ends[1 - k]
        far = pool[np.hypot(*(cand[pool] - other).T) >= 0.25 * scale]
        if not len(far):
            return None
        p = cand[int(rng.choice(far))]
        ends[k] = p
        out[which] = [float(p[0]), float(p[1])]
    return out


def _posed(name: str, index: int, rng: np.random.Generator,
           base: Callable[[np.random.Generator], tuple[dict, float]]) -> PoseCase:
    """A case of ``base``'s maps: ``base(rng)`` gives a map and the radius to aim at; the
    ends get room for it, then the radius shrinks to a third of the route's narrowest chord
    if need be (drawn again if that leaves less than MIN_SHRINK of it)."""
    for _ in range(50):
        m, target = base(rng)
        world = Map.from_dict(m)
        capsules = build_scene(world).capsules
        m = _ends_with_room(rng, m, capsules, world.bounds, 2.0 * target)
        if m is None:
            continue
        route = exact_route(m)
        if route is None:
            continue
        narrowest, pinch = narrowest_chord(capsules, world.bounds, route)
        radius = min(target, narrowest / 3.0)
        if radius < MIN_SHRINK * target:
            continue
        mode, start_heading, goal_heading = _headings(rng, route)
        m = {**m, "start_heading": start_heading, "goal_heading": goal_heading,
             "min_turning_radius": float(radius)}
        ends = room(capsules, world.bounds, np.array([m["start"], m["goal"]], float))
        return PoseCase(name, index, m, mode, float(radius), None, narrowest, pinch,
                        (float(ends[0]), float(ends[1])), route)
    raise RuntimeError(f"no {name} pose case {index} in 50 draws")


# The classes' maps and the radius each aims at (map units).

def clutter(rng: np.random.Generator) -> tuple[dict, float]:
    """tests/generated_maps.py's disc clutter (5-200 discs on a 100 m field)."""
    return disc_clutter(rng), float(rng.uniform(1.0, 5.0))


def aisles(rng: np.random.Generator) -> tuple[dict, float]:
    """tests/generated_shapes.py's polygon racks: rows of racks, cross aisles."""
    return racks(rng), float(rng.uniform(0.2, 1.0))


def office(rng: np.random.Generator) -> tuple[dict, float]:
    """An office floor as an occupancy grid (tests/generated_shapes.py's floor plan) whose
    doors leave the robot's centre 0.6-1.5 m, so that a turning radius fits through."""
    res = rng.uniform(0.05, 0.2)
    width, height = int(rng.integers(120, 260)), int(rng.integers(100, 200))
    robot = res * rng.uniform(1.5, 4)
    free_door = rng.uniform(0.6, 1.5)
    door = int(np.ceil((2 * robot + free_door) / res)) + 1
    cells = floor_plan(rng, width, height, int(rng.integers(1, 4)), door,
                       int(rng.integers(2, 4)))
    origin = tuple(rng.uniform(-50, 50, 2))
    m = {"start": [origin[0] + 0.25 * width * res, origin[1] + 0.5 * height * res],
         "goal": [origin[0] + 0.75 * width * res, origin[1] + 0.5 * height * res],
         "robot_radius": float(robot), "obstacles": [], "grid": grid(cells, res, origin)}
    return m, float(free_door / 3 * rng.uniform(0.6, 1.0))


def grid_maze(rng: np.random.Generator) -> tuple[dict, float]:
    """tests/generated_shapes.py's perfect maze, 4-8 rooms a side, with a robot that leaves
    its centre 40-70 % of a corridor: start and goal in opposite corner rooms."""
    rows, cols = int(rng.integers(4, 9)), int(rng.integers(4, 9))
    corridor, wall = int(rng.integers(3, 6)), int(rng.integers(1, 3))
    res = rng.uniform(0.3, 1.0)
    width = corridor * res
    robot = width * rng.uniform(0.15, 0.3)
    cells = maze_cells(rng, rows, cols, corridor, wall)
    centre = (wall + corridor / 2) * res
    far = ((cols - 1) * (corridor + wall) + wall + corridor / 2) * res, \
        ((rows - 1) * (corridor + wall) + wall + corridor / 2) * res
    m = {"start": [centre, centre], "goal": [float(far[0]), float(far[1])],
         "robot_radius": float(robot), "obstacles": [], "grid": grid(cells, res, (0.0, 0.0))}
    free = width - 2 * robot
    return m, float(free / 4 * rng.uniform(0.5, 1.0))


def open_field(rng: np.random.Generator) -> tuple[dict, float]:
    """No obstacles: a field 50-200 m a side, start and goal anywhere."""
    w, h = rng.uniform(50, 200, 2)
    start, goal = rng.uniform([0, 0], [w, h]), rng.uniform([0, 0], [w, h])
    m = field_map((), start=start, goal=goal, robot_radius=float(rng.uniform(0.2, 1.0)),
                  bounds=(0.0, float(w), 0.0, float(h)))
    return m, float(rng.uniform(0.02, 0.08) * min(w, h))


def big_discs(rng: np.random.Generator) -> tuple[dict, float]:
    """3-7 big discs (radius 8-20) on a 100 m field; start and goal on opposite sides."""
    robot = float(rng.uniform(0.3, 1.0))
    discs = [(*rng.uniform(15, 85, 2), rng.uniform(8, 20)) for _ in range(int(rng.integers(3, 8)))]
    start = (rng.uniform(2, 15), rng.uniform(5, 95))
    goal = (rng.uniform(85, 98), rng.uniform(5, 95))
    m = field_map(discs, start=start, goal=goal, robot_radius=robot)
    return m, float(rng.uniform(2.0, 8.0))


BASES: dict[str, Callable[[np.random.Generator], tuple[dict, float]]] = {
    "clutter": clutter, "aisles": aisles, "office": office, "grid-maze": grid_maze,
    "open": open_field, "big-discs": big_discs,
}


def _quarter_turned(m: dict, k: int) -> dict:
    """``m`` (discs, polygons, bounds, poses) turned by k quarter turns about its centre."""
    b = m["bounds"]
    cx, cy = (b["x_min"] + b["x_max"]) / 2, (b["y_min"] + b["y_max"]) / 2
    c, s = round(np.cos(k * np.pi / 2)), round(np.sin(k * np.pi / 2))

    def move(p) -> list[float]:
        x, y = p[0] - cx, p[1] - cy
        return [float(cx + c * x - s * y), float(cy + s * x + c * y)]

    corners = np.array([move((b["x_min"], b["y_min"])), move((b["x_max"], b["y_max"]))])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    out = {**m, "start": move(m["start"]), "goal": move(m["goal"]),
           "bounds": {"x_min": float(lo[0]), "x_max": float(hi[0]), "y_min": float(lo[1]),
                      "y_max": float(hi[1])},
           "obstacles": [polygon([move(p) for p in o["points"]]) if o.get("type") == "polygon"
                         else {**o, "x": move((o["x"], o["y"]))[0],
                               "y": move((o["x"], o["y"]))[1]} for o in m["obstacles"]]}
    for key in ("start_heading", "goal_heading"):
        if m.get(key) is not None:
            out[key] = float(np.angle(np.exp(1j * (m[key] + k * np.pi / 2))))
    return out


def _u_turn(rng: np.random.Generator) -> tuple[dict, str]:
    """A dead-end corridor (a U of polygons) whose free width is 40-90 % of 2R; the start
    inside it heading for the closed end, the goal outside, past the opening behind it."""
    robot, radius = float(rng.uniform(0.2, 0.8)), float(rng.uniform(1.0, 4.0))
    free = 2 * radius * rng.uniform(0.4, 0.9)
    wall = rng.uniform(0.5, 2.0)
    inner = free + 2 * robot
    length = rng.uniform(4, 8) * radius
    w, h = length + wall, inner + 2 * wall
    angle = rng.uniform(0, 2 * np.pi)
    centre = np.array([50.0, 50.0])
    u = polygon(turned(u_shape(w, h, wall), angle, centre))  # opening towards +x, turned
    axis = np.array([np.cos(angle), np.sin(angle)])
    closed = centre - (w / 2 - wall) * axis  # inner face of the closed end
    start = closed + rng.uniform(0.4, 0.6) * length * axis
    goal = centre + (w / 2 + rng.uniform(1.5, 3) * radius) * axis \
        + rng.uniform(-2, 2) * radius * np.array([-axis[1], axis[0]])
    m = shape_map([u], robot=robot, start=tuple(start), goal=tuple(goal))
    m.update(start_heading=float(np.arctan2(-axis[1], -axis[0])),
             goal_heading=float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.5 else None,
             min_turning_radius=radius)
    return m, (f"u-turn: the start faces the closed end of a corridor {free:.4g} wide "
               f"(free for the centre), narrower than 2R = {2 * radius:.4g}")


def _wall_ahead(rng: np.random.Generator, at_goal: bool) -> tuple[dict, str]:
    """A wall across the whole field (a polygon, or the bounds' edge), the start heading
    straight into it from closer than R (or the goal heading straight away from it, with
    the wall closer than R behind)."""
    robot, radius = float(rng.uniform(0.2, 0.8)), float(rng.uniform(1.0, 5.0))
    gap = radius * rng.uniform(0.2, 0.8)  # from the centre to the inflated rim
    obstacles, top = [], 100.0
    if rng.random() < 0.6:  # a polygon wall, reaching past the bounds
        y = rng.uniform(40, 80)
        obstacles.append(rect(-1.0, y, 101.0, y + rng.uniform(1, 5)))
        top = y - robot
    end = np.array([rng.uniform(10, 90), top - gap])
    other = np.array([rng.uniform(10, 90), rng.uniform(5, max(6.0, end[1] - 4 * radius))])
    start, goal = (other, end) if at_goal else (end, other)
    m = shape_map(obstacles, robot=robot, start=tuple(start), goal=tuple(goal))
    toward = float(np.pi / 2)  # +y: into the wall
    drawn = float(rng.uniform(-np.pi, np.pi)) if rng.random() < 0.5 else None
    m.update(start_heading=drawn if at_goal else toward,
             goal_heading=float(-np.pi / 2) if at_goal else drawn, min_turning_radius=radius)
    what = "a wall" if obstacles else "the bounds' edge"
    m = _quarter_turned(m, int(rng.integers(4)))
    if at_goal:
        return m, (f"wall-behind-goal: the goal heading points straight away from {what} "
                   f"{gap:.4g} behind it, closer than R = {radius:.4g}")
    return m, (f"wall-ahead: the start heading points straight into {what} {gap:.4g} ahead, "
               f"closer than R = {radius:.4g}")


def _arc(centre: np.ndarray, radius: float, t0: float, sweep: float) -> np.ndarray:
    t = t0 + sweep * np.linspace(0.0, 1.0, 65)
    return centre + radius * np.column_stack([np.cos(t), np.sin(t)])


def turn_at_end(name: str, index: int, rng: np.random.Generator) -> PoseCase:
    """Rows of racks whose aisles leave the robot's centre 0.5-0.9 of 2R, gaps between
    the racks of a row that leave it under R, and room to turn beyond both ends of the
    rows. The start faces along its aisle towards one end and the goal faces back along
    another aisle: no U-turn fits in an aisle, so a path drives to the end of the rows and
    turns there (``witness``, built with the map: a straight, two quarter turns of radius
    R joined by a straight past the racks' ends, a straight). The exact route slips
    through the gaps, and obstacles grown by R close every aisle."""
    robot, radius = float(rng.uniform(0.2, 0.5)), float(rng.uniform(1.0, 2.5))
    slack = TURN_SLACK * radius
    aisle = 2 * radius * rng.uniform(0.5, 0.9) + 2 * robot  # wall to wall
    depth = max(float(rng.uniform(1.0, 3.0)), 2 * radius + slack - aisle)
    pitch = aisle + depth  # >= 2R + slack between aisle centres
    rows = int(rng.integers(2, 5))
    ends = [float(rng.uniform(1.05, 1.6)) * (radius + 2 * robot + 2 * slack) for _ in "lr"]
    length = float(rng.uniform(6, 12)) * radius
    width, height = ends[0] + length + ends[1], (rows + 1) * aisle + rows * depth
    racks_per_row = int(rng.integers(1, 4))
    gap = float(rng.uniform(0.2, 0.8)) * radius + 2 * robot  # wall to wall
    piece = (length - (racks_per_row - 1) * gap) / racks_per_row
    obstacles = []
    for row in range(rows):
        y = aisle + row * pitch
        for k in range(racks_per_row):
            x = ends[0] + k * (piece + gap)
            obstacles.append(rect(x, y, x + piece, y + depth))
    lanes = [0.5 * aisle + k * pitch for k in range(rows + 1)]
    a, b = (int(v) for v in rng.choice(rows + 1, 2, replace=False))
    east = bool(rng.random() < 0.5)  # the start faces east and turns at the right end
    # Each end beside a rack, not in the gap between two, where it would have room to turn.
    xs, xg = (ends[0] + int(rng.integers(racks_per_row)) * (piece + gap)
              + float(rng.uniform(0.1, 0.9)) * piece for _ in "sg")
    return _turned_at_end(name, index, obstacles, robot, radius, (width, height),
                          (xs, lanes[a]), (xg, lanes[b]), (ends[0], ends[0] + length), east)


def adjacent_aisles(name: str, index: int, rng: np.random.Generator) -> PoseCase:
    """Rows of racks without gaps, aisles that leave the robot's centre 0.8-1.5 of 2R,
    start and goal in neighbouring aisles, the start facing one end of the rows and the
    goal facing back: the path drives out of its aisle, round the rack's end into the next
    and back (``witness``, as turn-at-end's). Where the aisle is narrower than 2R the
    racks' edges near the ends grow by less than R, and the route among grown obstacles
    bends tighter than R there; where it is wider, that route may go round the far end."""
    robot, radius = float(rng.uniform(0.2, 0.5)), float(rng.uniform(1.0, 2.5))
    slack = TURN_SLACK * radius
    aisle = 2 * radius * rng.uniform(0.8, 1.5) + 2 * robot  # wall to wall
    # Aisle centres at least 2R + slack apart: the witness's two quarter turns fit.
    depth = max(float(rng.uniform(0.3, 2.8)) * radius, 2 * radius + slack - aisle)
    pitch = aisle + depth
    rows = int(rng.integers(2, 5))
    ends = [float(rng.uniform(1.05, 1.6)) * (radius + 2 * robot + 2 * slack) for _ in "lr"]
    length = float(rng.uniform(4, 12)) * radius
    width, height = ends[0] + length + ends[1], (rows + 1) * aisle + rows * depth
    obstacles = [rect(ends[0], aisle + row * pitch, ends[0] + length, aisle + row * pitch + depth)
                 for row in range(rows)]
    lanes = [0.5 * aisle + k * pitch for k in range(rows + 1)]
    a = int(rng.integers(rows))
    a, b = (a, a + 1) if rng.random() < 0.5 else (a + 1, a)
    east = bool(rng.random() < 0.5)
    xs, xg = (ends[0] + float(rng.uniform(0.1, 0.9)) * length for _ in "sg")
    return _turned_at_end(name, index, obstacles, robot, radius, (width, height),
                          (xs, lanes[a]), (xg, lanes[b]), (ends[0], ends[0] + length), east)


def _turned_at_end(name: str, index: int, obstacles: list[dict], robot: float, radius: float,
                   size: tuple[float, float], start: tuple[float, float],
                   goal: tuple[float, float], rows: tuple[float, float], east: bool) -> PoseCase:
    """The case of a start facing east (or west) along its aisle and a goal facing back
    along another, with its witness: a straight to just past the end of the ``rows``
    (their x extent), two quarter turns of radius R joined by a straight across, a
    straight back."""
    (xs, ya), (xg, yb) = start, goal
    slack = TURN_SLACK * radius
    xc = rows[1] + robot + slack if east else rows[0] - robot - slack
    up = 1.0 if yb > ya else -1.0
    if east:
        turn = np.vstack([_arc(np.array([xc, ya + up * radius]), radius, -up * np.pi / 2,
                               up * np.pi / 2),
                          _arc(np.array([xc, yb - up * radius]), radius, 0.0, up * np.pi / 2)])
    else:
        turn = np.vstack([_arc(np.array([xc, ya + up * radius]), radius, -up * np.pi / 2,
                               -up * np.pi / 2),
                          _arc(np.array([xc, yb - up * radius]), radius, np.pi,
                               -up * np.pi / 2)])
    witness = np.vstack([[xs, ya], turn, [xg, yb]])
    m = shape_map(obstacles, robot=robot, bounds=(0.0, size[0], 0.0, size[1]), start=start,
                  goal=goal)
    m.update(start_heading=0.0 if east else float(np.pi),
             goal_heading=float(np.pi) if east else 0.0, min_turning_radius=radius)
    return PoseCase(name, index, m, "aligned", radius, witness=witness)


def same_aisle(name: str, index: int, rng: np.random.Generator) -> PoseCase:
    """Rows of racks without gaps whose aisles leave the robot's centre 0.5-0.9 of 2R, and
    room to turn beyond the rows' east end; start and goal in one aisle, the start facing
    east and the goal west, the goal behind the start (even cases) or ahead of it (odd).
    The witness: east to past the rows' end, a loop of 3/2 pi of radius R (up, or down
    from the top aisle) and a quarter turn the other way back into the aisle, west to the
    goal."""
    robot, radius = float(rng.uniform(0.2, 0.5)), float(rng.uniform(1.0, 2.5))
    slack = TURN_SLACK * radius
    aisle = 2 * radius * rng.uniform(0.5, 0.9) + 2 * robot  # wall to wall
    depth = max(float(rng.uniform(1.0, 3.0)), 2 * radius + slack - aisle)
    pitch = aisle + depth
    rows = int(rng.integers(2, 5))
    length = float(rng.uniform(6, 12)) * radius
    west = float(rng.uniform(1.05, 1.6)) * (radius + 2 * robot + 2 * slack)
    # The loop reaches R past its centre, 2R past the rows' end and the robot's radius
    # and the slack beyond that.
    east = 3 * radius + 2 * robot + 3 * slack + float(rng.uniform(0.0, 1.0)) * radius
    width, height = west + length + east, (rows + 1) * aisle + rows * depth
    obstacles = [rect(west, aisle + row * pitch, west + length, aisle + row * pitch + depth)
                 for row in range(rows)]
    y = 0.5 * aisle + int(rng.integers(rows + 1)) * pitch
    up = 1.0 if y + 2 * radius + robot + slack < height else -1.0
    xs = west + float(rng.uniform(0.3, 0.9)) * length
    xg = west + float(rng.uniform(0.1, 0.9)) * (xs - west)
    if index % 2:  # the goal ahead: drive past it, turn round and come back
        xs, xg = xg, xs
    xc = west + length + robot + slack + 2 * radius  # the loop's centre line
    loop = _arc(np.array([xc, y + up * radius]), radius, -up * np.pi / 2, up * 1.5 * np.pi)
    # The quarter turn starts where the loop ends.
    back = _arc(np.array([xc - 2 * radius, y + up * radius]), radius, 0.0, -up * np.pi / 2)[1:]
    m = shape_map(obstacles, robot=robot, bounds=(0.0, width, 0.0, height), start=(xs, y),
                  goal=(xg, y))
    m.update(start_heading=0.0, goal_heading=float(np.pi), min_turning_radius=radius)
    return PoseCase(name, index, m, "aligned", radius,
                    witness=np.vstack([[xs, y], loop, back, [xg, y]]))


def stray_cells(name: str, index: int, rng: np.random.Generator) -> PoseCase:
    """same-aisle's rows and trip as an occupancy grid of 5-10 cm cells, with a yard of
    4-8 R beyond the rows' east end, and 0.05-0.3 stray occupied cells a square metre
    (pallets, people, sensor noise, as a real map has them) wherever they keep the
    robot's radius and a cell clear of the witness. The open yard then has few points with
    R of room all round, and those far apart."""
    res = float(rng.uniform(0.05, 0.1))
    robot, radius = float(rng.uniform(0.2, 0.5)), float(rng.uniform(1.0, 2.5))
    slack = TURN_SLACK * radius

    def cells(length: float) -> int:
        return int(np.ceil(length / res))

    aisle = cells(2 * radius * rng.uniform(0.5, 0.9) + 2 * robot)  # wall to wall
    depth = cells(max(float(rng.uniform(1.0, 3.0)), 2 * radius + slack - aisle * res))
    pitch, rows = aisle + depth, int(rng.integers(2, 5))
    length = cells(float(rng.uniform(6, 12)) * radius)
    west = cells(float(rng.uniform(1.05, 1.6)) * (radius + 2 * robot + 2 * slack))
    yard = cells(3 * radius + 2 * robot + 3 * slack + float(rng.uniform(1.0, 5.0)) * radius)
    occupied = np.zeros(((rows + 1) * aisle + rows * depth, west + length + yard), np.int8)
    for row in range(rows):
        y0 = aisle + row * pitch
        occupied[y0:y0 + depth, west:west + length] = 100
    height = occupied.shape[0] * res
    y = (0.5 * aisle + int(rng.integers(rows + 1)) * pitch) * res
    up = 1.0 if y + 2 * radius + robot + slack < height else -1.0
    x0, x1 = west * res, (west + length) * res
    xs = x0 + float(rng.uniform(0.3, 0.9)) * (x1 - x0)
    xg = x0 + float(rng.uniform(0.1, 0.9)) * (xs - x0)
    if index % 2:
        xs, xg = xg, xs
    xc = x1 + robot + slack + 2 * radius
    loop = _arc(np.array([xc, y + up * radius]), radius, -up * np.pi / 2, up * 1.5 * np.pi)
    back = _arc(np.array([xc - 2 * radius, y + up * radius]), radius, 0.0, -up * np.pi / 2)[1:]
    witness = np.vstack([[xs, y], loop, back, [xg, y]])
    stray = np.argwhere(rng.random(occupied.shape) < rng.uniform(0.05, 0.3) * res * res)
    centres = (stray[:, ::-1] + 0.5) * res
    legs = np.column_stack([witness[:-1], witness[1:], np.zeros(len(witness) - 1)])
    gap = segment_capsule_distance(centres, centres, legs).min(axis=0)
    keep = stray[gap > robot + slack + res]
    occupied[keep[:, 0], keep[:, 1]] = 100
    m = {"start": [xs, y], "goal": [xg, y], "robot_radius": robot, "obstacles": [],
         "grid": grid(occupied, res, (0.0, 0.0)), "start_heading": 0.0,
         "goal_heading": float(np.pi), "min_turning_radius": radius}
    return PoseCase(name, index, m, "aligned", radius, witness=witness)


UNREACHABLE_KINDS = ("u-turn", "wall-ahead", "wall-behind-goal")


def unreachable(name: str, index: int, rng: np.random.Generator) -> PoseCase:
    kind = UNREACHABLE_KINDS[index % len(UNREACHABLE_KINDS)]
    m, reason = _u_turn(rng) if kind == "u-turn" else _wall_ahead(rng, kind != "wall-ahead")
    return PoseCase(name, index, m, kind, float(m["min_turning_radius"]), reason)


POSE_CLASSES = (*BASES, "turn-at-end", "adjacent-aisles", "same-aisle", "stray-cells",
                "unreachable")


def generate_pose(name: str, index: int) -> PoseCase:
    """Case ``index`` of pose class ``name``, from a seed fixed by both."""
    rng = np.random.default_rng(zlib.crc32(f"poses/{name}/{index}".encode()))
    if name == "unreachable":
        return unreachable(name, index, rng)
    if name == "turn-at-end":
        return turn_at_end(name, index, rng)
    if name == "adjacent-aisles":
        return adjacent_aisles(name, index, rng)
    if name == "same-aisle":
        return same_aisle(name, index, rng)
    if name == "stray-cells":
        return stray_cells(name, index, rng)
    return _posed(name, index, rng, BASES[name])


def as_json(case: PoseCase) -> str:
    """The case's map as canonical JSON (what determinism is checked on)."""
    return json.dumps(case.map, sort_keys=True)
