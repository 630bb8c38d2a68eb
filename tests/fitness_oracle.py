"""The numpy fitness and metrics the compiled kernels replaced, kept only as the tests' oracle.

Straight from the pre-kernel planner: every segment against every obstacle laid out
obstacles-first, or the grid's (segment, obstacle) pairs expanded with no padding, then
reduced with numpy. Slow and memory-hungry on big inputs; never used by the service.
"""

from __future__ import annotations

import numpy as np

from planner.geometry import menger_curvature, polyline_lengths
from planner.kernels import INFEASIBLE_OFFSET
from planner.spatial import AllObstacles, GridIndex, SegmentStats


def segment_point_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from each point c (m, 2) to each segment a->b (..., 2), shape (m, ...)."""
    ax, ay = np.ascontiguousarray(a[..., 0]), np.ascontiguousarray(a[..., 1])
    dx, dy = b[..., 0] - ax, b[..., 1] - ay
    len2 = dx * dx + dy * dy
    inv = np.divide(1.0, len2, out=np.zeros_like(len2), where=len2 > 0.0)
    shape = (len(c),) + (1,) * ax.ndim
    wx = c[:, 0].reshape(shape) - ax
    wy = c[:, 1].reshape(shape) - ay
    t = np.clip((wx * dx + wy * dy) * inv, 0.0, 1.0)
    wx -= t * dx
    wy -= t * dy
    return np.sqrt(wx * wx + wy * wy)


def segment_capsule_distance(a: np.ndarray, b: np.ndarray, capsules: np.ndarray) -> np.ndarray:
    """Distance from each capsule's segment (m, 5: ax, ay, bx, by, r) to each segment a->b
    (..., 2), shape (m, ...)."""
    shape = (len(capsules),) + (1,) * (a.ndim - 1)
    return _capsule_gap(a, b, *(capsules[:, k].reshape(shape) for k in range(4)))


def _capsule_gap(a, b, px, py, qx, qy) -> np.ndarray:
    """Elementwise (broadcast) distance between segments a->b and p->q: zero where they
    cross, else the least of the four end-point-to-segment distances."""
    ax, ay = a[..., 0], a[..., 1]
    dx, dy = b[..., 0] - ax, b[..., 1] - ay
    ex, ey = qx - px, qy - py

    def cross(ux, uy, vx, vy):
        return ux * vy - uy * vx

    def point_segment(x, y, sx, sy, tx, ty):
        len2 = tx * tx + ty * ty
        inv = np.divide(1.0, len2, out=np.zeros(np.broadcast(len2, x).shape),
                        where=np.broadcast_to(len2 > 0.0, np.broadcast(len2, x).shape))
        wx, wy = x - sx, y - sy
        t = np.clip((wx * tx + wy * ty) * inv, 0.0, 1.0)
        wx, wy = wx - t * tx, wy - t * ty
        return wx * wx + wy * wy

    c1, c2 = cross(dx, dy, px - ax, py - ay), cross(dx, dy, px + ex - ax, py + ey - ay)
    c3, c4 = cross(ex, ey, ax - px, ay - py), cross(ex, ey, ax + dx - px, ay + dy - py)
    crossing = (c1 * c2 < 0) & (c3 * c4 < 0)
    d2 = np.minimum(np.minimum(point_segment(px, py, ax, ay, dx, dy),
                               point_segment(px + ex, py + ey, ax, ay, dx, dy)),
                    np.minimum(point_segment(ax, ay, px, py, ex, ey),
                               point_segment(ax + dx, ay + dy, px, py, ex, ey)))
    return np.where(crossing, 0.0, np.sqrt(d2))


def distance_to(obstacles: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Each obstacle's (discs (m, 3) or capsules (m, 5)) segment distance to a->b."""
    if obstacles.shape[1] == 3:
        return segment_point_distance(a, b, obstacles[:, :2])
    return segment_capsule_distance(a, b, obstacles)


