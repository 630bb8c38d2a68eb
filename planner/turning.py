"""The drivable seed: a clear path of bounded curvature from pose to pose, as fillet corners.

The exact shortest route bends on the obstacles' round corners at the robot's radius, far
tighter than a vehicle with a turning radius R can drive. Grown to at least R (by a few per
cent more), every circle the route may bend on is one the vehicle can follow, and a shortest
route among grown obstacles consists of tangent segments and arcs of radius >= R: drivable,
bar its two ends. A start heading is then met by a Dubins curve from the start pose to a
pose on that route (the route's point and direction), the shortest of those that keeps
clear, and the goal heading the same way. The result, cut into corners of at most
MAX_CORNER, is a fillet encoding whose zero position is exactly that path; it is checked
with the result's own tests before the swarm starts from it, so elitism keeps every answer
drivable. The optimiser then pulls it tighter.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from planner.corridor import shrunk_bounds
from planner.dubins import DubinsPath, dubins_paths, piece_table
from planner.fillets import ARC_SAMPLES, MAX_CORNER, FilletEncoding
from planner.kernels import arcs_clear_indexed, segments_clear_indexed
from planner.maps import Map
from planner.scene import POLYGON, Scene, point_gaps
from planner.shortest import Route, blocking, lazy_shortest_route
from planner.spatial import AllObstacles, GridIndex, build_index
from planner.verdict import HEADING_TOLERANCE, heading_errors

# Circles grow to this many times R, so that arcs drawn as chords still bend at <= 1 / R.
GROWTH = 1.03
# ... and every obstacle by at least this (normalised units), like the route margins.
MARGIN = 1e-4
# Straight stub before the first arc and after the last, as a share of R (of the map, for
# a radius beyond it): the first and last segments then run exactly along the headings.
# The shorter ones are for a heading that points at an obstacle with less room than the
# first stub before the turn.
STUBS = (1e-3, 1e-5, 1e-7)
# Stub lengths (fractions of the map) tried for a robot that turns on the spot.
STUB_LENGTHS = (1e-4, 1e-6, 1e-8)
# Connection poses along the route: at most this many, this many R apart.
STATIONS, STATION_STEP = 48, 0.5
# Joins drawn and tested at a time, and the clear ones kept per end.
JOIN_BATCH, OPTIONS = 48, 4
# A join turning more than this has looped: short manoeuvres are tried first, chains of
# up to MANOEUVRE_DEPTH primitives, each a turn of MANOEUVRE_TURN or a straight of R,
# joined to the nearest MANOEUVRE_STATIONS stations.
LOOP = 1.25 * np.pi
MANOEUVRE_DEPTH, MANOEUVRE_TURN, MANOEUVRE_STATIONS = 3, np.pi / 3, 16
# Slack (a share of the exact shortest length) before the route among grown obstacles
# counts as a detour, and Dubins curves along the exact route are tried beside it.
DETOUR = 0.01
# Shares of R the obstacles grow by for the routes Dubins chains follow when neither the
# exact route nor the one among obstacles grown by R gives a drivable path.
PARTIAL_GROWTHS = (0.5, 0.75, 0.9)
# ... the ends of those routes barred behind the start and past the goal this far off them.
BAR_GAP = 1e-4
# A drivable path from the grown route whose joins add more turning (radians) to the
# route's own than a loop at each end has turned the vehicle round where the headings do
# not ask it to (a heading back along the route asks one turn round, up to a loop): the
# route went the other way round, and the barred routes are tried beside it.
TURNED_ROUND = 2 * LOOP
# Links of a Dubins chain along the exact route join each station to the next this many.
LINK_SPAN = 24
# Free headings tried at an end without one, when the route turns too tightly there.
FREE_HEADINGS = 16
# How far (times R) a corner may move in each of its directions.
CORNER_RANGE = 3.0
# Samples per arc tried in turn, when chords of the coarser one cut an obstacle.
FINER = (ARC_SAMPLES, 17, 33)
# Where no chain along a route from start to goal keeps clear (the vehicle faces the wrong
# way in an aisle too narrow to turn in), a chain through a turning circle: a circle of
# radius R inside the walls whose whole rim keeps clear of every obstacle (one inside it
# is driven round), its centre on a lattice TURN_STEP * R and at least a TURN_LATTICE-th
# of the map apart. The vehicle joins its rim at one of TURN_POSES poses along it, drives
# round it either way and leaves at another. Up to TURN_CANDIDATES circles are taken,
# nearest first as the crow flies, each centre at least TURN_SPREAD * R from those taken
# before, the first half at most TURN_PER_PATCH from one patch of neighbouring clear
# circles while another patch has some left; the TURN_TRIED the vehicle can reach and
# leave with the shortest exact routes through them are tried in turn, the shortest
# TURN_CHAINS distinct chains round each.
TURN_STEP, TURN_LATTICE, TURN_SPREAD, TURN_POSES = 0.25, 128, 4.0, 12
TURN_CHAINS = 16
TURN_CANDIDATES, TURN_PER_PATCH, TURN_TRIED = 16, 3, 3


@dataclass(frozen=True)
class DrivableSeed:
    """A fillet encoding whose zero position is a path from pose to pose (``verified``:
    clear and within the curvature bound by the result's own tests, else ``detail`` says
    what failed)."""

    encoding: FilletEncoding
    verified: bool
    detail: str | None


def grown_scene(local: Map, scene: Scene, radius: float) -> Scene:
    """``scene`` with every capsule at least GROWTH * ``radius`` (and MARGIN more than its
    own), but never over the start or goal: a capsule grows by at most half its gap."""
    capsules = scene.capsules.copy()
    gap = point_gaps(np.stack([local.start, local.goal]), capsules).min(axis=0)
    wanted = np.maximum(capsules[:, 4] + MARGIN, GROWTH * radius)
    capsules[:, 4] = np.minimum(wanted, capsules[:, 4] + np.maximum(0.5 * gap, 0.0))
    return scene.with_capsules(capsules)


def _barred(local: Map, scene: Scene, radius: float) -> Scene:
    """``scene`` with a thin wall 4R long across each heading, just behind the start and
    just past the goal: a route then leaves the start and reaches the goal along their
    headings, as a vehicle that cannot turn round on the spot does, instead of running
    off the way it cannot take (back along an aisle too narrow to turn in)."""
    walls = []
    for point, heading, side in ((local.start, local.start_heading, -1.0),
                                 (local.goal, local.goal_heading, 1.0)):
        if heading is None:
            continue
        along = np.array([np.cos(heading), np.sin(heading)])
        across = np.array([-along[1], along[0]])
        centre = point + side * BAR_GAP * along
        walls.append([*(centre - 2 * radius * across), *(centre + 2 * radius * across),
                      BAR_GAP / 4])
    if not walls:
        return scene
    extra = np.array(walls)
    n, c = len(extra), len(scene.circles)
    circles = np.vstack([scene.circles, np.column_stack(
        [extra[:, :4].reshape(-1, 2), np.repeat(extra[:, 4], 2)])])
    return replace(scene, capsules=np.vstack([scene.capsules, extra]),
                   ends=np.vstack([scene.ends, c + np.arange(2 * n).reshape(n, 2)]),
                   circles=circles, reflex=np.concatenate([scene.reflex, np.zeros(2 * n, bool)]),
                   group=np.concatenate([scene.group, scene.group.max(initial=-1) + 1
                                         + np.arange(n)]),
                   kind=np.concatenate([scene.kind, np.full(n, POLYGON)]))


@dataclass(frozen=True)
class _Curve:
    """A path from start to goal as arcs (cx, cy, r, t0, sweep) joined by segments."""

    start: np.ndarray
    goal: np.ndarray
    arcs: np.ndarray

    @property
    def length(self) -> float:
        ends = _arc_ends(self.arcs)
        points = np.concatenate([[self.start], ends.reshape(-1, 2), [self.goal]])
        straight = np.linalg.norm(points[1::2] - points[0::2], axis=1).sum()
        return float(straight + np.sum(self.arcs[:, 2] * np.abs(self.arcs[:, 4])))


def _arc_ends(arcs: np.ndarray) -> np.ndarray:
    """(a, 2, 2): each arc's first and last point."""
    t = np.stack([arcs[:, 3], arcs[:, 3] + arcs[:, 4]], axis=1)
    return arcs[:, None, :2] + arcs[:, 2, None, None] * np.stack([np.cos(t), np.sin(t)], -1)


