"""The planner's one entry point: plan(map, settings, on_progress) -> the contract's result."""

from __future__ import annotations

import dataclasses
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner.corridor import grid_frame, route_frame
from planner.dubins import dubins_from_point, dubins_paths, dubins_to_point
from planner.encoding import Encoding, make_encoding, path_samples
from planner.fillets import FilletEncoding
from planner.geometry import frame_angle, headings, polyline_lengths
from planner.guidance import (
    GRID_CLEARANCE,
    GRID_ROUTE_CELLS,
    MAX_AUTO_NODES,
    Guidance,
    auto_nodes,
    guide,
    route_cells,
    route_position,
    route_sample_budget,
    runs_forward,
    seed_rows,
    with_seed_route,
)
from planner.kernels import segments_clear
from planner.maps import Map
from planner.objectives import (
    INFEASIBLE_OFFSET,
    TOUCH,
    DrivableCost,
    PathCost,
    PosePenalty,
    touching,
)
from planner.optimizers import Progress, make_algorithm, minimize
from planner.optimizers.init import initial_population
from planner.scene import Scene, build_scene, point_gaps
from planner.spatial import build_index
from planner.turning import drivable_seed, heading_stubs
from planner.verdict import CURVATURE_TOLERANCE, judge

# Obstacles grow by this fraction of the map's size inside the optimiser, so that a path it
# scores as clear is still clear after the round trip to world units.
CLEARANCE_GUARD = 1e-7
# Dense samples per unit of route length the route search starts from (its index's cell).
ROUTE_SAMPLES_PER_UNIT = 400
# Standard deviation of the jitter around a route-seeded wolf (normalised map units).
SEED_SPREAD = 0.01
# ... and around the route search's clear seed, as a fraction of each node's range.
ROUTE_SEED_SPREAD = 0.05


@dataclass(frozen=True)
class PlanSettings:
    """Algorithm settings; every field has a default (the contract's AlgorithmSettings)."""

    algorithm: str = "gwo-woa"
    search: str = "auto"
    population: int = 50
    iterations: int = 200
    nodes: int | str = "auto"
    seed: int | None = None
    seeding: str = "route"
    seed_fraction: float = 0.2
    reference_max_obstacles: int = 400
    samples_per_segment: int = 20
    init: str | None = None
    tent_q: float = 0.7
    penalty: str = "graded"
    penalty_weight: float = 100.0
    smoothness_weight: float = 0.0
    safety_weight: float = 0.0
    safety_margin: float = 0.0
    time_limit_s: float | None = None

    def __post_init__(self) -> None:
        choices = {"search": ("auto", "1d", "2d", "route"), "penalty": ("graded", "flat"),
                   "seeding": ("route", "none"), "init": (None, "uniform", "tent")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, not {getattr(self, name)!r}")
        if self.nodes != "auto" and not (isinstance(self.nodes, int) and self.nodes >= 1):
            raise ValueError(f"nodes must be 'auto' or a positive integer, not {self.nodes!r}")
        if self.population < 2 or self.iterations < 1 or self.samples_per_segment < 2:
            raise ValueError("population >= 2, iterations >= 1, samples_per_segment >= 2")

    @classmethod
    def from_dict(cls, data: dict) -> PlanSettings:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown settings {sorted(unknown)}")
        return cls(**data)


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
                  scene: Scene | None = None) -> Problem:
    """The optimisation problem of the valid map ``m`` (``scene``: its normalised scene, if
    built already); ``search`` and ``nodes`` override the settings', ``encoding`` (a route
    frame or a drivable seed's) both. With a turning radius, a spline encoding's fitness
    carries the curvature bound and the headings as penalty terms."""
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
    cost = PathCost(**terms)
    if local.min_turning_radius > 0.0:
        cost = PosePenalty(cost, local.min_turning_radius, local.start_heading,
                           local.goal_heading, CURVATURE_TOLERANCE)
    return Problem(m, local, encoding, cost)


