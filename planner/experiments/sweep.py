"""Budget sweep for Table 2: dimension, agents and iterations, all four algorithms."""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np

from planner.experiments.functions import ORDER, PAPER
from planner.experiments.progress import Bar
from planner.experiments.tables import markdown
from planner.functions import BENCHMARKS
from planner.optimizers import make_algorithm, minimize
from planner.optimizers.init import uniform_population


@dataclass(frozen=True)
class Grid:
    dims: tuple[int, ...] = (10, 30)
    agents: tuple[int, ...] = (30, 50, 300)
    iterations: tuple[int, ...] = (500, 1000, 2000)


FULL_GRID = Grid()
QUICK_GRID = Grid((10,), (8,), (10, 20))
# Shekel is 4-D whatever the sweep's dimension (NOTES.md item 12).
FIXED_DIM = {"F4": 4}


def cells(grid: Grid) -> list[tuple[str, int, int, int]]:
    """(function, dimension, agents, iterations) of every cell; F4 once per budget."""
    out = []
    for name in BENCHMARKS:
        dims = (FIXED_DIM[name],) if name in FIXED_DIM else grid.dims
        out += [(name, d, n, t) for d in dims for n in grid.agents for t in grid.iterations]
    return out


def run(runs: int, seed: int, grid: Grid = FULL_GRID) -> dict:
    """Best value of every (cell, algorithm, run); run r of every algorithm in a cell starts
    from the same uniform population (seed + r), as in Table 2."""
    out: dict = {}
    todo = cells(grid)
    bar = Bar(len(todo) * len(ORDER) * runs, "sweep")
    for cell in todo:
        name, dim, agents, iterations = cell
        bm = replace(BENCHMARKS[name], dim=dim)
        lo, hi = bm.bounds()
        for r in range(runs):
            X0 = uniform_population(agents, lo, hi, np.random.default_rng(seed + r))
            for alg in ORDER:
                res = minimize(bm.f, lo, hi, make_algorithm(alg), agents, iterations,
                               np.random.default_rng(seed + 1000 + r), initial=X0)
                out.setdefault((cell, alg), []).append(res.fun)
                bar.step(f"{name} {dim}-D {agents}x{iterations} {alg}")
    return out


def concordant_pairs(ours: dict[str, float], paper: dict[str, float]) -> tuple[int, int]:
    """Pairs of algorithms that ours orders as the paper does, out of the pairs it orders."""
    pairs = [(a, b) for a, b in combinations(ORDER, 2) if paper[a] != paper[b]]
    same = sum((ours[a] < ours[b]) == (paper[a] < paper[b]) for a, b in pairs)
    return same, len(pairs)


def log_gap(ours: float, paper: float, f_min: float) -> float:
    """Orders of magnitude between our and the paper's distance to the optimum."""
    tiny = 1e-300
    return abs(np.log10(max(ours - f_min, tiny)) - np.log10(max(paper - f_min, tiny)))


def report(results: dict, grid: Grid = FULL_GRID) -> str:
    """Mean per cell and algorithm, then each budget's distance to the paper's Table 2."""
    header = ["function", "dim", "agents", "iterations", *(f"{a} mean" for a in ORDER),
              "order (best first)"]
    rows = []
    means: dict = {}
    for cell in cells(grid):
        m = {alg: float(np.mean(results[(cell, alg)])) for alg in ORDER}
        means[cell] = m
        rows.append([*cell, *(m[a] for a in ORDER), " < ".join(sorted(ORDER, key=m.get))])
    table = markdown(header, rows)

    header = ["dim", "agents", "iterations", "median log10 gap to paper (F1-F3, F5)",
              "pairs ordered as the paper", "F2: gwo-woa beats woa", "F3: gwo-woa best"]
    rows = []
    for d in grid.dims:
        for n in grid.agents:
            for t in grid.iterations:
                gaps, same, total = [], 0, 0
                for name, bm in BENCHMARKS.items():
                    cell = (name, FIXED_DIM.get(name, d), n, t)
                    paper = dict(zip(ORDER, PAPER[name], strict=True))
                    s, k = concordant_pairs(means[cell], paper)
                    same, total = same + s, total + k
                    if name not in FIXED_DIM:
                        gaps += [log_gap(means[cell][a], paper[a], bm.f_min) for a in ORDER]
                f2, f3 = means[("F2", d, n, t)], means[("F3", d, n, t)]
                rows.append([d, n, t, float(np.median(gaps)), f"{same}/{total}",
                             "yes" if f2["gwo-woa"] < f2["woa"] else "no",
                             "yes" if min(f3, key=f3.get) == "gwo-woa" else "no"])
    return table + "\n" + markdown(header, rows)
