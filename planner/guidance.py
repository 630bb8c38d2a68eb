"""Route guidance: the exact shortest route as a yardstick, and what it tells the optimiser.

When the route search (planner.corridor) cannot be used, the route decides the 1-D or 2-D
search (1-D only when the route never runs backwards along the start-goal axis) and their
``auto`` node count (more nodes for more wraps around discs), and warm-starts part of the
population with spline nodes laid along a route that keeps a small margin, so that the
swarm starts in the right corridor of a cluttered map.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from planner.encoding import Encoding, FrameEncoding, path_samples, route_path_samples
from planner.geometry import to_frame
from planner.kernels import compiled, polyline_gaps
from planner.maps import Map
from planner.scene import Scene, point_gaps
from planner.shortest import Route, blocking, lazy_shortest_route, raster_chain
from planner.spatial import build_index

# Margins (fractions of the map's longer side, times trip_scale) tried for the warm start's
# route, widest first; one that is not 0 is at least MIN_MARGIN.
WARM_MARGINS = (5e-3, 1e-3, 0.0)
# Start and goal closer than SHORT_ROUTE (a fraction of the map) shrink the margins, and the
# jitter round the warm start, in proportion (trip_scale); but a margin that is not 0 is
# never below MIN_MARGIN, four times the optimiser's clearance guard (planner.problem).
SHORT_ROUTE, MIN_MARGIN = 0.1, 4e-7
# Auto node counts: the 1-D and 2-D searches stop at 12 (more only slowed them on
# tests/hard_maps.py); the route search takes as many as its route needs, up to 256 (a
# grid maze's route of 86 turns needed 215).
MIN_NODES, MAX_PAPER_AUTO_NODES, MAX_AUTO_NODES = 3, 12, 256
# While a route corridor is refined its dense samples may grow to this many times a route
# encoding's usual most (the maze above needed 1,900 of them).
ROUTE_SAMPLE_GROWTH = 4
GRID_ROUTE_CELLS = 512
MAX_ROUTE_CELLS = 2048
# Most discs the exact search may need where no grid route focuses it (the
# reference_max_obstacles a client sets otherwise): office grids with stray cells whose
# doors a grid route misses needed 482 and 666 corners, in 0.08 and 0.47 s CPU.
GRIDLESS_MAX_DISCS = 1000
# Maps of more circles than this (or than the cap, if fewer) are first cut down along a
# grid route: unfocused, tests/generated_maps.py's dead-end (518) took 1.32 s, not 0.88.
FOCUS_ABOVE = 400
# A grid cell of the default grid is free when its centre is this far (a quarter cell)
# outside every disc.
GRID_CLEARANCE = 0.25 / GRID_ROUTE_CELLS


@dataclass(frozen=True)
class Guidance:
    status: str  # "exact", "skipped" or "no_path"
    detail: str | None
    route: Route | None
    warm_route: Route | None
    considered: np.ndarray | None = None  # mask of the capsules the exact route was found among
    reach: np.ndarray | None = None  # mask of the capsules a path no longer than known can meet


def guide(local: Map, scene: Scene, max_obstacles: int,
          warm: bool = True, deadline: float | None = None) -> Guidance:
    """Shortest routes on the normalised map ``local`` among the inflated obstacles of
    ``scene`` (in the same units).

    The exact route is found among as few obstacles as it needs (planner.shortest's lazy
    search), starting from those across the straight line. A large map (more than
    FOCUS_ABOVE circles, or than ``max_obstacles``) is first cut down to the obstacles a
    short path can reach: a path no longer than a known clear one (the
    grid route) stays inside the ellipse with foci start and goal, and the obstacles near
    that grid route are where the search starts (those across the straight line, among
    all of them, when the grid finds no clear route). If the exact route needs more than
    ``max_obstacles`` circles (discs and corners; GRIDLESS_MAX_DISCS without a grid
    route), the exact yardstick is skipped and the grid route, if any, guides.
    ``warm`` adds the warm start's route (``with_warm_route``) to an exact answer. A search
    still running at ``deadline`` (time.perf_counter) is skipped too.
    """
    capsules = scene.capsules
    reach = np.ones(len(capsules), bool)
    first = blocking(local.start, local.goal, capsules)
    grid, cap = None, max_obstacles
    if len(scene.circles) > min(max_obstacles, FOCUS_ABOVE):
        cells = route_cells(local)
        grid = grid_route(local, capsules, cells)
        near = _within_reach(local, scene, grid)
        if near is not None:
            reach = near
            first = reach & near_line(grid.polyline, capsules, 2.0 / cells, stride=1)
        else:
            # No clear grid route (aisles narrower than a cell, say): the search runs
            # among all the obstacles, from those across the straight line. Unfocused,
            # each of its rounds may add a band of them, so it stops sooner.
            cap = min(max_obstacles, GRIDLESS_MAX_DISCS)
    lazy = lazy_shortest_route(local.start, local.goal, scene.subset(reach), local.bounds,
                               first[reach], cap, deadline=deadline)
    if lazy.late:
        return Guidance("skipped", "the exact shortest path was not found within the "
                        "plan's time limit", None, grid)
    if not lazy.complete:
        return Guidance("skipped", f"the exact shortest path is computed among at most "
                        f"{cap} obstacles (discs and corners); this map has "
                        f"{len(scene.circles)} and the route needs more of them", None, grid)
    considered = np.zeros(len(capsules), bool)
    considered[np.flatnonzero(reach)[lazy.considered]] = True
    route = lazy.route
    if route is None:
        return Guidance("no_path", "no collision-free path exists between start and goal "
                        "among the inflated obstacles within the bounds", None, None,
                        considered)
    exact = Guidance("exact", None, route, route, considered, reach)
    return with_warm_route(local, scene, exact) if warm else exact


def with_warm_route(local: Map, scene: Scene, guidance: Guidance) -> Guidance:
    """``guidance`` (an exact one) with its warm start's route: the shortest route that keeps the
    widest margin of WARM_MARGINS that still lets one through, else the exact route."""
    near = scene.subset(guidance.reach)
    first = guidance.considered[guidance.reach]
    ends = np.stack([local.start, local.goal])
    for margin in scaled_margins(WARM_MARGINS, local):
        grown = near.grown(margin)
        if np.any(point_gaps(ends, grown.capsules) < 0.0):
            continue
        lazy = lazy_shortest_route(local.start, local.goal, grown, local.bounds, first,
                                   len(grown.circles))
        if lazy.route is not None:
            return replace(guidance, warm_route=lazy.route)
    return guidance


def trip_scale(local: Map) -> float:
    """What margins and jitter of the map's scale are multiplied by on the normalised map
    ``local``: 1, or less where start and goal are closer than SHORT_ROUTE. A margin of the
    map's scale dwarfs a short trip's discs and sends it the long way round: with start and
    goal 1e-3 of the map apart round a disc, the 2-D search came back 24 times the
    shortest."""
    straight = float(np.hypot(*(local.goal - local.start)))
    return min(1.0, straight / SHORT_ROUTE)


def scaled_margins(margins: tuple[float, ...], local: Map) -> list[float]:
    """``margins`` (fractions of the map) times trip_scale, each that is not 0 at least
    MIN_MARGIN, in order and without repeats (on a very short trip several floor to one)."""
    scale = trip_scale(local)
    return list(dict.fromkeys(max(m * scale, MIN_MARGIN) if m else 0.0 for m in margins))


def near_line(line: np.ndarray, capsules: np.ndarray, band: float,
              stride: int = 8) -> np.ndarray:
    """Mask of the capsules (or discs) that come within ``band`` of the polyline ``line``
    (and perhaps a few more): measured against every ``stride``-th vertex's chord, with the
    band widened by how far the skipped vertices can lie from it."""
    if not len(capsules):
        return np.zeros(0, bool)
    keep = np.unique(np.concatenate([np.arange(0, len(line), stride), [len(line) - 1]]))
    coarse = line[keep]
    legs = np.linalg.norm(np.diff(line, axis=0), axis=1)
    slack = float(np.add.reduceat(legs, keep[:-1]).max()) if len(keep) > 1 else 0.0
    if len(coarse) == 1:
        coarse = np.concatenate([coarse, coarse])
    capsules = np.asarray(capsules)
    radii = capsules[:, -1]
    # A grid route has thousands of short legs: each is measured against the capsules
    # near it, not against all in the line's bounding box.
    ends = np.concatenate([coarse, capsules[:, :-1].reshape(-1, 2)])
    box = (*(float(v) for v in (ends[:, 0].min(), ends[:, 0].max())),
           *(float(v) for v in (ends[:, 1].min(), ends[:, 1].max())))
    index = build_index(capsules, box, 0.0, band + slack)
    return polyline_gaps(coarse, index) < radii + band + slack


def _within_reach(local: Map, scene: Scene, route: Route | None) -> np.ndarray | None:
    """Mask of the capsules that a path no longer than ``route`` can touch, if it is clear."""
    if route is None:
        return None
    line = route.polyline
    half = 0.5 * float(np.linalg.norm(np.diff(line, axis=0), axis=1).max())
    index = build_index(scene.capsules, local.bounds, half)
    if index.stats(line[:-1], line[1:]).depth.any():
        return None
    gaps = point_gaps(np.stack([local.start, local.goal]), scene.capsules)
    return gaps.sum(axis=0) <= route.length * (1.0 + 1e-9)


def grid_route(local: Map, capsules: np.ndarray,
               cells: int = GRID_ROUTE_CELLS) -> Route | None:
    """A shortest 8-connected route over grid cells clear of every obstacle, or None.

    A cell is free when its centre is at least r + a quarter cell from each capsule's
    segment: moves between free neighbours may graze a rim by a fraction of a cell, which
    the optimiser, warm-started near the route, then clears.
    """
    x_min, x_max, y_min, y_max = local.bounds
    size = max(x_max - x_min, y_max - y_min) / cells
    cols = max(1, int(np.ceil((x_max - x_min) / size)))
    rows = max(1, int(np.ceil((y_max - y_min) / size)))
    grow = capsules[:, 4] + 0.25 * size
    low = np.minimum(capsules[:, :2], capsules[:, 2:4])
    high = np.maximum(capsules[:, :2], capsules[:, 2:4])
    lo = np.floor((low - grow[:, None] - [x_min, y_min]) / size).astype(np.int64)
    hi = np.floor((high + grow[:, None] - [x_min, y_min]) / size).astype(np.int64)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, [cols - 1, rows - 1])
    blocked = np.zeros(cols * rows, np.bool_)
    _rasterise(np.ascontiguousarray(capsules, float), lo, hi, float(x_min), float(y_min),
               float(size), grow, cols, blocked)

    def cell_of(p: np.ndarray) -> int:
        i = min(cols - 1, max(0, int((p[0] - x_min) / size)))
        j = min(rows - 1, max(0, int((p[1] - y_min) / size)))
        return j * cols + i

    source, target = cell_of(local.start), cell_of(local.goal)
    blocked[[source, target]] = False
    found = raster_chain(blocked, cols, size, source, target)
    if found is None:
        return None
    chain = np.array(found[1])
    inner = np.stack([x_min + (chain % cols + 0.5) * size,
                      y_min + (chain // cols + 0.5) * size], axis=1)[1:-1]
    line = np.concatenate([[local.start], inner, [local.goal]])
    length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
    return Route(length, line, 0, 0.0)


@compiled
def _rasterise(capsules, lo, hi, x_min, y_min, size, grow, cols, blocked):
    """Mark each cell of capsule i's rectangle lo[i]..hi[i] whose centre is nearer than
    grow[i] to its segment, in numpy's arithmetic of scene.nearest_points and a norm."""
    for i in range(capsules.shape[0]):
        ax, ay = capsules[i, 0], capsules[i, 1]
        dx, dy = capsules[i, 2] - ax, capsules[i, 3] - ay
        len2 = dx * dx + dy * dy
        for iy in range(lo[i, 1], hi[i, 1] + 1):
            cy = y_min + (iy + 0.5) * size
            for ix in range(lo[i, 0], hi[i, 0] + 1):
                cx = x_min + (ix + 0.5) * size
                t = ((cx - ax) * dx + (cy - ay) * dy) / (len2 if len2 > 0 else 1.0)
                t = min(max(t, 0.0), 1.0)
                ex, ey = cx - (ax + t * dx), cy - (ay + t * dy)
                if math.sqrt(ex * ex + ey * ey) < grow[i]:
                    blocked[iy * cols + ix] = True