def guarded(local: Map, scene: Scene) -> np.ndarray:
    """The optimiser's capsules: inflated, and grown by CLEARANCE_GUARD, but never over
    the start or goal: a capsule grows by at most half its gap to the nearer of them, so an
    end point on (or a hair off) a rim still has a clear first step."""
    obstacles = scene.capsules.copy()
    gap = point_gaps(np.stack([local.start, local.goal]), obstacles).min(axis=0)
    # A capsule an end point touches shrinks by half the touching tolerance instead: enough
    # that rounding cannot put the end point inside it, and no path the optimiser then
    # finds clear enters it by more than the verdict allows.
    obstacles[:, 4] += np.where(gap > TOUCH, np.minimum(0.5 * gap, CLEARANCE_GUARD),
                                -0.5 * TOUCH)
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


def resolve(m: Map, local: Map, settings: PlanSettings, deadline: float | None = None,
            world: Scene | None = None,
            scene: Scene | None = None) -> tuple[str, int, Guidance, Encoding | None]:
    """The search and node count to use on the normalised map ``local`` of ``m`` (their
    scenes ``world`` and ``scene``, if built already), the guidance of the exact shortest
    route, and the route frame when the route search runs; the route searches give up at
    ``deadline`` (time.perf_counter)."""
    world, scene = world or build_scene(m), scene or build_scene(local)
    auto_count = settings.nodes == "auto"
    search = settings.search
    wants_route = search == "route" or (search == "auto" and settings.seeding == "route")
    guidance = guide(local, scene, settings.reference_max_obstacles,
                     seeded=not wants_route and (settings.seeding == "route" or auto_count),
                     deadline=deadline)
    sps = settings.samples_per_segment
    max_samples = (route_sample_budget(sps) if auto_count
                   else path_samples(int(settings.nodes), sps))
    clear = clear_segments(m, world, scene)
    if wants_route and guidance.route is not None:
        frame = route_frame(local, scene, guidance.considered, guarded(local, scene), sps,
                            clear, None if auto_count else int(settings.nodes),
                            MAX_AUTO_NODES if auto_count else int(settings.nodes),
                            settings.reference_max_obstacles, guidance.route.length,
                            max_samples, deadline)
        if frame is not None:
            return "route", frame.encoding.nodes, guidance, frame.encoding
    if wants_route and guidance.status == "skipped":
        grid = guidance.seed_route
        frame = None if grid is None or not auto_count else grid_frame(
            local, scene, grid.polyline, guarded(local, scene), sps, clear, MAX_AUTO_NODES,
            GRID_CLEARANCE * GRID_ROUTE_CELLS / route_cells(local), max_samples)
        if frame is not None:
            return "route", frame.encoding.nodes, guidance, frame.encoding
    if wants_route and guidance.route is not None and (settings.seeding == "route"
                                                       or auto_count):
        # No frame: the 1-D or 2-D search, with the seed route.
        guidance = with_seed_route(local, scene, guidance)
    if search in ("auto", "route"):
        route = guidance.route or guidance.seed_route
        forward = route is None or runs_forward(route, local.start,
                                                frame_angle(local.start, local.goal))
        search = "1d" if forward else "2d"
    nodes = auto_nodes(guidance, len(scene.circles)) if auto_count else int(settings.nodes)
    return search, nodes, guidance, None


class PlanProgress:
    """One iteration's news for ``on_progress``; the path is decoded only if asked for."""

    def __init__(self, problem: Problem, progress: Progress) -> None:
        self._problem = problem
        self.iteration = progress.iteration
        self.iterations = progress.iterations
        self.evaluations = progress.evaluations
        self.best_fitness = progress.best_fitness * problem.world.scale
        self.feasible = progress.best_fitness < INFEASIBLE_OFFSET
        self._position = progress.best_position

    @cached_property
    def best_path(self) -> np.ndarray:
        local = self._problem.encoding.decode(self._position[None])[0]
        return self._problem.to_world(local)

    @cached_property
    def best_length(self) -> float:
        return float(polyline_lengths(self.best_path))


