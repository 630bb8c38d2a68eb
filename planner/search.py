"""The choice of search for one plan (a drivable seed, a route corridor, or the paper's 1-D or
2-D search with a warm start) and the swarm it starts from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.corridor import grid_corridor, pinched, route_corridor
from planner.encoding import Encoding, path_samples
from planner.fillets import FilletEncoding
from planner.geometry import frame_angle
from planner.guidance import (
    GRID_CLEARANCE,
    GRID_ROUTE_CELLS,
    MAX_AUTO_NODES,
    MIN_MARGIN,
    Guidance,
    auto_nodes,
    guide,
    jittered_rows,
    route_cells,
    route_position,
    route_sample_budget,
    runs_forward,
    trip_scale,
    with_warm_route,
)
from planner.maps import Map
from planner.optimizers.init import initial_population
from planner.problem import clear_segments, drivable_test, guarded
from planner.scene import Scene, build_scene
from planner.settings import PlanSettings
from planner.turning import DrivableSeed, drivable_seed

# Standard deviation of the jitter around a warm-started wolf (normalised map units, times
# trip_scale).
WARM_SPREAD = 0.01
# ... and around the route search's clear start, as a fraction of each node's range.
ROUTE_WARM_SPREAD = 0.05


@dataclass(frozen=True)
class SearchChoice:
    """The search to run and what it starts from."""

    search: str  # "route", "1d" or "2d"
    nodes: int
    guidance: Guidance
    # The route corridor's or the drivable seed's encoding; None: the 1-D or 2-D one.
    encoding: Encoding | FilletEncoding | None = None
    drivable: DrivableSeed | None = None
    # What the result's optimality says if the path it gives is infeasible.
    note: str | None = None


def choose_search(m: Map, local: Map, settings: PlanSettings, *, world: Scene | None = None,
                  scene: Scene | None = None, deadline: float | None = None) -> SearchChoice:
    """The search for the map ``m`` (normalised: ``local``; their scenes ``world`` and
    ``scene``, if built already); the route searches give up at ``deadline``
    (time.perf_counter). With a turning radius the drivable seed comes first; else the
    route corridor, when the route search is wanted and one verifies."""
    world, scene = world or build_scene(m), scene or build_scene(local)
    drives = local.min_turning_radius > 0.0 and settings.search in ("auto", "route")
    if drives:
        guidance = guide(local, scene, settings.reference_max_obstacles, warm=False,
                         deadline=deadline)
        drivable = drivable_seed(local, scene, guarded(local, scene),
                                 drivable_test(m, world, scene),
                                 settings.reference_max_obstacles,
                                 guidance.route.length if guidance.route else None, deadline)
        if drivable is not None:
            return SearchChoice("route", drivable.encoding.nodes, guidance, drivable.encoding,
                                drivable, drivable.detail)
    choice = resolve(m, local, settings, world=world, scene=scene, deadline=deadline)
    if drives:
        return SearchChoice(choice.search, choice.nodes, choice.guidance, choice.encoding,
                            note="no route keeps min_turning_radius from the obstacles' "
                            "corners: the search ran on the shortest route with the "
                            "curvature as a penalty")
    return choice


def resolve(m: Map, local: Map, settings: PlanSettings, *, world: Scene | None = None,
            scene: Scene | None = None, deadline: float | None = None) -> SearchChoice:
    """The search without a drivable seed: the route corridor when the route search is wanted
    and one verifies (along the exact route, else along the grid route when the exact one
    was skipped), else the 1-D search if the route runs forward in the rotated frame and
    the 2-D one if not, with the warm start's route."""
    world, scene = world or build_scene(m), scene or build_scene(local)
    auto_count = settings.chooses_nodes
    wants_route = settings.search == "route" or (settings.search == "auto"
                                                 and settings.seeding == "route")
    guidance = guide(local, scene, settings.reference_max_obstacles,
                     warm=not wants_route and (settings.seeding == "route" or auto_count),
                     deadline=deadline)
    corridor = None
    if wants_route:
        sps = settings.samples_per_segment
        fixed = None if auto_count else int(settings.nodes)
        max_samples = route_sample_budget(sps) if auto_count else path_samples(fixed, sps)
        clear = clear_segments(m, world, scene)
        if guidance.route is not None:
            corridor = route_corridor(local, scene, first=guidance.considered,
                                obstacles=guarded(local, scene), samples_per_segment=sps,
                                clear=clear, nodes=fixed, max_nodes=fixed or MAX_AUTO_NODES,
                                max_discs=settings.reference_max_obstacles,
                                shortest=guidance.route.length, max_samples=max_samples,
                                deadline=deadline)
        if (corridor is None and guidance.status == "skipped" and guidance.warm_route is not None
                and auto_count):
            corridor = grid_corridor(local, scene, grid=guidance.warm_route.polyline,
                               obstacles=guarded(local, scene), samples_per_segment=sps,
                               clear=clear, max_nodes=MAX_AUTO_NODES,
                               clearance=GRID_CLEARANCE * GRID_ROUTE_CELLS / route_cells(local),
                               max_samples=max_samples)
    if corridor is not None:
        return SearchChoice("route", corridor.encoding.nodes, guidance, corridor.encoding)
    note = None
    if wants_route and guidance.status == "exact" and pinched(
            local, scene, guidance.considered, guidance.reach,
            settings.reference_max_obstacles, deadline):
        note = (f"every way from start to goal passes a gap with less than {MIN_MARGIN:g} "
                "of the map to spare, where the robot all but touches both sides; the "
                "planner keeps a clearance that closes such gaps")
    if wants_route and guidance.route is not None and (settings.seeding == "route"
                                                       or auto_count):
        guidance = with_warm_route(local, scene, guidance)
    search = settings.search
    if search in ("auto", "route"):
        route = guidance.route or guidance.warm_route
        forward = route is None or runs_forward(route, local.start,
                                                frame_angle(local.start, local.goal))
        search = "1d" if forward else "2d"
    nodes = auto_nodes(guidance, len(scene.circles)) if auto_count else int(settings.nodes)
    return SearchChoice(search, nodes, guidance, note=note)


def initial_swarm(choice: SearchChoice, local: Map, encoding: Encoding | FilletEncoding,
                  settings: PlanSettings, init: str, rng: np.random.Generator) -> np.ndarray:
    """The starting swarm on the normalised map ``local``: ``init`` (tent chaos or uniform)
    over the encoding's box, with the last wolves warm-started at the route."""
    lower, upper = encoding.lower, encoding.upper
    swarm = initial_population(init, settings.population, lower, upper, rng, settings.tent_q)
    count = settings.warm_count
    if choice.search == "route":
        # The verified clear route (zero offsets) always starts in the swarm, so elitism
        # alone guarantees a feasible answer no longer than it (and a drivable one, from a
        # drivable seed).
        spread = ROUTE_WARM_SPREAD * (upper - lower)
        swarm[-count:] = jittered_rows(np.zeros(len(lower)), count, 1.0, rng) * spread
        swarm[-1] = 0.0
        return swarm
    route = choice.guidance.warm_route
    position = (route_position(route, encoding)
                if settings.seeding == "route" and route is not None else None)
    if position is not None:
        swarm[-count:] = jittered_rows(position, count, WARM_SPREAD * trip_scale(local), rng)
    return swarm
