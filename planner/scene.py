"""The obstacle scene: every obstacle kind as inflated capsules, and the circles a route bends on.

A disc of radius r is a capsule of length zero; an edge of a polygon or of the traced grid
is a capsule of radius robot_radius round the edge. Their union is exactly the inflated
obstacle region (the Minkowski sum with the robot's disc): a path from a free start that
keeps every capsule's radius from every capsule never enters a polygon or a cell, since it
would have to cross an edge first. So one exact distance test, segment to capsule, serves
the fitness, the verdict and the yardstick alike.

A shortest path bends only on the convex parts of that union's boundary: the discs, and
the round corners, circles of radius robot_radius at the polygons' and cells' corners.
Those are the tangent graph's ``circles``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.kernels import segment_capsule_distance
from planner.maps import POINT_ROBOT, Map

AX, AY, BX, BY, R = range(5)
DISC, POLYGON, GRID = range(3)


@dataclass(frozen=True)
class SceneSummary:
    """What a map's obstacles became, counted, for the result."""

    discs: int
    polygons: int
    grid_cells: int
    edges: int
    vertices: int
    covered_discs: int
    # No simplification beyond the exact one is applied yet; the contract has room for one.
    simplified: bool = False
    detail: str | None = None


@dataclass(frozen=True)
class Scene:
    """A map's obstacles, inflated, as capsules (ax, ay, bx, by, r) and corner circles.

    Discs come first, in the map's order: disc k is capsule k and circle k. Each capsule's
    ends are circles ``ends`` (a disc's both its own); ``group`` numbers the obstacle a
    capsule belongs to (a disc, a polygon, a connected set of grid edges), and a group of
    at most SMALL_GROUP capsules is always searched whole. ``reflex`` marks corners on the
    inside of their polygon, which no shortest path touches once the polygon is whole.
    """

    capsules: np.ndarray  # (n, 5)
    ends: np.ndarray  # (n, 2) int: circle at each end
    circles: np.ndarray  # (c, 3): x, y, r
    reflex: np.ndarray  # (c,) bool
    group: np.ndarray  # (n,) int
    kind: np.ndarray  # (n,) int: DISC, POLYGON or GRID
    bounds: tuple[float, float, float, float]
    discs: int
    polygons: int
    grid_cells: int
    covered_discs: int = 0  # the map's discs left out (Map.without_covered_discs)

    @property
    def units(self) -> int:
        """Obstacles for the penalty's mean: a disc, a polygon, a set of grid edges each."""
        return int(len(np.unique(self.group))) if len(self.group) else 0

    @property
    def summary(self) -> SceneSummary:
        """What the obstacles became, for the result's ``scene`` block."""
        return SceneSummary(self.discs, self.polygons, self.grid_cells,
                            edges=len(self.capsules) - self.discs,
                            vertices=len(self.circles) - self.discs,
                            covered_discs=self.covered_discs)

    def with_capsules(self, capsules: np.ndarray) -> Scene:
        """The same scene with the capsules grown, and discs (never edges) moved; a corner
        circle takes the largest radius of the capsules that end there."""
        circles = self.circles.copy()
        circles[:self.discs, :2] = capsules[:self.discs, :2]
        circles[:, 2] = 0.0
        for side in (0, 1):
            np.maximum.at(circles[:, 2], self.ends[:, side], capsules[:, R])
        return replace(self, capsules=capsules, circles=circles)


    def subset(self, mask: np.ndarray) -> Scene:
        """The scene of the capsules in ``mask`` and the circles at their ends."""
        used = np.unique(self.ends[mask].ravel())
        remap = np.full(len(self.circles), -1)
        remap[used] = np.arange(len(used))
        return replace(self, capsules=self.capsules[mask], ends=remap[self.ends[mask]],
                       circles=self.circles[used], reflex=self.reflex[used],
                       group=self.group[mask], kind=self.kind[mask],
                       discs=int(np.count_nonzero(mask[:self.discs])))

    def grown(self, margin: float | np.ndarray) -> Scene:
        """Every capsule grown by ``margin`` (one, or one per capsule)."""
        capsules = self.capsules.copy()
        capsules[:, R] += margin
        return self.with_capsules(capsules)