ProgressCallback = Callable[[PlanProgress], bool | None]


def plan(
    m: Map | dict,
    settings: PlanSettings | dict | None = None,
    on_progress: ProgressCallback | None = None,
) -> dict:
    """Plan a smooth collision-free path; returns plain data in the contract's result shape.

    ``on_progress`` is called once per iteration and may return True to stop early; the
    result then carries the best path so far and ``cut_short: "stopped"``. A time limit in
    the settings ends the run the same way with ``cut_short: "time_limit"``.
    Raises MapError for a map that cannot have a path, ValueError for bad settings.
    """
    t0 = time.perf_counter()
    m = m if isinstance(m, Map) else Map.from_dict(m)
    if not isinstance(settings, PlanSettings):
        settings = PlanSettings.from_dict(settings or {})
    seed = settings.seed if settings.seed is not None else secrets.randbits(63)
    algorithm = make_algorithm(settings.algorithm)
    m.validate()
    # The verdict and the reported clearance see every disc of the request; the search
    # sees the discs a path can meet.
    every_capsule = build_scene(m).capsules
    m = m.without_covered_discs()
    # The route searches before the optimiser count against a time limit too.
    deadline = None if settings.time_limit_s is None else t0 + settings.time_limit_s
    local = m.normalized()
    world, scene = build_scene(m), build_scene(local)
    if local.min_turning_radius > 0.0 and settings.search in ("auto", "route"):
        guidance = guide(local, scene, settings.reference_max_obstacles, seeded=False,
                         deadline=deadline)
        drivable = drivable_seed(local, scene, guarded(local, scene),
                                 drivable_test(m, world, scene),
                                 settings.reference_max_obstacles,
                                 guidance.route.length if guidance.route else None, deadline)
    else:
        drivable = None
    note = None
    if drivable is not None:
        frame = drivable.encoding
        search, nodes = "route", frame.nodes
        note = drivable.detail
    else:
        search, nodes, guidance, frame = resolve(m, local, settings, deadline, world, scene)
        if local.min_turning_radius > 0.0 and settings.search in ("auto", "route"):
            note = ("no route keeps min_turning_radius from the obstacles' corners: the "
                    "search ran on the shortest route with the curvature as a penalty")
    problem = build_problem(m, settings, search, nodes, frame, scene)
    rng = np.random.default_rng(seed)
    enc = problem.encoding
    initial = initial_population(settings.init or algorithm.init, settings.population,
                                 enc.lower, enc.upper, rng, settings.tent_q)
    if search == "route":
        # The verified clear route (zero offsets) always starts in the swarm, so elitism
        # alone guarantees a feasible answer no longer than it (and a drivable one, from a
        # drivable seed).
        count = max(1, round(settings.seed_fraction * settings.population))
        spread = ROUTE_SEED_SPREAD * (enc.upper - enc.lower)
        initial[-count:] = seed_rows(np.zeros(len(enc.lower)), count, 1.0, rng) * spread
        initial[-1] = 0.0
    else:
        position = (route_position(guidance.seed_route, enc)
                    if settings.seeding == "route" and guidance.seed_route is not None else None)
        if position is not None:
            count = max(1, round(settings.seed_fraction * settings.population))
            initial[-count:] = seed_rows(position, count, SEED_SPREAD, rng)

    cut_short: list[str] = []

    def report(progress: Progress) -> bool:
        if on_progress is not None and on_progress(PlanProgress(problem, progress)):
            cut_short.append("stopped")
            return True
        if deadline is not None and time.perf_counter() >= deadline:
            cut_short.append("time_limit")
            return True
        return False

    t1 = time.perf_counter()
    opt = minimize(problem.cost, enc.lower, enc.upper, algorithm, settings.population,
                   settings.iterations, rng, initial=initial, on_progress=report)
    t2 = time.perf_counter()

    path = result_path(m, enc, opt.x)
    metrics, violations = judge(path, m, every_capsule)
    x = opt.x
    if violations and drivable is not None and drivable.verified:
        # Rounding between the fitness and the verdict must not cost a drivable answer:
        # the verified seed is one.
        x = np.zeros_like(opt.x)
        path = result_path(m, enc, x)
        metrics, violations = judge(path, m, every_capsule)
    if local.min_turning_radius == 0.0 and (m.start_heading is not None
                                            or m.goal_heading is not None):
        # A robot that turns on the spot: the path of the point-to-point search, with
        # a stub along each heading.
        path = heading_stubs(path, m, lambda p: not judge(p, m, every_capsule)[1])
        metrics, violations = judge(path, m, every_capsule)
    waypoints = problem.to_world(problem.encoding.knots(x[None])[0])
    scale = m.scale
    return {
        "feasible": metrics["feasible"],
        "violations": violations,
        "path": path.tolist(),
        "headings": headings(path).tolist(),
        "waypoints": waypoints.tolist(),
        "length": metrics["length"],
        "fitness": opt.fun * scale,
        "metrics": {k: metrics[k] for k in ("min_clearance", "max_curvature", "bending_energy",
                                            "curvature_bound")},
        "convergence": [f * scale for f in opt.convergence],
        "timing": {"total_s": time.perf_counter() - t0, "optimize_s": t2 - t1, "queued_s": 0.0},
        "optimality": optimality(guidance, metrics["length"], m, world,
                                 note if violations else None),
        "algorithm": settings.algorithm,
        "search": search,
        "seed": seed,
        "nodes": nodes,
        "iterations": opt.iterations,
        "evaluations": opt.evaluations,
        "cut_short": cut_short[0] if cut_short else None,
        "scene": world.summary,
    }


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
        return bool(clear(local).all()) and not judge(path, m, world.capsules, 1e-4)[1]

    return accept


