"""Table 2: F1-F5, GWO, PSO, WOA and GWO-WOA, runs from shared initial populations."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from planner.experiments.progress import Bar
from planner.experiments.tables import markdown
from planner.functions import BENCHMARKS
from planner.optimizers import Algorithm, make_algorithm, minimize
from planner.optimizers.init import uniform_population

ORDER = ("gwo", "pso", "woa", "gwo-woa")
# Table 2 of the paper (one value per cell; the text does not say which statistic).
PAPER = {
    "F1": (1.2488e-62, 4.7799e-10, 3.1636e-108, 2.5591e-102),
    "F2": (1.783e-35, 4.2067e-05, 1.1003e-60, 2.284e-70),
    "F3": (4.4661e-17, 0.30541, 0.92221, 5.494e-21),
    "F4": (-10.5269, -10.5364, -10.5331, -10.5364),
    "F5": (0.002521, 0.025413, 0.033233, 0.0015186),
}


def run(runs: int, population: int, iterations: int, seed: int,
        readings: Mapping[str, Algorithm] = MappingProxyType({})) -> dict:
    """Best value and convergence of every (function, algorithm, run).

    Run r of every algorithm starts from the same uniform population, drawn from seed+r
    ("starting from same populations randomly generated"); GWO-WOA's tent initialisation
    therefore does not apply here, as in the paper's comparison. ``readings`` replaces an
    algorithm of ORDER, by name, with another reading of it (WOA(member="coordinate")).
    """
    out: dict = {}
    bar = Bar(len(BENCHMARKS) * len(ORDER) * runs, "functions")
    for name, bm in BENCHMARKS.items():
        lo, hi = bm.bounds()
        for r in range(runs):
            X0 = uniform_population(population, lo, hi, np.random.default_rng(seed + r))
            for alg in ORDER:
                algorithm = readings.get(alg) or make_algorithm(alg)
                res = minimize(bm.f, lo, hi, algorithm, population, iterations,
                               np.random.default_rng(seed + 1000 + r), initial=X0)
                out.setdefault((name, alg), []).append(res)
                bar.step(f"{name} {alg}")
    return out


def report(results: dict) -> str:
    header = ["function", "algorithm", "best", "mean", "std", "paper"]
    rows = []
    for name in BENCHMARKS:
        for k, alg in enumerate(ORDER):
            vals = np.array([r.fun for r in results[(name, alg)]])
            rows.append([name, alg, float(vals.min()), float(vals.mean()), float(vals.std()),
                         PAPER[name][k]])
    return markdown(header, rows)


def plot(results: dict, out: Path) -> list[Path]:
    """Figs. 4-8: mean best-so-far per iteration, one PNG per function."""
    from planner.experiments.plots import convergence_figure

    paths = []
    for k, (name, bm) in enumerate(BENCHMARKS.items()):
        curves = {alg: np.mean([r.convergence for r in results[(name, alg)]], axis=0)
                  for alg in ORDER}
        shift = -bm.f_min + 1e-300 if bm.f_min < 0 else 0.0
        path = out / f"fig{4 + k}_{name}.png"
        convergence_figure(curves, path, f"{name}: mean best value over runs",
                           log=True, shift=shift)
        paths.append(path)
    return paths
