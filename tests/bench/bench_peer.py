"""Peer comparison: the same path objective and budget through mealpy and through ours.

mealpy (3.0.3) pins numpy <= 1.26.0, so run this from its own environment (numba works
with that numpy too):

    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install -e . mealpy httpx
    /tmp/peer/bin/python -m tests.bench.bench_peer [--iterations N] [--population N]

Both minimise the identical fitness (planner.objectives.PathCost on the paper's case 1 map
of planner/experiments/maps, 1-D search, 3 nodes, no route seeding): mealpy calls it one
agent at a time, as its API requires; ours scores the whole population per call. Prints
path length, feasibility (exact check) and time per plan, and the speed ratio, from one
run each. Then the same budget for GWO-WOA through a real service: ``POST /v1/plan`` on a
uvicorn on loopback (median of ``--requests``), against mealpy's GWO_WOA in-process, once
scoring with this project's compiled fitness (the strict comparison: mealpy's time is then
almost all its own) and once with the numpy implementation of the same fitness that the
kernel replaced (tests/fitness_oracle.py; how the comparison was first measured).
"""

from __future__ import annotations

import argparse
import statistics
import time

import httpx
import numpy as np

from planner.experiments.paths import load_map
from planner.maps import Map
from planner.objectives import path_metrics
from planner.optimizers import make_algorithm, minimize
from planner.problem import build_problem
from planner.runtime import prepare_process
from planner.scene import build_scene
from planner.settings import PlanSettings
from tests import fitness_oracle
from tests.servers import start_server, stop_server


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--population", type=int, default=300)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--service-population", type=int, default=50)
    parser.add_argument("--service-iterations", type=int, default=200)
    parser.add_argument("--requests", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    prepare_process()
    from mealpy import FloatVar
    from mealpy.swarm_based import GWO, PSO, WOA

    world = load_map("case1")
    m = Map.from_dict(world)
    problem = build_problem(m, PlanSettings(nodes=3, search="1d", seeding="none"), "1d", 3)
    enc = problem.encoding

    def verdict(x: np.ndarray) -> tuple[float, bool]:
        path = problem.to_world(enc.decode(x[None])[0])
        metrics = path_metrics(path, build_scene(m).capsules, m.bounds)
        return metrics["length"], metrics["feasible"]

    def compiled_cost(x: np.ndarray) -> float:
        return float(problem.cost(x[None])[0])

    def numpy_cost(x: np.ndarray) -> float:
        return float(fitness_oracle.path_cost(problem.cost, enc.decode(x[None]))[0])

    def mealpy_run(peer, population: int, iterations: int,
                   objective=compiled_cost) -> tuple[np.ndarray, float]:
        spec = {"bounds": FloatVar(lb=enc.lower.tolist(), ub=enc.upper.tolist()),
                "minmax": "min", "obj_func": objective, "log_to": None}
        model = peer(epoch=iterations, pop_size=population)
        t0 = time.perf_counter()
        best = model.solve(spec, seed=args.seed)
        return np.asarray(best.solution), time.perf_counter() - t0

    peers = {"gwo-woa": GWO.GWO_WOA, "gwo": GWO.OriginalGWO, "woa": WOA.OriginalWOA,
             "pso": PSO.OriginalPSO}
    print(f"case 1 (7 discs), 1-D search, 3 nodes, {args.population} agents x "
          f"{args.iterations} iterations, one run each\n")
    print("| algorithm | library | length | feasible | s/plan | evaluations/s | speed-up |")
    print("|---|---|---|---|---|---|---|")
    for name, peer in peers.items():
        x_peer, t_peer = mealpy_run(peer, args.population, args.iterations)
        peer_evals = args.population * (args.iterations + 1)
        t0 = time.perf_counter()
        ours = minimize(problem.cost, enc.lower, enc.upper, make_algorithm(name),
                        args.population, args.iterations, np.random.default_rng(args.seed))
        t_ours = time.perf_counter() - t0
        for label, x, t, evals in (("mealpy", x_peer, t_peer, peer_evals),
                                   ("this project", ours.x, t_ours, ours.evaluations)):
            length, feasible = verdict(x)
            speed = f"{t_peer / t_ours:.0f}x" if label == "this project" else ""
            print(f"| {name} | {label} | {length:.3f} | {feasible} | {t:.2f} | "
                  f"{evals / t:,.0f} | {speed} |")

    pop, its = args.service_population, args.service_iterations
    x_peer, t_peer = mealpy_run(GWO.GWO_WOA, pop, its)
    x_numpy, t_numpy = mealpy_run(GWO.GWO_WOA, pop, its, numpy_cost)
    body = {"map": world, "algorithm": "gwo-woa", "search": "1d",
            "settings": {"nodes": 3, "seeding": "none", "population": pop, "iterations": its,
                         "stall_iterations": 0}}
    server = start_server(PLANNER_WORKERS="1", PLANNER_LOG_LEVEL="warning")
    served, lengths = [], []
    try:
        with httpx.Client(base_url=server.url, timeout=120) as c:
            for seed in range(args.requests + 1):
                body["settings"]["seed"] = seed
                t0 = time.perf_counter()
                r = c.post("/v1/plan", json=body)
                elapsed = time.perf_counter() - t0
                r.raise_for_status()
                if seed:  # the first request only warms the connection
                    served.append(elapsed)
                    lengths.append(r.json()["length"])
    finally:
        stop_server(server)
    t_served = statistics.median(served)
    print(f"\nGWO-WOA, {pop} agents x {its} iterations, case 1 (7 discs), 1-D, 3 nodes, "
          "no seeding\n")
    print("| run | length | s/plan | POST /v1/plan is faster by |")
    print("|---|---|---|---|")
    for label, x, t in (("mealpy GWO_WOA in-process, compiled fitness", x_peer, t_peer),
                        ("mealpy GWO_WOA in-process, numpy fitness", x_numpy, t_numpy)):
        length, feasible = verdict(x)
        print(f"| {label} | {length:.3f} (feasible {feasible}) | {t:.3f} | "
              f"{t / t_served:.0f}x |")
    print(f"| POST /v1/plan, median of {len(served)} | {statistics.median(lengths):.3f} | "
          f"{t_served:.3f} | |")


if __name__ == "__main__":
    main()
