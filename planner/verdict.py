"""The verdict on one world-unit path: collision, bounds, curvature and headings, by how much."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.maps import Map
from planner.objectives import path_metrics, touching

# The contract's tolerances: curvature relative to the bound, headings in radians.
CURVATURE_TOLERANCE = 1e-3
HEADING_TOLERANCE = 1e-3
# A drivable path turns less than this at any one vertex: three points that double back
# are collinear, of Menger curvature 0, and only the turn tells a cusp from a straight.
MAX_VERTEX_TURN = np.pi / 2


@dataclass(frozen=True)
class Violation:
    """A constraint the path breaks, by how much, in words."""

    constraint: str
    amount: float
    detail: str


@dataclass(frozen=True)
class PathMetrics:
    """How close the path comes and how it bends (world units)."""

    min_clearance: float | None
    max_curvature: float
    bending_energy: float
    curvature_bound: float | None


@dataclass(frozen=True)
class Verdict:
    """The verdict on one path: drivable and clear when ``violations`` is empty."""

    length: float
    metrics: PathMetrics
    violations: tuple[Violation, ...]

    @property
    def feasible(self) -> bool:
        return not self.violations


def vertex_turns(path: np.ndarray) -> np.ndarray:
    """The turn (rad, 0..pi) at each interior vertex of ``path``; 0 beside a repeated point."""
    d = np.diff(path, axis=0)
    a, b = d[:-1], d[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return np.abs(np.arctan2(cross, np.einsum("ij,ij->i", a, b)))


def heading_errors(path: np.ndarray, m: Map) -> tuple[float, float]:
    """Angle between the first (last) segment of ``path`` and the start (goal) heading."""
    def error(d: np.ndarray, heading: float | None) -> float:
        if heading is None:
            return 0.0
        a = np.arctan2(d[1], d[0]) - heading
        return float(abs((a + np.pi) % (2.0 * np.pi) - np.pi))

    return error(path[1] - path[0], m.start_heading), error(path[-1] - path[-2], m.goal_heading)


def judge(path: np.ndarray, m: Map, capsules: np.ndarray,
          curvature_tolerance: float = CURVATURE_TOLERANCE) -> Verdict:
    """path_metrics of ``path`` against the world ``capsules``, with the curvature bound,
    and the constraints it breaks.

    Measured from the map's corner: a map far from the origin would otherwise lose the
    Menger curvature of closely spaced samples to rounding of their coordinates."""
    x_min, x_max, y_min, y_max = m.bounds
    corner = np.array([x_min, y_min])
    near = capsules.copy()
    near[:, 0:2] -= corner
    near[:, 2:4] -= corner
    measured = path_metrics(path - corner, near, (0.0, x_max - x_min, 0.0, y_max - y_min))
    radius = m.min_turning_radius
    bound = 1.0 / radius if radius > 0.0 else None
    metrics = PathMetrics(measured["min_clearance"], measured["max_curvature"],
                          measured["bending_energy"], bound)
    broken = []
    if not measured["feasible"]:
        rim = metrics.min_clearance
        outside = float(np.max(np.maximum.reduce([x_min - path[:, 0], path[:, 0] - x_max,
                                                  y_min - path[:, 1], path[:, 1] - y_max])))
        if outside > 0.0:
            broken.append(Violation("bounds", outside,
                                    f"the path leaves the bounds by {outside:.6g}"))
        if rim is not None and rim < -touching(m.bounds):
            broken.append(Violation("collision", -rim,
                                    f"the path enters an inflated obstacle by {-rim:.6g}"))
        if not broken:
            broken.append(Violation("collision", 0.0,
                                    "the path holds a point that is not a finite number"))
    turn = float(vertex_turns(path).max(initial=0.0))
    if bound is not None and turn >= MAX_VERTEX_TURN:
        broken.append(Violation("curvature", turn,
                                f"the path turns by {turn:.6g} rad at one vertex: a cusp, "
                                "which no forward-driving vehicle can follow"))
    elif bound is not None and metrics.max_curvature > bound * (1.0 + curvature_tolerance):
        broken.append(Violation("curvature", metrics.max_curvature - bound,
                                f"the path turns at curvature {metrics.max_curvature:.6g} "
                                f"where 1 / min_turning_radius is {bound:.6g}"))
    for name, err in zip(("start_heading", "goal_heading"), heading_errors(path, m),
                         strict=True):
        if err > HEADING_TOLERANCE:
            end = "first" if name == "start_heading" else "last"
            broken.append(Violation(name, err,
                                    f"the path's {end} segment is {err:.6g} rad off {name}"))
    return Verdict(measured["length"], metrics, tuple(broken))
