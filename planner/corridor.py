"""The route search: a corridor along the shortest route, with a verified clear start.

The paper's 1-D search fixes stations along the start-goal line and searches each node's
offset along its normal. Here the line becomes the shortest route itself (computed with a
small clearance margin): stations are spaced along its arc length, closer where it turns,
and each variable is a node's offset along the route's normal, bounded by the free space on
either side. All offsets zero is the route itself, splined; it is checked with the exact
segment test of the result and stations, or samples, are added where it fails, so the
swarm always holds one collision-free path from the first iteration.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.encoding import RouteEncoding, route_counts, route_encoding
from planner.guidance import MIN_MARGIN, near_line, scaled_margins
from planner.kernels import (
    bounds_reach,
    ray_entries,
    segment_capsule_distance_near,
    segments_clear,
)
from planner.maps import Map
from planner.objectives import TOUCH
from planner.scene import Scene, nearest_points, point_gaps, radii_clear_of
from planner.shortest import lazy_shortest_route
from planner.spatial import build_index

# Clearance margins (fractions of the map's longer side) tried for the route: tight first,
# since the tighter the route, the closer its verified start to the optimum; then wider ones
# for a spline that cannot follow so closely; then tighter ones for a route through a gap
# narrower than twice the first (down to 1e-5 of the map to spare).
ROUTE_MARGINS = (1e-4, 4e-4, 1.5e-3, 5e-3, 2.5e-5, 5e-6)
# A margin route the same way as the exact one is longer by about the margin times its
# turning (each arc a margin wider; measured within one margin of that on the generated
# maps), plus twice each lifted end's step; one longer by more than DETOUR_SLACK margins
# on top goes another way (round a disc the exact route threads past) and is kept only if
# no margin gives one that does not.
DETOUR_SLACK = 4.0
# An end point that nearly touches something steps this many margins away from it.
LIFT_STEPS = (2.0, 4.0, 8.0, 16.0)
# Near a gap narrower than the margin allows, a disc (or wall) keeps at most this share of
# the gap instead, so that the margin route still passes where the exact one does; a gap
# that would leave it less than MIN_MARGIN stays closed.
GAP_SHARE = 0.4
# A margin route's arcs are drawn with chords inside the grown rim by at most this share of
# the margin, so the polyline (and the encoding's knots on it) keeps most of the margin.
ARC_SAG = 0.25
# String pulling looks this many grid-route vertices ahead (bounds its cost).
PULL_WINDOW = 256
# Largest turn of the route between two stations, and the stations a straight route gets.
STATION_TURN = np.pi / 8
MIN_INTERVALS = 4
# How far (fraction of the map) a node may move off the route on either side.
CORRIDOR = 0.05
REFINE_ROUNDS = 8
# Samples per sample at which a failing interval is probed for the spline's own strays.
PROBE = 8


@dataclass(frozen=True)
class Corridor:
    """A verified route corridor: the route encoding and the clearance margin of its route."""

    encoding: RouteEncoding
    margin: float


@dataclass(frozen=True)
class Clearances:
    """What a margin route keeps from each capsule (``kept``, per capsule, the least it
    keeps anywhere round it) and from each wall (``walls``: x_min, x_max, y_min, y_max),
    and the obstacles it goes round (``grown``: each capsule grown by ``margin``, but a
    disc with a single narrow gap leans away from it, so that only the side facing the gap
    comes closer)."""

    kept: np.ndarray
    walls: np.ndarray
    grown: Scene


def clearances(local: Map, scene: Scene, near: np.ndarray, margin: float) -> Clearances:
    """``margin`` everywhere, except at the open gaps next to a capsule of the mask ``near``
    (those the exact route was found among): both sides of such a gap, and a wall, keep at
    most GAP_SHARE of it, so the margin narrows only where the exact route may squeeze
    through. Gaps between two edges of one polygon or grid component are not counted: most
    lie across the obstacle's inside. A disc with one such gap to another disc or a wall
    keeps ``margin`` elsewhere: grown by it but moved away from the gap by the difference,
    its rim facing the gap keeps the share, and more the farther round it, so a route round
    it needs no finer spline than before. Memory O(near x capsules), in blocks; time
    that of the capsules near each (planner.spatial's index)."""
    capsules = scene.capsules
    n = len(capsules)
    keep, walls = np.full(n, margin), np.full(4, margin)
    tight = np.zeros(n, int)  # narrow gaps per capsule
    away = np.zeros((n, 2))  # unit vector from the narrowest gap's other side (discs)
    leans = np.zeros(n, bool)  # that other side is a disc or a wall
    idx = np.flatnonzero(near)
    radii = capsules[:, 4]
    is_disc = np.arange(n) < scene.discs

    def usable(gap: np.ndarray) -> np.ndarray:
        share = GAP_SHARE * gap
        return np.where(share >= MIN_MARGIN, share, np.inf)

    x_min, x_max, y_min, y_max = local.bounds
    normals = np.array([(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)])  # out of each wall
    lo = np.minimum(capsules[:, :2], capsules[:, 2:4])
    hi = np.maximum(capsules[:, :2], capsules[:, 2:4])
    to_walls_all = np.stack([lo[:, 0] - x_min, x_max - hi[:, 0], lo[:, 1] - y_min,
                             y_max - hi[:, 1]], axis=1) - radii[:, None]
    block = max(1, 1_000_000 // max(1, n))
    # Only gaps whose share is under the margin count: wider ones (inf from the index) are
    # never kept, counted tight, nor leaned from.
    reach = float(radii.max(initial=0.0)) + margin / GAP_SHARE
    index = build_index(capsules, local.bounds, reach, reach)
    for k in range(0, len(idx), block):
        part = idx[k:k + block]
        rows = np.arange(len(part))
        between = segment_capsule_distance_near(capsules[part, :2], capsules[part, 2:4],
                                                index).T
        between -= radii[part, None] + radii[None, :]
        between[scene.group[part, None] == scene.group[None, :]] = np.inf
        to_walls = usable(to_walls_all[part])
        between = usable(between)
        # The considered capsule's own gaps, to any capsule or wall.
        both = np.concatenate([between, to_walls], axis=1)
        nearest = both.argmin(axis=1)
        keep[part] = np.minimum(keep[part], both[rows, nearest])
        tight[part] = (both < margin).sum(axis=1)
        to_disc = nearest < scene.discs
        offset = capsules[np.minimum(nearest, n - 1), :2] - capsules[part, :2]
        toward = np.where(to_disc[:, None], offset, normals[np.maximum(nearest - n, 0)])
        away[part] = -_unit(toward)
        leans[part] = to_disc | (nearest >= n)
        # The other side of each gap, when it is not a considered capsule itself.
        other = ~near
        column = between.argmin(axis=0)
        share = between[column, np.arange(n)]
        narrower = other & (share < keep)
        keep[narrower] = share[narrower]
        tight[other] += (between[:, other] < margin).sum(axis=0)
        lean = capsules[np.arange(n), :2] - capsules[part[column], :2]
        away[narrower] = _unit(lean[narrower])
        leans[narrower] = is_disc[part[column]][narrower]
        walls = np.minimum(walls, to_walls.min(axis=0))
    grown = capsules.copy()
    one = (tight == 1) & is_disc & leans
    grown[:, 4] += np.where(one, margin, keep)
    shift = away[one] * (margin - keep[one])[:, None]
    grown[one, :2] += shift
    grown[one, 2:4] += shift
    return Clearances(keep, walls, scene.with_capsules(grown))


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` scaled to length 1 (a zero row stays zero)."""
    size = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(size > 0.0, size, 1.0)


def grown_capsules(local: Map, scene: Scene, margin: float | np.ndarray) -> Scene:
    """The scene grown by ``margin`` (one, or one per capsule), but never over start or
    goal: a capsule that nearly touches an end point grows by at most half its clearance
    from it."""
    grown = scene.capsules.copy()
    grown[:, 4] = radii_clear_of(scene.capsules, np.stack([local.start, local.goal]), margin)
    return scene.with_capsules(grown)


def shrunk_bounds(local: Map, margin: float | np.ndarray,
                  clamp: bool = True) -> tuple[float, float, float, float]:
    """The bounds moved in by ``margin`` (one, or x_min, x_max, y_min, y_max's); with
    ``clamp``, each wall by at most half its distance to an end."""
    x_min, x_max, y_min, y_max = local.bounds
    margins = [float(m) for m in np.broadcast_to(margin, 4)]
    if clamp:
        ends = np.stack([local.start, local.goal])
        gaps = (ends[:, 0] - x_min, x_max - ends[:, 0], ends[:, 1] - y_min, y_max - ends[:, 1])
        margins = [min(m, 0.5 * float(gap.min())) for m, gap in zip(margins, gaps, strict=True)]
    return x_min + margins[0], x_max - margins[1], y_min + margins[2], y_max - margins[3]


def initial_stations(line: np.ndarray, count: int | None = None) -> np.ndarray:
    """Arc-length stations along the polyline ``line``: at most STATION_TURN of turning and
    a quarter of the length between two; exactly ``count`` interior ones if given."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    turn = np.concatenate([[0.0], np.cumsum(turns(line)), [0.0]])
    turn[-1] = turn[-2]
    # A progress measure mixing length and turning; equal steps of it are the stations.
    progress = MIN_INTERVALS * s / s[-1] + turn / STATION_TURN
    steps = count + 1 if count is not None else max(MIN_INTERVALS, int(np.ceil(progress[-1])))
    stations = np.interp(np.linspace(0.0, progress[-1], steps + 1), progress, s)
    return distinct(stations)


def distinct(stations: np.ndarray) -> np.ndarray:
    """Sorted stations without near-duplicates (the spline needs increasing knots)."""
    stations = np.unique(stations)
    keep = np.concatenate([[True], np.diff(stations) > 1e-9 * stations[-1]])
    keep[-1] = True
    out = stations[keep]
    return out if len(out) < 2 or out[-2] < out[-1] - 1e-9 * out[-1] else np.delete(out, -2)


def free_offsets(points: np.ndarray, normals: np.ndarray, capsules: np.ndarray,
                 bounds: tuple[float, float, float, float],
                 cap: float) -> tuple[np.ndarray, np.ndarray]:
    """How far each point may move along -normal and +normal before it enters an obstacle
    or leaves the bounds (at most ``cap``): the per-node range of the route search."""
    # Both ways in one pass: the rows along -normal, then those along +normal.
    at, ways = np.concatenate([points, points]), np.concatenate([-1.0 * normals, normals])
    reach = bounds_reach(at, ways, bounds, cap)
    if len(capsules):
        reach = np.minimum(reach, ray_entries(at, ways, capsules, cap))
    return -reach[:len(points)], reach[len(points):]


def lifted(local: Map, p: np.ndarray, capsules: np.ndarray, margin: float) -> np.ndarray | None:
    """A point a few margins from the end point ``p``, straight away from the obstacles and
    walls that ``p`` nearly touches, clear of all capsules grown by ``margin``; ``p`` itself
    if it is clear already, None if no such step leaves cleanly."""
    inner = shrunk_bounds(local, margin, clamp=False)

    def fits(q: np.ndarray) -> bool:
        inside = inner[0] <= q[0] <= inner[1] and inner[2] <= q[1] <= inner[3]
        return inside and bool(np.all(point_gaps(q, capsules)[0] >= margin))

    if fits(p):
        return p
    nearest = nearest_points(p, capsules)
    away = p - nearest
    dist = np.linalg.norm(away, axis=1)
    near = dist - capsules[:, 4] < 2.0 * margin
    direction = (away[near] / np.where(dist[near] > 0, dist[near], 1.0)[:, None]).sum(axis=0)
    x_min, x_max, y_min, y_max = local.bounds
    for gap, normal in ((p[0] - x_min, (1, 0)), (x_max - p[0], (-1, 0)),
                        (p[1] - y_min, (0, 1)), (y_max - p[1], (0, -1))):
        if gap < 2.0 * margin:
            direction = direction + normal
    size = np.linalg.norm(direction)
    if size < 1e-9:
        return None
    direction = direction / size
    for step in margin * np.array(LIFT_STEPS):
        q = p + step * direction
        if fits(q) and segments_clear(p[None], q[None], capsules, TOUCH)[0]:  # p may touch a rim
            return q
    return None


def margin_route(local: Map, scene: Scene, first: np.ndarray, margin: float,
                 max_circles: int) -> tuple[np.ndarray, np.ndarray] | None:
    """A polyline from start to goal keeping ``margin`` from obstacles and walls, and the
    arc lengths of the points where it left an end point that nearly touched something.

    An end point that nearly touches an obstacle or wall first steps straight away from it,
    so the route's first and last legs leave in a clear direction; if no step leaves
    cleanly, the obstacles near that end grow by less instead. The route is the lazy exact
    one among the grown obstacles, starting from the mask ``first``; near the gaps it
    squeezes through, the margin narrows (``clearances``).
    """
    keep = clearances(local, scene, first, margin)
    sagitta = ARC_SAG * keep.kept
    start = lifted(local, local.start, scene.capsules, margin)
    goal = lifted(local, local.goal, scene.capsules, margin)
    if start is None or goal is None:
        lazy = lazy_shortest_route(local.start, local.goal,
                                   grown_capsules(local, scene, keep.kept),
                                   shrunk_bounds(local, keep.walls), first, max_circles, sagitta)
        return None if lazy.route is None else (lazy.route.polyline, np.zeros(0))
    lazy = lazy_shortest_route(start, goal, keep.grown, shrunk_bounds(local, keep.walls, False),
                               first, max_circles, sagitta)
    if lazy.route is None:
        return None
    line = lazy.route.polyline
    lifts = []
    if start is not local.start:
        line = np.concatenate([[local.start], line])
        lifts.append(float(np.linalg.norm(start - local.start)))
    if goal is not local.goal:
        line = np.concatenate([line, [local.goal]])
    total = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
    if goal is not local.goal:
        lifts.append(total - float(np.linalg.norm(goal - local.goal)))
    return line, np.array(lifts)


def verified_encoding(local: Map, line: np.ndarray, lifts: np.ndarray, obstacles: np.ndarray,
                      samples_per_segment: int, clear: Callable[[np.ndarray], np.ndarray],
                      nodes: int | None, max_nodes: int,
                      max_samples: int) -> RouteEncoding | None:
    """The route encoding whose zero offsets ``clear`` accepts, refining it where it does
    not; None if it cannot within ``max_nodes`` free nodes and ``max_samples`` samples.

    ``clear(path)`` returns a boolean per dense segment of the local ``path``; the knots at
    arc lengths ``lifts`` may also move along the route. A failing interval gets a station
    in its middle while free nodes are left (unless ``nodes`` fixes them), then twice its
    samples. If that fails with ``nodes`` free, the refinement starts again and tells
    the two faults apart: an interval whose spline is clear at PROBE times its samples
    only has chords cutting a rim, and gets twice the samples; the others get a station.
    Fewer nodes that way, but splitting everywhere measured better on the generated maps,
    where both work.
    """
    # With ``nodes`` given no station is added, so a second pass would repeat the first.
    for probe in (False,) if nodes is not None else (False, True):
        encoding = _refined(local, line, lifts, obstacles, samples_per_segment, clear, nodes,
                            max_nodes, max_samples, probe)
        if encoding is not None:
            return encoding
    return None


def _refined(local: Map, line: np.ndarray, lifts: np.ndarray, obstacles: np.ndarray,
             samples_per_segment: int, clear: Callable[[np.ndarray], np.ndarray],
             nodes: int | None, max_nodes: int, max_samples: int,
             probe: bool) -> RouteEncoding | None:
    # Lifted end points bring a station each; a count given includes them.
    count = None if nodes is None else nodes - len(lifts)
    if count is not None and count < 0:
        return None
    stations = distinct(np.union1d(initial_stations(line, count), lifts))
    if len(stations) - 2 > max_nodes:
        return None
    boost = np.ones(len(stations) - 1, int)
    for _ in range(REFINE_ROUNDS + 1):
        counts = route_counts(stations, samples_per_segment) * boost
        if counts.sum() + 1 > max_samples:
            return None
        encoding = _ranged_encoding(local, line, stations, counts, lifts, obstacles)
        ok = clear(encoding.decode(np.zeros((1, len(encoding.lower))))[0])
        if ok.all():
            return encoding
        bad = _intervals(encoding, ~ok)
        room = 0 if nodes is not None else max_nodes - (len(stations) - 2)
        # Spline knots must stay distinct: an interval this short is not split.
        splittable = bad[np.diff(stations)[bad] > 1e-8 * stations[-1]]
        if probe:  # at most PROBE times max_samples, for one path
            denser = counts.copy()
            denser[bad] *= PROBE
            fine = _ranged_encoding(local, line, stations, denser, lifts, obstacles)
            strays = _intervals(fine, ~clear(fine.decode(np.zeros((1, len(fine.lower))))[0]))
            splittable = np.intersect1d(splittable, strays)
        split = splittable[:room]
        doubled = np.zeros(len(boost), bool)  # the bad intervals not split
        doubled[bad] = True
        doubled[split] = False
        boost[doubled] *= 2
        stations = np.insert(stations, split + 1, 0.5 * (stations[split] + stations[split + 1]))
        boost = np.insert(boost, split + 1, boost[split])
    return None


def _ranged_encoding(local: Map, line: np.ndarray, stations: np.ndarray, counts: np.ndarray,
                     lifts: np.ndarray, obstacles: np.ndarray) -> RouteEncoding:
    encoding = route_encoding(local, line, stations, counts, lifts)
    lower, upper = free_offsets(encoding.points[encoding.var_knot], encoding.directions,
                                obstacles, local.bounds, CORRIDOR)
    return encoding.with_ranges(lower, upper)


def _intervals(encoding: RouteEncoding, segments: np.ndarray) -> np.ndarray:
    """The intervals between stations that hold the dense segments in the mask."""
    return np.unique(np.searchsorted(encoding.knot_index, np.flatnonzero(segments),
                                     side="right") - 1)


def route_margins(local: Map) -> list[float]:
    """ROUTE_MARGINS for ``local``, shrunk on a short trip (trip_scale), at least MIN_MARGIN."""
    return scaled_margins(ROUTE_MARGINS, local)


def pinched(local: Map, scene: Scene, first: np.ndarray, reach: np.ndarray | None,
            max_circles: int, deadline: float | None = None) -> bool:
    """Whether every way from start to goal passes a gap of less than MIN_MARGIN to spare,
    which no margin route opens: no route is left among the obstacles grown by that much
    (less near start and goal, so that an end touching a rim stays outside). On a grid
    whose cells lie exactly a robot's diameter apart (a door three cells wide for a robot
    1.5 cells in radius), the only ways pass where the robot touches both sides.
    ``first`` and ``reach`` are the exact search's masks (planner.guidance)."""
    reach = np.ones(len(scene.capsules), bool) if reach is None else reach
    capsules = scene.capsules.copy()
    gap = point_gaps(np.stack([local.start, local.goal]), capsules).min(axis=0)
    capsules[:, 4] += np.minimum(MIN_MARGIN, np.maximum(0.5 * gap, 0.0))
    lazy = lazy_shortest_route(local.start, local.goal, scene.with_capsules(capsules).subset(reach),
                               local.bounds, first[reach], max_circles, deadline=deadline)
    return lazy.complete and lazy.route is None


def route_corridor(local: Map, scene: Scene, *, first: np.ndarray, obstacles: np.ndarray,
                   samples_per_segment: int,
                   clear: Callable[[np.ndarray], np.ndarray], nodes: int | None,
                   max_nodes: int, max_discs: int, shortest: float, max_samples: int,
                   deadline: float | None = None) -> Corridor | None:
    """The route corridor on ``local`` that verifies, from the first margin whose route runs
    the way of the exact one (of length ``shortest``), else the shortest that verifies;
    None if none does.

    ``first`` masks the capsules of ``scene`` (the inflated obstacles) the exact route was
    found among (the margin routes start from them), ``obstacles`` are the optimiser's
    capsules (for the node ranges). Past
    ``deadline`` (time.perf_counter) no further margin is tried.
    """
    detour: tuple[float, Corridor] | None = None
    for margin in route_margins(local):
        if deadline is not None and time.perf_counter() >= deadline:
            break
        route = margin_route(local, scene, first, margin, max_discs)
        if route is None:
            continue
        line, lifts = route
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        if detour is not None and length >= detour[0]:
            continue
        encoding = verified_encoding(local, line, lifts, obstacles, samples_per_segment,
                                     clear, nodes, max_nodes, max_samples)
        if encoding is None:
            continue
        same_way = margin * (turns(line).sum() + DETOUR_SLACK + 2 * LIFT_STEPS[-1] * len(lifts))
        if length <= shortest + same_way:
            return Corridor(encoding, margin)
        detour = (length, Corridor(encoding, margin))
    return None if detour is None else detour[1]


def turns(line: np.ndarray) -> np.ndarray:
    """The absolute turn at each inner vertex of the polyline ``line``, in radians."""
    heading = np.unwrap(np.arctan2(*np.diff(line, axis=0).T[::-1]))
    return np.abs(np.diff(heading))


def pulled(line: np.ndarray, capsules: np.ndarray, margin: float) -> np.ndarray:
    """The polyline ``line`` with corners cut wherever a straight leg keeps ``margin`` from
    every capsule (string pulling): a grid route becomes a few legs that round the obstacles."""
    grown = capsules.copy()
    grown[:, 4] += margin
    out, i = [line[0]], 0
    while i < len(line) - 1:
        ahead = line[i + 1:i + 1 + PULL_WINDOW]
        clear = segments_clear(np.broadcast_to(line[i], ahead.shape), ahead, grown)
        blocked = np.flatnonzero(~clear)
        step = max(1, int(blocked[0]) if len(blocked) else len(ahead))
        i += step
        out.append(line[i])
    return np.array(out)


def grid_corridor(local: Map, scene: Scene, *, grid: np.ndarray, obstacles: np.ndarray,
                  samples_per_segment: int, clear: Callable[[np.ndarray], np.ndarray],
                  max_nodes: int, clearance: float, max_samples: int) -> Corridor | None:
    """A route corridor along the grid route ``grid`` (a polyline), string-pulled with each
    margin below the grid's own ``clearance`` in turn, or None if none verifies. Only the
    obstacles near the grid route count for the pulling; the check is against all."""
    capsules = scene.capsules
    near = near_line(grid, capsules, 4.0 * max(ROUTE_MARGINS))
    for margin in (m for m in ROUTE_MARGINS if m < clearance):
        line = pulled(grid, capsules[near], margin)
        encoding = verified_encoding(local, line, np.zeros(0), obstacles, samples_per_segment,
                                     clear, None, max_nodes, max_samples)
        if encoding is not None:
            return Corridor(encoding, margin)
    return None
