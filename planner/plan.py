"""The planner's one entry point: plan(map, settings, on_progress) -> PlanResult."""

from __future__ import annotations

import dataclasses
import secrets
import time
from collections.abc import Callable
from functools import cached_property

import numpy as np

from planner.geometry import headings, polyline_lengths
from planner.maps import Map
from planner.objectives import INFEASIBLE_OFFSET
from planner.optimizers import Iteration, make_algorithm, minimize
from planner.problem import Problem, build_problem, result_path
from planner.result import PlanResult, Timing, optimality
from planner.scene import build_scene
from planner.search import choose_search, initial_swarm
from planner.settings import PlanSettings
from planner.turning import heading_stubs
from planner.verdict import judge


class PlanProgress:
    """One iteration's news for ``on_progress``; the path is decoded only if asked for.
    ``last``: the run ends after this iteration, its budget spent or its best stalled (a
    run that ``on_progress`` or a time limit ends is never told ``last``)."""

    def __init__(self, problem: Problem, iteration: Iteration, last: bool) -> None:
        self._problem = problem
        self.iteration = iteration.iteration
        self.iterations = iteration.iterations
        self.last = last
        self.evaluations = iteration.evaluations
        self.best_fitness = iteration.best_fitness * problem.world.scale
        self.feasible = iteration.best_fitness < INFEASIBLE_OFFSET
        self._position = iteration.best_position

    @cached_property
    def best_path(self) -> np.ndarray:
        local = self._problem.encoding.decode(self._position[None])[0]
        return self._problem.to_world(local)

    @cached_property
    def best_length(self) -> float:
        return float(polyline_lengths(self.best_path))


ProgressCallback = Callable[[PlanProgress], bool | None]
# A route plan this far over the exact shortest path is planned again by the paper's 1-D
# search: start and goal 1e-6 of the map apart round a disc of a fifth of that gave a route
# plan 4.0 times the shortest and a 1-D one 1.1 times. The generated benchmarks' plans stay
# under 1.005.
SECOND_OPINION_RATIO = 1.05


def stalled(bests: list[float], window: int, tolerance: float) -> bool:
    """Whether the best so far (one per iteration, ``bests``) is feasible and has improved by
    at most ``tolerance`` of itself over the last ``window`` iterations.

    A swarm started at the verified route is within 0.1 % of its final fitness after a
    median of one iteration on the generated maps; the rest of a fixed budget polishes
    the last digits. An infeasible best never stalls: its cost carries INFEASIBLE_OFFSET,
    against which the step to a feasible path would look small.
    """
    if window == 0 or len(bests) <= window or bests[-1] >= INFEASIBLE_OFFSET:
        return False
    return bests[-window - 1] - bests[-1] <= tolerance * abs(bests[-1])


def plan(
    m: Map | dict,
    settings: PlanSettings | dict | None = None,
    on_progress: ProgressCallback | None = None,
    threads: int = 1,
) -> PlanResult:
    """Plan a smooth collision-free path.

    ``threads``: how many threads a large population's fitness may be split over (300
    agents of the 1-D search, not the default 50); the answer is the same on any number.

    ``on_progress`` is called once per iteration and may return True to stop early; the
    result then carries the best path so far and ``cut_short="stopped"``. A time limit in
    the settings ends the run the same way with ``cut_short="time_limit"``. A run whose
    feasible best has stalled (the settings' ``stall_iterations``) ends as a normal finish,
    with fewer ``iterations`` than asked. A route plan more than SECOND_OPINION_RATIO
    times the exact shortest path is planned once more by the 1-D search (whose progress
    follows, from its first iteration) and the shorter feasible answer is returned, with
    the evaluations and the time of both.
    Raises MapError for a map that cannot have a path, ValueError for bad settings.
    """
    t0 = time.perf_counter()
    m = m if isinstance(m, Map) else Map.from_dict(m)
    if not isinstance(settings, PlanSettings):
        settings = PlanSettings.from_dict(settings or {})
    first = _plan(m, settings, on_progress, t0, threads)
    left = None if settings.time_limit_s is None else settings.time_limit_s - (
        time.perf_counter() - t0)
    if not _doubtful(first, settings, m) or (left is not None and left <= 0.0):
        return first
    second = _plan(m, dataclasses.replace(settings, search="1d", seed=first.seed,
                                          time_limit_s=left), on_progress, time.perf_counter(),
                   threads)
    best = second if second.feasible and second.length < first.length else first
    return dataclasses.replace(
        best, evaluations=first.evaluations + second.evaluations,
        timing=dataclasses.replace(best.timing, total_s=time.perf_counter() - t0))


