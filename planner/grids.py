"""Occupancy grids (ROS nav_msgs/OccupancyGrid conventions) and their exact tracing into edges.

The occupied cells' union is bounded by cell edges; tracing keeps exactly those edges that
separate an occupied cell from a free one (or from the free space round the grid) and merges
collinear runs of them into one edge each, which loses nothing: the union of the inflated
edges is the same. A run may pass through a point where two occupied cells touch only at a
corner; the corner is then inside both crossing runs' inflated edges, so no vertex is needed
there. Every run end is a corner of the occupied region: convex where one of the four cells
round it is occupied, reflex where three are.
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner.errors import MapError

UNKNOWN_CHOICES = ("occupied", "free")


@dataclass(frozen=True)
class OccupancyGrid:
    """Cells row-major, row 0 the bottom row; ``cells[i, j]`` covers x in
    [ox + j res, ox + (j + 1) res] and y in [oy + i res, oy + (i + 1) res]."""

    resolution: float
    origin: np.ndarray
    cells: np.ndarray  # (height, width) int8: -1 unknown, 0..100
    occupied_thresh: int = 65
    unknown: str = "occupied"

    @classmethod
    def from_dict(cls, data: dict) -> OccupancyGrid:
        """Build from the contract's grid object, checking everything a client can get wrong."""
        def fail(field: str, message: str) -> MapError:
            return MapError("INVALID_GRID", f"grid {field}: {message}", ("grid", field))

        try:
            resolution = float(data["resolution"])
            origin = np.asarray(data["origin"], float).reshape(2)
            width, height = int(data["width"]), int(data["height"])
        except KeyError as exc:
            raise fail(str(exc.args[0]), "missing") from None
        except (TypeError, ValueError):
            raise MapError("INVALID_GRID", "grid resolution, origin, width and height must be "
                           "numbers (origin a pair)", ("grid",)) from None
        if not (np.isfinite(resolution) and resolution > 0):
            raise fail("resolution", f"must be a finite number > 0, not {resolution}")
        if not np.all(np.isfinite(origin)):
            raise fail("origin", "must be finite")
        if width < 1 or height < 1:
            raise fail("width", f"width and height must be >= 1, not {width} x {height}")
        thresh = int(data.get("occupied_thresh", 65))
        if not 0 <= thresh <= 100:
            raise fail("occupied_thresh", f"must lie in 0..100, not {thresh}")
        unknown = data.get("unknown", "occupied")
        if unknown not in UNKNOWN_CHOICES:
            raise fail("unknown", f"must be one of {UNKNOWN_CHOICES}, not {unknown!r}")
        cells = _decode(data.get("data"), width * height, fail)
        return cls(resolution, origin, cells.reshape(height, width), thresh, unknown)

    @property
    def height(self) -> int:
        return self.cells.shape[0]

    @property
    def width(self) -> int:
        return self.cells.shape[1]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid."""
        ox, oy = (float(v) for v in self.origin)
        return (ox, ox + self.width * self.resolution, oy, oy + self.height * self.resolution)

    @property
    def occupied(self) -> np.ndarray:
        """(height, width) bool: the cells that are obstacles."""
        known = self.cells >= self.occupied_thresh
        if self.unknown == "occupied":
            return known | (self.cells < 0)
        return known & (self.cells >= 0)

    @cached_property
    def tracing(self) -> Tracing:
        """The occupied cells' boundary, in cell units (see ``trace``)."""
        return trace(self.occupied)

    def scaled(self, origin: np.ndarray, scale: float) -> OccupancyGrid:
        """The same grid in units where ``origin`` is 0 and ``scale`` is 1 (traced once:
        the tracing, in cell units, carries over)."""
        out = OccupancyGrid(self.resolution / scale, (self.origin - origin) / scale,
                            self.cells, self.occupied_thresh, self.unknown)
        out.__dict__["tracing"] = self.tracing
        return out