def nearest_points(points: np.ndarray, capsules: np.ndarray) -> np.ndarray:
    """The point of each capsule's segment nearest the point beside it (or the one point),
    elementwise: points (n, 2) or (2,), capsules (n, 5) -> (n, 2)."""
    a, d = capsules[:, :2], capsules[:, 2:4] - capsules[:, :2]
    len2 = np.einsum("ij,ij->i", d, d)
    w = np.broadcast_to(points, a.shape) - a
    t = np.clip(np.einsum("ij,ij->i", w, d) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
    return a + t[:, None] * d


def point_gaps(points: np.ndarray, capsules: np.ndarray) -> np.ndarray:
    """Distance from each point (p, 2) to each capsule's rim, (p, n): negative inside."""
    points = np.asarray(points, float).reshape(-1, 2)
    return segment_capsule_distance(points, points, capsules).T - capsules[:, R]


def radii_clear_of(capsules: np.ndarray, points: np.ndarray,
                   margin: float | np.ndarray) -> np.ndarray:
    """Each capsule's radius grown by ``margin`` (one, or one per capsule), but by at most
    half its gap to the nearest of ``points`` (start and goal): a grown obstacle never
    covers an end point, and one already touching it does not grow."""
    gap = np.maximum(point_gaps(points, capsules).min(axis=0), 0.0)
    return capsules[:, R] + np.minimum(margin, 0.5 * gap)


# Polygons and grid components of at most this many edges join the exact search whole.
SMALL_GROUP = 64


def edge_radius(m: Map) -> float:
    """The capsule radius of edges: the robot's, but at least POINT_ROBOT of the map, so that
    a point robot crossing an edge is always inside the capsule, never on its rim."""
    return max(m.robot_radius, POINT_ROBOT * m.scale)


def build_scene(m: Map) -> Scene:
    """The scene of the (valid) map ``m`` in its own units."""
    discs = m.inflated
    n = len(discs)
    capsules = [np.column_stack([discs[:, :2], discs[:, :2], discs[:, 2]])]
    ends = [np.repeat(np.arange(n)[:, None], 2, axis=1)]
    centres, reflex, groups = [discs[:, :2]], [np.zeros(n, bool)], [np.arange(n)]
    kinds = [np.full(n, DISC)]
    circles = n
    group = n
    radius = edge_radius(m)
    if m.polygons:
        vertices = np.concatenate(m.polygons)
        sizes = np.array([len(p) for p in m.polygons])
        first = np.repeat(np.cumsum(sizes) - sizes, sizes)
        local = np.arange(len(vertices)) - first
        nxt = first + (local + 1) % np.repeat(sizes, sizes)
        capsules.append(np.column_stack([vertices, vertices[nxt], np.full(len(vertices), radius)]))
        ends.append(circles + np.stack([np.arange(len(vertices)), nxt], axis=1))
        centres.append(vertices)
        reflex.append(~_convex_corners(vertices, sizes, nxt))
        groups.append(group + np.repeat(np.arange(len(sizes)), sizes))
        kinds.append(np.full(len(vertices), POLYGON))
        circles += len(vertices)
        group += len(sizes)
    cells = 0
    if m.grid is not None:
        tracing = m.grid.tracing
        res, origin = m.grid.resolution, m.grid.origin
        corners = origin + tracing.corners * res
        edges = np.column_stack([origin + tracing.edges[:, :2] * res,
                                 origin + tracing.edges[:, 2:] * res])
        capsules.append(np.column_stack([edges, np.full(len(edges), radius)]))
        ends.append(circles + tracing.edge_corners)
        centres.append(corners)
        reflex.append(~tracing.convex)
        groups.append(group + tracing.component)
        kinds.append(np.full(len(edges), GRID))
        cells = int(m.grid.occupied.sum())
    centre = np.concatenate(centres)
    radii = np.concatenate([discs[:, 2], np.full(len(centre) - n, radius)])
    return Scene(np.concatenate(capsules), np.concatenate(ends).astype(np.int64),
                 np.column_stack([centre, radii]), np.concatenate(reflex),
                 np.concatenate(groups).astype(np.int64), np.concatenate(kinds), m.bounds, n,
                 len(m.polygons), cells, m.covered_discs)


def _convex_corners(vertices: np.ndarray, sizes: np.ndarray, nxt: np.ndarray) -> np.ndarray:
    """Per vertex of the simple polygons laid end to end in ``vertices`` (``sizes`` each,
    ``nxt`` each vertex's successor round its polygon): whether its interior angle is under
    180 degrees."""
    prev = np.empty(len(vertices), int)
    prev[nxt] = np.arange(len(vertices))
    before, after = vertices - vertices[prev], vertices[nxt] - vertices
    cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    x, y = vertices[:, 0], vertices[:, 1]
    shoelace = x * y[nxt] - x[nxt] * y
    area = np.add.reduceat(shoelace, np.cumsum(sizes) - sizes)
    return cross * np.repeat(np.sign(area), sizes) > 0.0


def disc_scene(discs: np.ndarray, bounds: tuple[float, float, float, float]) -> Scene:
    """A scene of inflated discs (x, y, r) alone."""
    discs = np.asarray(discs, float).reshape(-1, 3)
    n = len(discs)
    return Scene(np.column_stack([discs[:, :2], discs[:, :2], discs[:, 2]]),
                 np.repeat(np.arange(n)[:, None], 2, axis=1), discs.copy(), np.zeros(n, bool),
                 np.arange(n), np.full(n, DISC), bounds, n, 0, 0)


def as_scene(obstacles: Scene | np.ndarray, bounds: tuple[float, float, float, float]) -> Scene:
    """``obstacles`` as a scene: itself, or a scene of the discs (n, 3) it holds."""
    return obstacles if isinstance(obstacles, Scene) else disc_scene(obstacles, bounds)
