"""Planner speed and memory: time per plan, evaluations per second, peak memory, and where
the optimiser's time goes (the fitness kernel, which decodes each path as it scores it;
the algorithm's update; the loop).

Run: python -m tests.bench.bench_planner [--repeats N] [--threads N]

Wall time is what a caller waits; CPU time (process_time) is the steadier figure on a shared
machine. The split runs the same problem once more through ``minimize`` with timers around
the objective and the algorithm's step; the rest of ``minimize`` is the loop's own
overhead.
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc
from dataclasses import dataclass

import numpy as np

from planner import plan
from planner.experiments.paths import load_map
from planner.maps import Map
from planner.optimizers import make_algorithm, minimize
from planner.problem import build_problem
from planner.runtime import prepare_process
from planner.search import resolve
from planner.settings import PlanSettings
from tests.maps import CASE1_OBSTACLES, field_map

# The paper's method: no route seeding, three nodes, the search named, the whole budget.
PAPER = {"nodes": 3, "seeding": "none", "stall_iterations": 0}
PAPER_1D = {**PAPER, "search": "1d", "population": 300, "iterations": 300}
THREE, SEVEN = "3 discs", "7 discs"
CASES = {
    "paper (1-D, 3 nodes, 300 agents x 300 it)": (THREE, PAPER_1D),
    "paper (1-D, 3 nodes, 300 x 300)": (SEVEN, PAPER_1D),
    "paper 2-D (3 nodes, 300 x 300)": (THREE, {**PAPER_1D, "search": "2d"}),
    "small (1-D, 50 agents x 200 it)": (THREE, {**PAPER, "search": "1d", "population": 50,
                                                "iterations": 200}),
    "service defaults (auto, seeded, 50 x 200)": (THREE, {}),
}


def layouts() -> dict:
    return {THREE: field_map(CASE1_OBSTACLES), SEVEN: load_map("case1")}


@dataclass
class Split:
    fitness: float = 0.0
    step: float = 0.0
    total: float = 0.0


def split(m: dict, settings: dict) -> Split:
    """CPU seconds of one optimisation by part (seed 0)."""
    settings = PlanSettings.from_dict({**settings, "seed": 0})
    world = Map.from_dict(m)
    choice = resolve(world, world.normalized(), settings)
    problem = build_problem(world, settings, choice.search, choice.nodes, choice.encoding)
    algorithm = make_algorithm(settings.algorithm)
    out = Split()

    def objective(X: np.ndarray) -> np.ndarray:
        t = time.process_time()
        f = problem.cost(X)
        out.fitness += time.process_time() - t
        return f

    class Timed:
        name, init = algorithm.name, algorithm.init

        def step(self, swarm, ctx):
            t = time.process_time()
            move = algorithm.step(swarm, ctx)
            out.step += time.process_time() - t
            return move

    enc = problem.encoding
    t = time.process_time()
    minimize(objective, enc.lower, enc.upper, Timed(), settings.population,
             settings.iterations, np.random.default_rng(0))
    out.total = time.process_time() - t
    return out


def measure(m: dict, settings: dict, repeats: int, threads: int) -> dict:
    walls, cpus, evals, lengths = [], [], 0, []
    for seed in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        r = plan(m, {**settings, "seed": seed}, threads=threads)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        evals, lengths = r.evaluations, lengths + [r.length]
    tracemalloc.start()
    plan(m, {**settings, "seed": 0})
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    wall = statistics.median(walls)
    return {"wall": wall, "cpu": statistics.median(cpus), "evals_per_s": evals / wall,
            "peak_mib": peak / 2**20, "median_length": statistics.median(lengths)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1,
                        help="threads a plan may split its fitness over (the split below uses 1)")
    args = parser.parse_args()
    prepare_process()
    maps = layouts()
    print("| case | layout | median s/plan | median CPU s | evaluations/s | peak MiB (numpy) "
          "| median length |")
    print("|---|---|---|---|---|---|---|")
    for name, (layout, settings) in CASES.items():
        r = measure(maps[layout], settings, args.repeats, args.threads)
        print(f"| {name} | {layout} | {r['wall']:.3f} | {r['cpu']:.3f} | "
              f"{r['evals_per_s']:,.0f} | {r['peak_mib']:.1f} | {r['median_length']:.3f} |")
    print("\nWhere an optimisation's CPU time goes (seed 0):\n")
    print("| case | layout | fitness kernel (with decoding) s | algorithm update s "
          "| loop overhead s | total s |")
    print("|---|---|---|---|---|---|")
    for name, (layout, settings) in CASES.items():
        s = split(maps[layout], settings)
        print(f"| {name} | {layout} | {s.fitness:.3f} | {s.step:.3f} | "
              f"{s.total - s.fitness - s.step:.3f} | {s.total:.3f} |")


if __name__ == "__main__":
    main()
