"""What the stall stop costs: every (map, seed) planned with the default stall stop and with
the whole budget (``stall_iterations: 0``), on maps no setting was tuned on (maps 5-7 of
every disc, polygon and grid class, or of every pose class; seeds 2 and 3). Prints the
feasible runs each way, the iterations run, the length with over without the stall stop,
and both lengths over the exact shortest route where the yardstick has one.

Run: python -m tests.bench.bench_stall [--poses] [--maps 5,6,7] [--seeds 2,3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from planner import plan
from planner.runtime import prepare_process
from tests.generated_maps import ALL_CLASSES, generate
from tests.generated_poses import POSE_CLASSES, generate_pose


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--poses", action="store_true", help="the pose classes instead")
    parser.add_argument("--maps", type=_ints, default=[5, 6, 7])
    parser.add_argument("--seeds", type=_ints, default=[2, 3])
    args = parser.parse_args()
    prepare_process()
    if args.poses:
        cases = [(f"poses/{n}", generate_pose(n, i).map) for n in POSE_CLASSES for i in args.maps]
    else:
        cases = [(n, generate(n, i)) for n in ALL_CLASSES for i in args.maps]
    runs = []
    for _, m in cases:
        for seed in args.seeds:
            pair = []
            for stall in (0, None):
                settings = {"seed": seed} | ({} if stall is None else {"stall_iterations": 0})
                cpu = time.process_time()
                result = plan(m, settings)
                pair.append((result, time.process_time() - cpu))
            runs.append(pair)
    both = [(w, s) for (w, _), (s, _) in runs if w.feasible and s.feasible]
    ratios = [s.length / w.length for w, s in both]
    exact = [(w.optimality.length_ratio, s.optimality.length_ratio) for w, s in both
             if w.optimality.length_ratio and s.optimality.length_ratio]
    print(f"{len(runs)} runs; feasible without, with the stall stop: "
          f"{sum(w.feasible for (w, _), _ in runs)}, {sum(s.feasible for _, (s, _) in runs)}; "
          f"the same runs: {all(w.feasible == s.feasible for (w, _), (s, _) in runs)}")
    print(f"iterations run with it: median {statistics.median(s.iterations for _, (s, _) in runs)}"
          f" of {runs[0][0][0].iterations}")
    print(f"length with / without: median {statistics.median(ratios):.6f}, "
          f"worst {max(ratios):.6f}")
    print(f"over the exact shortest, without: median {statistics.median(e[0] for e in exact):.5f},"
          f" worst {max(e[0] for e in exact):.5f}; with: median "
          f"{statistics.median(e[1] for e in exact):.5f}, worst {max(e[1] for e in exact):.5f}")
    print(f"CPU s per plan, median: without {statistics.median(c for (_, c), _ in runs):.4f}, "
          f"with {statistics.median(c for _, (_, c) in runs):.4f}")


if __name__ == "__main__":
    main()
