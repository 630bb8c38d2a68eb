"""The planner's typed, frozen result: what plan() returns, the yardstick's verdict, and
their JSON form."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from planner.dubins import dubins_from_point, dubins_paths, dubins_to_point
from planner.guidance import Guidance
from planner.kernels import segments_clear
from planner.maps import MIN_TURNING_RADIUS, Map
from planner.objectives import touching
from planner.scene import Scene, SceneSummary
from planner.verdict import PathMetrics, Violation


@dataclass(frozen=True)
class Timing:
    """Seconds: the whole plan, the optimiser's share, and (in the service) the queue's."""

    total_s: float
    optimize_s: float
    queued_s: float = 0.0


@dataclass(frozen=True)
class Optimality:
    """How far the path is from the best known lower bound on the shortest one."""

    status: str  # exact, lower_bound, skipped or no_path
    detail: str | None
    shortest_length: float | None
    dubins_length: float | None
    lower_bound: float | None
    length_ratio: float | None
    path: np.ndarray | None  # the exact shortest route (world units)


@dataclass(frozen=True)
class PlanResult:
    """One plan: the path and its verdict, how it was found, and what it cost.

    Arrays are numpy; ``to_dict`` gives the JSON contract's plain data."""

    feasible: bool
    violations: tuple[Violation, ...]
    path: np.ndarray  # (k, 2), world units, start to goal
    headings: np.ndarray  # (k,) rad
    waypoints: np.ndarray  # the spline's knots, world units
    length: float
    fitness: float
    metrics: PathMetrics
    convergence: np.ndarray  # best fitness after each iteration
    timing: Timing
    optimality: Optimality
    algorithm: str
    search: str
    seed: int
    nodes: int
    iterations: int
    evaluations: int
    cut_short: str | None  # "stopped", "time_limit" or None
    scene: SceneSummary

    def to_dict(self) -> dict:
        return _plain(self)


def _plain(value: object) -> object:
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def optimality(guidance: Guidance, length: float, m: Map, world: Scene,
               detail: str | None = None) -> Optimality:
    """How far a path of ``length`` is from the best known lower bound on the shortest one:
    the exact shortest route among the obstacles (exact without a turning radius) and,
    with one, the obstacle-free Dubins length between the poses (exact when that Dubins
    path is clear); and that route (world units)."""
    route = guidance.route
    shortest = route.length * m.scale if route is not None else None
    line = None
    if route is not None:
        line = route.polyline * m.scale + m.origin
        line[0], line[-1] = m.start, m.goal
    status, note = guidance.status, guidance.detail
    dubins, dubins_clear = dubins_bound(m, world)
    lower = max((v for v in (shortest, dubins) if v is not None), default=None)
    if m.min_turning_radius > 0.0 and status == "exact":
        straight = route.arcs == 0 and m.start_heading is None and m.goal_heading is None
        if dubins_clear or straight:
            lower = dubins if dubins_clear else shortest
        else:
            status = "lower_bound"
            note = ("with a turning radius the exact shortest path and the Dubins length "
                    "are lower bounds")
    if 0.0 < m.min_turning_radius < MIN_TURNING_RADIUS * m.scale:
        floored = (f"min_turning_radius {m.min_turning_radius:g} was planned as "
                   f"{MIN_TURNING_RADIUS * m.scale:g}, {MIN_TURNING_RADIUS:g} of the bounds' "
                   "longer side")
        note = f"{note}; {floored}" if note else floored
    if detail is not None:
        note = f"{note}; {detail}" if note else detail
    return Optimality(status, note, shortest, dubins, lower,
                      length / lower if lower else None, line)


_DUBINS_FLOOR = 1e-12


def dubins_bound(m: Map, world: Scene) -> tuple[float | None, bool]:
    """The obstacle-free Dubins length between the poses (pose to point with one heading;
    None without a radius or a heading), and whether the shortest such curve between two
    poses keeps clear of ``world``'s obstacles and inside the bounds."""
    hs, hg = m.start_heading, m.goal_heading
    if m.min_turning_radius <= 0.0 or (hs is None and hg is None):
        return None, False
    # Far below the planner's own floor (MIN_TURNING_RADIUS), where the length changes
    # by less than the map's resolution: a radius of 1e-160 of the map overflowed to an
    # infinite length, one of 1e-308 to NaN.
    radius = max(m.min_turning_radius, _DUBINS_FLOOR * m.scale)
    if hg is None:
        return dubins_to_point((*m.start, hs), m.goal, radius), False
    if hs is None:
        return dubins_from_point(m.start, (*m.goal, hg), radius), False
    best = dubins_paths((*m.start, hs), (*m.goal, hg), radius)[0]
    # Straight pieces as one segment each: a step tied to a radius of 1e-7 of the map cut
    # them into hundreds of millions.
    points = best.sample(math.inf, arc_step=radius * np.pi / 64)
    x_min, x_max, y_min, y_max = m.bounds
    inside = bool(np.all((points[:, 0] >= x_min) & (points[:, 0] <= x_max)
                         & (points[:, 1] >= y_min) & (points[:, 1] <= y_max)))
    capsules = world.capsules.copy()
    capsules[:, 4] -= touching(m.bounds)
    clear = inside and bool(segments_clear(points[:-1], points[1:], capsules, 0.0).all())
    return best.length, clear