def bounds_violation(paths: np.ndarray, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """Mean distance by which each path's vertices leave the rectangle, (n,)."""
    x_min, x_max, y_min, y_max = bounds
    x, y = paths[..., 0], paths[..., 1]
    out = (np.maximum(0.0, x_min - x) + np.maximum(0.0, x - x_max)
           + np.maximum(0.0, y_min - y) + np.maximum(0.0, y - y_max))
    return out.mean(axis=-1)


def all_stats(obstacles: np.ndarray, reach: float, a: np.ndarray, b: np.ndarray) -> SegmentStats:
    if not len(obstacles):
        shape = a.shape[:-1]
        return SegmentStats(np.zeros(shape), np.full(shape, reach))
    radii = obstacles[:, -1].reshape((-1,) + (1,) * (a.ndim - 1))
    rim = distance_to(obstacles, a, b) - radii
    nearest = np.minimum(rim.min(axis=0), reach) if reach > 0 else np.zeros(rim.shape[1:])
    return SegmentStats((np.maximum(-rim, 0.0) / radii).sum(axis=0), nearest)


def grid_stats(index: GridIndex, a: np.ndarray, b: np.ndarray) -> SegmentStats:
    shape = a.shape[:-1]
    a2, b2 = a.reshape(-1, 2), b.reshape(-1, 2)
    d = b2 - a2
    half = 0.5 * np.sqrt(np.einsum("ij,ij->i", d, d))
    level = np.ceil(np.log2(np.maximum(half / index.cell0, 1.0))).astype(int)
    level = np.minimum(level, len(index.columns) - 1)
    cols, rows = index.columns[level], index.rows_per_level[level]
    cell = (a2 + 0.5 * d - index.origin) / (index.cell0 * np.exp2(level))[:, None]
    ix = np.clip(cell[:, 0].astype(int), 0, cols - 1)
    iy = np.clip(cell[:, 1].astype(int), 0, rows - 1)
    g = index.bases[level] + iy * cols + ix
    first, counts = index.starts[g], index.starts[g + 1] - index.starts[g]
    seg = np.repeat(np.arange(len(a2)), counts)
    offsets = np.cumsum(counts) - counts
    disc = index.obstacles[index.members[first[seg] + np.arange(len(seg)) - offsets[seg]]]
    if disc.shape[1] == 3:
        ax, ay, dx, dy = a2[seg, 0], a2[seg, 1], d[seg, 0], d[seg, 1]
        len2 = dx * dx + dy * dy
        inv = np.divide(1.0, len2, out=np.zeros_like(len2), where=len2 > 0.0)
        wx, wy = disc[:, 0] - ax, disc[:, 1] - ay
        t = np.clip((wx * dx + wy * dy) * inv, 0.0, 1.0)
        wx -= t * dx
        wy -= t * dy
        gap = np.sqrt(wx * wx + wy * wy)
    else:  # one (segment, capsule) pair per row
        gap = _capsule_gap(a2[seg], b2[seg], disc[:, 0], disc[:, 1], disc[:, 2], disc[:, 3])
    rim = gap - disc[:, -1]
    depth = np.bincount(seg, weights=np.maximum(0.0, -rim) / disc[:, -1], minlength=len(a2))
    nearest = np.full(len(a2), index.reach)
    if index.reach > 0 and len(seg):
        busy = counts > 0
        nearest[busy] = np.minimum(np.minimum.reduceat(rim, offsets[busy]), index.reach)
    return SegmentStats(depth.reshape(shape), nearest.reshape(shape))


def stats(index: AllObstacles | GridIndex, a: np.ndarray, b: np.ndarray) -> SegmentStats:
    if isinstance(index, GridIndex):
        return grid_stats(index, a, b)
    return all_stats(index.obstacles, index.reach, a, b)


def bending_energy(paths: np.ndarray) -> np.ndarray:
    """Integral of squared curvature along each path, sum(kappa^2 * ds), (n,)."""
    kappa = menger_curvature(paths)
    ds = np.linalg.norm(np.diff(paths, axis=-2), axis=-1)
    return (kappa**2 * 0.5 * (ds[..., 1:] + ds[..., :-1])).sum(axis=-1)


def path_cost(cost, paths: np.ndarray) -> np.ndarray:
    """The cost (a PathCost) of the paths (n, S, 2), as the numpy code computed it."""
    length = polyline_lengths(paths)  # Eq. (18)
    near = stats(cost.index, paths[..., :-1, :], paths[..., 1:, :])
    units = cost.index.grid.units
    cells = max(1, units) * near.depth.shape[-1]
    violation = near.depth.sum(axis=-1) / cells + bounds_violation(paths, cost.bounds)
    infeasible = violation > 0.0
    if cost.penalty == "flat":
        out = np.where(infeasible, INFEASIBLE_OFFSET, length)
    else:
        out = length * (1.0 + cost.penalty_weight * violation)
        out = out + INFEASIBLE_OFFSET * infeasible
    if cost.smoothness_weight:
        out = out + cost.smoothness_weight * bending_energy(paths)
    if cost.safety_weight and cost.safety_margin > 0 and cost.index.count:
        closeness = np.clip(1.0 - near.rim / cost.safety_margin, 0.0, 1.0)
        out = out + cost.safety_weight * length * closeness.mean(axis=-1)
    return out


def path_metrics(path: np.ndarray, obstacles: np.ndarray,
                 bounds: tuple[float, float, float, float]) -> dict:
    """What planner.objectives.path_metrics returned before the kernels."""
    rim = all_stats(obstacles, np.inf, path[:-1], path[1:]).rim.min()
    inside = bounds_violation(path[None], bounds)[0] == 0.0
    kappa = menger_curvature(path)
    return {
        "feasible": bool(inside and rim >= 0.0),
        "length": float(polyline_lengths(path)),
        "min_clearance": float(rim) if len(obstacles) else None,
        "max_curvature": float(kappa.max()) if kappa.size else 0.0,
        "bending_energy": float(bending_energy(path[None])[0]),
    }
