"""The exact shortest path among discs: tangent segments and arcs, searched as a graph.

Among static discs in a convex field, a shortest path is a chain of tangent segments
(start/goal to disc, disc to disc) and arcs along disc rims. Every candidate segment is
checked exactly against every disc; an arc is blocked exactly when another disc (or a
wall) covers part of it, which with both ends uncovered means the covered interval's
centre angle lies inside the arc. Dijkstra over the graph then gives the length.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planner.geometry import segment_point_distance
from planner.kernels import segments_clear

TWO_PI = 2.0 * np.pi
# Arcs are drawn as chords at most this angle apart (finer where a sagitta bound asks).
ARC_STEP = np.pi / 32


@dataclass(frozen=True)
class Route:
    """A shortest route: its length, and a dense polyline of it (arcs sampled)."""

    length: float
    polyline: np.ndarray
    arcs: int
    turning: float


def _tangent_dirs(d: np.ndarray, cos_a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors n with n . d/|d| = cos_a, both signs: shapes (..., 2) each."""
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    u = d / dist
    perp = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    c = cos_a[..., None]
    s = np.sqrt(np.clip(1.0 - c * c, 0.0, None))
    return c * u + s * perp, c * u - s * perp


def _covered_intervals(discs: np.ndarray, bounds: tuple[float, float, float, float]):
    """Per disc: centre angles and half-widths of the rim parts that other discs cover or
    that lie outside the bounds (a half-width of pi is the whole rim)."""
    centres, radii = discs[:, :2], discs[:, 2]
    diff = centres[None, :, :] - centres[:, None, :]
    dist = np.linalg.norm(diff, axis=-1)
    ri, rj = radii[:, None], radii[None, :]
    touches = (dist < ri + rj) & ~np.eye(len(discs), dtype=bool) & (dist + rj > ri)
    cos_half = (ri**2 + dist**2 - rj**2) / (2.0 * ri * np.where(dist > 0, dist, 1.0))
    half = np.where(dist + ri <= rj, np.pi, np.arccos(np.clip(cos_half, -1.0, 1.0)))
    centre = np.arctan2(diff[..., 1], diff[..., 0])
    x_min, x_max, y_min, y_max = bounds
    # Each wall as (angle of the outward normal, distance from the disc centre to the wall).
    walls = [(np.pi, centres[:, 0] - x_min), (0.0, x_max - centres[:, 0]),
             (-np.pi / 2, centres[:, 1] - y_min), (np.pi / 2, y_max - centres[:, 1])]
    out = []
    for i in range(len(discs)):
        angles, halves = list(centre[i, touches[i]]), list(half[i, touches[i]])
        for angle, gap in walls:
            if gap[i] < radii[i]:
                angles.append(angle)
                halves.append(float(np.arccos(np.clip(gap[i] / radii[i], -1.0, 1.0))))
        out.append((np.array(angles), np.array(halves)))
    return out


