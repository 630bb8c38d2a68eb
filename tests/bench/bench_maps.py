"""Plan time and quality on polygon and grid maps of the sizes fleets bring, at default settings.

Families (seeded, several maps each): a polygon warehouse of 100 racks in rows with cross
aisles; a 400 x 300-cell warehouse grid (racks traced from cells); 1000 x 1000-cell office
grids (walls with doors), without and with 0.2 % scattered occupied cells; and, for
comparison, a 30-disc field. Each plan's time includes validation, grid tracing and the
exact yardstick. Prints a markdown table: feasible share, yardstick status, median and worst
ratio to the exact shortest, median and worst seconds.

Run: python -m tests.bench.bench_maps [--maps N] [--seeds N]
"""

from __future__ import annotations

import argparse
import base64
import statistics
import time

import numpy as np

from planner import plan
from planner.runtime import prepare_process
from tests.maps import field_map


def rack_warehouse(rng: np.random.Generator) -> dict:
    """100 racks (10 rows of 10), 1.2 m deep, aisles 2.5-3 m, two cross aisles."""
    racks, y = [], 4.0
    aisle = rng.uniform(2.5, 3.0)
    for _ in range(10):
        x = 3.0
        for k in range(10):
            length = rng.uniform(4.0, 6.0)
            racks.append({"type": "polygon", "points": [[x, y], [x + length, y],
                                                       [x + length, y + 1.2], [x, y + 1.2]]})
            x += length + (3.0 if k in (3, 6) else 0.3)
        y += 1.2 + aisle
    width, height = x + 3.0, y + 3.0
    return {"bounds": {"x_min": 0, "x_max": width, "y_min": 0, "y_max": height},
            "start": [1.0, 1.0], "goal": [width - 1.0, height - 1.0], "robot_radius": 0.4,
            "obstacles": racks}


def _grid(cells: np.ndarray, resolution: float) -> dict:
    h, w = cells.shape
    return {"resolution": resolution, "origin": [0.0, 0.0], "width": w, "height": h,
            "data": base64.b64encode(cells.astype(np.int8).tobytes()).decode()}


def grid_warehouse(rng: np.random.Generator) -> dict:
    """400 x 300 cells of 5 cm: rows of racks 24 cells deep, aisles 50-60 cells."""
    cells = np.zeros((300, 400), np.int8)
    y = 20
    while y + 24 < 280:
        x = 20
        while x < 370:
            length = int(rng.integers(60, 100))
            cells[y:y + 24, x:min(x + length, 380)] = 100
            x += length + int(rng.integers(6, 12))
        y += 24 + int(rng.integers(50, 60))
    return {"start": [0.5, 0.5], "goal": [19.5, 14.5], "robot_radius": 0.3,
            "grid": _grid(cells, 0.05)}


def office(rng: np.random.Generator, noise: float) -> dict:
    """1000 x 1000 cells of 5 cm: 5 walls across and 4 along, 3 cells thick, each with
    doors 16 cells wide; ``noise`` of the cells occupied at random."""
    size = 1000
    cells = np.zeros((size, size), np.int8)
    for k in range(1, 6):
        y = k * size // 6
        cells[y:y + 3, :] = 100
        door = int(rng.integers(10, size - 30))
        cells[y:y + 3, door:door + 16] = 0
    for k in range(1, 5):
        x = k * size // 5
        cells[:, x:x + 3] = 100
        for j in range(6):
            y = j * size // 6 + int(rng.integers(5, size // 6 - 20))
            cells[y:y + 16, x:x + 3] = 0
    cells[rng.random((size, size)) < noise] = 100
    cells[:8, :8] = cells[-8:, -8:] = 0
    return {"start": [0.2, 0.2], "goal": [49.8, 49.8], "robot_radius": 0.2,
            "grid": _grid(cells, 0.05)}


def discs(rng: np.random.Generator) -> dict:
    """30 discs scattered over the paper's field."""
    obstacles = [(float(x), float(y), float(r)) for x, y, r in
                 zip(rng.uniform(25, 75, 30), rng.uniform(25, 75, 30), rng.uniform(2, 5, 30),
                     strict=True)]
    keep = [o for o in obstacles if all(np.hypot(o[0] - p[0], o[1] - p[1]) > o[2] + 1
                                        for p in ((20, 80), (80, 20)))]
    return field_map(keep)


FAMILIES = {
    "100-rack polygon warehouse": rack_warehouse,
    "400 x 300 warehouse grid": grid_warehouse,
    "1000 x 1000 office grid": lambda rng: office(rng, 0.0),
    "1000 x 1000 office grid, 0.2 % stray cells": lambda rng: office(rng, 0.002),
    "30 discs": discs,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    prepare_process()
    print("| family | feasible | exact | median ratio | worst ratio | median s | worst s |")
    print("|---|---|---|---|---|---|---|")
    for name, make in FAMILIES.items():
        results, times = [], []
        for index in range(args.maps):
            m = make(np.random.default_rng(index))
            for seed in range(args.seeds):
                t0 = time.perf_counter()
                results.append(plan(m, {"seed": seed}))
                times.append(time.perf_counter() - t0)
        feasible = sum(r.feasible for r in results)
        exact = [r for r in results if r.optimality.status == "exact"]
        ratios = [r.optimality.length_ratio for r in exact if r.feasible]
        median = f"{statistics.median(ratios):.4f}" if ratios else "-"
        worst = f"{max(ratios):.4f}" if ratios else "-"
        print(f"| {name} | {feasible}/{len(results)} | {len(exact)}/{len(results)} | {median} "
              f"| {worst} | {statistics.median(times):.2f} | {max(times):.2f} |")


if __name__ == "__main__":
    main()