def _decode(data: object, count: int, fail) -> np.ndarray:
    """The cell values of ``data``: a list of ints or a base64 string of signed bytes."""
    if isinstance(data, str):
        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            raise fail("data", "is not valid base64") from None
        cells = np.frombuffer(raw, dtype=np.int8)
    elif isinstance(data, (list, tuple, np.ndarray)):
        values = np.asarray(data)
        if values.ndim != 1 or not (values.size == 0 or np.issubdtype(values.dtype, np.integer)):
            raise fail("data", "must be a flat list of integers")
        if values.size and (values.min() < -1 or values.max() > 100):
            bad = int(np.flatnonzero((values < -1) | (values > 100))[0])
            raise fail("data", f"cell values lie in -1..100; cell {bad} holds {values[bad]}")
        cells = values.astype(np.int8)
    else:
        raise fail("data", "must be a list of integers or a base64 string")
    if cells.size != count:
        raise fail("data", f"holds {cells.size} cells; width x height is {count}")
    if cells.size and (cells.min() < -1 or cells.max() > 100):
        bad = int(np.flatnonzero((cells < -1) | (cells > 100))[0])
        raise fail("data", f"cell values lie in -1..100; cell {bad} holds {cells[bad]}")
    return cells


@dataclass(frozen=True)
class Tracing:
    """A grid's occupied region as merged boundary edges, in cell units (lattice points)."""

    edges: np.ndarray  # (e, 4) int: x0, y0, x1, y1 of each edge, x = column, y = row
    corners: np.ndarray  # (v, 2) int: every edge end, once
    convex: np.ndarray  # (v,) bool: one of the four cells round the corner is occupied
    edge_corners: np.ndarray  # (e, 2) int: the corners at each edge's ends
    component: np.ndarray  # (e,) int: edges joined through shared corners, numbered


def trace(occupied: np.ndarray) -> Tracing:
    """Boundary edges of the union of the True cells of ``occupied`` (height, width)."""
    occ = np.pad(np.asarray(occupied, bool), 1)
    # Horizontal edges on the line y = i between rows i - 1 and i; vertical ones on x = j.
    horizontal = occ[:-1, 1:-1] != occ[1:, 1:-1]  # (H + 1, W)
    vertical = occ[1:-1, :-1] != occ[1:-1, 1:]  # (H, W + 1)
    h_rows, h_start, h_stop = _runs(horizontal)
    v_cols, v_start, v_stop = _runs(vertical.T)
    edges = np.concatenate([
        np.stack([h_start, h_rows, h_stop, h_rows], axis=1),
        np.stack([v_cols, v_start, v_cols, v_stop], axis=1),
    ]).astype(np.int64)
    width = occupied.shape[1]
    ends = np.concatenate([edges[:, :2], edges[:, 2:]])
    ids, edge_corners = np.unique(ends[:, 1] * (width + 1) + ends[:, 0], return_inverse=True)
    corners = np.stack([ids % (width + 1), ids // (width + 1)], axis=1)
    edge_corners = edge_corners.reshape(2, -1).T
    # The four cells round lattice point (x, y) are occ[y - 1 + 1 .. y + 1, x - 1 + 1 .. x + 1]
    # in the padded array.
    x, y = corners[:, 0], corners[:, 1]
    around = (occ[y, x].astype(int) + occ[y, x + 1] + occ[y + 1, x] + occ[y + 1, x + 1])
    return Tracing(edges, corners, around == 1, edge_corners,
                   _components(edge_corners, len(corners)))


def _runs(lines: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of True along each row of ``lines``: (row, first, one past the last)."""
    padded = np.pad(lines, ((0, 0), (1, 1)))
    change = np.diff(padded.astype(np.int8), axis=1)
    rows, starts = np.nonzero(change == 1)
    _, stops = np.nonzero(change == -1)
    return rows, starts, stops


def _components(edge_corners: np.ndarray, corners: int) -> np.ndarray:
    """Connected components of edges that share a corner."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not len(edge_corners):
        return np.zeros(0, np.int64)
    graph = coo_matrix((np.ones(len(edge_corners)), (edge_corners[:, 0], edge_corners[:, 1])),
                       shape=(corners, corners))
    _, labels = connected_components(graph, directed=False)
    return labels[edge_corners[:, 0]].astype(np.int64)
