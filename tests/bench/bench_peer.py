"""Peer comparison: the same path objective and budget through mealpy and through ours.

mealpy (3.0.3) pins numpy <= 1.26.0, so run this from its own environment:

    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install -e . mealpy
    /tmp/peer/bin/python -m tests.bench.bench_peer [--iterations N] [--population N]

Both minimise the identical fitness (planner.objectives.PathCost on the paper's case 1 map
of planner/experiments/maps, 1-D search, 3 nodes): mealpy calls it one agent at a time, as
its API requires; ours scores the whole population per call. Prints path length,
feasibility (exact check) and time per plan, and the speed ratio, from one run each.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planner.experiments.paths import load_map
from planner.maps import Map
from planner.objectives import path_metrics
from planner.optimizers import make_algorithm, minimize
from planner.plan import PlanSettings, build_problem
from planner.runtime import tune_allocator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--population", type=int, default=300)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    tune_allocator()
    from mealpy import FloatVar
    from mealpy.swarm_based import GWO, PSO, WOA

    m = Map.from_dict(load_map("case1"))
    problem = build_problem(m, PlanSettings(nodes=3, search="1d"), "1d", 3)
    enc = problem.encoding

    def verdict(x: np.ndarray) -> tuple[float, bool]:
        path = problem.to_world(enc.decode(x[None])[0])
        metrics = path_metrics(path, m.inflated, m.bounds)
        return metrics["length"], metrics["feasible"]

    peers = {"gwo-woa": GWO.GWO_WOA, "gwo": GWO.OriginalGWO, "woa": WOA.OriginalWOA,
             "pso": PSO.OriginalPSO}
    print(f"case 1, 1-D search, 3 nodes, {args.population} agents x {args.iterations} "
          "iterations, one run each\n")
    print("| algorithm | library | length | feasible | s/plan | evaluations/s | speed-up |")
    print("|---|---|---|---|---|---|---|")
    for name, peer in peers.items():
        spec = {"bounds": FloatVar(lb=enc.lower.tolist(), ub=enc.upper.tolist()),
                "minmax": "min", "obj_func": lambda x: float(problem.cost(x[None])[0]),
                "log_to": None}
        model = peer(epoch=args.iterations, pop_size=args.population)
        t0 = time.perf_counter()
        best = model.solve(spec, seed=args.seed)
        t_peer = time.perf_counter() - t0
        peer_evals = args.population * (args.iterations + 1)
        t0 = time.perf_counter()
        ours = minimize(problem.cost, enc.lower, enc.upper, make_algorithm(name),
                        args.population, args.iterations, np.random.default_rng(args.seed))
        t_ours = time.perf_counter() - t0
        for label, x, t, evals in (("mealpy", best.solution, t_peer, peer_evals),
                                   ("this project", ours.x, t_ours, ours.evaluations)):
            length, feasible = verdict(np.asarray(x))
            speed = f"{t_peer / t_ours:.0f}x" if label == "this project" else ""
            print(f"| {name} | {label} | {length:.3f} | {feasible} | {t:.2f} | "
                  f"{evals / t:,.0f} | {speed} |")


if __name__ == "__main__":
    main()
