"""Ablation of the paper's ambiguous readings: GWO-WOA on F1-F5 and the two path cases."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from planner.experiments import functions, paths
from planner.experiments.progress import Bar
from planner.experiments.tables import markdown
from planner.functions import BENCHMARKS, Benchmark, sphere
from planner.maps import Map
from planner.objectives import path_metrics
from planner.optimizers import GWOWOA, minimize
from planner.problem import build_problem
from planner.scene import build_scene
from planner.settings import PlanSettings

DEFAULT = GWOWOA()
DEFAULT_Q = PlanSettings().tent_q
# F1 with its optimum moved from the origin to (SHIFT, ..., SHIFT): how much of a reading's
# F1-F3 precision is a pull towards the origin (the C * X_p term of Eq. 4 scales with |X_p|).
SHIFT = 37.0


def shifted_sphere(X: np.ndarray) -> np.ndarray:
    return sphere(X - SHIFT)


FUNCTIONS: Mapping[str, Benchmark] = MappingProxyType(
    {**BENCHMARKS, "F1 shifted": Benchmark("F1 shifted", shifted_sphere, -100.0, 100.0, 30,
                                           0.0)})


@dataclass(frozen=True)
class Reading:
    """One way to read the paper: the algorithm's options and the tent map's q."""

    label: str
    algorithm: GWOWOA = DEFAULT
    tent_q: float = DEFAULT_Q


READINGS: tuple[Reading, ...] = (
    Reading("default (the faithful reading)"),
    Reading("exploration: Algorithm 1's branches", replace(DEFAULT, exploration="algorithm")),
    Reading("spiral l in [0, 1]", replace(DEFAULT, l_min=0.0)),
    Reading("draws once per agent", replace(DEFAULT, draws="agent")),
    Reading("draws per dimension", replace(DEFAULT, draws="dimension")),
    Reading("draws per leader", replace(DEFAULT, draws="leader")),
    Reading("X_rand coordinate by coordinate", replace(DEFAULT, member="coordinate")),
    Reading("in-place updates", replace(DEFAULT, update="in-place")),
    Reading("in-place, X_rand per coordinate (as WOA's code)",
            replace(DEFAULT, update="in-place", member="coordinate")),
    Reading("tent q 0.5, re-seeded", tent_q=0.5),
    Reading("tent q 0.5, not re-seeded", replace(DEFAULT, init="tent-unguarded"), 0.5),
    Reading("tent q 0.7, not re-seeded", replace(DEFAULT, init="tent-unguarded")),
    Reading("uniform start", replace(DEFAULT, init="uniform")),
    Reading("P 0 (spiral only)", replace(DEFAULT, P=0.0)),
    Reading("P 0.25", replace(DEFAULT, P=0.25)),
    Reading("P 0.75", replace(DEFAULT, P=0.75)),
    Reading("P 1 (GWO step only)", replace(DEFAULT, P=1.0)),
)


@dataclass(frozen=True)
class Budget:
    """Agents and iterations of the function runs and of the path runs."""

    function_agents: int = 30
    function_iterations: int = 500
    path_agents: int = 300
    path_iterations: int = 300


PAPER_BUDGET = Budget()
QUICK_BUDGET = Budget(10, 20, 12, 15)
# The paper's rows this table is read against: Table 2 (GWO-WOA) and Tables 3-4 (GWO-WOA-2).
PAPER_ROW: Mapping[str, object] = MappingProxyType(
    {**{name: functions.PAPER[name][functions.ORDER.index("gwo-woa")] for name in BENCHMARKS},
     **{case: paths.PAPER[case][("gwo-woa", "2d")] for case in paths.CASES}})


@dataclass(frozen=True)
class PathRun:
    feasible: bool
    length: float


def plan_path(m: Map, algorithm: GWOWOA, tent_q: float, agents: int, iterations: int,
              seed: int) -> PathRun:
    """``plan`` with the paper's settings (3 nodes, 2-D search, no route seeding) and any
    GWO-WOA reading, for the whole budget; for the default reading it returns plan()'s path
    for the same seed and ``stall_iterations: 0``."""
    settings = PlanSettings(search="2d", nodes=3, population=agents, iterations=iterations,
                            seeding="none", tent_q=tent_q)
    problem = build_problem(m, settings)
    enc = problem.encoding
    opt = minimize(problem.cost, enc.lower, enc.upper, algorithm, agents, iterations,
                   np.random.default_rng(seed), tent_q=tent_q)
    path = problem.to_world(enc.decode(opt.x[None])[0])
    path[0], path[-1] = m.start, m.goal
    metrics = path_metrics(path, build_scene(m).capsules, m.bounds)
    return PathRun(bool(metrics["feasible"]), float(metrics["length"]))


def run(runs: int, seed: int, budget: Budget = PAPER_BUDGET,
        readings: tuple[Reading, ...] = READINGS) -> dict:
    """Best value of every (reading, function, run) and path of every (reading, case, run).

    Every reading starts run r from seed + r with its own initialisation (the tent map
    and q are readings too), so readings differ in nothing but the reading.
    """
    maps = {case: Map.from_dict(paths.load_map(case)) for case in paths.CASES}
    for m in maps.values():
        m.validate()
    out: dict = {}
    bar = Bar(len(readings) * (len(FUNCTIONS) + len(maps)) * runs, "ablation")
    for reading in readings:
        for name, bm in FUNCTIONS.items():
            lo, hi = bm.bounds()
            for r in range(runs):
                res = minimize(bm.f, lo, hi, reading.algorithm, budget.function_agents,
                               budget.function_iterations, np.random.default_rng(seed + r),
                               tent_q=reading.tent_q)
                out.setdefault((reading.label, name), []).append(res.fun)
                bar.step(f"{name}")
        for case, m in maps.items():
            for r in range(runs):
                out.setdefault((reading.label, case), []).append(
                    plan_path(m, reading.algorithm, reading.tent_q, budget.path_agents,
                              budget.path_iterations, seed + r))
                bar.step(case)
    return out


def report(results: dict, readings: tuple[Reading, ...] = READINGS) -> str:
    header = ["reading", *(f"{name} mean" for name in FUNCTIONS)]
    for case in paths.CASES:
        header += [f"{case} feasible", f"{case} best", f"{case} average"]
    rows = []
    for reading in readings:
        row: list[object] = [reading.label]
        row += [float(np.mean(results[(reading.label, name)])) for name in FUNCTIONS]
        for case in paths.CASES:
            runs = results[(reading.label, case)]
            ok = [p.length for p in runs if p.feasible]
            row += [f"{len(ok)}/{len(runs)}", min(ok) if ok else "-",
                    float(np.mean(ok)) if ok else "-"]
        rows.append(row)
    paper: list[object] = ["paper (GWO-WOA, GWO-WOA-2)"]
    paper += [PAPER_ROW[name] for name in BENCHMARKS] + ["-"]
    for case in paths.CASES:
        best, _, average, _ = PAPER_ROW[case]
        paper += ["-", best, average]
    rows.append(paper)
    return markdown(header, rows)
