"""Which obstacles each path segment must be checked against: all of them, or a grid's pick.

Both answer the same question exactly, per segment: the summed penetration depth
max(0, 1 - d/r) over the obstacles and the smallest rim distance, clipped at ``reach``
(the safety margin): farther than that, how far does not matter.
The multi-level grid keeps the cost of a segment proportional to the obstacles near it,
so a map of 10,000 discs costs little more than one of 10.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner.kernels import AX, AY, EX, EY, RADIUS, compiled, kernel_rows, segment_stats

# Below this many obstacles, checking all of them is faster than any index.
GRID_THRESHOLD = 48
MAX_LEVEL0_CELLS_PER_SIDE = 256
# (cell, obstacle) pairs of the finest level at most (or 64 per obstacle): 16 bytes each.
MAX_REGISTRATIONS = 1_000_000


@dataclass(frozen=True)
class SegmentStats:
    depth: np.ndarray  # sum over obstacles of max(0, 1 - d/r), shape (..., S-1)
    rim: np.ndarray  # smallest rim distance, at most ``reach`` (all 0 when reach is 0)


@dataclass(frozen=True)
class GridIndex:
    """Grids of cell size g0 * 2**level; a segment of half-length <= g goes to the level of
    cell size g, whose cell holding its midpoint lists every obstacle within g (+ reach) of
    that cell, so no obstacle the segment comes near is missed.

    The cells of all levels are one CSR table (``starts``, ``members``), which the compiled
    kernels of planner.kernels walk directly. Arrays are float64 / int64, C-contiguous.
    """

    obstacles: np.ndarray  # discs (n, 3) or capsules (n, 5), as given
    cell0: float
    origin: np.ndarray
    columns: np.ndarray  # per level
    rows_per_level: np.ndarray
    bases: np.ndarray  # first global cell id of each level
    starts: np.ndarray  # CSR offsets into ``members``, one per global cell, plus the end
    members: np.ndarray
    reach: float
    units: int  # obstacles the penalty's mean counts (a polygon once, not per edge)
    rows: np.ndarray  # the obstacles as planner.kernels reads them (kernel_rows)

    @property
    def count(self) -> int:
        return len(self.obstacles)

    @property
    def grid(self) -> GridIndex:
        """The index as the kernels read it."""
        return self

    def stats(self, a: np.ndarray, b: np.ndarray) -> SegmentStats:
        return SegmentStats(*segment_stats(a, b, self))


@dataclass(frozen=True)
class AllObstacles:
    """Every segment against every obstacle: a grid of one cell that lists them all."""

    obstacles: np.ndarray
    reach: float = 0.0
    units: int | None = None

    @property
    def count(self) -> int:
        return len(self.obstacles)

    @cached_property
    def grid(self) -> GridIndex:
        """The index as the kernels read it: one cell at every scale, listing every disc."""
        rows = kernel_rows(self.obstacles)
        one = np.ones(1, dtype=np.int64)
        units = len(rows) if self.units is None else self.units
        return GridIndex(self.obstacles, 1.0, np.zeros(2), one, one, np.zeros(1, dtype=np.int64),
                         np.array([0, len(rows)], dtype=np.int64),
                         np.arange(len(rows), dtype=np.int64), float(self.reach), units, rows)

    def stats(self, a: np.ndarray, b: np.ndarray) -> SegmentStats:
        return self.grid.stats(a, b)


def build_index(obstacles: np.ndarray, bounds: tuple[float, float, float, float],
                typical_half: float, reach: float = 0.0,
                units: int | None = None) -> AllObstacles | GridIndex:
    """The cheaper exact index for these obstacles (discs (n, 3) or capsules (n, 5));
    ``typical_half`` is the expected half-length of a path segment, ``reach`` how far
    beyond a rim distances matter, ``units`` how many obstacles the penalty's mean counts
    (default one per row)."""
    if len(obstacles) < GRID_THRESHOLD:
        return AllObstacles(obstacles, reach, units)
    x_min, x_max, y_min, y_max = bounds
    extent = max(x_max - x_min, y_max - y_min)
    cell0 = max(typical_half, extent / MAX_LEVEL0_CELLS_PER_SIDE)
    rows_ = kernel_rows(obstacles)
    if rows_.shape[1] == 3:  # discs
        ax, ay, r = rows_[:, 0], rows_[:, 1], rows_[:, 2]
        bx, by = ax, ay
    else:
        ax, ay, r = rows_[:, AX], rows_[:, AY], rows_[:, RADIUS]
        bx, by = ax + rows_[:, EX], ay + rows_[:, EY]
    x0, x1 = np.minimum(ax, bx), np.maximum(ax, bx)
    y0, y1 = np.minimum(ay, by), np.maximum(ay, by)

    def spans(size: float) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The level of cell ``size``: columns, rows, and each obstacle's cell rectangle."""
        cols = max(1, int(np.ceil((x_max - x_min) / size)))
        rows = max(1, int(np.ceil((y_max - y_min) / size)))
        grow = r + size + reach
        lo_x = np.clip(((x0 - grow - x_min) // size).astype(int), 0, cols - 1)
        hi_x = np.clip(((x1 + grow - x_min) // size).astype(int), 0, cols - 1)
        lo_y = np.clip(((y0 - grow - y_min) // size).astype(int), 0, rows - 1)
        hi_y = np.clip(((y1 + grow - y_min) // size).astype(int), 0, rows - 1)
        return cols, rows, lo_x, hi_x, lo_y, hi_y

    # Obstacles far larger than a cell would fill every cell of the finer levels: coarser
    # cells then, so that memory follows the obstacles' count, not their size.
    while True:
        _, _, lo_x, hi_x, lo_y, hi_y = spans(cell0)
        if (((hi_x - lo_x + 1) * (hi_y - lo_y + 1)).sum() <= max(MAX_REGISTRATIONS, 64 * len(r))
                or cell0 >= extent):
            break
        cell0 *= 2.0
    levels = []
    size = cell0
    while True:
        levels.append(spans(size))
        if levels[-1][:2] == (1, 1):
            break
        size *= 2.0
    columns, rows = (np.array([level[k] for level in levels], dtype=np.int64) for k in (0, 1))
    bases = np.concatenate([[0], np.cumsum(columns * rows)[:-1]]).astype(np.int64)
    lo_x, hi_x, lo_y, hi_y = (np.array([level[k] for level in levels], dtype=np.int64)
                              for k in (2, 3, 4, 5))
    starts, members = _cell_table(lo_x, hi_x, lo_y, hi_y, columns, bases,
                                  int((columns * rows).sum()))
    return GridIndex(obstacles, float(cell0), np.array([x_min, y_min], dtype=float),
                     columns, rows, bases, starts, members, float(reach),
                     len(rows_) if units is None else units, rows_)


@compiled
def _cell_table(lo_x, hi_x, lo_y, hi_y, columns, bases, cells):
    """The CSR table (starts, members) of every level's cells: obstacle i is a member of
    each cell of its rectangle [lo, hi] (one row per level), in obstacle order within a
    cell. Compiled and counted first: a million registrations cost their list, their
    sort and their copies in numpy, most of a large scene's index."""
    starts = np.zeros(cells + 1, np.int64)
    for level in range(lo_x.shape[0]):
        for i in range(lo_x.shape[1]):
            for y in range(lo_y[level, i], hi_y[level, i] + 1):
                row = bases[level] + y * columns[level]
                for x in range(lo_x[level, i], hi_x[level, i] + 1):
                    starts[row + x + 1] += 1
    for c in range(cells):
        starts[c + 1] += starts[c]
    members = np.empty(starts[cells], np.int64)
    fill = starts[:-1].copy()
    for level in range(lo_x.shape[0]):
        for i in range(lo_x.shape[1]):
            for y in range(lo_y[level, i], hi_y[level, i] + 1):
                row = bases[level] + y * columns[level]
                for x in range(lo_x[level, i], hi_x[level, i] + 1):
                    members[fill[row + x]] = i
                    fill[row + x] += 1
    return starts, members


def warm_up() -> None:
    """Compile (or load from the cache) the cell table for the types build_index passes."""
    discs = np.column_stack([np.linspace(0.1, 0.9, GRID_THRESHOLD), np.full(GRID_THRESHOLD, 0.5),
                             np.full(GRID_THRESHOLD, 0.01)])
    build_index(discs, (0.0, 1.0, 0.0, 1.0), 0.01)
