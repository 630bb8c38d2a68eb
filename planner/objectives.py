"""Path fitness (length, obstacle penalty, smoothness, safety) and the exact metrics of one path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.encoding import Encoding
from planner.geometry import menger_curvature, polyline_lengths
from planner.spatial import AllObstacles, GridIndex

# An infeasible path costs more than any feasible one (feasibility first): lengths are in
# map units normalised to a longest side of 1, so no sensible path is this long.
INFEASIBLE_OFFSET = 1.0e3


def bounds_violation(paths: np.ndarray, bounds: tuple[float, float, float, float]) -> np.ndarray:
    """Mean distance by which each path's vertices leave the rectangle, (n,)."""
    x_min, x_max, y_min, y_max = bounds
    x, y = paths[..., 0], paths[..., 1]
    out = (np.maximum(0.0, x_min - x) + np.maximum(0.0, x - x_max)
           + np.maximum(0.0, y_min - y) + np.maximum(0.0, y - y_max))
    return out.mean(axis=-1)


@dataclass(frozen=True)
class PathCost:
    """Vectorised fitness of a population of wolves on one (normalised) map.

    ``graded`` (default): length * (1 + beta * violation), violation the mean over segments
    and obstacles of max(0, 1 - d/r) with d the exact segment-centre distance; infeasible
    paths also carry INFEASIBLE_OFFSET so that any feasible path ranks first. ``flat``: the
    paper's "very big value" for any collision (Section 4.1, Step 3). ``index`` must have
    been built with ``reach = safety_margin``.
    """

    encoding: Encoding
    index: AllObstacles | GridIndex
    bounds: tuple[float, float, float, float]
    penalty: str = "graded"
    penalty_weight: float = 100.0
    smoothness_weight: float = 0.0
    safety_weight: float = 0.0
    safety_margin: float = 0.0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.of_paths(self.encoding.decode(X))

    def of_paths(self, paths: np.ndarray) -> np.ndarray:
        length = polyline_lengths(paths)  # Eq. (18)
        near = self.index.stats(paths[..., :-1, :], paths[..., 1:, :])
        cells = max(1, self.index.count) * near.depth.shape[-1]
        violation = near.depth.sum(axis=-1) / cells + bounds_violation(paths, self.bounds)
        infeasible = violation > 0.0
        if self.penalty == "flat":
            cost = np.where(infeasible, INFEASIBLE_OFFSET, length)
        else:
            cost = length * (1.0 + self.penalty_weight * violation)
            cost = cost + INFEASIBLE_OFFSET * infeasible
        if self.smoothness_weight:
            cost = cost + self.smoothness_weight * bending_energy(paths)
        if self.safety_weight and self.safety_margin > 0 and self.index.count:
            closeness = np.clip(1.0 - near.rim / self.safety_margin, 0.0, 1.0)
            cost = cost + self.safety_weight * length * closeness.mean(axis=-1)
        return cost


def bending_energy(paths: np.ndarray) -> np.ndarray:
    """Integral of squared curvature along each path, sum(kappa^2 * ds), (n,)."""
    kappa = menger_curvature(paths)
    ds = np.linalg.norm(np.diff(paths, axis=-2), axis=-1)
    return (kappa**2 * 0.5 * (ds[..., 1:] + ds[..., :-1])).sum(axis=-1)


def path_metrics(path: np.ndarray, obstacles: np.ndarray,
                 bounds: tuple[float, float, float, float]) -> dict:
    """Exact verdict and metrics of one polyline (world units): every segment, not only vertices.

    ``obstacles`` must already be inflated by the robot radius.
    """
    rim = AllObstacles(obstacles, reach=np.inf).stats(path[:-1], path[1:]).rim.min()
    inside = bounds_violation(path[None], bounds)[0] == 0.0
    kappa = menger_curvature(path)
    return {
        "feasible": bool(inside and rim >= 0.0),
        "length": float(polyline_lengths(path)),
        "min_clearance": float(rim) if len(obstacles) else None,
        "max_curvature": float(kappa.max()) if kappa.size else 0.0,
        "bending_energy": float(bending_energy(path[None])[0]),
    }
