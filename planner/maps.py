"""The map model: bounds, discs, polygons, a grid, start and goal poses, the robot; checks."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import shapely

from planner.errors import MapError
from planner.grids import OccupancyGrid
from planner.kernels import covered_discs

__all__ = ["Map", "MapError", "OccupancyGrid"]

# Map numbers beyond this magnitude overflow the squared lengths and curvatures (1e150 did).
MAX_COORDINATE = 1e100
# A span below this (or below RESOLUTION of its coordinates) has no room to plan in.
MIN_SPAN = 1e-100
RESOLUTION = 1e-9
# A point robot (robot_radius 0) keeps this fraction of the map from polygons and cells (a
# hundred times the exact search's tolerance, so that the edges count there), so
# that crossing an edge is never a touch: see planner.scene.edge_radius.
POINT_ROBOT = 1e-7
# A turning radius below this fraction of the map is planned with this one: a turn that
# tight is a turn on the spot at the map's size, and the arcs of a tighter one round away
# (on a radius of 1e-10 of the map a path left its start 22 degrees off its heading). The
# paths keep the client's looser bound; each turn costs up to pi times this much of the map
# more than the client's radius would, and the answer's optimality detail says so.
MIN_TURNING_RADIUS = 1e-6
# A turning radius above this many times the map is refused: within the map its curves are
# straight to rounding, and the Dubins arithmetic at 1e7 times lost the straight line.
MAX_TURNING_RADIUS = 1e6
# A disc is left out only when the others hold its rim this deep (of the map's longer
# side): far past rounding and past the verdict's touching tolerance, so a path the verdict
# passes among the rest passes among all.
COVER_SLACK = 1e-9


@dataclass(frozen=True)
class Map:
    """A rectangular field with static obstacles; the robot is a disc (Assumptions 1-2 of the
    paper, with polygons and cells beside the discs).

    ``bounds`` is (x_min, x_max, y_min, y_max); ``obstacles`` has one row (x, y, r) per disc;
    ``polygons`` one (k, 2) array of vertices each. ``disc_index`` and ``polygon_index`` give
    each disc's and polygon's place in the request's obstacle list. ``start_heading`` and
    ``goal_heading`` (radians, counter-clockwise from +x) fix the directions the path leaves
    and arrives in; ``min_turning_radius`` (0: turns on the spot) bounds its curvature.
    """

    bounds: tuple[float, float, float, float]
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    robot_radius: float = 0.0
    polygons: tuple[np.ndarray, ...] = ()
    grid: OccupancyGrid | None = None
    disc_index: np.ndarray | None = None
    polygon_index: np.ndarray | None = None
    start_heading: float | None = None
    goal_heading: float | None = None
    min_turning_radius: float = 0.0
    covered_discs: int = 0

    @classmethod
    def from_dict(cls, data: dict) -> Map:
        """Build from the contract's map shape (``bounds`` a dict, obstacles dicts)."""
        discs, polygons, disc_index, polygon_index = [], [], [], []
        for i, o in enumerate(data.get("obstacles", [])):
            kind = o.get("type", "circle")
            if kind == "polygon":
                polygons.append(_vertices(o.get("points"), i))
                polygon_index.append(i)
            elif kind == "circle":
                discs.append([o["x"], o["y"], o["r"]])
                disc_index.append(i)
            else:
                raise MapError("INVALID_OBSTACLE", f"obstacle {i} has type {kind!r}; "
                               "types are 'circle' and 'polygon'", ("obstacles", i, "type"))
        grid = OccupancyGrid.from_dict(data["grid"]) if data.get("grid") is not None else None
        b = data.get("bounds")
        if b is None:
            if grid is None:
                raise MapError("INVALID_MAP", "bounds are needed unless a grid gives them",
                               ("bounds",))
            bounds = grid.extent
        else:
            bounds = (float(b["x_min"]), float(b["x_max"]), float(b["y_min"]), float(b["y_max"]))
        return cls(
            bounds=bounds,
            start=np.asarray(data["start"], float),
            goal=np.asarray(data["goal"], float),
            obstacles=np.array(discs, float).reshape(-1, 3),
            robot_radius=float(data.get("robot_radius", 0.0)),
            polygons=tuple(polygons),
            grid=grid,
            disc_index=np.array(disc_index, int),
            polygon_index=np.array(polygon_index, int),
            start_heading=_heading(data.get("start_heading")),
            goal_heading=_heading(data.get("goal_heading")),
            min_turning_radius=float(data.get("min_turning_radius") or 0.0),
        )

    @property
    def posed(self) -> bool:
        """Whether a heading or a turning radius constrains the path's shape."""
        return (self.start_heading is not None or self.goal_heading is not None
                or self.min_turning_radius > 0.0)

    @property
    def inflated(self) -> np.ndarray:
        """Discs with the robot radius added to each radius (Assumption 2)."""
        out = self.obstacles.copy()
        out[:, 2] += self.robot_radius
        return out

    @property
    def scale(self) -> float:
        x_min, x_max, y_min, y_max = self.bounds
        return max(x_max - x_min, y_max - y_min)

    @property
    def origin(self) -> np.ndarray:
        x_min, _, y_min, _ = self.bounds
        return np.array([x_min, y_min])

    def request_index(self, kind: str, k: int) -> int:
        """The place in the request's obstacle list of disc or polygon ``k``."""
        index = self.disc_index if kind == "disc" else self.polygon_index
        return int(index[k]) if index is not None and len(index) > k else k

    def _first_holding(self, bad: Callable[[np.ndarray], np.ndarray]
                       ) -> tuple[str | int, ...] | None:
        """The location of the first number ``bad`` flags among the bounds, the ends, the
        robot's radius and the discs."""
        every = np.concatenate([np.asarray(self.bounds, float), self.start, self.goal,
                                [self.robot_radius], self.obstacles.ravel()])
        if not bad(every).any():  # the usual answer, in one pass rather than one per part
            return None
        for name, value in (("bounds", self.bounds), ("start", self.start),
                            ("goal", self.goal), ("robot_radius", self.robot_radius)):
            if np.any(bad(np.asarray(value, float))):
                return (name,)
        rows = np.any(bad(self.obstacles), axis=1)
        if rows.any():
            return ("obstacles", self.request_index("disc", int(np.argmax(rows))))
        return None

    def validate(self) -> None:
        """Raise MapError for a map on which no path can exist."""
        for bad, what in ((lambda v: ~np.isfinite(v), "a NaN or infinite number"),
                          (lambda v: np.abs(v) > MAX_COORDINATE,
                           f"a number beyond +-{MAX_COORDINATE:g}; choose a unit closer to "
                           "the map's size")):
            where = self._first_holding(bad)
            if where is not None:
                name = where[0] if len(where) == 1 else f"obstacle {where[1]}"
                raise MapError("INVALID_MAP", f"{name} holds {what}", where)
        x_min, x_max, y_min, y_max = self.bounds
        if not (x_max > x_min and y_max > y_min):
            raise MapError("INVALID_MAP", "bounds are empty or inverted", ("bounds",))
        for axis, lo, hi in (("x", x_min, x_max), ("y", y_min, y_max)):
            floor = max(MIN_SPAN, RESOLUTION * max(abs(lo), abs(hi)))
            if hi - lo < floor:
                raise MapError("INVALID_MAP",
                               f"bounds {axis}_min..{axis}_max span {hi - lo:g}, too small to "
                               f"plan in (at least {floor:g} at these coordinates)",
                               ("bounds", f"{axis}_max"))
        if self.robot_radius < 0:
            raise MapError("INVALID_MAP", "robot_radius is negative", ("robot_radius",))
        for name in ("start_heading", "goal_heading", "min_turning_radius"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and abs(value) <= MAX_COORDINATE):
                raise MapError("INVALID_MAP", f"{name} is not a finite number within "
                               f"+-{MAX_COORDINATE:g}", (name,))
        if self.min_turning_radius < 0:
            raise MapError("INVALID_MAP", "min_turning_radius is negative",
                           ("min_turning_radius",))
        if self.min_turning_radius > MAX_TURNING_RADIUS * self.scale:
            raise MapError("INVALID_MAP", f"min_turning_radius {self.min_turning_radius:g} is "
                           f"more than {MAX_TURNING_RADIUS:g} times the bounds' longer side "
                           f"({self.scale:g}): its curves are straight lines across the map; "
                           f"give at most {MAX_TURNING_RADIUS * self.scale:g}",
                           ("min_turning_radius",))
        if np.any(self.obstacles[:, 2] <= 0):
            k = int(np.argmax(self.obstacles[:, 2] <= 0))
            i = self.request_index("disc", k)
            raise MapError("INVALID_MAP", f"obstacle {i} has a radius <= 0", ("obstacles", i, "r"))
        for k, points in enumerate(self.polygons):
            _check_polygon(points, self.shapes[k], self.request_index("polygon", k))
        if self.grid is not None and np.any(np.abs(np.asarray(self.grid.extent))
                                            > MAX_COORDINATE):
            raise MapError("INVALID_GRID", "the grid reaches beyond +-"
                           f"{MAX_COORDINATE:g}", ("grid", "origin"))
        for name, point in (("start", self.start), ("goal", self.goal)):
            if not (x_min <= point[0] <= x_max and y_min <= point[1] <= y_max):
                raise MapError(f"{name.upper()}_OUTSIDE_MAP",
                               f"{name} {point.tolist()} lies outside the bounds", (name,))
            what = self.occupant(point)
            if what is not None:
                raise MapError(f"{name.upper()}_OCCUPIED",
                               f"{name} {point.tolist()} lies inside {what} (inflated by "
                               f"robot_radius {self.robot_radius})", (name,))
        if np.all(np.abs(self.goal - self.start) <= RESOLUTION * self.scale):
            gap = float(np.hypot(*(self.goal - self.start)))
            raise MapError("INVALID_MAP", "start and goal are the same point" if gap == 0.0
                           else f"start and goal are {gap:g} apart, within {RESOLUTION:g} of "
                           f"the bounds' longer side ({self.scale:g}) in each coordinate, "
                           "too close to tell apart: give bounds nearer the area the path "
                           "crosses",
                           ("goal",))

    def occupant(self, point: np.ndarray) -> str | None:
        """What inflated obstacle holds ``point`` in its interior, named for a client, or None."""
        inf = self.inflated
        inside = np.flatnonzero(np.hypot(inf[:, 0] - point[0], inf[:, 1] - point[1]) < inf[:, 2])
        if inside.size:
            return f"obstacle {self.request_index('disc', int(inside[0]))}"
        reach = max(self.robot_radius, POINT_ROBOT * self.scale)
        if self.polygons:
            near = np.flatnonzero(shapely.distance(self.shapes, shapely.Point(point)) < reach)
            if near.size:
                return f"obstacle {self.request_index('polygon', int(near[0]))} (a polygon)"
        if self.grid is not None:
            cell = _occupied_cell_near(self.grid, np.asarray(point, float), reach)
            if cell is not None:
                return f"the grid's occupied cell at row {cell[0]}, column {cell[1]}"
        return None

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Per point (n, 2): whether it lies inside a polygon or an occupied grid cell, the
        robot's radius not counted. Deep inside one, a point is as far from the edges (the
        capsules) as one in the open."""
        points = np.asarray(points, float).reshape(-1, 2)
        out = np.zeros(len(points), bool)
        if self.polygons:
            hit, _ = shapely.STRtree(self.shapes).query(shapely.points(points),
                                                        predicate="within")
            out[hit] = True
        if self.grid is not None:
            g = self.grid
            cell = np.floor((points - np.asarray(g.origin)) / g.resolution).astype(np.int64)
            on = (cell >= 0).all(axis=1) & (cell[:, 0] < g.width) & (cell[:, 1] < g.height)
            out[on] |= g.occupied[cell[on, 1], cell[on, 0]]
        return out

    @cached_property
    def shapes(self) -> np.ndarray:
        """The polygons as shapely geometries, for validity and distances."""
        return np.array([shapely.Polygon(v) if len(v) >= 3 and np.isfinite(v).all()
                         else shapely.Polygon()
                         for v in self.polygons], dtype=object)

    def without_covered_discs(self) -> Map:
        """The valid map without the discs that no path from its start can meet: inside
        another disc, or with the whole rim inflated by the robot's radius inside others or
        beyond the bounds. The free space a path can reach stays as it was, but every
        obstacle test gets cheaper: 10,000 discs piled in one block keep a hundred or so."""
        covered = covered_discs(self.inflated, self.bounds, COVER_SLACK * self.scale)
        if not covered.any():
            return self
        keep = ~covered
        index = self.disc_index if self.disc_index is not None and len(self.disc_index) else None
        return replace(self, obstacles=self.obstacles[keep],
                       disc_index=None if index is None else index[keep],
                       covered_discs=self.covered_discs + int(covered.sum()))

    def normalized(self) -> Map:
        """The same map scaled so that the bounds' longer side is 1 and x_min, y_min is 0.

        The optimiser works in these units so that its constants (penalty, tolerances)
        mean the same on a 1 m cell and on a 10 km field.
        """
        s, o = self.scale, self.origin
        x_min, x_max, y_min, y_max = self.bounds
        obstacles = self.obstacles.copy()
        obstacles[:, :2] = (obstacles[:, :2] - o) / s
        obstacles[:, 2] /= s
        return Map(
            bounds=(0.0, (x_max - x_min) / s, 0.0, (y_max - y_min) / s),
            start=(self.start - o) / s,
            goal=(self.goal - o) / s,
            obstacles=obstacles,
            robot_radius=self.robot_radius / s,
            polygons=tuple((p - o) / s for p in self.polygons),
            grid=None if self.grid is None else self.grid.scaled(o, s),
            disc_index=self.disc_index,
            polygon_index=self.polygon_index,
            start_heading=self.start_heading,
            goal_heading=self.goal_heading,
            min_turning_radius=(max(self.min_turning_radius / s, MIN_TURNING_RADIUS)
                                if self.min_turning_radius > 0.0 else 0.0),
            covered_discs=self.covered_discs,
        )


def _heading(value: object) -> float | None:
    """A heading read modulo 2 pi, into [-pi, pi] if it lies outside: the planner's angle
    arithmetic (a difference taken modulo 2 pi, a Dubins pose's remainder) loses a large
    angle's direction, where sine and cosine reduce it exactly. A value that validate
    refuses (not finite, or beyond MAX_COORDINATE) is kept for it to name."""
    if value is None:
        return None
    angle = float(value)
    if math.pi < abs(angle) <= MAX_COORDINATE:
        return math.atan2(math.sin(angle), math.cos(angle))
    return angle


def _vertices(points: object, i: int) -> np.ndarray:
    """A polygon's vertices as an (k, 2) array, without repeats of a vertex just before."""
    try:
        vertices = np.asarray(points, float).reshape(-1, 2)
    except (TypeError, ValueError):
        raise MapError("INVALID_OBSTACLE", f"obstacle {i}: points must be a list of [x, y] pairs",
                       ("obstacles", i, "points")) from None
    if len(vertices) and np.array_equal(vertices[0], vertices[-1]):
        vertices = vertices[:-1]  # a ring closed as in GeoJSON
    keep = np.ones(len(vertices), bool)
    keep[1:] = np.any(vertices[1:] != vertices[:-1], axis=1)
    return vertices[keep]


def _check_polygon(vertices: np.ndarray, polygon: shapely.Polygon, i: int) -> None:
    where = ("obstacles", i, "points")
    if not np.all(np.isfinite(vertices)) or np.any(np.abs(vertices) > MAX_COORDINATE):
        raise MapError("INVALID_OBSTACLE", f"obstacle {i}: a vertex is not a finite number "
                       f"within +-{MAX_COORDINATE:g}", where)
    if len(vertices) < 3:
        raise MapError("INVALID_OBSTACLE", f"obstacle {i}: a polygon needs at least 3 distinct "
                       f"vertices, not {len(vertices)}", where)
    if not polygon.is_valid:
        reason = shapely.is_valid_reason(polygon)
        raise MapError("INVALID_OBSTACLE", f"obstacle {i}: not a simple polygon ({reason})", where)
    if not polygon.area > 0:
        raise MapError("INVALID_OBSTACLE", f"obstacle {i}: the polygon has no area", where)


def _occupied_cell_near(grid: OccupancyGrid, point: np.ndarray,
                        reach: float) -> tuple[int, int] | None:
    """(row, column) of the occupied cell nearest ``point`` within ``reach`` of it, if any."""
    res = grid.resolution
    lo = np.floor((point - reach - grid.origin) / res).astype(int)
    hi = np.floor((point + reach - grid.origin) / res).astype(int)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [grid.width - 1, grid.height - 1])
    if np.any(hi < lo):
        return None
    block = grid.occupied[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
    rows, cols = np.nonzero(block)
    if not rows.size:
        return None
    rows, cols = rows + lo[1], cols + lo[0]
    x0 = grid.origin[0] + cols * res
    y0 = grid.origin[1] + rows * res
    dx = np.maximum(0.0, np.maximum(x0 - point[0], point[0] - (x0 + res)))
    dy = np.maximum(0.0, np.maximum(y0 - point[1], point[1] - (y0 + res)))
    d = np.hypot(dx, dy)
    k = int(np.argmin(d))
    return (int(rows[k]), int(cols[k])) if d[k] < reach else None
