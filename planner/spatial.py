"""Which obstacles each path segment must be checked against: all of them, or a grid's pick.

Both answer the same question exactly, per segment: the summed penetration depth
max(0, 1 - d/r) over the obstacles and the smallest rim distance, clipped at ``reach``
(the safety margin): farther than that, how far does not matter.
The multi-level grid keeps the cost of a segment proportional to the obstacles near it,
so a map of 10,000 discs costs little more than one of 10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.geometry import segment_point_distance

# Below this many obstacles, checking all of them is faster than any index.
GRID_THRESHOLD = 48
MAX_LEVEL0_CELLS_PER_SIDE = 256


@dataclass(frozen=True)
class SegmentStats:
    depth: np.ndarray  # sum over obstacles of max(0, 1 - d/r), shape (..., S-1)
    rim: np.ndarray  # smallest rim distance, at most ``reach`` (all 0 when reach is 0)


def _reduce(rim: np.ndarray, radii: np.ndarray, reach: float) -> SegmentStats:
    """Aggregate rim distances laid out obstacles-first, (k, ...); overwrites ``rim``."""
    nearest = (np.minimum(rim.min(axis=0), reach) if reach > 0
               else np.zeros(rim.shape[1:]))
    np.negative(rim, out=rim)
    np.maximum(rim, 0.0, out=rim)
    rim /= radii
    return SegmentStats(rim.sum(axis=0), nearest)


@dataclass(frozen=True)
class AllObstacles:
    """Every segment against every obstacle."""

    obstacles: np.ndarray
    reach: float = 0.0

    @property
    def count(self) -> int:
        return len(self.obstacles)

    def stats(self, a: np.ndarray, b: np.ndarray) -> SegmentStats:
        if not self.count:
            shape = a.shape[:-1]
            return SegmentStats(np.zeros(shape), np.full(shape, self.reach))
        rim = segment_point_distance(a, b, self.obstacles[:, :2])
        rim -= self.obstacles[:, 2].reshape((-1,) + (1,) * (rim.ndim - 1))
        return _reduce(rim, self.obstacles[:, 2].reshape((-1,) + (1,) * (rim.ndim - 1)),
                       self.reach)


@dataclass(frozen=True)
class GridIndex:
    """Grids of cell size g0 * 2**level; a segment of half-length <= g goes to the level of
    cell size g, whose cell holding its midpoint lists every obstacle within g (+ reach) of
    that cell, so no obstacle the segment comes near is missed.

    The cells of all levels are one CSR table (``starts``, ``members``); a query expands
    each segment into its (segment, obstacle) pairs with no padding, scores the pairs in
    one pass and sums them back per segment.
    """

    obstacles: np.ndarray
    cell0: float
    origin: np.ndarray
    columns: np.ndarray  # per level
    rows: np.ndarray  # per level
    bases: np.ndarray  # first global cell id of each level
    starts: np.ndarray  # CSR offsets into ``members``, one per global cell, plus the end
    members: np.ndarray
    reach: float

    @property
    def count(self) -> int:
        return len(self.obstacles)

    def stats(self, a: np.ndarray, b: np.ndarray) -> SegmentStats:
        shape = a.shape[:-1]
        a2, b2 = a.reshape(-1, 2), b.reshape(-1, 2)
        d = b2 - a2
        half = 0.5 * np.sqrt(np.einsum("ij,ij->i", d, d))
        level = np.ceil(np.log2(np.maximum(half / self.cell0, 1.0))).astype(int)
        level = np.minimum(level, len(self.columns) - 1)
        cols, rows = self.columns[level], self.rows[level]
        cell = (a2 + 0.5 * d - self.origin) / (self.cell0 * np.exp2(level))[:, None]
        ix = np.clip(cell[:, 0].astype(int), 0, cols - 1)
        iy = np.clip(cell[:, 1].astype(int), 0, rows - 1)
        g = self.bases[level] + iy * cols + ix
        first, counts = self.starts[g], self.starts[g + 1] - self.starts[g]
        seg = np.repeat(np.arange(len(a2)), counts)
        offsets = np.cumsum(counts) - counts
        disc = self.obstacles[self.members[first[seg] + np.arange(len(seg)) - offsets[seg]]]
        ax, ay, dx, dy = a2[seg, 0], a2[seg, 1], d[seg, 0], d[seg, 1]
        len2 = dx * dx + dy * dy
        inv = np.divide(1.0, len2, out=np.zeros_like(len2), where=len2 > 0.0)
        wx, wy = disc[:, 0] - ax, disc[:, 1] - ay
        t = np.clip((wx * dx + wy * dy) * inv, 0.0, 1.0)
        wx -= t * dx
        wy -= t * dy
        rim = np.sqrt(wx * wx + wy * wy) - disc[:, 2]
        depth = np.bincount(seg, weights=np.maximum(0.0, -rim) / disc[:, 2],
                            minlength=len(a2))
        nearest = np.full(len(a2), self.reach)
        if self.reach > 0 and len(seg):
            busy = counts > 0
            nearest[busy] = np.minimum(np.minimum.reduceat(rim, offsets[busy]), self.reach)
        return SegmentStats(depth.reshape(shape), nearest.reshape(shape))


def build_index(obstacles: np.ndarray, bounds: tuple[float, float, float, float],
                typical_half: float, reach: float = 0.0) -> AllObstacles | GridIndex:
    """The cheaper exact index for these obstacles; ``typical_half`` is the expected
    half-length of a path segment, ``reach`` how far beyond a rim distances matter."""
    if len(obstacles) < GRID_THRESHOLD:
        return AllObstacles(obstacles, reach)
    x_min, x_max, y_min, y_max = bounds
    extent = max(x_max - x_min, y_max - y_min)
    cell0 = max(typical_half, extent / MAX_LEVEL0_CELLS_PER_SIDE)
    x, y, r = obstacles[:, 0], obstacles[:, 1], obstacles[:, 2]
    shapes, cells, owners, base = [], [], [], 0
    size = cell0
    while True:
        cols = max(1, int(np.ceil((x_max - x_min) / size)))
        rows = max(1, int(np.ceil((y_max - y_min) / size)))
        grow = r + size + reach
        lo_x = np.clip(((x - grow - x_min) // size).astype(int), 0, cols - 1)
        hi_x = np.clip(((x + grow - x_min) // size).astype(int), 0, cols - 1)
        lo_y = np.clip(((y - grow - y_min) // size).astype(int), 0, rows - 1)
        hi_y = np.clip(((y + grow - y_min) // size).astype(int), 0, rows - 1)
        cell, owner = _registrations(lo_x, hi_x, lo_y, hi_y, cols)
        shapes.append((cols, rows))
        cells.append(cell + base)
        owners.append(owner)
        base += cols * rows
        if cols == 1 and rows == 1:
            break
        size *= 2.0
    cell, owner = np.concatenate(cells), np.concatenate(owners)
    order = np.argsort(cell, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(cell, minlength=base))])
    columns, rows = (np.array(v) for v in zip(*shapes, strict=True))
    bases = np.concatenate([[0], np.cumsum(columns * rows)[:-1]])
    return GridIndex(obstacles, cell0, np.array([x_min, y_min]), columns, rows, bases,
                     starts, owner[order], reach)


def _registrations(lo_x, hi_x, lo_y, hi_y, cols) -> tuple[np.ndarray, np.ndarray]:
    """(cell, obstacle) pairs for every cell of every obstacle's [lo, hi] rectangle."""
    nx, ny = hi_x - lo_x + 1, hi_y - lo_y + 1
    per = nx * ny
    owner = np.repeat(np.arange(len(per)), per)
    k = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
    cell = (lo_y[owner] + k // nx[owner]) * cols + lo_x[owner] + k % nx[owner]
    return cell, owner
