"""An independent yardstick for polygon and grid maps, built on shapely, not on the planner.

``collides(map, path)`` checks a polyline against the inflated obstacles exactly (shapely's
distances to the closed polygons and cell squares, the discs' in closed form), with a
tolerance of ``TOL`` times the map's size.

``estimate(map)`` brackets the shortest collision-free length between two visibility-graph
routes. The lower one goes round the obstacles buffered by R with ``QUAD_SEGS`` chords per
quarter circle (GEOS): the straight parts are exact, the chords' ends lie on (or, measured,
up to 7.6e-5 R inside) the rounded corners, and as GEOS rounds a corner's chord count to a
whole number a chord may span 1.5 theta (theta the quarter circle over QUAD_SEGS), cutting
up to R (1 - cos(0.75 theta)), 1.7e-4 R at 64 chords, into the corner. So the region lies
inside the true inflated one and its route is no longer than the true shortest. The upper
one adds round every polygon and cell corner, and makes every disc, a regular polygon whose
edges touch the true circle from outside: the region holds the true one, and its route is
no shorter than the true shortest. tests/unit/test_generated_shapes.py measures both
regions' outlines against the exact obstacles; the bracket's width on a map is what the
chords cost its route, at most about twice their depth per radian the route turns. Maps with
many corners get fewer chords (``Estimate.quad_segs``), a wider bracket.
"""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import LineString, Point, Polygon

TOL = 1e-9  # the checker's tolerance, relative to the map's size
# A point robot keeps this much of the map's size from polygons and cells (docs/maps.md),
# so that two cells touching at a corner do not let a path through.
POINT_ROBOT = 1e-7
QUAD_SEGS = 64
# Past this many graph nodes the quadratic tangent search would take more than seconds.
MAX_NODES = 12_000
MIN_QUAD_SEGS = 8


@dataclass(frozen=True)
class Scene:
    """A map's obstacles in coordinates moved by ``-offset`` (the bounds' centre), so that
    maps far from the origin keep their digits."""

    offset: np.ndarray
    box: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max, moved
    robot: float
    scale: float
    keep: float  # what the robot keeps from polygons and cells: its radius, or POINT_ROBOT
    start: np.ndarray
    goal: np.ndarray
    discs: np.ndarray  # (n, 3): x, y, r, moved
    pieces: np.ndarray  # shapely polygons: the map's polygons and the occupied cells' row runs
    tree: shapely.STRtree


def grid_cells(grid: dict) -> np.ndarray:
    """The grid's occupied cells as an (H, W) bool array, row 0 the bottom row."""
    data = grid["data"]
    if isinstance(data, str):
        values = np.frombuffer(base64.b64decode(data), dtype=np.int8).astype(int)
    else:
        values = np.asarray(data, dtype=int)
    values = values.reshape(grid["height"], grid["width"])
    occupied = values >= grid.get("occupied_thresh", 65)
    if grid.get("unknown", "occupied") == "occupied":
        occupied |= values == -1
    return occupied


def _cell_runs(grid: dict, offset: np.ndarray) -> np.ndarray:
    """One box per run of occupied cells along a row (exactly the union of their squares)."""
    occupied = grid_cells(grid)
    res = float(grid["resolution"])
    ox, oy = np.asarray(grid["origin"], float) - offset
    padded = np.zeros((occupied.shape[0], occupied.shape[1] + 2), bool)
    padded[:, 1:-1] = occupied
    edges = np.diff(padded.astype(np.int8), axis=1)
    rows, first = np.nonzero(edges == 1)
    _, after = np.nonzero(edges == -1)  # row-major order pairs each run's start and end
    return shapely.box(ox + first * res, oy + rows * res, ox + after * res, oy + (rows + 1) * res)


def _bounds(m: dict) -> tuple[float, float, float, float]:
    if "bounds" in m:
        b = m["bounds"]
        return float(b["x_min"]), float(b["x_max"]), float(b["y_min"]), float(b["y_max"])
    g = m["grid"]
    ox, oy = map(float, g["origin"])
    return ox, ox + g["width"] * g["resolution"], oy, oy + g["height"] * g["resolution"]


def scene(m: dict) -> Scene:
    """The map's obstacles as shapely geometry, moved near the origin."""
    x0, x1, y0, y1 = _bounds(m)
    offset = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    discs, polygons = [], []
    for o in m.get("obstacles", []):
        if o.get("type", "circle") == "polygon":
            polygons.append(Polygon(np.asarray(o["points"], float) - offset))
        else:
            discs.append((o["x"] - offset[0], o["y"] - offset[1], o["r"]))
    pieces = np.array(polygons, dtype=object)
    if m.get("grid"):
        pieces = np.concatenate([pieces, _cell_runs(m["grid"], offset)])
    return Scene(offset=offset, box=(x0 - offset[0], x1 - offset[0], y0 - offset[1],
                                     y1 - offset[1]),
                 robot=float(m["robot_radius"]), scale=max(x1 - x0, y1 - y0),
                 keep=max(float(m["robot_radius"]), POINT_ROBOT * max(x1 - x0, y1 - y0)),
                 start=np.asarray(m["start"], float) - offset,
                 goal=np.asarray(m["goal"], float) - offset,
                 discs=np.asarray(discs, float).reshape(-1, 3), pieces=pieces,
                 tree=shapely.STRtree(pieces))


