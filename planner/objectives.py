"""Path fitness (length, obstacle penalty, smoothness, safety) and the exact metrics of one path."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner import kernels
from planner.encoding import Encoding
from planner.fillets import MAX_TURN, FilletEncoding
from planner.geometry import menger_curvature, polyline_lengths
from planner.kernels import INFEASIBLE_OFFSET
from planner.spatial import AllObstacles, GridIndex

# A path may touch a rim to within this fraction of the map (rounding), never enter it.
TOUCH = 1e-12

__all__ = ["INFEASIBLE_OFFSET", "PathCost", "path_metrics"]


@dataclass(frozen=True)
class PathCost:
    """Fitness of a population of wolves on one (normalised) map, one compiled pass per call.

    ``graded`` (default): length * (1 + beta * violation), violation the mean over segments
    and obstacles of max(0, 1 - d/r) with d the exact segment-centre distance, plus the mean
    distance by which the vertices leave the bounds; infeasible paths also carry
    INFEASIBLE_OFFSET so that any feasible path ranks first. ``flat``: the paper's "very big
    value" for any collision (Section 4.1, Step 3). ``smoothness_weight`` adds the bending
    energy, ``safety_weight`` adds length times the mean over segments of
    clip(1 - rim / safety_margin, 0, 1). ``index`` must have been built with
    ``reach = safety_margin``. ``threads``: how many threads a large population is scored
    on (planner.kernels.THREADED_SEGMENTS), every cost the same.
    """

    encoding: Encoding
    index: AllObstacles | GridIndex
    bounds: tuple[float, float, float, float]
    penalty: str = "graded"
    penalty_weight: float = 100.0
    smoothness_weight: float = 0.0
    safety_weight: float = 0.0
    safety_margin: float = 0.0
    threads: int = 1

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Cost of each wolf's decoded path, X (n, d) -> (n,)."""
        return self._cost(X)

    @cached_property
    def _cost(self) -> Callable[[np.ndarray], np.ndarray]:
        return kernels.fitness_function(
            *self.encoding.affine, self.index.grid, self.bounds, self.penalty == "flat",
            self.penalty_weight, self.smoothness_weight, self.safety_weight, self.safety_margin,
            self.threads)


# A corner's arc may fall short of the turning radius by this share (rounding) unpenalised.
RADIUS_SLACK = 1e-9


@dataclass(frozen=True)
class DrivableCost:
    """PathCost's fitness of a fillet encoding's paths, plus the curvature bound: a path
    whose arcs fall short of the turning radius (``excess`` > RADIUS_SLACK) carries
    INFEASIBLE_OFFSET and length * penalty_weight * excess / corners, so that drivable
    paths rank first and the shortfall is graded."""

    encoding: FilletEncoding
    index: AllObstacles | GridIndex
    bounds: tuple[float, float, float, float]
    penalty: str = "graded"
    penalty_weight: float = 100.0
    smoothness_weight: float = 0.0
    safety_weight: float = 0.0
    safety_margin: float = 0.0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        cost, excess, length = self._fillet_cost(X)
        short = excess > RADIUS_SLACK * self.encoding.nodes
        extra = np.where(cost < INFEASIBLE_OFFSET, INFEASIBLE_OFFSET, 0.0)
        if self.penalty != "flat":
            extra = extra + length * self.penalty_weight * excess / self.encoding.nodes
        return np.where(short, cost + extra, cost)

    @cached_property
    def _fillet_cost(self) -> Callable[[np.ndarray], tuple[np.ndarray, ...]]:
        e = self.encoding
        return kernels.fillet_fitness(
            e.base, e.moves, e.start, e.goal, e.radii, e.min_radius, e.reserve, e.tau,
            MAX_TURN, self.index.grid, self.bounds, self.penalty == "flat",
            self.penalty_weight, self.smoothness_weight, self.safety_weight,
            self.safety_margin)


@dataclass(frozen=True)
class PosePenalty:
    """The 1-D and 2-D searches' fitness with a pose's constraints as penalty terms: a
    path turning tighter than ``radius`` somewhere, or leaving or arriving off the
    headings, carries INFEASIBLE_OFFSET and length * penalty_weight * (mean curvature
    excess over 1 / radius, relative, plus each heading's error in radians); a path is
    judged by its worst vertex, as the verdict judges it, and graded by the mean."""

    cost: PathCost
    radius: float
    start_heading: float | None
    goal_heading: float | None
    tolerance: float

    @property
    def encoding(self) -> Encoding:
        return self.cost.encoding

    def __call__(self, X: np.ndarray) -> np.ndarray:
        cost = self.cost(X)
        paths = self.cost.encoding.decode(X)
        violation, worst = np.zeros(len(cost)), np.zeros(len(cost))
        if self.radius > 0.0:
            over = np.maximum(menger_curvature(paths) * self.radius - 1.0, 0.0)
            violation += over.mean(axis=1)
            worst = over.max(axis=1)
        for heading, d in ((self.start_heading, paths[:, 1] - paths[:, 0]),
                           (self.goal_heading, paths[:, -1] - paths[:, -2])):
            if heading is not None:
                off = np.arctan2(d[:, 1], d[:, 0]) - heading
                error = np.abs((off + np.pi) % (2.0 * np.pi) - np.pi)
                violation += error
                worst = np.maximum(worst, error)
        bad = worst > self.tolerance
        extra = np.where(cost < INFEASIBLE_OFFSET, INFEASIBLE_OFFSET, 0.0)
        extra = extra + polyline_lengths(paths) * self.cost.penalty_weight * violation
        return np.where(bad, cost + extra, cost)


def touching(bounds: tuple[float, float, float, float]) -> float:
    """How far inside a rim still counts as touching it, not entering: TOUCH of the map's
    longer side, a few roundings of a coordinate (a start placed on a rim is allowed)."""
    x_min, x_max, y_min, y_max = bounds
    return TOUCH * max(x_max - x_min, y_max - y_min)


def path_metrics(path: np.ndarray, obstacles: np.ndarray,
                 bounds: tuple[float, float, float, float]) -> dict:
    """Exact verdict and metrics of one polyline (world units): every segment, not only vertices.

    ``obstacles`` must already be inflated by the robot radius. Time at most O(segments x
    discs), memory O(segments) whatever the number of discs.
    """
    length, rim, outside, max_kappa, bend = kernels.path_metrics(path, obstacles, bounds)
    # NaN compares false everywhere, so without this a NaN vertex would pass every test.
    finite = bool(np.isfinite(path).all())
    return {
        "feasible": finite and bool(outside == 0.0 and rim >= -touching(bounds)),
        "length": length,
        "min_clearance": rim if len(obstacles) else None,
        "max_curvature": max_kappa,
        "bending_energy": bend,
    }
