"""The exact shortest path among inflated obstacles: tangent segments and arcs, as a graph.

Among static obstacles in a convex field whose inflated union is bounded by straight
pieces and circular arcs (discs, and polygons and cells with round corners: see
planner.scene), a shortest path is a chain of tangent segments (start/goal to circle,
circle to circle) and arcs along the circles. Every candidate segment and every arc is
checked exactly against every capsule of the scene and against the walls. Dijkstra over
the graph then gives the length.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from planner.kernels import (
    arcs_clear_indexed,
    compiled,
    inlined,
    pair_tangents,
    points_clear_of,
    polyline_gaps,
    segment_capsule_distance,
    segments_clear,
    segments_clear_indexed,
)
from planner.scene import GRID, SMALL_GROUP, Scene, as_scene
from planner.spatial import AllObstacles, GridIndex, build_index

TWO_PI = 2.0 * np.pi
# Rounds of the lazy search after which it takes every obstacle, if they fit its cap.
WHOLE_AFTER = 3
# Arcs are drawn as chords at most this angle apart (finer where a sagitta bound asks).
ARC_STEP = np.pi / 32
# A capsule this much nearer the lazy route than its radius and the chords' depth is in reach.
NEAR_SLACK = 1e-9
# The slack a segment may touch a rim with (shortest_route's tol).
TOL = 1e-9


@dataclass(frozen=True)
class Route:
    """A shortest route: its length, and a dense polyline of it (arcs sampled).

    ``bends`` holds its arcs in order, one row (cx, cy, r, t0, sweep) each: the circle,
    the angle of the arc's first point seen from the centre, and the signed sweep
    (counter-clockwise positive); straight segments join start, bends and goal.
    """

    length: float
    polyline: np.ndarray
    arcs: int
    turning: float
    bends: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))


@compiled
def _end_tangents(start, goal, centres, radii, a, b, from_start):
    """The candidate segments from start and goal: row 0 the straight one (start to goal),
    then, for start and then goal, the tangent points on every circle (x, y) ``centres`` of
    ``radii`` of both signs: n with n . d/|d| = r/|d|, d the point less the centre. Fills
    a and b (1 + 4 m, 2) and ``from_start`` (whether a row's a is the start)."""
    m = centres.shape[0]
    a[0], b[0], from_start[0] = start, goal, True
    row = 1
    for end in range(2):
        px, py = (start[0], start[1]) if end == 0 else (goal[0], goal[1])
        for sign in (1.0, -1.0):
            for k in range(m):
                a[row, 0], a[row, 1], from_start[row] = px, py, end == 0
                dx, dy = px - centres[k, 0], py - centres[k, 1]
                dist = math.sqrt(dx * dx + dy * dy)
                if dist == 0.0:  # the end on a centre: no tangent, as numpy's nan says
                    b[row, 0] = b[row, 1] = math.nan
                else:
                    c = radii[k] / dist
                    ux, uy = dx / dist, dy / dist
                    s = sign * math.sqrt(max(1.0 - c * c, 0.0))
                    # c u + s perp, perp = (-uy, ux); the second sign's is c u - |s| perp
                    b[row, 0] = centres[k, 0] + radii[k] * (c * ux + s * -uy)
                    b[row, 1] = centres[k, 1] + radii[k] * (c * uy + s * ux)
                row += 1


def _arcs(points: np.ndarray, point_circle: np.ndarray, circles: np.ndarray,
          index: AllObstacles | GridIndex, bounds: tuple[float, float, float, float],
          tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The free arcs between angularly consecutive points of each circle (clear of the
    capsules of ``index``), as node pairs u < v sorted by (u, v), with the signed sweep
    from u to v (counter-clockwise positive).
    Of two arcs between the same pair (a circle with two points), the shorter is kept, the
    first found on a tie."""
    on = np.flatnonzero(point_circle >= 0)
    if not len(on):
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    rel = points[on] - circles[point_circle[on], :2]
    angles = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), TWO_PI)
    order = np.lexsort((angles, point_circle[on]))
    on, angles = on[order], angles[order]
    owner = point_circle[on]
    # Each point's counter-clockwise neighbour on its circle (the first one after the last).
    first = np.concatenate([[True], owner[1:] != owner[:-1]])
    last = np.concatenate([owner[1:] != owner[:-1], [True]])
    nxt = np.arange(len(on)) + 1
    group_first = np.maximum.accumulate(np.where(first, np.arange(len(on)), 0))
    nxt[last] = group_first[last]
    pairs = nxt != np.arange(len(on))
    u, v, t0 = on[pairs], on[nxt[pairs]], angles[pairs]
    span = np.mod(angles[nxt[pairs]] - t0, TWO_PI)
    c = circles[point_circle[u]]
    arcs = np.column_stack([c, t0, span])
    free = _arcs_inside(arcs, bounds, tol)
    free[free] = arcs_clear_indexed(arcs[free], index, tol)
    u, v, sweep = u[free], v[free], span[free]
    flip = u > v
    u, v = np.where(flip, v, u), np.where(flip, u, v)
    sweep = np.where(flip, -sweep, sweep)
    order = np.lexsort((np.abs(sweep), v, u))  # stable: a tie keeps the first found
    u, v, sweep = u[order], v[order], sweep[order]
    keep = np.ones(len(u), bool)
    keep[1:] = (u[1:] != u[:-1]) | (v[1:] != v[:-1])
    return u[keep], v[keep], sweep[keep]


def _outside_own(points: np.ndarray, circle: np.ndarray, capsules: np.ndarray,
                 adjacent: np.ndarray, tol: float) -> np.ndarray:
    """Per point on ``circle`` (-1: none): whether it keeps clear of the capsules that end on
    that circle (to ``tol``), as the full segment test would find."""
    owners = np.where(circle[:, None] >= 0, adjacent[np.maximum(circle, 0)], -1)
    return points_clear_of(points, owners, capsules, tol)


def _arcs_inside(arcs: np.ndarray, bounds: tuple[float, float, float, float],
                 tol: float) -> np.ndarray:
    """Per arc (cx, cy, r, t0, sweep): whether it stays within the bounds (to ``tol``): its
    extreme points are its ends and the circle's axis points that lie on it."""
    out = np.empty(len(arcs), np.bool_)
    _arcs_inside_kernel(np.ascontiguousarray(arcs, np.float64), *(float(v) for v in bounds),
                        float(tol), out)
    return out


@compiled
def _arcs_inside_kernel(arcs, x_min, x_max, y_min, y_max, tol, out):
    for k in range(arcs.shape[0]):
        cx, cy, r, t0, sweep = arcs[k, 0], arcs[k, 1], arcs[k, 2], arcs[k, 3], arcs[k, 4]
        if math.isnan(sweep):  # numpy's min and max of a nan are nan, which fails the test
            out[k] = False
            continue
        e0, e1 = t0 + 0.0, t0 + sweep
        x0, x1 = cx + r * math.cos(e0), cx + r * math.cos(e1)
        y0, y1 = cy + r * math.sin(e0), cy + r * math.sin(e1)
        x_lo, x_hi, y_lo, y_hi = min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1)
        if (0.0 - t0) % TWO_PI <= sweep:
            x_hi = cx + r
        if (math.pi / 2 - t0) % TWO_PI <= sweep:
            y_hi = cy + r
        if (math.pi - t0) % TWO_PI <= sweep:
            x_lo = cx - r
        if (1.5 * math.pi - t0) % TWO_PI <= sweep:
            y_lo = cy - r
        out[k] = (x_lo >= x_min - tol and x_hi <= x_max + tol
                  and y_lo >= y_min - tol and y_hi <= y_max + tol)


def shortest_chain(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, nodes: int,
                   source: int, target: int) -> tuple[float, list[int]] | None:
    """The length and the nodes, source first, of a shortest path from ``source`` to
    ``target`` in the undirected graph of ``nodes`` nodes whose edges join rows[k] and
    cols[k] at weights[k] (of parallel edges the lightest counts); None if none joins them.

    Dijkstra with a binary heap, compiled: scipy's csgraph needs a sparse matrix, whose
    construction and checks cost more than the search on a route's graph of some thirty
    nodes (0.2 of a small plan's 0.8 ms per exact route)."""
    pred = np.empty(nodes, np.int64)
    length = _dijkstra(np.asarray(rows, np.int64), np.asarray(cols, np.int64),
                       np.asarray(weights, float), nodes, source, target, pred)
    return _chain(length, pred, source, target)


def raster_chain(blocked: np.ndarray, cols: int, size: float, source: int,
                 target: int) -> tuple[float, list[int]] | None:
    """shortest_chain on the 8-connected raster of cells ``blocked`` (row-major, ``cols``
    a row, cells ``size`` across): moves between free neighbours, size long along an axis
    and hypot(1, 1) size on a diagonal. The neighbours are visited in the order their
    edges would be listed direction by direction (right, up, up-right, down-right), so the
    chain is shortest_chain's on that edge list to the bit; without the list, a raster of
    4 million cells costs its own few arrays, not a gigabyte of edges."""
    pred = np.empty(len(blocked), np.int64)
    length = _raster_dijkstra(np.ascontiguousarray(blocked, np.bool_), int(cols),
                              float(np.hypot(1.0, 0.0) * size), float(np.hypot(1.0, 1.0) * size),
                              int(source), int(target), pred)
    return _chain(length, pred, source, target)


def _chain(length: float, pred: np.ndarray, source: int,
           target: int) -> tuple[float, list[int]] | None:
    """A Dijkstra's answer: the length and the nodes from ``source`` to ``target``."""
    if not np.isfinite(length):
        return None
    chain = [target]
    while chain[-1] != source:
        chain.append(int(pred[chain[-1]]))
    return float(length), chain[::-1]


@inlined
def _pop(heap_d, heap_u, size):
    """The root (distance, node) of a binary heap's first ``size`` entries, removed, and the
    heap's new size."""
    d, u = heap_d[0], heap_u[0]
    size -= 1
    last_d, last_u, i = heap_d[size], heap_u[size], 0
    while 2 * i + 1 < size:  # sift the last entry down from the root
        c = 2 * i + 1
        if c + 1 < size and heap_d[c + 1] < heap_d[c]:
            c += 1
        if heap_d[c] >= last_d:
            break
        heap_d[i], heap_u[i] = heap_d[c], heap_u[c]
        i = c
    heap_d[i], heap_u[i] = last_d, last_u
    return d, u, size


@inlined
def _push(heap_d, heap_u, size, d, u):
    """(d, u) sifted up into the heap of ``size`` entries: its arrays (twice as long when
    they were full) and its new size."""
    if size == heap_d.shape[0]:
        grown_d, grown_u = np.empty(2 * size + 1), np.empty(2 * size + 1, np.int64)
        grown_d[:size], grown_u[:size] = heap_d, heap_u
        heap_d, heap_u = grown_d, grown_u
    i = size
    while i > 0 and heap_d[(i - 1) // 2] > d:
        heap_d[i], heap_u[i] = heap_d[(i - 1) // 2], heap_u[(i - 1) // 2]
        i = (i - 1) // 2
    heap_d[i], heap_u[i] = d, u
    return heap_d, heap_u, size + 1


@compiled
def _dijkstra(rows, cols, weights, nodes, source, target, pred):
    """The distance from ``source`` to ``target`` (inf if unreached), with ``pred`` filled
    for every node settled on the way (see shortest_chain)."""
    edges = rows.shape[0]
    first = np.zeros(nodes + 1, np.int64)  # the adjacency lists, both ways, as CSR
    for e in range(edges):
        first[rows[e] + 1] += 1
        first[cols[e] + 1] += 1
    for u in range(nodes):
        first[u + 1] += first[u]
    fill = first[:-1].copy()
    other, weight = np.empty(2 * edges, np.int64), np.empty(2 * edges)
    for e in range(edges):
        u, v = rows[e], cols[e]
        other[fill[u]], weight[fill[u]] = v, weights[e]
        fill[u] += 1
        other[fill[v]], weight[fill[v]] = u, weights[e]
        fill[v] += 1
    dist, done, heap_d, heap_u, size = _search_from(nodes, source, pred)
    while True:
        d, u, size = _settle(done, heap_d, heap_u, size)
        if u < 0 or u == target:
            break
        for k in range(first[u], first[u + 1]):
            v, through = other[k], d + weight[k]
            if through < dist[v]:
                dist[v], pred[v] = through, u
                heap_d, heap_u, size = _push(heap_d, heap_u, size, through, v)
    return dist[target]


@inlined
def _search_from(nodes, source, pred):
    """Dijkstra's start: the distances (0 at ``source``), the settled flags, ``pred``
    cleared, and a binary heap of (distance, node) holding the source, whose stale entries
    _settle skips."""
    dist = np.full(nodes, np.inf)
    done = np.zeros(nodes, np.bool_)
    pred[:] = -1
    heap_d, heap_u = np.empty(nodes + 1), np.empty(nodes + 1, np.int64)
    dist[source] = 0.0
    heap_d, heap_u, size = _push(heap_d, heap_u, 0, 0.0, source)
    return dist, done, heap_d, heap_u, size


@inlined
def _settle(done, heap_d, heap_u, size):
    """The nearest node not settled yet, off the heap and settled now: its distance, itself
    (-1 once the heap is empty) and the heap's new size."""
    while size:
        d, u, size = _pop(heap_d, heap_u, size)
        if not done[u]:
            done[u] = True
            return d, u, size
    return np.inf, -1, 0


# A raster cell's neighbours in the order grid_route's edge list gave them (see
# raster_chain): left, right, down, up, down-left, up-right, down-right, up-left.
_STEP_X = (-1, 1, 0, 0, -1, 1, 1, -1)
_STEP_Y = (0, 0, -1, 1, -1, 1, -1, 1)


@compiled
def _raster_dijkstra(blocked, cols, axis, diagonal, source, target, pred):
    """_dijkstra on the raster of raster_chain, its edges found as it goes."""
    nodes = blocked.shape[0]
    rows = nodes // cols
    dist, done, heap_d, heap_u, size = _search_from(nodes, source, pred)
    while True:
        d, u, size = _settle(done, heap_d, heap_u, size)
        if u < 0 or u == target:
            break
        gx, gy = u % cols, u // cols
        for k in range(8):
            x, y = gx + _STEP_X[k], gy + _STEP_Y[k]
            if x < 0 or x >= cols or y < 0 or y >= rows:
                continue
            v = y * cols + x
            if blocked[v]:
                continue
            through = d + (axis if k < 4 else diagonal)
            if through < dist[v]:
                dist[v], pred[v] = through, u
                heap_d, heap_u, size = _push(heap_d, heap_u, size, through, v)
    return dist[target]


def shortest_route(start: np.ndarray, goal: np.ndarray, circles: np.ndarray,
                   bounds: tuple[float, float, float, float], tol: float = TOL,
                   max_sagitta: float | np.ndarray = np.inf,
                   capsules: np.ndarray | None = None,
                   adjacent: np.ndarray | None = None,
                   pairs: tuple[np.ndarray, ...] | None = None,
                   index: AllObstacles | GridIndex | None = None) -> Route | None:
    """Shortest collision-free route from start to goal that bends on ``circles`` (x, y, r)
    and keeps clear of ``capsules`` (ax, ay, bx, by, r; default: the circles as discs), or
    None if there is none.

    ``tol`` is the slack (in map units) allowed when a segment touches a rim it is tangent to.
    The polyline's chords of an arc lie inside the rim by at most ``max_sagitta`` (one
    bound, or one per circle). ``adjacent`` (circles, k) lists the capsules that end on
    each circle (-1 for none): a tangent point inside one of them is dropped before the
    full test (most of a polygon corner's circle lies inside its two edges). ``pairs``, if
    given, are the clear tangents between the circles, as ``clear_pairs`` gives them;
    ``index``, if given, is build_index's of the capsules.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    discs = np.asarray(circles, float).reshape(-1, 3)
    if capsules is None:
        capsules = np.column_stack([discs[:, :2], discs[:, :2], discs[:, 2]])
    m = len(discs)
    if m == 0:
        clear = segments_clear(start[None], goal[None], capsules, tol)[0]
        return Route(float(np.linalg.norm(goal - start)), np.stack([start, goal]), 0, 0.0) \
            if clear else None
    centres, radii = discs[:, :2], discs[:, 2]
    sagittas = np.broadcast_to(np.asarray(max_sagitta, float), (m,))

    # Candidate segments as (point a, point b, disc of a or -1, disc of b or -1); whether
    # a is the start is kept, not found again by comparing points.
    a, b = np.empty((1 + 4 * m, 2)), np.empty((1 + 4 * m, 2))
    from_start = np.empty(1 + 4 * m, np.bool_)
    _end_tangents(start, goal, np.ascontiguousarray(centres), np.ascontiguousarray(radii), a, b,
                  from_start)
    da = np.full(1 + 4 * m, -1)
    db = np.concatenate([[-1], np.tile(np.arange(m), 4)])
    x_min, x_max, y_min, y_max = bounds
    inside = lambda p: ((p[:, 0] >= x_min - tol) & (p[:, 0] <= x_max + tol)  # noqa: E731
                        & (p[:, 1] >= y_min - tol) & (p[:, 1] <= y_max + tol))
    owners = adjacent if adjacent is not None else np.full((m, 1), -1)
    ends_free = inside(a) & inside(b) & _outside_own(b, db, capsules, owners, tol)
    a, b, da, db = a[ends_free], b[ends_free], da[ends_free], db[ends_free]
    from_start = from_start[ends_free]
    # Most candidates run far across the map: each is tested against the capsules near it.
    index = build_index(capsules, bounds, 0.0) if index is None else index
    free = segments_clear_indexed(a, b, index, tol)
    pa, pb, pi, pj, _ = pairs if pairs is not None else clear_pairs(discs, owners, capsules,
                                                                     index, bounds, tol)
    a, b = np.concatenate([a[free], pa]), np.concatenate([b[free], pb])
    da, db = np.concatenate([da[free], pi]), np.concatenate([db[free], pj])
    # Only candidates' a ends are the start (the pairs' a ends lie on circles); their b
    # ends off a circle are the goal. ``ends`` below is a, then b.
    is_start = np.concatenate([from_start[free], np.zeros(len(pa) + len(b), np.bool_)])

    # Graph nodes: 0 = start, 1 = goal, then every kept tangent point.
    ends = np.concatenate([a, b])
    end_disc = np.concatenate([da, db])
    on_disc = end_disc >= 0
    n_pts = int(on_disc.sum())
    node = np.empty(len(ends), int)
    node[~on_disc] = np.where(is_start[~on_disc], 0, 1)
    node[on_disc] = 2 + np.arange(n_pts)
    points = np.concatenate([[start, goal], ends[on_disc]])
    point_disc = np.concatenate([[-1, -1], end_disc[on_disc]])
    half = len(a)

    arc_u, arc_v, arc_sweep = _arcs(points, point_disc, discs, index, bounds, tol)
    rows = np.concatenate([node[:half], arc_u])
    cols = np.concatenate([node[half:], arc_v])
    weights = np.concatenate([np.linalg.norm(b - a, axis=1),
                              radii[point_disc[arc_u]] * np.abs(arc_sweep)])
    n_nodes = len(points)
    # Parallel segments between the same two nodes keep the shortest.
    order = np.lexsort((weights, cols, rows))
    r_, c_, w_ = rows[order], cols[order], weights[order]
    first = np.ones(len(r_), bool)
    first[1:] = (r_[1:] != r_[:-1]) | (c_[1:] != c_[:-1])
    found = shortest_chain(r_[first], c_[first], w_[first], n_nodes, 0, 1)
    if found is None:
        return None
    length, chain = found
    arc_key = arc_u * n_nodes + arc_v  # sorted: _arcs returns the arcs in this order
    polyline, arcs, turning, bends = [points[0]], 0, 0.0, []
    step = arc_step(radii, sagittas)  # per circle, in one call rather than one per arc
    for u, v in zip(chain[:-1], chain[1:], strict=True):
        # Two points of one disc are joined only by an arc (segments join different discs);
        # two tangent points that coincide, by an arc of no sweep, which is no turn.
        sweep = 0.0
        if point_disc[u] >= 0 and point_disc[u] == point_disc[v]:
            lo, hi = min(u, v), max(u, v)
            sweep = float(arc_sweep[np.searchsorted(arc_key, lo * n_nodes + hi)])
            sweep = sweep if u == lo else -sweep
        if sweep != 0.0:
            c, r = centres[point_disc[u]], radii[point_disc[u]]
            t0 = np.arctan2(points[u][1] - c[1], points[u][0] - c[0])
            disc = point_disc[u]
            steps = max(2, int(np.ceil(abs(sweep) / step[disc])) + 1)
            t = t0 + np.linspace(0.0, sweep, steps)[1:]
            polyline.extend(c + r * np.stack([np.cos(t), np.sin(t)], axis=1))
            arcs += 1
            turning += abs(sweep)
            bends.append((c[0], c[1], r, t0, sweep))
        else:
            polyline.append(points[v])
    return Route(length, np.array(polyline), arcs, turning,
                 np.array(bends, float).reshape(-1, 5))


def clear_pairs(circles: np.ndarray, owners: np.ndarray, capsules: np.ndarray,
                index: AllObstacles | GridIndex, bounds: tuple[float, float, float, float],
                tol: float, fresh: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """The tangents between circles (every two, or every two of which one is ``fresh``)
    that keep clear of the capsules (``index`` lists them): pair_tangents' rows, in its
    order, that segments_clear_indexed passes. Their ends come pre-checked against each
    end circle's own capsules (``owners`` rows of ``capsules``)."""
    pa, pb, pi, pj, kind = pair_tangents(circles, owners, capsules, bounds, tol, fresh)
    free = segments_clear_indexed(pa, pb, index, tol)
    return pa[free], pb[free], pi[free], pj[free], kind[free]


@dataclass
class _Tangents:
    """The clear tangents between the circles of the lazy search's last round, kept for the
    next: circle and capsule ids are the scene's. A round only adds circles and capsules,
    so a tangent between two circles whose own capsules stay as they were stays a
    candidate, and stays clear unless a new capsule blocks it; only the pairs with a new
    circle, or one whose own capsules changed, are computed again. The rows are then
    merged into pair_tangents' order, so that the graph, and the route, are the ones the
    whole computation gives."""

    circles: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    owners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), int))
    considered: np.ndarray | None = None
    rows: tuple[np.ndarray, ...] = ()  # a, b, circle id of a, circle id of b, kind

    def update(self, nodes: np.ndarray, adjacent: np.ndarray, considered: np.ndarray,
               scene: Scene, index: AllObstacles | GridIndex,
               bounds: tuple[float, float, float, float],
               tol: float) -> tuple[np.ndarray, ...]:
        """The clear tangents among the circles ``nodes`` (their own capsules ``adjacent``,
        rows of the scene's capsules ``considered``, which ``index`` lists), as clear_pairs
        gives them."""
        ids = np.flatnonzero(considered)
        owners = np.where(adjacent >= 0, ids[np.maximum(adjacent, 0)], -1)
        at = np.minimum(np.searchsorted(self.circles, nodes), max(len(self.circles) - 1, 0))
        same = np.zeros(len(nodes), bool)
        if len(self.circles):
            same = (self.circles[at] == nodes) & np.all(self.owners[at] == owners, axis=1)
        capsules = scene.capsules[considered]
        fresh_a, fresh_b, fresh_i, fresh_j, fresh_kind = clear_pairs(
            scene.circles[nodes], adjacent, capsules, index, bounds, tol, ~same)
        rows = [(fresh_a, fresh_b, fresh_i, fresh_j, fresh_kind)]
        if self.rows:
            a, b, ci, cj, kind = self.rows
            where = np.full(len(scene.circles), -1)
            where[nodes[same]] = np.flatnonzero(same)
            i, j = where[ci], where[cj]
            kept = (i >= 0) & (j >= 0)
            added = scene.capsules[considered & ~self.considered]
            kept[kept] = segments_clear(a[kept], b[kept], added, tol)
            rows.append((a[kept], b[kept], i[kept], j[kept], kind[kept]))
        a, b, i, j, kind = (np.concatenate(column) for column in zip(*rows, strict=True))
        order = np.lexsort((j, i, kind))
        a, b, i, j, kind = a[order], b[order], i[order], j[order], kind[order]
        self.circles, self.owners, self.considered = nodes, owners, considered.copy()
        self.rows = (a, b, nodes[i], nodes[j], kind)
        return a, b, i, j, kind