def _arcs(points: np.ndarray, point_disc: np.ndarray, discs: np.ndarray,
          covered: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The free rim arcs between angularly consecutive points of each disc, as node pairs
    u < v sorted by (u, v), with the signed sweep from u to v (counter-clockwise positive).
    Of two arcs between the same pair (a disc with two points), the shorter is kept, the
    first found on a tie."""
    on = np.flatnonzero(point_disc >= 0)
    rel = points[on] - discs[point_disc[on], :2]
    angles = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), TWO_PI)
    order = np.lexsort((angles, point_disc[on]))
    on, angles = on[order], angles[order]
    owner = point_disc[on]
    cuts = np.flatnonzero(np.diff(owner)) + 1
    us, vs, sweeps = [], [], []
    for lo, hi in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(on)]]),
                      strict=True):
        if hi - lo < 2:
            continue
        idx, ang = on[lo:hi], angles[lo:hi]
        nxt = np.roll(np.arange(len(idx)), -1)
        span = np.mod(ang[nxt] - ang, TWO_PI)
        centre_angles, halves = covered[owner[lo]]
        free = np.ones(len(idx), bool)
        if len(centre_angles):
            offset = np.mod(centre_angles[None, :] - ang[:, None], TWO_PI)
            free = ~(np.any(halves >= np.pi) | np.any(offset < span[:, None], axis=1))
        us.append(idx[free])
        vs.append(idx[nxt][free])
        sweeps.append(span[free])
    if not us:
        return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    u, v, sweep = np.concatenate(us), np.concatenate(vs), np.concatenate(sweeps)
    flip = u > v
    u, v = np.where(flip, v, u), np.where(flip, u, v)
    sweep = np.where(flip, -sweep, sweep)
    order = np.lexsort((np.abs(sweep), v, u))  # stable: a tie keeps the first found
    u, v, sweep = u[order], v[order], sweep[order]
    first = np.ones(len(u), bool)
    first[1:] = (u[1:] != u[:-1]) | (v[1:] != v[:-1])
    return u[first], v[first], sweep[first]


def shortest_route(start: np.ndarray, goal: np.ndarray, discs: np.ndarray,
                   bounds: tuple[float, float, float, float], tol: float = 1e-9,
                   max_sagitta: float | np.ndarray = np.inf) -> Route | None:
    """Shortest collision-free route from start to goal among ``discs`` (x, y, r), or None.

    ``tol`` is the slack (in map units) allowed when a segment touches a rim it is tangent to.
    The polyline's chords of an arc lie inside the rim by at most ``max_sagitta`` (one
    bound, or one per disc).
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    m = len(discs)
    if m == 0:
        return Route(float(np.linalg.norm(goal - start)), np.stack([start, goal]), 0, 0.0)
    centres, radii = discs[:, :2], discs[:, 2]
    sagittas = np.broadcast_to(np.asarray(max_sagitta, float), (m,))

    # Candidate segments as (point a, point b, disc of a or -1, disc of b or -1).
    seg_a, seg_b, disc_a, disc_b = [start[None]], [goal[None]], [np.array([-1])], [np.array([-1])]
    for p in (start, goal):
        d = p - centres
        dirs = _tangent_dirs(d, radii / np.linalg.norm(d, axis=1))
        for n in dirs:
            seg_a.append(np.broadcast_to(p, (m, 2)))
            seg_b.append(centres + radii[:, None] * n)
            disc_a.append(np.full(m, -1))
            disc_b.append(np.arange(m))
    i, j = np.triu_indices(m, 1)
    d = centres[j] - centres[i]
    dist = np.linalg.norm(d, axis=1)
    for inner in (False, True):
        rsum = radii[i] + radii[j] if inner else radii[i] - radii[j]
        ok = dist > np.abs(rsum) + tol
        for n in _tangent_dirs(d[ok], rsum[ok] / dist[ok]):
            seg_a.append(centres[i[ok]] + radii[i[ok], None] * n)
            sign = -1.0 if inner else 1.0
            seg_b.append(centres[j[ok]] + sign * radii[j[ok], None] * n)
            disc_a.append(i[ok])
            disc_b.append(j[ok])
    a, b = np.concatenate(seg_a), np.concatenate(seg_b)
    da, db = np.concatenate(disc_a), np.concatenate(disc_b)

    x_min, x_max, y_min, y_max = bounds
    inside = lambda p: ((p[:, 0] >= x_min - tol) & (p[:, 0] <= x_max + tol)  # noqa: E731
                        & (p[:, 1] >= y_min - tol) & (p[:, 1] <= y_max + tol))
    free = inside(a) & inside(b)
    free[free] = segments_clear(a[free], b[free], discs, tol)
    a, b, da, db = a[free], b[free], da[free], db[free]

    # Graph nodes: 0 = start, 1 = goal, then every kept tangent point.
    ends = np.concatenate([a, b])
    end_disc = np.concatenate([da, db])
    on_disc = end_disc >= 0
    n_pts = int(on_disc.sum())
    node = np.empty(len(ends), int)
    node[~on_disc] = np.where(np.all(np.isclose(ends[~on_disc], start), axis=1), 0, 1)
    node[on_disc] = 2 + np.arange(n_pts)
    points = np.concatenate([[start, goal], ends[on_disc]])
    point_disc = np.concatenate([[-1, -1], end_disc[on_disc]])
    half = len(a)

    arc_u, arc_v, arc_sweep = _arcs(points, point_disc, discs, _covered_intervals(discs, bounds))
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
    graph = coo_matrix((w_[first], (r_[first], c_[first])), shape=(n_nodes, n_nodes)).tocsr()
    dist_from_start, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist_from_start[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    arc_key = arc_u * n_nodes + arc_v  # sorted: _arcs returns the arcs in this order
    polyline, arcs, turning = [points[0]], 0, 0.0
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
            steps = max(2, int(np.ceil(abs(sweep) / arc_step(r, sagittas[disc]))) + 1)
            t = t0 + np.linspace(0.0, sweep, steps)[1:]
            polyline.extend(c + r * np.stack([np.cos(t), np.sin(t)], axis=1))
            arcs += 1
            turning += abs(sweep)
        else:
            polyline.append(points[v])
    return Route(float(dist_from_start[1]), np.array(polyline), arcs, turning)


def arc_step(radius: float | np.ndarray,
             max_sagitta: float | np.ndarray) -> float | np.ndarray:
    """The angle between chord ends on a rim of ``radius``: ARC_STEP, or less so that a
    chord lies inside the rim by at most ``max_sagitta``, but not under ARC_STEP / 32 (a
    route's polyline stays at most 32 times its default size; that floor binds only for a
    sagitta under 1.2e-6 of the disc's radius). Elementwise over arrays."""
    radius, max_sagitta = np.asarray(radius, float), np.asarray(max_sagitta, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        fine = 2.0 * np.arccos(np.clip(1.0 - max_sagitta / radius, -1.0, 1.0))
    coarse = radius * (1.0 - np.cos(ARC_STEP / 2)) <= max_sagitta
    return np.where(coarse, ARC_STEP, np.maximum(fine, ARC_STEP / 32))[()]


def chord_depth(radius: float | np.ndarray,
                max_sagitta: float | np.ndarray) -> float | np.ndarray:
    """How far inside a rim of ``radius`` its chords lie (arc_step's sagitta); it grows
    with the radius. Elementwise over arrays."""
    return (np.asarray(radius, float) * (1.0 - np.cos(arc_step(radius, max_sagitta) / 2)))[()]


@dataclass(frozen=True)
class LazyRoute:
    """The exact shortest route found by adding discs as they get in the way, and which."""

    route: Route | None
    considered: np.ndarray  # boolean mask over the discs
    complete: bool  # False when more than the allowed number of discs were needed


def lazy_shortest_route(start: np.ndarray, goal: np.ndarray, discs: np.ndarray,
                        bounds: tuple[float, float, float, float], first: np.ndarray,
                        max_discs: int, max_sagitta: float | np.ndarray = np.inf,
                        band: float = 0.03, deadline: float | None = None) -> LazyRoute:
    """The exact shortest route among all ``discs``, computed among as few as it needs.

    Starting from the discs in the mask ``first``, the route among the considered discs
    is checked against the others; any disc within reach of it joins and the route is
    computed again. A route among a subset that no other disc touches is the shortest
    among all (more discs can only lengthen it), and no route among a subset means none
    at all. Arcs are drawn as chords, which lie inside the true arc by at most the
    sagitta, so a disc is in reach when it comes within that much more than its radius.
    With a disc that gets in the way, every disc within ``band`` of the route joins too
    (fewer rounds on maps of walls; more discs never change the answer). Past
    ``deadline`` (time.perf_counter) no new round starts, and the search is incomplete.
    """
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    considered = np.asarray(first, bool).copy()
    sagittas = np.broadcast_to(np.asarray(max_sagitta, float), (len(discs),))
    while True:
        late = deadline is not None and time.perf_counter() >= deadline
        if considered.sum() > max_discs or late:
            return LazyRoute(None, considered, False)
        route = shortest_route(start, goal, discs[considered], bounds,
                               max_sagitta=sagittas[considered])
        if route is None:
            return LazyRoute(None, considered, True)
        others = np.flatnonzero(~considered)
        if not len(others):
            return LazyRoute(route, considered, True)
        depths = chord_depth(discs[considered, 2], sagittas[considered])
        sagitta = float(np.max(depths)) if np.size(depths) else 0.0
        line = route.polyline
        gap = np.empty(len(others))
        chunk = max(1, 2_000_000 // len(line))
        for k in range(0, len(others), chunk):
            part = others[k:k + chunk]
            gap[k:k + chunk] = segment_point_distance(line[:-1], line[1:],
                                                      discs[part, :2]).min(axis=1)
        near = gap < discs[others, 2] + sagitta + 1e-9
        if not near.any():
            return LazyRoute(route, considered, True)
        considered[others[near | (gap < discs[others, 2] + band)]] = True


def blocking(start: np.ndarray, goal: np.ndarray, discs: np.ndarray) -> np.ndarray:
    """Mask of the discs that the straight segment from start to goal enters."""
    d = segment_point_distance(np.asarray(start, float)[None], np.asarray(goal, float)[None],
                               discs[:, :2])[:, 0]
    return d < discs[:, 2]