def optimality(guidance: Guidance, length: float, m: Map, world: Scene,
               detail: str | None = None) -> dict:
    """How far the path is from the best known lower bound on the shortest one: the exact
    shortest route among the obstacles (exact without a turning radius) and, with one,
    the obstacle-free Dubins length between the poses (exact when that Dubins path is
    clear); and that route (world units)."""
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
    if detail is not None:
        note = f"{note}; {detail}" if note else detail
    return {"status": status, "detail": note, "shortest_length": shortest,
            "dubins_length": dubins, "lower_bound": lower,
            "length_ratio": length / lower if lower else None,
            "path": line.tolist() if line is not None else None}


def dubins_bound(m: Map, world: Scene) -> tuple[float | None, bool]:
    """The obstacle-free Dubins length between the poses (pose to point with one heading;
    None without a radius or a heading), and whether the shortest such curve between two
    poses keeps clear of ``world``'s obstacles and inside the bounds."""
    radius = m.min_turning_radius
    hs, hg = m.start_heading, m.goal_heading
    if radius <= 0.0 or (hs is None and hg is None):
        return None, False
    if hg is None:
        return dubins_to_point((*m.start, hs), m.goal, radius), False
    if hs is None:
        return dubins_from_point(m.start, (*m.goal, hg), radius), False
    best = dubins_paths((*m.start, hs), (*m.goal, hg), radius)[0]
    points = best.sample(radius * np.pi / 64)
    x_min, x_max, y_min, y_max = m.bounds
    inside = bool(np.all((points[:, 0] >= x_min) & (points[:, 0] <= x_max)
                         & (points[:, 1] >= y_min) & (points[:, 1] <= y_max)))
    capsules = world.capsules.copy()
    capsules[:, 4] -= touching(m.bounds)
    clear = inside and bool(segments_clear(points[:-1], points[1:], capsules, 0.0).all())
    return best.length, clear
