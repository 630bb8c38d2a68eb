"""Time and peak memory of default plans on the largest occupancy grid the service admits.

The map: a warehouse of 2000 x 2000 cells of 5 cm (4 million, the default
``max_grid_cells``), rows of racks 1.5 m deep with aisles 2.5 m wide between them, a yard
15 m wide beyond their east end, and 0.05 % of the cells occupied at random (stray cells:
about 2,000, each a few corners for the exact search, so the plan first cuts the map down
along a grid route). Trips without a pose (across the rows, to the next aisle) and with
one (turning radius 1.8 m: no U-turn fits in an aisle; a reversal in one aisle, and
across the rows facing east at both ends). Each plan runs in a fresh process whose kernels are
loaded: its wall time, and how far its peak resident memory (VmHWM) rose over the ready
process's. Prints a markdown table, the median of ``--rounds`` processes per trip.

Run: python -m tests.bench.bench_large_grid [--rounds N]
"""

from __future__ import annotations

import argparse
import base64
import json
import statistics
import subprocess
import sys
import time

import numpy as np

SIZE, RESOLUTION, ROBOT, RADIUS = 2000, 0.05, 0.3, 1.8
RACK, AISLE, WEST, YARD = 30, 50, 100, 300  # cells
LANE = 105  # the first aisle's centre line, a cell row (every RACK + AISLE rows after)
TRIPS = {
    "across the rows, no pose": {"start": [20.0, 5.25], "goal": [50.0, 45.25]},
    "to the next aisle, no pose": {"start": [20.0, 5.25], "goal": [40.0, 9.25]},
    "reversal in one aisle, R 1.8": {"start": [30.0, 5.25], "goal": [20.0, 5.25],
                                     "start_heading": 0.0, "goal_heading": float(np.pi)},
    "across the rows facing east, R 1.8": {"start": [20.0, 5.25], "goal": [50.0, 45.25],
                                           "start_heading": 0.0, "goal_heading": 0.0},
}


def warehouse_map(trip: dict) -> dict:
    """The warehouse grid (seeded), with ``trip``'s ends and poses; stray cells are kept off
    the aisles' centre lines, where every trip starts and ends."""
    rng = np.random.default_rng(0)
    cells = np.zeros((SIZE, SIZE), np.int8)
    y = 50
    while y + RACK < SIZE - 50:
        cells[y:y + RACK, WEST:SIZE - YARD] = 100
        y += RACK + AISLE
    stray = rng.random((SIZE, SIZE)) < 5e-4
    for lane in range(LANE, SIZE, RACK + AISLE):
        stray[lane - 10:lane + 11] = False
    cells[stray] = 100
    grid = {"resolution": RESOLUTION, "origin": [0.0, 0.0], "width": SIZE, "height": SIZE,
            "data": base64.b64encode(cells.tobytes()).decode()}
    m = {"grid": grid, "robot_radius": ROBOT, "obstacles": [], **trip}
    if "start_heading" in trip:
        m["min_turning_radius"] = RADIUS
    return m


def _peak_kb() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM"):
                return int(line.split()[1])
    raise RuntimeError("no VmHWM in /proc/self/status")


def one(name: str) -> dict:
    """One plan of trip ``name`` in this (fresh) process."""
    from planner import plan
    from planner.runtime import prepare_process

    prepare_process()
    m = warehouse_map(TRIPS[name])
    ready = _peak_kb()
    t0 = time.perf_counter()
    result = plan(m, {"seed": 0})
    seconds = time.perf_counter() - t0
    return {"seconds": seconds, "rise_mib": (_peak_kb() - ready) / 1024,
            "ready_mib": ready / 1024, "feasible": result.feasible, "length": result.length,
            "ratio": result.optimality.length_ratio, "status": result.optimality.status}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one)))
        return
    print("| trip | feasible | length m | over the exact shortest | median s | "
          "peak memory rise MiB | ready MiB |")
    print("|---|---|---|---|---|---|---|")
    for name in TRIPS:
        runs = [json.loads(subprocess.run(
            [sys.executable, "-m", "tests.bench.bench_large_grid", "--one", name],
            check=True, capture_output=True, text=True).stdout.splitlines()[-1])
            for _ in range(args.rounds)]
        first = runs[0]
        ratio = f"{first['ratio']:.4f}" if first["ratio"] is not None else first["status"]
        print(f"| {name} | {sum(r['feasible'] for r in runs)}/{len(runs)} "
              f"| {first['length']:.2f} | {ratio} "
              f"| {statistics.median(r['seconds'] for r in runs):.2f} "
              f"| {statistics.median(r['rise_mib'] for r in runs):.0f} "
              f"| {statistics.median(r['ready_mib'] for r in runs):.0f} |")


if __name__ == "__main__":
    main()