def arc_step(radius: float | np.ndarray,
             max_sagitta: float | np.ndarray) -> float | np.ndarray:
    """The angle between chord ends on a rim of ``radius``: ARC_STEP, or less so that a
    chord lies inside the rim by at most ``max_sagitta``, but not under ARC_STEP / 32 (a
    route's polyline stays at most 32 times its default size; that floor binds only for a
    sagitta under 1.2e-6 of the disc's radius). Elementwise over arrays."""
    radius, max_sagitta = np.broadcast_arrays(np.asarray(radius, float),
                                              np.asarray(max_sagitta, float))
    out = np.empty(radius.shape)
    # Fresh copies: one argument type (broadcast views are read-only), the one warm_up compiles.
    _arc_steps(np.ravel(radius).copy(), np.ravel(max_sagitta).copy(), out.reshape(-1))
    return out[()]


@compiled
def _arc_steps(radius, max_sagitta, out):
    """arc_step over flat arrays, in one pass: it is asked a few times per route search."""
    depth = 1.0 - math.cos(ARC_STEP / 2)
    for k in range(radius.shape[0]):
        r, sagitta = radius[k], max_sagitta[k]
        if r * depth <= sagitta:
            out[k] = ARC_STEP
            continue
        if r == 0.0:  # numpy's quotient, where numba would raise: +-inf, or nan for nan / 0
            ratio = (math.copysign(math.inf, sagitta) * math.copysign(1.0, r)
                     if not math.isnan(sagitta) else math.nan)
        else:
            ratio = sagitta / r
        fine = 2.0 * math.acos(min(max(1.0 - ratio, -1.0), 1.0))
        out[k] = fine if math.isnan(fine) else max(fine, ARC_STEP / 32)


