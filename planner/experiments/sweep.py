"""Budget sweep for Table 2: dimension, agents and iterations, all four algorithms."""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np

from planner.experiments.functions import ORDER, PAPER
from planner.experiments.progress import Bar
from planner.experiments.tables import markdown
from planner.functions import BENCHMARKS
from planner.optimizers import GWOWOA, Algorithm, make_algorithm, minimize
from planner.optimizers.init import uniform_population

# The reading of the ablation closest to Table 2 (A, C, l, p once per agent and leader),
# run beside the four so that its ranking can be read too.
VARIANT = "gwo-woa per leader"


def algorithms() -> dict[str, Algorithm]:
    return {**{name: make_algorithm(name) for name in ORDER}, VARIANT: GWOWOA(draws="leader")}


@dataclass(frozen=True)
class Grid:
    dims: tuple[int, ...] = (10, 30)
    agents: tuple[int, ...] = (30, 50, 300)
    iterations: tuple[int, ...] = (500, 1000, 2000)


FULL_GRID = Grid()
QUICK_GRID = Grid((10,), (8,), (10, 20))
# Shekel is 4-D whatever the sweep's dimension (reading R12).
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
    algs = algorithms()
    bar = Bar(len(todo) * len(algs) * runs, "sweep")
    for cell in todo:
        name, dim, agents, iterations = cell
        bm = replace(BENCHMARKS[name], dim=dim)
        lo, hi = bm.bounds()
        for r in range(runs):
            X0 = uniform_population(agents, lo, hi, np.random.default_rng(seed + r))
            for alg, algorithm in algs.items():
                res = minimize(bm.f, lo, hi, algorithm, agents, iterations,
                               np.random.default_rng(seed + 1000 + r), initial=X0)
                out.setdefault((cell, alg), []).append(res.fun)
                bar.step(f"{name} {dim}-D {agents}x{iterations} {alg}")
    return out


def concordant_pairs(ours: dict[str, float], paper: dict[str, float]) -> tuple[int, int]:
    """Pairs of algorithms that ours orders as the paper does, out of the pairs it orders."""
    pairs = [(a, b) for a, b in combinations(paper, 2) if paper[a] != paper[b]]
    same = sum((ours[a] < ours[b]) == (paper[a] < paper[b]) for a, b in pairs)
    return same, len(pairs)


def log_gap(ours: float, paper: float, f_min: float) -> float:
    """Orders of magnitude between our and the paper's distance to the optimum."""
    tiny = 1e-300
    return abs(np.log10(max(ours - f_min, tiny)) - np.log10(max(paper - f_min, tiny)))


def report(results: dict, grid: Grid = FULL_GRID) -> str:
    """Mean per cell and algorithm, then each budget's distance to the paper's Table 2, for
    the default GWO-WOA and for the per-leader reading in its place."""
    names = [*ORDER, VARIANT]
    header = ["function", "dim", "agents", "iterations", *(f"{a} mean" for a in names),
              "order of the four (best first)"]
    rows = []
    means: dict = {}
    for cell in cells(grid):
        m = {alg: float(np.mean(results[(cell, alg)])) for alg in names}
        means[cell] = m
        rows.append([*cell, *(m[a] for a in names), " < ".join(sorted(ORDER, key=m.get))])
    table = markdown(header, rows)

    header = ["dim", "agents", "iterations"]
    for who in ("default", "per leader"):
        header += [f"log10 gap, {who}", f"pairs as paper, {who}",
                   f"F2 gwo-woa < woa, {who}", f"F3 gwo-woa best, {who}"]
    rows = []
    for d in grid.dims:
        for n in grid.agents:
            for t in grid.iterations:
                row: list[object] = [d, n, t]
                for ours in ("gwo-woa", VARIANT):
                    row += _closeness(means, d, n, t, ours)
                rows.append(row)
    return table + "\n" + markdown(header, rows)


def _closeness(means: dict, d: int, n: int, t: int, ours: str) -> list[object]:
    """Median orders of magnitude from the paper's means (F1-F3, F5), pairs of algorithms
    ordered as the paper orders them, and the two rankings the paper claims."""
    gaps, same, total = [], 0, 0
    for name, bm in BENCHMARKS.items():
        cell = (name, FIXED_DIM.get(name, d), n, t)
        m = {alg: means[cell][ours if alg == "gwo-woa" else alg] for alg in ORDER}
        paper = dict(zip(ORDER, PAPER[name], strict=True))
        s, k = concordant_pairs(m, paper)
        same, total = same + s, total + k
        if name not in FIXED_DIM:
            gaps += [log_gap(m[a], paper[a], bm.f_min) for a in ORDER]
    f2, f3 = means[("F2", d, n, t)], means[("F3", d, n, t)]
    f3_four = {alg: f3[ours if alg == "gwo-woa" else alg] for alg in ORDER}
    return [float(np.median(gaps)), f"{same}/{total}",
            "yes" if f2[ours] < f2["woa"] else "no",
            "yes" if min(f3_four, key=f3_four.get) == "gwo-woa" else "no"]
