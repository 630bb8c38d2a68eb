"""The verdict on one world-unit path: collision, bounds, curvature and headings, by how much."""

from __future__ import annotations

import numpy as np

from planner.maps import Map
from planner.objectives import path_metrics, touching

# The contract's tolerances: curvature relative to the bound, headings in radians.
CURVATURE_TOLERANCE = 1e-3
HEADING_TOLERANCE = 1e-3
# A drivable path turns less than this at any one vertex: three points that double back
# are collinear, of Menger curvature 0, and only the turn tells a cusp from a straight.
MAX_VERTEX_TURN = np.pi / 2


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
          curvature_tolerance: float = CURVATURE_TOLERANCE) -> tuple[dict, list[dict]]:
    """path_metrics of ``path`` against the world ``capsules``, with the curvature bound,
    and the constraints it breaks (empty when it is drivable and clear).

    Measured from the map's corner: a map far from the origin would otherwise lose the
    Menger curvature of closely spaced samples to rounding of their coordinates."""
    x_min, x_max, y_min, y_max = m.bounds
    corner = np.array([x_min, y_min])
    near = capsules.copy()
    near[:, 0:2] -= corner
    near[:, 2:4] -= corner
    metrics = path_metrics(path - corner, near, (0.0, x_max - x_min, 0.0, y_max - y_min))
    radius = m.min_turning_radius
    metrics["curvature_bound"] = 1.0 / radius if radius > 0.0 else None
    broken = []
    if not metrics["feasible"]:
        rim = metrics["min_clearance"]
        outside = float(np.max(np.maximum.reduce([x_min - path[:, 0], path[:, 0] - x_max,
                                                  y_min - path[:, 1], path[:, 1] - y_max])))
        if outside > 0.0:
            broken.append({"constraint": "bounds", "amount": outside,
                           "detail": f"the path leaves the bounds by {outside:.6g}"})
        if rim is not None and rim < -touching(m.bounds):
            broken.append({"constraint": "collision", "amount": -rim,
                           "detail": f"the path enters an inflated obstacle by {-rim:.6g}"})
        if not broken:
            broken.append({"constraint": "collision", "amount": 0.0,
                           "detail": "the path holds a point that is not a finite number"})
    bound = metrics["curvature_bound"]
    turn = float(vertex_turns(path).max(initial=0.0))
    if bound is not None and turn >= MAX_VERTEX_TURN:
        broken.append({"constraint": "curvature", "amount": turn,
                       "detail": f"the path turns by {turn:.6g} rad at one vertex: a cusp, "
                       "which no forward-driving vehicle can follow"})
    elif bound is not None and metrics["max_curvature"] > bound * (1.0 + curvature_tolerance):
        over = metrics["max_curvature"] - bound
        broken.append({"constraint": "curvature", "amount": over,
                       "detail": f"the path turns at curvature {metrics['max_curvature']:.6g} "
                       f"where 1 / min_turning_radius is {bound:.6g}"})
    for name, err in zip(("start_heading", "goal_heading"), heading_errors(path, m),
                         strict=True):
        if err > HEADING_TOLERANCE:
            broken.append({"constraint": name, "amount": err,
                           "detail": f"the path's {'first' if name == 'start_heading' else 'last'}"
                           f" segment is {err:.6g} rad off {name}"})
    metrics["feasible"] = not broken
    return metrics, broken
