"""Tables 3-4 and Figs. 9-12: the two path cases, every algorithm with the 1-D and 2-D search.

The paper gives only the end points; the obstacle layouts are ours, shipped as
planner/experiments/maps/case1.json and case2.json. Settings are the paper's: 3 nodes,
300 agents, 300 iterations, no route seeding (the paper has none), length-only fitness.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np

from planner import plan
from planner.experiments.progress import Bar
from planner.experiments.tables import markdown

CASES = ("case1", "case2")
RUNS = (("pso", "2d"), ("woa", "2d"), ("gwo", "2d"), ("gwo-woa", "2d"), ("gwo-woa", "1d"),
        ("pso", "1d"), ("woa", "1d"), ("gwo", "1d"))
# Tables 3-4 of the paper: best, worst, average, time (s); "-" where the paper has no row.
PAPER = {
    "case1": {("pso", "2d"): (85.829, 86.929, 86.797, 32.37),
              ("woa", "2d"): (85.725, 86.725, 86.436, 31.42),
              ("gwo", "2d"): (85.704, 86.979, 86.409, 31.37),
              ("gwo-woa", "2d"): (84.867, 85.685, 86.351, 30.18),
              ("gwo-woa", "1d"): (85.685, 86.161, 85.514, 25.85)},
    "case2": {("pso", "2d"): (142.46, 152.56, 147.55, 31.49),
              ("woa", "2d"): (142.81, 146.71, 144.76, 30.95),
              ("gwo", "2d"): (142.54, 148.41, 145.48, 32.48),
              ("gwo-woa", "2d"): (142.34, 146.31, 144.33, 30.19),
              ("gwo-woa", "1d"): (142.19, 145.99, 144.09, 26.17)},
}


def load_map(name: str) -> dict:
    text = resources.files("planner.experiments").joinpath(f"maps/{name}.json").read_text()
    return json.loads(text)


def run(runs: int, population: int, iterations: int, seed: int) -> dict:
    out: dict = {}
    bar = Bar(len(CASES) * len(RUNS) * runs, "paths")
    for case in CASES:
        m = load_map(case)
        for algorithm, search in RUNS:
            for r in range(runs):
                result = plan(m, {"algorithm": algorithm, "search": search, "nodes": 3,
                                  "population": population, "iterations": iterations,
                                  "seeding": "none", "seed": seed + r,
                                  "stall_iterations": 0})  # the paper's fixed budget
                out.setdefault((case, algorithm, search), []).append(result)
                bar.step(f"{case} {algorithm}-{search}")
    return out


def report(results: dict) -> str:
    header = ["case", "algorithm", "feasible", "best", "worst", "average", "time s",
              "shortest", "paper best", "paper worst", "paper avg", "paper time s"]
    rows = []
    for case in CASES:
        for algorithm, search in RUNS:
            rs = results[(case, algorithm, search)]
            ok = [r.length for r in rs if r.feasible]
            paper = PAPER[case].get((algorithm, search), ("-",) * 4)
            rows.append([case, f"{algorithm.upper()}-{search[0]}", f"{len(ok)}/{len(rs)}",
                         min(ok) if ok else "-", max(ok) if ok else "-",
                         float(np.mean(ok)) if ok else "-",
                         float(np.mean([r.timing.total_s for r in rs])),
                         rs[0].optimality.shortest_length, *paper])
    return markdown(header, rows)


def plot(results: dict, out: Path) -> list[Path]:
    """Figs. 9 and 11 (best path of each algorithm) and 10 and 12 (mean convergence)."""
    from planner.experiments.plots import convergence_figure, paths_figure

    files = []
    for k, case in enumerate(CASES):
        best = {}
        curves = {}
        for algorithm, search in RUNS:
            rs = results[(case, algorithm, search)]
            label = f"{algorithm.upper()}-{search[0]}"
            pick = min(rs, key=lambda r: (not r.feasible, r.length))
            best[label] = pick.path
            curves[label] = np.mean([r.convergence for r in rs], axis=0)
        fig_paths = out / f"fig{9 + 2 * k}_{case}_paths.png"
        paths_figure(load_map(case), best, fig_paths, f"{case}: best path of each algorithm")
        fig_conv = out / f"fig{10 + 2 * k}_{case}_convergence.png"
        convergence_figure(curves, fig_conv, f"{case}: mean best length over runs", log=True)
        files += [fig_paths, fig_conv]
    return files
