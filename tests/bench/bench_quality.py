"""Plan quality on the hard-map suite, and plan time against obstacle count.

For each map kind and algorithm (default settings otherwise): the share of seeds that end
feasible, the median and worst ratio of length to the exact shortest, the median time per
plan. Then time per plan on a 1 km site whose route crosses 10 obstacles while the rest
(up to 10,000) lie elsewhere, and on uniform clutter of growing density.

With --generated: the same figures per class of tests/generated_maps.py (maps nobody tuned
the planner on), GWO-WOA at defaults, and the maps with no path counted apart. With
--shapes as well: the polygon and grid classes of tests/generated_shapes.py, then a second
table of the same runs against tests/shape_yardstick.py (independent of the planner).

Run: python -m tests.bench.bench_quality [--seeds N] [--algorithms a,b]
     python -m tests.bench.bench_quality --generated [--maps N] [--seeds N] [--classes a,b]
     python -m tests.bench.bench_quality --generated --shapes [--maps N] [--seeds N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planner import MapError, plan
from planner.runtime import tune_allocator
from tests.generated_maps import CLASSES, MAPS_PER_CLASS, generate
from tests.generated_shapes import SHAPES
from tests.hard_maps import SUITE
from tests.maps import field_map
from tests.shape_yardstick import TOL, collides, estimate, scene


def quality(algorithms: list[str], seeds: int) -> None:
    print("| map | algorithm | feasible | median ratio | worst ratio | median s |")
    print("|---|---|---|---|---|---|")
    for name, m, solvable in SUITE:
        for algorithm in algorithms:
            runs = [plan(m, {"algorithm": algorithm, "seed": s}) for s in range(seeds)]
            feasible = sum(r.feasible for r in runs)
            ratios = [r.optimality.length_ratio for r in runs if r.feasible]
            med = f"{statistics.median(ratios):.4f}" if ratios else "-"
            worst = f"{max(ratios):.4f}" if ratios else "-"
            t = statistics.median(r.timing.total_s for r in runs)
            label = name if solvable else f"{name} (no path exists)"
            print(f"| {label} | {algorithm} | {feasible}/{seeds} | {med} | {worst} | {t:.2f} |")


def generated(classes: list[str], maps: int, seeds: int, algorithm: str) -> None:
    """Per class: runs feasible among runs whose map has an exact route, ratios, seconds."""
    print("| class | maps | runs feasible | median ratio | worst ratio | median s | no path "
          "| rejected | yardstick skipped: feasible |")
    print("|---|---|---|---|---|---|---|---|---|")
    every: list[float] = []
    for name in classes:
        ratios, times, feasible, runs, no_path, rejected = [], [], 0, 0, 0, 0
        skipped, skipped_feasible = 0, 0
        for index in range(maps):
            m = generate(name, index)
            for seed in range(seeds):
                try:
                    r = plan(m, {"seed": seed, "algorithm": algorithm})
                except MapError:
                    rejected += 1
                    break
                times.append(r.timing.total_s)
                status = r.optimality.status
                if status == "no_path":
                    no_path += 1
                    assert not r.feasible
                elif status != "exact":
                    skipped += 1
                    skipped_feasible += r.feasible
                else:
                    runs += 1
                    feasible += r.feasible
                    if r.feasible:
                        ratios.append(r.optimality.length_ratio)
        every += ratios
        med = f"{statistics.median(ratios):.4f}" if ratios else "-"
        worst = f"{max(ratios):.4f}" if ratios else "-"
        t = f"{statistics.median(times):.2f}" if times else "-"
        print(f"| {name} | {maps} | {feasible}/{runs} | {med} | {worst} | {t} | {no_path} | "
              f"{rejected} | {skipped_feasible}/{skipped} |", flush=True)
    if every:
        print(f"\nall classes: median ratio {statistics.median(every):.4f}, worst "
              f"{max(every):.4f} over {len(every)} feasible runs")


def against_yardstick(classes: list[str], maps: int, seeds: int, algorithm: str) -> None:
    """Per class: what the shapely yardstick found (maps with a route, no route, a route
    only in the lower region, skipped), its median seconds, the runs its checker finds
    clear among the planner's feasible ones, the planner's exact shortest inside the
    yardstick's bracket, and the worst plan length over the bracket's lower end."""
    print("\n| class | yardstick path / none / uncertain / skipped | yardstick median s "
          "| feasible runs clear | shortest in bracket | worst length / lower | no path agreed |")
    print("|---|---|---|---|---|---|---|")
    for name in classes:
        counts = dict.fromkeys(("path", "no_path", "uncertain", "skipped"), 0)
        seconds, clear, feasible, inside, compared, worst, agreed, sealed = [], 0, 0, 0, 0, 0.0, \
            0, 0
        for index in range(maps):
            m = generate(name, index)
            e = estimate(m)
            counts[e.status] += 1
            seconds.append(e.seconds)
            slack = TOL * scene(m).scale
            for seed in range(seeds):
                r = plan(m, {"seed": seed, "algorithm": algorithm})
                if e.status == "no_path":
                    sealed += 1
                    agreed += r.optimality.status == "no_path" and not r.feasible
                    continue
                if r.feasible:
                    feasible += 1
                    clear += not collides(m, r.path)
                if e.status == "path" and r.optimality.status == "exact":
                    compared += 1
                    inside += (e.lower - slack <= r.optimality.shortest_length
                               <= e.upper + slack)
                    if r.feasible:
                        worst = max(worst, r.length / e.lower)
        found = "/".join(str(counts[k]) for k in ("path", "no_path", "uncertain", "skipped"))
        print(f"| {name} | {found} | {statistics.median(seconds):.2f} | {clear}/{feasible} | "
              f"{inside}/{compared} | {worst:.4f} | {agreed}/{sealed} |", flush=True)


def site(total: int, seed: int = 0) -> dict:
    """A 1 km site: 10 discs around a 100 m route near one corner, the rest elsewhere."""
    rng = np.random.default_rng(seed)
    near = [(50 + 10 * k, 50 + 10 * k + rng.uniform(-3, 3), 3.0) for k in range(1, 11)]
    far = rng.uniform([200, 0], [1000, 1000], (max(0, total - 10), 2))
    discs = near[:total] + [(x, y, rng.uniform(1, 4)) for x, y in far]
    return field_map(discs, start=(40, 40), goal=(160, 160), robot_radius=0.5,
                     bounds=(0, 1000, 0, 1000))


def clutter(total: int, seed: int = 0) -> dict:
    """Uniform clutter over a 100 m field; discs shrink as their number grows."""
    rng = np.random.default_rng(seed)
    r = 9.0 / np.sqrt(total)
    centres = rng.uniform(0, 100, (2 * total, 2))
    clear = (np.hypot(*(centres - 5).T) > r + 1) & (np.hypot(*(centres - 95).T) > r + 1)
    discs = [(x, y, r) for x, y in centres[clear][:total]]
    return field_map(discs, start=(5, 5), goal=(95, 95), robot_radius=0.1)


def scaling(counts: list[int], seeds: int) -> None:
    print("\n| obstacles | map | median s/plan | x time of 10 | feasible | yardstick |")
    print("|---|---|---|---|---|---|")
    for label, make in (("1 km site, 10 near the route", site), ("uniform clutter", clutter)):
        base = None
        for count in counts:
            runs = []
            for s in range(seeds):
                t0 = time.perf_counter()
                r = plan(make(count), {"seed": s})
                runs.append((time.perf_counter() - t0, r))
            t = statistics.median(x for x, _ in runs)
            base = base or t
            feasible = sum(r.feasible for _, r in runs)
            print(f"| {count:,} | {label} | {t:.3f} | {t / base:.2f} | {feasible}/{seeds} | "
                  f"{runs[0][1]['optimality']['status']} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--algorithms", default="gwo-woa,gwo,woa,pso",
                        help="for --generated, the first one only (default gwo-woa)")
    parser.add_argument("--counts", default="10,100,1000,10000")
    parser.add_argument("--generated", action="store_true",
                        help="the generated map classes instead of the hard-map suite")
    parser.add_argument("--maps", type=int, default=MAPS_PER_CLASS)
    parser.add_argument("--classes", default=None,
                        help="default: every disc class, or with --shapes every shape class")
    parser.add_argument("--shapes", action="store_true",
                        help="with --generated: the polygon and grid classes, and the yardstick")
    args = parser.parse_args()
    tune_allocator()
    if args.generated:
        classes = (args.classes.split(",") if args.classes
                   else list(SHAPES if args.shapes else CLASSES))
        algorithm = args.algorithms.split(",")[0]
        generated(classes, args.maps, args.seeds, algorithm)
        if args.shapes:
            against_yardstick(classes, args.maps, args.seeds, algorithm)
        return
    quality(args.algorithms.split(","), args.seeds)
    scaling([int(c) for c in args.counts.split(",")], max(1, min(args.seeds, 3)))


if __name__ == "__main__":
    main()