def route_cells(local: Map) -> int:
    """Cells across the grid route's raster: GRID_ROUTE_CELLS, or as fine as the map's own
    occupancy grid up to MAX_ROUTE_CELLS, so that its narrowest doors stay open."""
    if local.grid is None:
        return GRID_ROUTE_CELLS
    x_min, x_max, y_min, y_max = local.bounds
    across = max(x_max - x_min, y_max - y_min) / local.grid.resolution
    return int(np.clip(np.ceil(across), GRID_ROUTE_CELLS, MAX_ROUTE_CELLS))


def auto_path_samples(samples_per_segment: int) -> int:
    """Most dense samples per path of the 1-D and 2-D searches with ``nodes: "auto"``, for
    the service's limit per agent. The route search's are bounded per path instead
    (``route_sample_budget``): its fitness walks one path at a time, so they cost memory
    once, not once per agent."""
    return path_samples(MAX_PAPER_AUTO_NODES, samples_per_segment)


def route_sample_budget(samples_per_segment: int) -> int:
    """Most dense samples a route corridor with ``nodes: "auto"`` may grow to."""
    return ROUTE_SAMPLE_GROWTH * route_path_samples(MAX_AUTO_NODES, samples_per_segment)


def runs_forward(route: Route, start: np.ndarray, theta: float) -> bool:
    """Whether the route's X' coordinate never decreases (a 1-D encoding can follow it)."""
    x = to_frame(route.polyline, start, theta)[:, 0]
    return bool(np.all(np.diff(x) >= -1e-9))