def _segment_distances(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each point ``c`` (k, 2) to the nearest of the segments a-b (n, 2)."""
    d = b - a
    length2 = np.maximum((d * d).sum(axis=1), 1e-300)
    t = np.clip(((c[:, None, :] - a[None]) * d[None]).sum(axis=2) / length2, 0.0, 1.0)
    nearest = a[None] + t[..., None] * d[None]
    return np.hypot(*(c[:, None, :] - nearest).transpose(2, 0, 1)).min(axis=1)


def clearance(s: Scene, point) -> float:
    """How far ``point`` (moved coordinates) lies outside the inflated obstacles."""
    p = np.asarray(point, float)
    best = np.inf
    if len(s.discs):
        best = float((np.hypot(*(s.discs[:, :2] - p).T) - s.discs[:, 2]).min()) - s.robot
    if len(s.pieces):
        q = Point(p)
        best = min(best, float(q.distance(s.pieces[s.tree.nearest(q)])) - s.keep)
    return best


def collides(m: dict, path) -> bool:
    """Whether the polyline ``path`` comes closer than robot_radius - TOL * size to an
    obstacle (a point robot: POINT_ROBOT * size to a polygon or cell, TOL * size less), or
    leaves the bounds by more than TOL * size."""
    s = scene(m)
    pts = np.asarray(path, float).reshape(-1, 2) - s.offset
    tol = TOL * s.scale
    x0, x1, y0, y1 = s.box
    if (np.any(pts[:, 0] < x0 - tol) or np.any(pts[:, 0] > x1 + tol)
            or np.any(pts[:, 1] < y0 - tol) or np.any(pts[:, 1] > y1 + tol)):
        return True
    a, b = (pts[:-1], pts[1:]) if len(pts) > 1 else (pts, pts)
    if len(s.discs) and np.any(_segment_distances(a, b, s.discs[:, :2]) - s.discs[:, 2]
                               < s.robot - tol):
        return True
    if not len(s.pieces):
        return False
    line = LineString(pts) if len(pts) > 1 else Point(pts[0])
    return len(s.tree.query(line, predicate="dwithin", distance=s.keep - tol)) > 0


@dataclass(frozen=True)
class Estimate:
    """The shortest length's bracket, or why there is none.

    ``status``: "path" (both routes found: lower <= shortest <= upper), "no_path" (not even
    the lower route: the true inflated region seals the goal off too), "uncertain" (only the
    lower route: a gap narrower than the chords' depth), "skipped" (``reason`` says why).
    """

    status: str
    lower: float | None = None
    upper: float | None = None
    path: np.ndarray | None = None  # the lower route, in map coordinates
    reason: str | None = None
    nodes: int = 0
    quad_segs: int = QUAD_SEGS
    seconds: float = 0.0


def region(s: Scene, quad_segs: int, upper: bool = False) -> shapely.Geometry:
    """The inflated obstacles as polygons, clipped a little outside the bounds: the lower
    region (GEOS's buffer: straight parts exact, chords inside the rounded corners) or the
    upper one (that, plus round every corner and as every disc a 4 quad_segs-gon whose
    edges touch the true circle from outside)."""
    widen = widening(quad_segs) if upper else 1.0
    parts = []
    if len(s.pieces):
        # Tolerance 0 drops only the collinear vertices where cell runs meet along a wall.
        union = shapely.simplify(shapely.unary_union(s.pieces), 0.0)
        parts.append(union.buffer(s.keep, quad_segs=quad_segs))
        if upper:  # a reflex corner's circle lies within its two edges' strips
            corners = shapely.points(_corners(union)[0])
            parts += list(shapely.buffer(corners, s.keep * widen, quad_segs=quad_segs))
    if len(s.discs):
        parts += list(shapely.buffer(shapely.points(s.discs[:, :2]),
                                     (s.discs[:, 2] + s.robot) * widen, quad_segs=quad_segs))
    x0, x1, y0, y1 = s.box
    margin = 0.01 * s.scale
    clip = shapely.box(x0 - margin, y0 - margin, x1 + margin, y1 + margin)
    return shapely.intersection(shapely.unary_union(parts), clip) if parts else Polygon()


def _corners(region: shapely.Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The region's convex boundary vertices with their two ring neighbours."""
    points, before, after = [], [], []
    for poly in getattr(region, "geoms", [region]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        poly = shapely.geometry.polygon.orient(poly, 1.0)  # interior on the left of every ring
        for ring in (poly.exterior, *poly.interiors):
            p = np.asarray(ring.coords)[:-1]
            prev, nxt = np.roll(p, 1, axis=0), np.roll(p, -1, axis=0)
            a, b = p - prev, nxt - p
            turn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
            keep = turn > 0
            points.append(p[keep])
            before.append(prev[keep])
            after.append(nxt[keep])
    if not points:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(points), np.concatenate(before), np.concatenate(after)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.hypot(v[:, 0], v[:, 1])
    return v / np.where(length > 0, length, 1.0)[:, None]


@numba.njit(cache=True)
def _tangent_pairs(nodes: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The node pairs i < j whose line keeps both ring neighbours of i on one side and
    both of j on one side (a shortest route only leaves or meets a corner along such a
    line); ``before`` and ``after`` are unit vectors to the neighbours, and sides within
    1e-12 of the line count as either."""
    n = len(nodes)
    out = np.empty((max(16, 8 * n), 2), np.int64)
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            dx, dy = nodes[j, 0] - nodes[i, 0], nodes[j, 1] - nodes[i, 1]
            a = dx * before[i, 1] - dy * before[i, 0]
            b = dx * after[i, 1] - dy * after[i, 0]
            eps = 1e-24 * (dx * dx + dy * dy)
            if a * b < 0 and a * a > eps and b * b > eps:
                continue
            a = dx * before[j, 1] - dy * before[j, 0]
            b = dx * after[j, 1] - dy * after[j, 0]
            if a * b < 0 and a * a > eps and b * b > eps:
                continue
            if count == len(out):
                grown = np.empty((2 * len(out), 2), np.int64)
                grown[:count] = out
                out = grown
            out[count, 0], out[count, 1] = i, j
            count += 1
    return out[:count]


def _route(s: Scene, area: shapely.Geometry) -> tuple[str, float | None, np.ndarray | None,
                                                         int]:
    """The shortest polyline from start to goal outside ``region``'s interior, in the box."""
    shapely.prepare(area)
    for p in (s.start, s.goal):
        if area.contains_properly(Point(p)):
            return "end inside", None, None, 0
    corner, before, after = _corners(area)
    x0, x1, y0, y1 = s.box
    inside = ((corner[:, 0] >= x0) & (corner[:, 0] <= x1) & (corner[:, 1] >= y0)
              & (corner[:, 1] <= y1))
    corner, before, after = corner[inside], before[inside], after[inside]
    # Start and goal are nodes 0 and 1: points without neighbours, every direction tangent.
    nodes = np.concatenate([[s.start, s.goal], corner])
    before = np.concatenate([[s.start, s.goal], before])
    after = np.concatenate([[s.start, s.goal], after])
    n = len(nodes)
    if n > MAX_NODES:
        return f"{n} graph nodes (over {MAX_NODES})", None, None, n
    pairs = _tangent_pairs(nodes, _unit(before - nodes), _unit(after - nodes))
    lines = shapely.linestrings(np.stack([nodes[pairs[:, 0]], nodes[pairs[:, 1]]], axis=1))
    visible = ~shapely.relate_pattern(area, lines, "T********")
    pairs = pairs[visible]
    lengths = np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1)
    graph = coo_matrix((lengths, (pairs[:, 0], pairs[:, 1])), shape=(n, n)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return "no route", None, None, n
    chain = [1]
    while chain[-1] != 0:
        chain.append(pred[chain[-1]])
    return "route", float(dist[1]), nodes[chain[::-1]] + s.offset, n


def widening(quad_segs: int) -> float:
    """A 4 quad_segs-gon of this radius over R has its edges' midpoints at R."""
    return 1 / np.cos(np.pi / 4 / quad_segs)


def estimate(m: dict) -> Estimate:
    """Bracket the shortest collision-free length from start to goal (see the module's
    docstring); the lower bound's route is returned as ``path``."""
    t0 = time.perf_counter()
    s = scene(m)
    q = QUAD_SEGS
    lower = region(s, q)
    corners = len(_corners(lower)[0])
    if corners > MAX_NODES:  # fewer chords: a wider bracket, seconds instead of minutes
        q = max(MIN_QUAD_SEGS, int(0.9 * q * MAX_NODES / corners))
        lower = region(s, q)
    inner = _route(s, lower)
    if inner[1] is None:
        status = "skipped" if "nodes" in inner[0] or "inside" in inner[0] else "no_path"
        return Estimate(status, reason=inner[0], nodes=inner[3], quad_segs=q,
                        seconds=time.perf_counter() - t0)
    outer = _route(s, region(s, q, upper=True))
    status = "path" if outer[1] is not None else "uncertain"
    return Estimate(status, lower=inner[1], upper=outer[1], path=inner[2],
                    reason=None if outer[1] is not None else f"upper route: {outer[0]}",
                    nodes=inner[3], quad_segs=q, seconds=time.perf_counter() - t0)


@lru_cache(maxsize=256)
def _cached(key: str) -> Estimate:
    import json

    return estimate(json.loads(key))


def shortest_estimate(m: dict) -> float | None:
    """The lower bound of ``estimate`` when a route exists, else None."""
    import json

    e = _cached(json.dumps(m, sort_keys=True))
    return e.lower if e.status == "path" else None