def _arcs_of(path: DubinsPath) -> np.ndarray:
    """A Dubins path's arcs as rows (cx, cy, r, t0, sweep)."""
    out = []
    for piece in path.pieces:
        if piece.kind == "S":
            continue
        c = piece.centre
        x, y, _ = piece.start
        out.append((c[0], c[1], piece.radius, float(np.arctan2(y - c[1], x - c[0])),
                    piece.sweep))
    return np.array(out, float).reshape(-1, 5)


def _pieces(route: Route) -> tuple[np.ndarray, np.ndarray]:
    """The route's straight segments' ends (a + 1, 2, 2) and the arc length at which each
    piece begins, segments and bends alternating (2 a + 2 values, the last the length)."""
    ends = _arc_ends(route.bends)
    line = np.concatenate([[route.polyline[0]], ends.reshape(-1, 2), [route.polyline[-1]]])
    segments = line.reshape(-1, 2, 2)
    pieces = np.empty(2 * len(route.bends) + 1)
    pieces[0::2] = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    pieces[1::2] = route.bends[:, 2] * np.abs(route.bends[:, 4])
    return segments, np.concatenate([[0.0], np.cumsum(pieces)])


def _stations(route: Route, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses exactly on ``route``: points (p, 2), headings (p,), arc lengths (p,), at most
    STATIONS of them, every bend's ends among them."""
    segments, at = _pieces(route)
    length = at[-1]
    step = max(STATION_STEP * radius, length / STATIONS)
    s = np.unique(np.concatenate([np.arange(0.0, length, step), at[1:-1], [length]]))
    piece = np.clip(np.searchsorted(at, s, side="right") - 1, 0, len(at) - 2)
    points, headings = np.empty((len(s), 2)), np.empty(len(s))
    straight = piece % 2 == 0
    seg = segments[piece[straight] // 2]
    d = seg[:, 1] - seg[:, 0]
    size = np.linalg.norm(d, axis=1)
    share = np.where(size > 0, (s[straight] - at[piece[straight]]) / np.where(size > 0, size, 1),
                     0.0)
    points[straight] = seg[:, 0] + share[:, None] * d
    # A segment of no length takes the direction of the bend it touches.
    headings[straight] = np.arctan2(d[:, 1], d[:, 0])
    bend = route.bends[piece[~straight] // 2]
    sign = np.sign(bend[:, 4])
    angle = bend[:, 3] + sign * (s[~straight] - at[piece[~straight]]) / bend[:, 2]
    points[~straight] = bend[:, :2] + bend[:, 2:3] * np.stack([np.cos(angle), np.sin(angle)], 1)
    headings[~straight] = angle + sign * 0.5 * np.pi
    flat = straight.copy()
    flat[straight] = size == 0
    keep = ~flat
    return points[keep], headings[keep], s[keep]


def _clip_route(route: Route, s0: float, s1: float) -> np.ndarray:
    """The bends of ``route`` between arc lengths s0 and s1, cut at both."""
    arcs = route.bends
    if not len(arcs):
        return arcs
    at = _pieces(route)[1]
    a0, a1 = at[1:-1:2], at[2::2]
    lo, hi = np.maximum(a0, s0), np.minimum(a1, s1)
    keep = hi > lo
    out = arcs[keep].copy()
    sign = np.sign(out[:, 4])
    out[:, 3] += sign * (lo[keep] - a0[keep]) / out[:, 2]
    out[:, 4] = sign * (hi[keep] - lo[keep]) / out[:, 2]
    return out


def _connections(pose: tuple[float, float, float], points: np.ndarray, headings: np.ndarray,
                 radius: float, towards: bool) -> list[tuple[int, DubinsPath]]:
    """Dubins paths from ``pose`` to each station pose (``towards``) or from each station
    to ``pose``: every word, as (station, path)."""
    out = []
    for i, (p, h) in enumerate(zip(points, headings, strict=True)):
        station = (float(p[0]), float(p[1]), float(h))
        for path in (dubins_paths(pose, station, radius) if towards
                     else dubins_paths(station, pose, radius)):
            out.append((i, path))
    return out


def _inside(points: np.ndarray, bounds: tuple[float, ...]) -> np.ndarray:
    x_min, x_max, y_min, y_max = bounds
    return ((points[:, 0] >= x_min) & (points[:, 0] <= x_max) & (points[:, 1] >= y_min)
            & (points[:, 1] <= y_max))


def _arc_box(arcs: np.ndarray) -> np.ndarray:
    """Each arc's bounding box (x_min, x_max, y_min, y_max): its ends, and each of its
    circle's extreme points that it passes."""
    cx, cy, r, t0, sweep = arcs.T
    t1 = t0 + sweep

    def passes(angle: float) -> np.ndarray:
        return (angle - t0) % (2.0 * np.pi) <= sweep

    cos, sin = np.stack([np.cos(t0), np.cos(t1)]), np.stack([np.sin(t0), np.sin(t1)])
    return np.column_stack([cx + r * np.where(passes(np.pi), -1.0, cos.min(0)),
                            cx + r * np.where(passes(0.0), 1.0, cos.max(0)),
                            cy + r * np.where(passes(1.5 * np.pi), -1.0, sin.min(0)),
                            cy + r * np.where(passes(0.5 * np.pi), 1.0, sin.max(0))])


@dataclass(frozen=True)
class Clearance:
    """What a Dubins path must keep clear of: the optimiser's guarded capsules, indexed
    once per seed search (tested in full, a large grid's thousands of traced edges took a
    third of a pose plan), and the bounds."""

    index: AllObstacles | GridIndex
    bounds: tuple[float, ...]

    @classmethod
    def build(cls, obstacles: np.ndarray, bounds: tuple[float, ...],
              radius: float) -> Clearance:
        """The index of ``obstacles`` for curves of turning radius ``radius``."""
        return cls(build_index(obstacles, bounds, 0.5 * radius), bounds)

    def of(self, paths: list[DubinsPath]) -> np.ndarray:
        """Which ``paths`` keep clear of the obstacles and inside the bounds: each straight
        and each arc tested exactly, all paths' pieces in two compiled passes."""
        if not paths:
            return np.zeros(0, bool)
        table = piece_table(paths)
        a, b, on_line = table.segments()
        arcs, on_arc = table.arcs()
        ok_line = (segments_clear_indexed(a, b, self.index) & _inside(a, self.bounds)
                   & _inside(b, self.bounds))
        box = _arc_box(arcs)
        ok_arc = (arcs_clear_indexed(arcs, self.index) & _inside(box[:, [0, 2]], self.bounds)
                  & _inside(box[:, [1, 3]], self.bounds))
        bad = (np.bincount(on_line, weights=~ok_line, minlength=len(paths))
               + np.bincount(on_arc, weights=~ok_arc, minlength=len(paths)))
        return bad == 0


def drivable_seed(local: Map, scene: Scene, obstacles: np.ndarray,
                  accept: Callable[[FilletEncoding], bool], max_circles: int,
                  shortest: float | None = None,
                  deadline: float | None = None) -> DrivableSeed | None:
    """The drivable seed on the normalised map ``local`` (its scene ``scene``, the
    optimiser's guarded capsules ``obstacles``); ``accept`` is the result's own test of an
    encoding's zero position, ``shortest`` the exact shortest length if known. None when no
    route exists at all.

    Each of STUBS is tried in turn until a seed verifies: a stub along a heading that
    points at an obstacle takes its length from the room the first turn has."""
    straight = _straight_seed(local, accept)
    if straight is not None:
        return straight
    radius = local.min_turning_radius
    clearance = Clearance.build(obstacles, local.bounds, radius)
    grown = grown_scene(local, scene, radius)
    route = lazy_shortest_route(local.start, local.goal, grown, local.bounds,
                                blocking(local.start, local.goal, grown.capsules), max_circles,
                                deadline=deadline).route
    # Obstacles grown by g lengthen a route that keeps its way round them by about g per
    # radian it turns: a route among the grown ones longer than that has gone another way.
    detour = shortest is not None and route is not None and (
        route.length > shortest * (1.0 + DETOUR) + GROWTH * radius * route.turning)

    @functools.cache
    def exact() -> Route | None:
        """The route among the obstacles ungrown, computed once if needed."""
        return lazy_shortest_route(local.start, local.goal, grown_scene(local, scene, 0.0),
                                   local.bounds, blocking(local.start, local.goal,
                                                          scene.capsules),
                                   max_circles, deadline=deadline).route

    @functools.cache
    def partly_grown(share: float, barred: bool) -> Route | None:
        """The route among the obstacles and walls grown by ``share`` of the radius (closed
        to gaps too narrow to drive through, yet open along aisles narrower than 2R), and
        ``barred`` behind the start and past the goal."""
        grown = grown_scene(local, scene, share * radius)
        grown = _barred(local, grown, radius) if barred else grown
        return lazy_shortest_route(local.start, local.goal, grown,
                                   shrunk_bounds(local, share * radius),
                                   blocking(local.start, local.goal, grown.capsules),
                                   max_circles, deadline=deadline).route

    links: dict[int, tuple[Route, list]] = {}

    def chain(along: Route, start: np.ndarray, goal: np.ndarray) -> tuple[float, np.ndarray] | None:
        """_along_route from these ends, the links between ``along``'s own stations drawn
        once for every stub (keyed by the route, kept alive here, from the caches above)."""
        if id(along) not in links:
            links[id(along)] = (along, _station_links(along, radius, clearance))
        return _along_route(along, radius, (*start, local.start_heading),
                            (*goal, local.goal_heading), clearance, links[id(along)][1])

    first = None
    for share in STUBS:
        stub = _stub(share, radius)
        start, goal = _stubbed(local, stub)
        candidates = [] if route is None else _grown_candidates(
            route, radius, start, goal, local.start_heading, local.goal_heading, clearance)
        if route is None or not candidates or detour:
            # A passage narrower than about 2R closes when the obstacles grow by R, yet a
            # vehicle may drive straight through it: Dubins curves along the exact route.
            if exact() is None and route is None:
                return None
            along = None if exact() is None else chain(exact(), start, goal)
            if along is not None:
                candidates.append(along)
        # The ways the exact and the fully grown routes take are not driven, or the grown
        # one went the other way round (it ignores the headings, and the joins then turn
        # the vehicle round): a route among obstacles grown less may go round where a
        # vehicle fits. Barred first; a bar can also close the only way (across a
        # neighbouring aisle nearer than 2R), so then not.
        tries = [(g, b) for g in PARTIAL_GROWTHS for b in (True, False)]
        for growth, barred in (tries if not candidates or detour
                               or _turned_round(candidates, route) else ()):
            route_in = partly_grown(growth, barred)
            along = None if route_in is None else chain(route_in, start, goal)
            if along is not None:
                candidates.append(along)
                break
        if candidates:
            candidates.sort(key=lambda c: c[0])
            seed = _verified(local, start, goal, stub, [arcs for _, arcs in candidates],
                             accept, deadline)
        else:
            arcs = _clip_route(route or exact(), 0.0, (route or exact()).length)
            detail = ("no Dubins curve from a heading to the route keeps clear" if route else
                      "the obstacles grown by the turning radius close every way, and no "
                      "chain of Dubins curves along the exact route keeps clear")
            seed = DrivableSeed(_encoding(local, start, goal, stub, arcs, ARC_SAMPLES),
                                False, detail)
        if seed.verified:
            return seed
        first = first or seed
        headless = local.start_heading is None and local.goal_heading is None
        if headless or (deadline is not None and time.perf_counter() >= deadline):
            break  # without a heading every stub gives the same ends
    out_of_time = deadline is not None and time.perf_counter() >= deadline
    if not out_of_time and (local.start_heading is not None or local.goal_heading is not None):
        return _turning_circle_seed(local, scene, clearance, accept, max_circles,
                                   deadline) or first
    return first


def _turning_circles(local: Map, clearance: Clearance, start: np.ndarray,
                     goal: np.ndarray) -> np.ndarray:
    """The centres of up to TURN_CANDIDATES turning circles (see TURN_STEP), spread apart,
    each the nearest to start and goal together as the crow flies of those left: for the
    first half, of those in a patch of neighbouring ones that has given fewer than
    TURN_PER_PATCH (while any has), then of all."""
    radius = local.min_turning_radius
    x_min, x_max, y_min, y_max = local.bounds
    step = max(TURN_STEP * radius, max(x_max - x_min, y_max - y_min) / TURN_LATTICE)
    xs = np.arange(x_min + radius, x_max - radius, step)
    ys = np.arange(y_min + radius, y_max - radius, step)
    lattice = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    rims = np.column_stack([lattice, np.full((len(lattice), 3), (radius, 0.0, 2.0 * np.pi))])
    # A rim that crosses no edge lies wholly outside an obstacle or wholly inside one: one
    # point of it tells which.
    free = (arcs_clear_indexed(rims, clearance.index)
            & ~local.inside(lattice + np.array([radius, 0.0])))
    # Neighbouring clear circles form one patch: a yard round the goal then gives a few
    # circles, not all, and a room beyond a long corridor gets its own; the rest, from
    # anywhere, reach the far side of a patch that wraps round rows of racks.
    patches = ndimage.label(free.reshape(len(ys), len(xs)), structure=np.ones((3, 3)))[0]
    centres, patch = lattice[free], patches.ravel()[free]
    crow = np.linalg.norm(centres - start, axis=1) + np.linalg.norm(centres - goal, axis=1)
    order = np.argsort(crow, kind="stable")
    centres, patch = centres[order], patch[order]
    taken: list[np.ndarray] = []
    per_patch = np.zeros(patch.max(initial=0) + 1, np.int64)
    apart = np.ones(len(centres), bool)
    while len(taken) < TURN_CANDIDATES:
        capped = apart & (per_patch[patch] < TURN_PER_PATCH)
        pool = capped if len(taken) < TURN_CANDIDATES // 2 and capped.any() else apart
        if not pool.any():
            break
        k = int(np.argmax(pool))
        taken.append(centres[k])
        per_patch[patch[k]] += 1
        apart &= np.linalg.norm(centres - centres[k], axis=1) >= TURN_SPREAD * radius
    return np.array(taken).reshape(-1, 2)


def _ways_through(local: Map, scene: Scene, start: np.ndarray, goal: np.ndarray,
                  centres: np.ndarray, max_circles: int, deadline: float | None
                  ) -> list[tuple[float, np.ndarray, Route, Route]]:
    """The TURN_TRIED turning circles of ``centres`` with the shortest exact routes from
    the start, barred behind it, to the point of the rim that faces the trip, and from
    there on to the goal, barred past it, so that they leave and arrive along the
    headings: (length, centre, there, back) each, shortest first. They are looked at
    nearest first as the crow flies: a circle whose trip that way is no shorter than the
    last kept cannot be shorter by road, so the search stops there."""
    ungrown = grown_scene(local, scene, 0.0)
    radius = local.min_turning_radius
    there_scene = _barred(replace(local, goal_heading=None), ungrown, radius)
    back_scene = _barred(replace(local, start_heading=None), ungrown, radius)

    def barred_route(a: np.ndarray, b: np.ndarray, barred: Scene) -> Route | None:
        return lazy_shortest_route(a, b, barred, local.bounds,
                                   blocking(a, b, barred.capsules), max_circles,
                                   deadline=deadline).route

    toward = 0.5 * (start + goal) - centres
    norm = np.linalg.norm(toward, axis=1, keepdims=True)
    rims = centres + radius * np.where(norm > 0.0, toward / np.where(norm > 0.0, norm, 1.0),
                                       [1.0, 0.0])
    crows = np.linalg.norm(rims - start, axis=1) + np.linalg.norm(rims - goal, axis=1)
    ways: list[tuple[float, np.ndarray, Route, Route]] = []
    for k in np.argsort(crows, kind="stable"):
        centre, rim, crow = centres[k], rims[k], float(crows[k])
        if len(ways) == TURN_TRIED and crow >= ways[-1][0]:
            break
        if deadline is not None and time.perf_counter() >= deadline:
            break
        there = barred_route(start, rim, there_scene)
        if there is None or (len(ways) == TURN_TRIED and there.length + float(
                np.linalg.norm(goal - rim)) >= ways[-1][0]):
            continue  # the way on is at least as far as the crow flies
        back = barred_route(rim, goal, back_scene)
        if back is not None:
            ways.append((there.length + back.length, centre, there, back))
            ways = sorted(ways, key=lambda way: way[0])[:TURN_TRIED]
    return ways


def _turning_circle_seed(local: Map, scene: Scene, clearance: Clearance,
                        accept: Callable[[FilletEncoding], bool], max_circles: int,
                        deadline: float | None) -> DrivableSeed | None:
    """A verified seed that turns round on a turning circle, or None: the circles of
    _ways_through in turn, the first whose chains verify."""
    radius = local.min_turning_radius
    stub = _stub(STUBS[0], radius)
    start, goal = _stubbed(local, stub)
    centres = _turning_circles(local, clearance, start, goal)
    for _, centre, there, back in _ways_through(local, scene, start, goal, centres,
                                                max_circles, deadline):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        chains = _chains_round(local, centre, there, back, start, goal, clearance, deadline)
        if chains:
            seed = _verified(local, start, goal, stub, chains, accept, deadline)
            if seed.verified:
                return seed
    return None


def _chains_round(local: Map, centre: np.ndarray, there: Route, back: Route,
                  start: np.ndarray, goal: np.ndarray, clearance: Clearance,
                  deadline: float | None) -> list[np.ndarray]:
    """The TURN_CHAINS shortest distinct chains of clear Dubins curves from the start pose
    along ``there`` to one of TURN_POSES poses along the turning circle round ``centre``,
    round it (either way) to another, and on along ``back`` to the goal pose: arcs each,
    shortest first (those found by ``deadline``)."""
    radius = local.min_turning_radius

    def late() -> bool:
        return deadline is not None and time.perf_counter() >= deadline

    angles = np.linspace(-np.pi, np.pi, TURN_POSES, endpoint=False)
    rim = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    links_there = _station_links(there, radius, clearance)
    links_back = None
    memo_there: dict = {}
    memo_back: dict = {}
    found = []
    for sense in (1.0, -1.0):  # counter-clockwise, then clockwise
        poses = [(float(x), float(y), float(a + sense * 0.5 * np.pi))
                 for (x, y), a in zip(rim, angles, strict=True)]
        arrivals = {}
        for i, pose in enumerate(poses):
            if late():
                break
            way = _along_route(there, radius, (*start, local.start_heading), pose, clearance,
                               links_there, memo_there)
            if way is not None:
                arrivals[i] = way
        if not arrivals:  # no chain reaches the circle: the way back is not needed
            continue
        if links_back is None:
            links_back = _station_links(back, radius, clearance)
        for j, pose in enumerate(poses):
            if late():
                break
            way_back = _along_route(back, radius, pose, (*goal, local.goal_heading),
                                    clearance, links_back, memo_back)
            if way_back is None:
                continue
            for i, way_there in arrivals.items():
                sweep = sense * ((sense * (angles[j] - angles[i])) % (2.0 * np.pi))
                turn = np.array([[centre[0], centre[1], radius, angles[i], sweep]])
                found.append((way_there[0] + radius * abs(sweep) + way_back[0],
                              (way_there[1], turn[:int(sweep != 0.0)], way_back[1])))
    # The Dubins curves into a rim pose and out of one often run along the circle itself:
    # chains through neighbouring poses are then one curve, cut at different places.
    distinct: dict[bytes, np.ndarray] = {}
    for _, parts in sorted(found, key=lambda c: c[0]):
        arcs = _merged(np.concatenate(parts))
        distinct.setdefault(np.round(arcs, 9).tobytes(), arcs)
        if len(distinct) == TURN_CHAINS:
            break
    return list(distinct.values())


def _merged(arcs: np.ndarray) -> np.ndarray:
    """``arcs`` with each run of arcs that continue one another on one circle, the same way
    round, joined into one."""
    out: list[list[float]] = []
    for arc in arcs.tolist():
        if out:
            last = out[-1]
            gap = (arc[3] - last[3] - last[4] + np.pi) % (2.0 * np.pi) - np.pi
            if (max(abs(arc[k] - last[k]) for k in range(3)) <= 1e-12
                    and (arc[4] > 0.0) == (last[4] > 0.0) and abs(gap) <= 1e-9):
                last[4] += arc[4]
                continue
        out.append(arc)
    return np.array(out).reshape(-1, 5)


def _turned_round(candidates: list[tuple[float, np.ndarray]], route: Route | None) -> bool:
    """Whether the shortest candidate turns more than TURNED_ROUND beyond ``route``'s own
    turning: its joins turn the vehicle round."""
    if route is None or not candidates:
        return False
    arcs = min(candidates, key=lambda c: c[0])[1]
    return float(np.abs(arcs[:, 4]).sum()) > route.turning + TURNED_ROUND


def _straight_seed(local: Map, accept: Callable[[FilletEncoding], bool]
                   ) -> DrivableSeed | None:
    """The straight line from start to goal, if its direction meets the headings (within
    the verdict's tolerance) and ``accept`` passes it: no curve is shorter. With a radius
    thousands of times the map it is the one drivable path found at all, since a Dubins
    curve bends there by less than its arcs' points, computed from a centre that far away,
    keep in their last digits."""
    if max(heading_errors(np.stack([local.start, local.goal]), local)) > HEADING_TOLERANCE:
        return None
    stub = _stub(STUBS[0], local.min_turning_radius)
    start, goal = _stubbed(local, stub)
    encoding = _encoding(local, start, goal, stub, np.zeros((0, 5)), ARC_SAMPLES)
    return DrivableSeed(encoding, True, None) if accept(encoding) else None


def _stub(share: float, radius: float) -> float:
    """A stub of ``share`` of the radius, but never of more than the (normalised) map: a
    radius of 1e5 maps made the first stub a hundred maps long, out of the bounds."""
    return share * min(radius, 1.0)


def _stubbed(local: Map, stub: float) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal moved ``stub`` along their headings (into the path), where given."""
    start, goal = local.start.copy(), local.goal.copy()
    if local.start_heading is not None:
        start = start + stub * np.array([np.cos(local.start_heading),
                                         np.sin(local.start_heading)])
    if local.goal_heading is not None:
        goal = goal - stub * np.array([np.cos(local.goal_heading), np.sin(local.goal_heading)])
    return start, goal


def _grown_candidates(route: Route, radius: float, start: np.ndarray, goal: np.ndarray,
                      hs: float | None, hg: float | None, clearance: Clearance
                      ) -> list[tuple[float, np.ndarray]]:
    """Drivable paths from the route among the grown obstacles, joined to the headings,
    and the direct Dubins curves that keep clear: (length, arcs) each."""
    points, headings, at = _stations(route, radius)
    tight = route.bends[:, 2] < radius * (1.0 - 1e-9)
    begin, end = _bend_spans(route)
    length = at[-1]
    early = tight & (begin + end < length)  # the bend's middle in the route's first half
    late = tight & ~early
    # The joins land past every tight bend of the first half and before every one of the
    # second, so that the route kept between them turns no tighter than R: a join on a
    # tight bend kept the rest of it (a rack's edge near an end, grown by less than R).
    first_ok = at >= end[early].max(initial=0.0)
    last_ok = at <= begin[late].min(initial=length)
    for limit in (OPTIONS, None):
        starts = _end_options(start, hs, points, headings, at, radius, clearance,
                              first_ok, True, limit)
        goals = _end_options(goal, hg, points, headings, at, radius, clearance,
                             last_ok, False, limit)
        # A join at station i and one at j >= i: the route runs between them.
        pairs = [(ci + (at[j] - at[i]) + cj, i, j) for i, ci, _ in starts
                 for j, cj, _ in goals if at[j] >= at[i]]
        if pairs or (len(starts) < OPTIONS and len(goals) < OPTIONS):
            break
    candidates: list[tuple[float, np.ndarray]] = []
    if pairs:
        total, i, j = min(pairs)
        arcs_i = next(a for k, _, a in starts if k == i)
        arcs_j = next(a for k, _, a in goals if k == j)
        middle = _clip_route(route, at[i], at[j])
        candidates.append((total, np.concatenate([arcs_i, middle, arcs_j]).reshape(-1, 5)))
    if hs is not None and hg is not None:
        direct = dubins_paths((*start, hs), (*goal, hg), radius)
        clear = clearance.of(direct)
        for k in np.flatnonzero(clear):
            candidates.append((direct[k].length, _arcs_of(direct[k])))
    return candidates


def _verified(local: Map, start: np.ndarray, goal: np.ndarray, stub: float,
              candidates: list[np.ndarray],
              accept: Callable[[FilletEncoding], bool], deadline: float | None) -> DrivableSeed:
    """The encoding of start -> arcs -> goal for the first of ``candidates`` (arcs each,
    shortest first) that ``accept`` passes at one of FINER's samplings; else the first's."""
    first = None
    for arcs in candidates:
        for samples in FINER:
            encoding = _encoding(local, start, goal, stub, arcs, samples)
            if first is None:
                first = encoding
            if accept(encoding):
                return DrivableSeed(encoding, True, None)
            if deadline is not None and time.perf_counter() >= deadline:
                return DrivableSeed(first, False, "the time limit ran out before a drivable "
                                    "seed passed the verdict")
    return DrivableSeed(first, False,
                        "the drivable seed failed the verdict (its chords' clearance, its "
                        "curvature or its headings) at every sampling tried")


def _station_poses(route: Route, radius: float) -> list[tuple[float, float, float]]:
    """The poses of ``route``'s stations strictly inside it (its own ends give way to the
    start and goal poses, moved by a stub, say)."""
    points, headings, at = _stations(route, radius)
    inner = (at > 0.0) & (at < _pieces(route)[1][-1])
    return [(float(x), float(y), float(h))
            for (x, y), h in zip(points[inner], headings[inner], strict=True)]


def _station_links(route: Route, radius: float,
                   clearance: Clearance) -> list[tuple[int, int, DubinsPath]]:
    """The clear Dubins links between ``route``'s inner stations, numbered from 1 as
    _along_route numbers its poses: the same whatever the end poses, so drawn once for
    all the stubs (most of the links, and of the time, on a long route)."""
    poses = _station_poses(route, radius)
    n = len(poses) + 2
    links = [(i, j, path) for i in range(1, n - 1)
             for j in range(i + 1, min(n - 1, i + 1 + LINK_SPAN))
             for path in dubins_paths(poses[i - 1], poses[j - 1], radius)]
    clear = clearance.of([path for _, _, path in links])
    return [link for link, ok in zip(links, clear, strict=True) if ok]


def _along_route(route: Route, radius: float, start: tuple, goal: tuple,
                 clearance: Clearance, inner: list[tuple[int, int, DubinsPath]],
                 memo: dict | None = None) -> tuple[float, np.ndarray] | None:
    """The length and arcs of the shortest chain of clear Dubins curves from the ``start`` pose
    through poses on ``route`` (its stations, in order) to the ``goal`` pose (a heading of
    None: the route's own direction there), or None if no chain keeps clear; ``inner`` is
    _station_links' for the route. Each station is linked to the next LINK_SPAN (a bound on
    the work along a long route), so a link can cut a bend wide where the route turns
    tighter than R; a shortest chain over the stations' order is then a shortest path in a
    graph without cycles. ``memo`` (kept by the caller for this route) holds each end
    pose's links, for chains that share one end: to every pose round a turning circle."""
    headings = _stations(route, radius)[1]
    first = headings[0] if start[2] is None else start[2]
    last = headings[-1] if goal[2] is None else goal[2]
    poses = [(float(start[0]), float(start[1]), float(first)), *_station_poses(route, radius),
             (float(goal[0]), float(goal[1]), float(last))]
    n = len(poses)

    def clear_links(pairs: list[tuple[int, int]]) -> list[tuple[int, int, DubinsPath]]:
        links = [(i, j, path) for i, j in pairs
                 for path in dubins_paths(poses[i], poses[j], radius)]
        return [link for link, ok in zip(links, clearance.of([p for _, _, p in links]),
                                         strict=True) if ok]

    def end_links(end: int) -> list[tuple[int, int, DubinsPath]]:
        """The clear links between the end pose ``end`` (0 or n - 1) and the stations."""
        key = (end, poses[end])
        if memo is None or key not in memo:
            pairs = ([(0, j) for j in range(1, min(n - 1, 1 + LINK_SPAN))] if end == 0 else
                     [(i, n - 1) for i in range(max(1, n - 1 - LINK_SPAN), n - 1)])
            found = clear_links(pairs)
            if memo is None:
                return found
            memo[key] = found
        return memo[key]

    direct = clear_links([(0, n - 1)] if n - 1 <= LINK_SPAN else [])
    cost = np.full((n, n), np.inf)
    best_path: dict[tuple[int, int], DubinsPath] = {}
    for i, j, path in end_links(0) + end_links(n - 1) + direct + inner:
        if path.length < cost[i, j]:
            cost[i, j] = path.length
            best_path[(i, j)] = path
    total = np.full(n, np.inf)
    total[0] = 0.0
    previous = np.zeros(n, dtype=np.int64)
    for j in range(1, n):
        via = total[:j] + cost[:j, j]
        previous[j] = int(np.argmin(via))
        total[j] = via[previous[j]]
    if not np.isfinite(total[-1]):
        return None
    chain, j = [], n - 1
    while j > 0:
        chain.append(_arcs_of(best_path[(int(previous[j]), j)]))
        j = int(previous[j])
    return float(total[-1]), np.concatenate(chain[::-1]).reshape(-1, 5)


def _bend_spans(route: Route) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths along ``route`` at which each bend begins and ends."""
    at = _pieces(route)[1]
    return at[1:-1:2], at[2::2]


Join = tuple[int, float, np.ndarray]  # station, length from the end to it, its arcs


def _end_options(point: np.ndarray, heading: float | None, points: np.ndarray,
                 headings: np.ndarray, at: np.ndarray, radius: float, clearance: Clearance,
                 allowed: np.ndarray,
                 is_start: bool, limit: int | None) -> list[Join]:
    """Ways to join one end to the route: the ``limit`` shortest clear ones (None: all)
    counting the route beyond the join. Without a heading, the route's own end, if
    allowed. A join that loops, or none at all, sends short manoeuvres out first (a swing
    to one side before a U-turn in an aisle), and joins from where they end."""
    end = 0 if is_start else len(at) - 1
    if heading is None and allowed[end]:
        return [(end, 0.0, np.zeros((0, 5)))]
    tries = [heading] if heading is not None else list(
        np.linspace(-np.pi, np.pi, FREE_HEADINGS, endpoint=False))
    idx = np.flatnonzero(allowed)
    idx = idx[np.argsort(np.abs(at[idx] - at[end]))][:STATIONS]
    rest = (at[-1] - at) if is_start else at
    roots = [((float(point[0]), float(point[1]), float(h)), np.zeros((0, 5)), 0.0)
             for h in tries]
    found = _joins(roots, points, headings, rest, idx, radius, clearance,
                   is_start, limit)
    if heading is not None and (not found or np.abs(found[0][2][:, 4]).sum() > LOOP):
        back = heading if is_start else heading + np.pi
        tree = _manoeuvres((float(point[0]), float(point[1]), float(back)), radius,
                           clearance)
        if not is_start:
            # Grown backwards from the goal: joined forwards, driven the other way.
            tree = [((x, y, h + np.pi), _reversed(arcs), length)
                    for (x, y, h), arcs, length in tree]
        found += _joins(tree, points, headings, rest, idx[:MANOEUVRE_STATIONS], radius,
                        clearance, is_start, limit)
    best: dict[int, Join] = {}
    for join in found:
        if join[0] not in best or join[1] < best[join[0]][1]:
            best[join[0]] = join
    return sorted(best.values(), key=lambda j: j[1] + rest[j[0]])[:limit]


def _joins(roots: list[tuple[tuple[float, float, float], np.ndarray, float]],
           points: np.ndarray, headings: np.ndarray, rest: np.ndarray, idx: np.ndarray,
           radius: float, clearance: Clearance,
           is_start: bool, limit: int | None) -> list[Join]:
    """Dubins joins from each root (a pose, the arcs driven to reach it, their length) to
    the stations ``idx``, shortest first a batch at a time, the first ``limit`` clear."""
    joins = []
    for pose, arcs, length in roots:
        for k, path in _connections(pose, points[idx], headings[idx], radius, is_start):
            joins.append((int(idx[k]), path, arcs, length))
    joins.sort(key=lambda j: j[1].length + j[3] + rest[j[0]])
    found: list[Join] = []
    # Shortest first, a batch at a time: most ends need one batch, not every join drawn.
    for b in range(0, len(joins), JOIN_BATCH):
        batch = joins[b:b + JOIN_BATCH]
        clear = clearance.of([j[1] for j in batch])
        for (i, path, arcs, length), ok in zip(batch, clear, strict=True):
            if ok and all(i != f[0] for f in found):
                own = _arcs_of(path)
                chain = np.concatenate([arcs, own] if is_start else [own, arcs])
                found.append((i, length + path.length, chain))
        if limit is not None and len(found) >= limit:
            break
    return found


def _manoeuvres(pose: tuple[float, float, float], radius: float, clearance: Clearance
                ) -> list[tuple[tuple[float, float, float],
                                                         np.ndarray, float]]:
    """Every clear chain of up to MANOEUVRE_DEPTH primitives from ``pose`` (an arc of
    MANOEUVRE_TURN either way, or a straight of R): (end pose, arcs, length)."""
    arc = MANOEUVRE_TURN * radius
    primitives = (("LSL", (arc, 0.0, 0.0)), ("RSR", (arc, 0.0, 0.0)), ("LSL", (0.0, radius, 0.0)))
    frontier = [(pose, np.zeros((0, 5)), 0.0)]
    out = []
    for _ in range(MANOEUVRE_DEPTH):
        children = [(DubinsPath(p, radius, word, lengths), arcs, length)
                    for p, arcs, length in frontier for word, lengths in primitives]
        clear = clearance.of([c[0] for c in children])
        frontier = [(path.end(), np.concatenate([arcs, _arcs_of(path)]), length + path.length)
                    for (path, arcs, length), ok in zip(children, clear, strict=True) if ok]
        out += frontier
    return out


def _reversed(arcs: np.ndarray) -> np.ndarray:
    """The same arcs driven the other way, in the other order."""
    out = arcs[::-1].copy()
    out[:, 3] += out[:, 4]
    out[:, 4] = -out[:, 4]
    return out


def _encoding(local: Map, start: np.ndarray, goal: np.ndarray, stub: float, arcs: np.ndarray,
              samples: int) -> FilletEncoding:
    """The fillet encoding whose zero position is the curve start -> ``arcs`` -> goal
    (straight stubs of length ``stub`` from the true start and to the true goal when
    headings were given)."""
    radius = local.min_turning_radius
    corners, radii, outward = [], [], []
    for cx, cy, r, t0, sweep in arcs:
        parts = max(1, int(np.ceil(abs(sweep) / MAX_CORNER - 1e-9)))
        phi = sweep / parts
        for j in range(parts):
            mid = t0 + (j + 0.5) * phi
            direction = np.array([np.cos(mid), np.sin(mid)])
            corners.append(np.array([cx, cy]) + r / np.cos(0.5 * phi) * direction)
            radii.append(r)
            outward.append(direction)
    if not corners:
        # A straight path: one corner without a turn, halfway, to move.
        corners, radii = [0.5 * (local.start + local.goal)], [radius]
        d = local.goal - local.start
        outward = [np.array([-d[1], d[0]]) / np.linalg.norm(d)]
    base = np.array(corners)
    k = len(base)
    rows, lower, upper = [], [], []
    reach = CORNER_RANGE * radius
    for i in range(k):
        ray = None
        if i == 0 and local.start_heading is not None:
            ray = np.array([np.cos(local.start_heading), np.sin(local.start_heading)])
            along = float(np.dot(base[i] - local.start, ray))
        elif i == k - 1 and local.goal_heading is not None:
            ray = -np.array([np.cos(local.goal_heading), np.sin(local.goal_heading)])
            along = float(np.dot(base[i] - local.goal, ray))
        directions = [ray] if ray is not None else [outward[i],
                                                     np.array([-outward[i][1], outward[i][0]])]
        for direction in directions:
            row = np.zeros((k, 2))
            row[i] = direction
            rows.append(row.reshape(-1))
            if ray is not None:
                lower.append(-(along - 2.0 * stub))
            else:
                lower.append(-reach)
            upper.append(reach)
    half = 0.5 * stub
    reserve = (half if local.start_heading is not None else 0.0,
               half if local.goal_heading is not None else 0.0)
    return FilletEncoding(np.array(lower), np.array(upper), base, np.array(rows),
                          np.array(radii, float), local.start.copy(), local.goal.copy(),
                          radius, reserve, samples)


def heading_stubs(path: np.ndarray, m: Map, accept: Callable[[np.ndarray], bool]) -> np.ndarray:
    """``path`` (world units) leaving and arriving along the map's headings for a robot
    that turns on the spot: a short straight stub along each heading (the shortest of
    STUB_LENGTHS of the map, under a quarter of the end segment, that ``accept`` passes),
    where it turns. The path itself if no stub passes."""
    for share in STUB_LENGTHS:
        out = [path[0]]
        if m.start_heading is not None:
            step = min(share * m.scale, 0.25 * float(np.linalg.norm(path[1] - path[0])))
            out.append(path[0] + step * np.array([np.cos(m.start_heading),
                                                  np.sin(m.start_heading)]))
        out.extend(path[1:-1])
        if m.goal_heading is not None:
            step = min(share * m.scale, 0.25 * float(np.linalg.norm(path[-1] - path[-2])))
            out.append(path[-1] - step * np.array([np.cos(m.goal_heading),
                                                   np.sin(m.goal_heading)]))
        out.append(path[-1])
        candidate = np.array(out)
        if accept(candidate):
            return candidate
    return path