def _doubtful(result: PlanResult, settings: PlanSettings, m: Map) -> bool:
    """Whether a finished plan of the search the planner chose is far over the exact
    shortest path of a point robot: the route corridor's margins never come nearer an
    obstacle than MIN_MARGIN, which on a trip a few margins long dwarfs the trip."""
    ratio = result.optimality.length_ratio
    return (settings.search == "auto" and result.search == "route" and result.feasible
            and result.cut_short is None and result.optimality.status == "exact"
            and ratio is not None and ratio > SECOND_OPINION_RATIO
            and m.min_turning_radius == 0.0 and m.start_heading is None
            and m.goal_heading is None)


def _plan(m: Map, settings: PlanSettings, on_progress: ProgressCallback | None,
          t0: float, threads: int) -> PlanResult:
    """One search of ``plan``, from ``t0`` (time.perf_counter)."""
    seed = settings.seed if settings.seed is not None else secrets.randbits(63)
    algorithm = make_algorithm(settings.algorithm)
    m.validate()
    # The verdict and the reported clearance see every disc of the request; the search
    # sees the discs a path can meet.
    whole = build_scene(m)
    every_capsule = whole.capsules
    searched = m.without_covered_discs()
    # The route searches before the optimiser count against a time limit too.
    deadline = None if settings.time_limit_s is None else t0 + settings.time_limit_s
    # Most maps keep every disc: their scene is built once (a large grid's takes a while).
    world = whole if searched is m else build_scene(searched)
    m = searched
    local = m.normalized()
    scene = build_scene(local)
    choice = choose_search(m, local, settings, world=world, scene=scene, deadline=deadline)
    problem = build_problem(m, settings, choice.search, choice.nodes, choice.encoding, scene,
                            threads)
    enc = problem.encoding
    rng = np.random.default_rng(seed)
    initial = initial_swarm(choice, local, enc, settings, settings.init or algorithm.init, rng)

    cut_short: list[str] = []
    bests: list[float] = []

    def report(iteration: Iteration) -> bool:
        bests.append(iteration.best_fitness)
        done = stalled(bests, settings.stall_iterations, settings.stall_tolerance)
        last = done or iteration.iteration == iteration.iterations
        if on_progress is not None and on_progress(PlanProgress(problem, iteration, last)):
            cut_short.append("stopped")
            return True
        if deadline is not None and time.perf_counter() >= deadline and not last:
            cut_short.append("time_limit")
            return True
        return done

    t1 = time.perf_counter()
    opt = minimize(problem.cost, enc.lower, enc.upper, algorithm, settings.population,
                   settings.iterations, rng, initial=initial, on_progress=report)
    t2 = time.perf_counter()

    x = opt.x
    path = result_path(m, enc, x)
    verdict = judge(path, m, every_capsule)
    if not verdict.feasible and choice.drivable is not None and choice.drivable.verified:
        # Rounding between the fitness and the verdict must not cost a drivable answer:
        # the verified seed is one.
        x = np.zeros_like(opt.x)
        path = result_path(m, enc, x)
        verdict = judge(path, m, every_capsule)
    if local.min_turning_radius == 0.0 and (m.start_heading is not None
                                            or m.goal_heading is not None):
        # A robot that turns on the spot: the path of the point-to-point search, with
        # a stub along each heading.
        path = heading_stubs(path, m, lambda p: judge(p, m, every_capsule).feasible)
        verdict = judge(path, m, every_capsule)
    scale = m.scale
    return PlanResult(
        feasible=verdict.feasible,
        violations=verdict.violations,
        path=path,
        headings=headings(path),
        waypoints=problem.to_world(enc.knots(x[None])[0]),
        length=verdict.length,
        fitness=opt.fun * scale,
        metrics=verdict.metrics,
        convergence=np.asarray(opt.convergence) * scale,
        timing=Timing(total_s=time.perf_counter() - t0, optimize_s=t2 - t1),
        optimality=optimality(choice.guidance, verdict.length, m, world,
                              None if verdict.feasible else choice.note),
        algorithm=settings.algorithm,
        search=choice.search,
        seed=seed,
        nodes=choice.nodes,
        iterations=opt.iterations,
        evaluations=opt.evaluations,
        cut_short=cut_short[0] if cut_short else None,
        scene=world.summary,
    )