def auto_nodes(guidance: Guidance, obstacle_count: int) -> int:
    """Free spline nodes for the route: three, two more per disc it wraps, one per quarter
    turn; measured on tests/hard_maps.py, where more nodes only slowed the search."""
    route = guidance.warm_route
    if route is None or guidance.route is None:  # a grid route knows no arcs
        return MIN_NODES if obstacle_count < 10 else 2 * MIN_NODES
    wanted = 3 + 2 * route.arcs + int(route.turning / (np.pi / 2))
    return int(np.clip(wanted, MIN_NODES, MAX_PAPER_AUTO_NODES))


def route_position(route: Route, encoding: Encoding) -> np.ndarray | None:
    """The wolf position whose spline nodes lie on ``route``, or None if it cannot."""
    line = route.polyline
    if isinstance(encoding, FrameEncoding):
        if not runs_forward(route, encoding.start, encoding.theta):
            return None
        local = to_frame(line, encoding.start, encoding.theta)
        x, order = np.maximum.accumulate(local[:, 0]), np.arange(len(line))
        keep = np.concatenate([[True], np.diff(x) > 0])
        return np.interp(encoding.stations[1:-1], x[keep], local[order[keep], 1])
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    t = encoding.stations[1:-1]
    nodes = np.stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])], axis=1)
    return nodes.ravel()


def jittered_rows(position: np.ndarray, count: int, spread: float,
                  rng: np.random.Generator) -> np.ndarray:
    """``count`` wolves around ``position``: the first on it, the rest jittered."""
    rows = np.repeat(position[None], count, axis=0)
    rows[1:] += rng.normal(0.0, spread, size=rows[1:].shape)
    return rows


def warm_up() -> None:
    """Compile (or load from the cache) the grid route's rasteriser for the types it passes."""
    corners = np.zeros((1, 2), np.int64)
    _rasterise(np.array([[0.5, 0.5, 0.5, 0.5, 0.1]]), corners, corners, 0.0, 0.0, 1.0,
               np.array([0.35]), 1, np.zeros(1, np.bool_))
