"""Where a plan's time goes, from the request's bytes to the answer's: parsing and checks,
the map's scene, the exact route and its corridor, the swarm, the optimiser's update, the
fitness (which decodes each path as it scores it), the verdict and metrics, the result's
encoding, and the HTTP and worker hand-off; and how far the whole is from its floor, the
fitness kernel alone on the same paths.

Run: python -m tests.bench.bench_profile [--repeats N]

The planner's phases are timed by wrapping its own functions (perf_counter, no profiler:
cProfile would inflate the Python-heavy parts); each figure is the median over repeats of
one seeded plan, timed and plain runs taking turns. The hand-off is a sync ``POST
/v1/plan`` of the same request to a live 1-worker service, less the plain in-process plan
and the service's own parsing and encoding; the shares are of the sum of the rows.
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from contextlib import ExitStack, contextmanager
from unittest import mock

import httpx

import planner
from planner import objectives
from planner.experiments.paths import load_map
from planner.maps import Map
from planner.runtime import prepare_process
from service.limits import check_request, check_sync_budget
from service.schemas import PlanRequest, PlanResult
from service.settings import ServiceSettings
from tests.bench.bench_fleet import job_body
from tests.generated_maps import generate
from tests.servers import start_server, stop_server

# The module, not the function ``planner.plan`` that the package exports under its name.
plan_module = importlib.import_module("planner.plan")
CASES = {  # map, the request's settings, the request's other fields
    "default plan, 7 discs": (lambda: load_map("case1"), {}, {}),
    "paper's setting, 7 discs (1-D, 3 nodes, 300 x 300)": (
        lambda: load_map("case1"),
        {"nodes": 3, "seeding": "none", "population": 300, "iterations": 300,
         "stall_iterations": 0},
        {"search": "1d"}),
    "default plan, 199 discs (forest)": (lambda: generate("forest", 0), {}, {}),
    # bench_fleet's job: what the service's throughput of small jobs is made of.
    "fleet's small job, 7 discs (30 x 50)": (lambda: job_body(1)["map"],
                                             {"population": 30, "iterations": 50}, {}),
}
# The planner's phases: the functions plan() calls, by the module it finds them in (none
# calls another of them, so nothing is counted twice; the cases have no turning radius).
PHASES = {
    "map checks and scene": ["build_scene"],
    "route and corridor": ["choose_search"],
    "problem": ["build_problem"],
    "initial swarm": ["initial_swarm"],
    "optimiser (all)": ["minimize"],
    "verdict and metrics": ["judge", "optimality"],
}
COSTS = [getattr(objectives, name) for name in dir(objectives)
         if isinstance(getattr(objectives, name), type)
         and "__call__" in vars(getattr(objectives, name))]


@contextmanager
def timed_phases(spent: dict[str, float]):
    """Time the planner's phases into ``spent`` while inside."""
    def wrap(phase: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[phase] += time.perf_counter() - t
        return timed

    with ExitStack() as stack:
        for phase, names in PHASES.items():
            for name in names:
                stack.enter_context(mock.patch.object(plan_module, name,
                                                      wrap(phase, getattr(plan_module, name))))
        stack.enter_context(mock.patch.object(Map, "validate", wrap("map checks and scene",
                                                                    Map.validate)))
        stack.enter_context(mock.patch.object(
            Map, "without_covered_discs", wrap("map checks and scene",
                                               Map.without_covered_discs)))
        for cost in COSTS:
            stack.enter_context(mock.patch.object(cost, "__call__",
                                                  wrap("fitness", cost.__call__)))
        yield


def step_time(m: dict, settings: dict, spent: dict[str, float]) -> None:
    """The algorithm's update inside minimize: its step method, timed."""
    real = plan_module.make_algorithm

    def timed_algorithm(name: str):
        algorithm = real(name)
        step = algorithm.step

        def timed_step(*args, **kwargs):
            t = time.perf_counter()
            try:
                return step(*args, **kwargs)
            finally:
                spent["update"] += time.perf_counter() - t
        object.__setattr__(algorithm, "step", timed_step)
        return algorithm

    with mock.patch.object(plan_module, "make_algorithm", timed_algorithm):
        plan_module.plan(m, settings)


def in_process(m: dict, settings: dict,
               repeats: int) -> tuple[dict[str, float], float, planner.PlanResult]:
    """Median seconds per phase (and "all", the timed plan), the median plain plan, and
    one result; the timed and plain runs take turns, so that both meet the same machine."""
    samples: dict[str, list[float]] = defaultdict(list)
    plain, result = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        result = plan_module.plan(m, settings)
        plain.append(time.perf_counter() - t)
        spent: dict[str, float] = defaultdict(float)
        with timed_phases(spent):
            t = time.perf_counter()
            step_time(m, settings, spent)
            spent["all"] = time.perf_counter() - t
        for phase, seconds in spent.items():
            samples[phase].append(seconds)
    return ({k: statistics.median(v) for k, v in samples.items()}, statistics.median(plain),
            result)


def service_side(body: dict, result: planner.PlanResult, repeats: int) -> tuple[float, float]:
    """Median seconds of the service's own parsing and checks, and of encoding the answer."""
    settings = ServiceSettings()
    text = json.dumps(body).encode()
    parse, encode = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        request = PlanRequest.model_validate_json(text)
        check_request(request, settings)
        check_sync_budget(request, settings)
        parse.append(time.perf_counter() - t)
        t = time.perf_counter()
        PlanResult.model_validate(result.to_dict()).model_dump_json()
        encode.append(time.perf_counter() - t)
    return statistics.median(parse), statistics.median(encode)


def over_http(url: str, body: dict, repeats: int) -> float:
    with httpx.Client(base_url=url, timeout=120) as client:
        client.post("/v1/plan", json=body).raise_for_status()  # warm
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            client.post("/v1/plan", json=body).raise_for_status()
            times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    prepare_process()
    server = start_server(PLANNER_WORKERS="1", PLANNER_ACCESS__RATE_LIMIT_PER_S="0")
    try:
        for name, (make_map, settings, options) in CASES.items():
            body = {"map": make_map(), "settings": {**settings, "seed": 1}, **options}
            # The request as the service hands it to the planner (its defaults filled in).
            request = PlanRequest.model_validate(body)
            planned = request.model_dump(exclude_none=True)
            phases, total, result = in_process(planned["map"], planned["settings"] | {
                "algorithm": planned["algorithm"], "search": planned["search"]},
                args.repeats)
            parse, encode = service_side(body, result, args.repeats)
            http = over_http(server.url, body, args.repeats)
            timed_total = phases.pop("all")
            optimiser = phases.pop("optimiser (all)", 0.0)
            fitness, update = phases.pop("fitness", 0.0), phases.pop("update", 0.0)
            rows = [("parse and check the request", parse), *phases.items(),
                    ("fitness (decode and score)", fitness), ("optimiser's update", update),
                    ("optimiser's loop", max(0.0, optimiser - fitness - update)),
                    ("rest of plan()", max(0.0, timed_total - optimiser
                                           - sum(phases.values()))),
                    ("encode the result", encode),
                    ("HTTP and worker hand-off", max(0.0, http - total - parse - encode))]
            whole = sum(seconds for _, seconds in rows)
            print(f"\n{name}: {result.evaluations:,} evaluations; in-process "
                  f"{total * 1e3:.1f} ms (timed by phase {timed_total * 1e3:.1f} ms), sync "
                  f"POST /v1/plan {http * 1e3:.1f} ms: {whole / fitness:.1f}x the fitness "
                  "alone, its floor")
            print(f"  {'phase':<30} {'ms':>8} {'share':>6}")
            for phase, seconds in rows:
                print(f"  {phase:<30} {seconds * 1e3:8.2f} {seconds / whole:6.1%}")
    finally:
        stop_server(server)


if __name__ == "__main__":
    main()
