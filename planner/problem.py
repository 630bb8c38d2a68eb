"""The optimisation problem of a map: the guarded obstacles, the encoding's fitness, and the
tests that a normalised path is clear both for the optimiser and for the verdict."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.encoding import Encoding, make_encoding
from planner.fillets import FilletEncoding
from planner.maps import Map
from planner.objectives import TOUCH, DrivableCost, PathCost, PosePenalty, touching
from planner.scene import Scene, build_scene, point_gaps, radii_clear_of
from planner.settings import PlanSettings
from planner.spatial import build_index
from planner.verdict import CURVATURE_TOLERANCE, judge

# Obstacles grow by this fraction of the map's size inside the optimiser, so that a path it
# scores as clear is still clear after the round trip to world units.
CLEARANCE_GUARD = 1e-7
# Dense samples per unit of route length the route search starts from (its index's cell).
ROUTE_SAMPLES_PER_UNIT = 400


@dataclass(frozen=True)
class Problem:
    """A map and settings turned into a box-bounded minimisation in normalised units."""

    world: Map
    local: Map
    encoding: Encoding | FilletEncoding
    cost: PathCost | DrivableCost | PosePenalty

    def to_world(self, points: np.ndarray) -> np.ndarray:
        return points * self.world.scale + self.world.origin


def build_problem(m: Map, settings: PlanSettings, search: str | None = None,
                  nodes: int | None = None, encoding: Encoding | FilletEncoding | None = None,
                  scene: Scene | None = None, threads: int = 1) -> Problem:
    """The optimisation problem of the valid map ``m`` under ``settings`` (``scene``: the
    normalised scene, if built already); ``search`` and ``nodes`` override
    the settings', ``encoding`` (a route corridor or a drivable seed's) both. With a turning
    radius, a spline encoding's fitness carries the curvature bound and the headings as
    penalty terms. ``threads``: what a spline encoding's fitness may use (PathCost)."""
    local = m.normalized()
    scene = scene or build_scene(local)
    obstacles = guarded(local, scene)
    encoding = encoding or make_encoding(local, search or settings.search,
                                         nodes or settings.nodes, settings.samples_per_segment)
    segments = encoding.decode(np.zeros((1, len(encoding.lower)))).shape[1] - 1
    straight = float(np.hypot(*(local.goal - local.start)))
    margin = settings.safety_margin / m.scale
    terms = {
        "encoding": encoding,
        "index": build_index(obstacles, local.bounds, 0.5 * straight / segments, margin,
                             scene.units),
        "bounds": local.bounds,
        "penalty": settings.penalty,
        "penalty_weight": settings.penalty_weight,
        "smoothness_weight": settings.smoothness_weight,
        "safety_weight": settings.safety_weight,
        "safety_margin": margin,
    }
    if isinstance(encoding, FilletEncoding):
        return Problem(m, local, encoding, DrivableCost(**terms))
    cost = PathCost(**terms, threads=threads)
    if local.min_turning_radius > 0.0:
        cost = PosePenalty(cost, local.min_turning_radius, local.start_heading,
                           local.goal_heading, CURVATURE_TOLERANCE)
    return Problem(m, local, encoding, cost)


def guarded(local: Map, scene: Scene) -> np.ndarray:
    """The optimiser's capsules: inflated, and grown by CLEARANCE_GUARD, but never over
    the start or goal: a capsule grows by at most half its gap to the nearer of them, so an
    end point on (or a hair off) a rim still has a clear first step."""
    obstacles = scene.capsules.copy()
    ends = np.stack([local.start, local.goal])
    gap = point_gaps(ends, obstacles).min(axis=0)
    # A capsule an end point touches shrinks by half the touching tolerance instead: enough
    # that rounding cannot put the end point inside it, and no path the optimiser then
    # finds clear enters it by more than the verdict allows.
    obstacles[:, 4] = np.where(gap > TOUCH, radii_clear_of(obstacles, ends, CLEARANCE_GUARD),
                               obstacles[:, 4] - 0.5 * TOUCH)
    return obstacles


def clear_segments(m: Map, world: Scene, scene: Scene) -> Callable[[np.ndarray], np.ndarray]:
    """Per dense segment of a normalised path: clear both for the optimiser (guarded
    capsules of the normalised ``scene``) and for the result's exact test in world units
    (path_metrics' semantics against ``world``: inside the bounds, and no segment nearer a
    capsule than its radius)."""
    local = m.normalized()
    world_capsules, local_capsules = world.capsules.copy(), guarded(local, scene)
    world_capsules[:, 4] -= touching(m.bounds)  # as path_metrics judges
    x_min, x_max, y_min, y_max = m.bounds
    # A dense segment is about this long (normalised units): the indexes' cell size.
    half = 0.5 / ROUTE_SAMPLES_PER_UNIT
    world_index = build_index(world_capsules, m.bounds, half * m.scale)
    local_index = build_index(local_capsules, local.bounds, half)

    def clear(path: np.ndarray) -> np.ndarray:
        world_path = path * m.scale + m.origin
        world_path[0], world_path[-1] = m.start, m.goal
        inside = ((world_path[:, 0] >= x_min) & (world_path[:, 0] <= x_max)
                  & (world_path[:, 1] >= y_min) & (world_path[:, 1] <= y_max))
        return (inside[:-1] & inside[1:]
                & (world_index.stats(world_path[:-1], world_path[1:]).depth == 0.0)
                & (local_index.stats(path[:-1], path[1:]).depth == 0.0))

    return clear


def result_path(m: Map, encoding: Encoding | FilletEncoding, x: np.ndarray) -> np.ndarray:
    """The path of position ``x`` as the result gives it, in world units."""
    if isinstance(encoding, FilletEncoding):
        local = encoding.path(x, float(np.max(np.abs(m.bounds))) / m.scale)
    else:
        local = encoding.decode(x[None])[0]
    path = local * m.scale + m.origin
    path[0], path[-1] = m.start, m.goal
    return path


def drivable_test(m: Map, world: Scene, scene: Scene) -> Callable[[FilletEncoding], bool]:
    """Whether an encoding's zero position passes the verdict with the curvature to spare
    (1e-4 of the bound, a tenth of the contract's 1e-3) and the optimiser's guarded test."""
    clear = clear_segments(m, world, scene)

    def accept(encoding: FilletEncoding) -> bool:
        path = result_path(m, encoding, np.zeros(len(encoding.lower)))
        local = (path - m.origin) / m.scale
        return bool(clear(local).all()) and judge(path, m, world.capsules, 1e-4).feasible

    return accept
