"""Planner speed and memory: wall time per plan, evaluations per second, peak memory.

Run: python -m tests.bench.bench_planner [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc

from planner import plan
from planner.runtime import tune_allocator
from tests.maps import CASE1_OBSTACLES, field_map

# The paper's method: no route seeding, three nodes, the search named.
PAPER = {"nodes": 3, "seeding": "none"}
CASES = {
    "paper (1-D, 3 nodes, 300 agents x 300 it)": {**PAPER, "search": "1d", "population": 300,
                                                  "iterations": 300},
    "paper 2-D (3 nodes, 300 x 300)": {**PAPER, "search": "2d", "population": 300,
                                       "iterations": 300},
    "small (1-D, 50 agents x 200 it)": {**PAPER, "search": "1d", "population": 50,
                                        "iterations": 200},
    "service defaults (auto, seeded, 50 x 200)": {},
}


def measure(settings: dict, repeats: int) -> dict:
    m = field_map(CASE1_OBSTACLES)
    times, evals, lengths = [], 0, []
    for seed in range(repeats):
        t0 = time.perf_counter()
        r = plan(m, {**settings, "seed": seed})
        times.append(time.perf_counter() - t0)
        evals, lengths = r["evaluations"], lengths + [r["length"]]
    tracemalloc.start()
    plan(m, {**settings, "seed": 0})
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    median = statistics.median(times)
    return {"median_s": median, "evals_per_s": evals / median, "peak_mib": peak / 2**20,
            "median_length": statistics.median(lengths)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-tune", action="store_true", help="keep glibc's default malloc")
    args = parser.parse_args()
    tuned = False if args.no_tune else tune_allocator()
    print(f"allocator tuned: {tuned}")
    print("| case | median s/plan | evaluations/s | peak MiB (numpy) | median length |")
    print("|---|---|---|---|---|")
    for name, settings in CASES.items():
        r = measure(settings, args.repeats)
        print(f"| {name} | {r['median_s']:.3f} | {r['evals_per_s']:,.0f} | "
              f"{r['peak_mib']:.1f} | {r['median_length']:.3f} |")


if __name__ == "__main__":
    main()