def chord_depth(radius: float | np.ndarray,
                max_sagitta: float | np.ndarray) -> float | np.ndarray:
    """How far inside a rim of ``radius`` its chords lie (arc_step's sagitta); it grows
    with the radius. Elementwise over arrays."""
    return (np.asarray(radius, float) * (1.0 - np.cos(arc_step(radius, max_sagitta) / 2)))[()]


@dataclass(frozen=True)
class LazyRoute:
    """The exact shortest route found by adding obstacles as they get in the way, and which."""

    route: Route | None
    considered: np.ndarray  # boolean mask over the scene's capsules
    complete: bool  # False when more than the allowed number of circles were needed
    late: bool = False  # incomplete because the deadline passed


def lazy_shortest_route(start: np.ndarray, goal: np.ndarray, obstacles: Scene | np.ndarray,
                        bounds: tuple[float, float, float, float], first: np.ndarray,
                        max_circles: int, max_sagitta: float | np.ndarray = np.inf,
                        band: float = 0.03, deadline: float | None = None) -> LazyRoute:
    """The exact shortest route among all ``obstacles`` (a scene, or inflated discs),
    computed among as few as it needs.

    Starting from the capsules in the mask ``first``, the route among the considered
    capsules (bending on their circles) is checked against the others; any capsule within
    reach of it joins and the route is computed again. A route among a subset that no other
    capsule touches is the shortest among all (more obstacles can only lengthen it), and no
    route among a subset means none at all. A polygon or grid component of at most
    SMALL_GROUP edges joins whole, so that its inner (reflex) corners, which a path from
    outside cannot touch, need no circle; a larger one joins edge by edge with every corner.
    Arcs are drawn as chords, which lie inside the true arc by at most the sagitta, so a
    capsule is in reach when it comes within that much more than its radius. With one that
    gets in the way, every disc and polygon within ``band`` of the route joins too (fewer
    rounds on maps of walls and racks; more obstacles never change the answer; a band of
    grid edges would bring in every stray cell). ``max_sagitta`` is one bound or one per capsule;
    ``max_circles`` caps the circles the graph may hold; after WHOLE_AFTER rounds, every
    obstacle joins if they all fit it and that round should end before ``deadline``. Past
    ``deadline``
    (time.perf_counter) no new round starts, and the search is incomplete.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    scene = as_scene(obstacles, bounds)
    capsules, ends = scene.capsules, scene.ends
    whole = np.bincount(scene.group)[scene.group] <= SMALL_GROUP if len(capsules) else \
        np.zeros(0, bool)
    on_whole = np.zeros(len(scene.circles), bool)
    on_whole[ends[whole].ravel()] = True
    skip = scene.reflex & on_whole
    sagittas = np.broadcast_to(np.asarray(max_sagitta, float), (len(capsules),))
    circle_sagitta = np.full(len(scene.circles), np.inf)
    for side in (0, 1):
        np.minimum.at(circle_sagitta, ends[:, side], sagittas)
    considered = _with_groups(scene, np.asarray(first, bool), whole)
    # Each round measures the route against the capsules near it only: the index lists
    # every capsule within the widest reach a round asks (band + the deepest chord).
    deepest = chord_depth(scene.circles[:, 2], circle_sagitta) if len(scene.circles) else 0.0
    reach = band + float(np.max(deepest, initial=0.0)) + NEAR_SLACK
    # Cells as wide as the reach: finer ones would each list the same capsules again.
    index = build_index(capsules, bounds, reach, reach)
    tangents = _Tangents()
    rounds, first_round = 0, None
    while True:
        nodes = np.unique(ends[considered].ravel())
        nodes = nodes[~skip[nodes]]
        late = deadline is not None and time.perf_counter() >= deadline
        if len(nodes) > max_circles or late:
            return LazyRoute(None, considered, False, late and len(nodes) <= max_circles)
        began = time.perf_counter()
        adjacent = _adjacency(ends[considered], nodes)
        # One index of the round's capsules, for its tangents and its route alike.
        round_index = build_index(capsules[considered], bounds, 0.0)
        # No circle, no tangent between two (shortest_route then tries the straight line).
        pairs = tangents.update(nodes, adjacent, considered, scene, round_index, bounds, TOL) \
            if len(nodes) else None
        route = shortest_route(start, goal, scene.circles[nodes], bounds, TOL,
                               max_sagitta=circle_sagitta[nodes], capsules=capsules[considered],
                               adjacent=adjacent, pairs=pairs, index=round_index)
        # The first round computes every tangent, as a round among all would.
        first_round = first_round or (time.perf_counter() - began, len(nodes))
        if route is None:
            return LazyRoute(None, considered, True)
        others = np.flatnonzero(~considered)
        if not len(others):
            return LazyRoute(route, considered, True)
        depths = chord_depth(scene.circles[nodes, 2], circle_sagitta[nodes])
        sagitta = float(np.max(depths)) if np.size(depths) else 0.0
        gap = polyline_gaps(route.polyline, index)[others]
        near = gap < capsules[others, 4] + sagitta + NEAR_SLACK
        if not near.any():
            return LazyRoute(route, considered, True)
        banded = (gap < capsules[others, 4] + band) & (scene.kind[others] != GRID)
        considered[others[near | banded]] = True
        considered = _with_groups(scene, considered, whole)
        rounds += 1
        every = len(scene.circles) - np.count_nonzero(skip)
        # A round's time grows as the square of its circles.
        whole_takes = first_round[0] * (every / max(first_round[1], 1)) ** 2
        if (rounds >= WHOLE_AFTER and every <= max_circles
                and (deadline is None or time.perf_counter() + whole_takes < deadline)):
            # A route that keeps running into more obstacles round after round will need
            # most of them (a rack warehouse's needed 340 of its 400 corners): one round
            # among all is cheaper than the rest of the rounds.
            considered[:] = True


def _adjacency(ends: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Per node circle (ids ``nodes``), the capsules (rows of ``ends``) ending on it, at
    most two (a corner's edges; a disc's own capsule), -1 where fewer."""
    out = np.full((len(nodes), 2), -1)
    where = np.full(max(int(ends.max(initial=-1)), int(nodes.max(initial=-1))) + 1, -1)
    where[nodes] = np.arange(len(nodes))
    rows = np.concatenate([np.arange(len(ends)), np.arange(len(ends))])
    circle = where[np.concatenate([ends[:, 0], ends[:, 1]])]
    # A disc ends twice on its own circle: count it once.
    second = np.arange(len(rows)) >= len(ends)
    keep = (circle >= 0) & ~(second & (ends[:, 0] == ends[:, 1])[rows])
    rows, circle = rows[keep], circle[keep]
    order = np.argsort(circle, kind="stable")
    rows, circle = rows[order], circle[order]
    rank = np.arange(len(circle)) - np.searchsorted(circle, circle)
    two = rank < 2
    out[circle[two], rank[two]] = rows[two]
    return out


def _with_groups(scene: Scene, mask: np.ndarray, whole: np.ndarray) -> np.ndarray:
    """``mask`` with every small group that it touches made whole."""
    touched = np.zeros(int(scene.group.max(initial=-1)) + 1, bool)
    touched[scene.group[mask & whole]] = True
    return mask | (whole & touched[scene.group])


def blocking(start: np.ndarray, goal: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Mask of the obstacles (discs (n, 3) or capsules (n, 5)) that the straight segment
    from start to goal enters."""
    d = segment_capsule_distance(np.asarray(start, float)[None], np.asarray(goal, float)[None],
                                 obstacles)[:, 0]
    return d < np.asarray(obstacles)[:, -1]


def warm_up() -> None:
    """Compile (or load from the cache) the search's kernels for the types it passes."""
    shortest_chain(np.zeros(1, np.int64), np.ones(1, np.int64), np.ones(1), 2, 0, 1)
    raster_chain(np.zeros(4, bool), 2, 1.0, 0, 3)
    shortest_route(np.zeros(2), np.full(2, 3.0), np.array([[1.5, 1.5, 0.5]]), (0.0, 3.0, 0.0, 3.0))
