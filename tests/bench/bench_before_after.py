"""Plan time before and after a change, interleaved in one run, on the hard-map suite.

Two worker processes plan the same (map, seed) pairs in turn: one imports the planner from
``--before`` (the older code, e.g. ``mkdir /tmp/before && git archive <commit> planner |
tar -x -C /tmp/before``), the other from this tree. Each reports the wall and CPU time of
its own ``plan`` call; the CPU time is the steadier figure on a shared machine. Prints per
map the median times, the speed-up, whether the two returned the identical path and
length, and the median and worst ratio of the after length to the before length over the
runs both made feasible.

With ``--scaling`` the maps are bench_quality's obstacle-count series instead (a 1 km site
with 10 discs near the route, and uniform clutter, at 10 to 10,000 obstacles); with
``--generated N`` maps 0..N-1 of every class of tests/generated_maps.py, one row per class;
with ``--fleet`` bench_fleet's small job (its own 30 x 50 settings) and map 0 of each of
bench_maps' families (a 100-rack polygon warehouse, a 400 x 300 warehouse grid, a
1000 x 1000 office grid).

Run: python -m tests.bench.bench_before_after --before /tmp/before [--seeds N] [--settings JSON]
     [--scaling | --generated N | --fleet]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.bench.bench_fleet import job_body
from tests.bench.bench_maps import grid_warehouse, office, rack_warehouse
from tests.bench.bench_quality import clutter, site
from tests.generated_maps import CLASSES, generate
from tests.hard_maps import SUITE

WORKER = """
import json, sys, time
from planner import plan
from planner.runtime import prepare_process
prepare_process()
print(json.dumps({"ready": True}), flush=True)
for line in sys.stdin:
    task = json.loads(line)
    wall, cpu = time.perf_counter(), time.process_time()
    r = plan(task["map"], task["settings"])
    # Commits before the typed result returned its plain data.
    r = r.to_dict() if hasattr(r, "to_dict") else r
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    print(json.dumps({"wall": wall, "cpu": cpu, "length": r["length"],
                      "feasible": r["feasible"], "path": r["path"]}), flush=True)
"""


class Worker:
    """A planner process importing the package from ``tree``."""

    def __init__(self, tree: Path) -> None:
        env = {**os.environ, "PYTHONPATH": str(tree)}
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env, cwd="/")
        assert json.loads(self.proc.stdout.readline())["ready"]

    def plan(self, m: dict, settings: dict) -> dict:
        self.proc.stdin.write(json.dumps({"map": m, "settings": settings}) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", type=Path, required=True)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--settings", default="{}", help="plan settings as JSON")
    parser.add_argument("--scaling", action="store_true")
    parser.add_argument("--generated", type=int, metavar="N", default=0)
    parser.add_argument("--fleet", action="store_true")
    args = parser.parse_args()
    own: dict[str, dict] = {}  # settings of a map's own, under --settings
    if args.fleet:
        job = job_body(0)
        maps = [("fleet's small job", [job["map"]]),
                *((name, [make(np.random.default_rng(0))]) for name, make in (
                    ("100-rack polygon warehouse", rack_warehouse),
                    ("400 x 300 warehouse grid", grid_warehouse),
                    ("1000 x 1000 office grid", lambda rng: office(rng, 0.0))))]
        own["fleet's small job"] = {k: v for k, v in job["settings"].items() if k != "seed"}
    elif args.scaling:
        maps = [(f"{label} {n:,}", [make(n)]) for label, make in (("site", site),
                                                                 ("clutter", clutter))
                for n in (10, 100, 1000, 10_000)]
    elif args.generated:
        maps = [(name, [generate(name, i) for i in range(args.generated)]) for name in CLASSES]
    else:
        maps = [(name, [m]) for name, m, _ in SUITE]
    extra = json.loads(args.settings)
    here = Path(__file__).resolve().parents[2]
    before, after = Worker(args.before), Worker(here)
    print(f"settings {extra or 'defaults'}, seeds 0..{args.seeds - 1}, interleaved\n")
    print("| map | before median s (cpu) | after median s (cpu) | speed-up wall | speed-up cpu "
          "| identical paths | feasible before, after | length after / before: median, worst |")
    print("|---|---|---|---|---|---|---|---|")
    all_b, all_a = [], []
    try:
        for name, group in maps:
            runs = []
            for m in group:
                for seed in range(args.seeds):
                    settings = {**own.get(name, {}), **extra, "seed": seed}
                    # Alternate who goes first, so neither always meets a warmer machine.
                    if (seed + len(runs)) % 2:
                        y = after.plan(m, settings)
                        runs.append((before.plan(m, settings), y))
                    else:
                        x = before.plan(m, settings)
                        runs.append((x, after.plan(m, settings)))
            b = [r[0] for r in runs]
            a = [r[1] for r in runs]
            same = sum(x["path"] == y["path"] and x["length"] == y["length"] for x, y in runs)
            bw, bc = (statistics.median(r[k] for r in b) for k in ("wall", "cpu"))
            aw, ac = (statistics.median(r[k] for r in a) for k in ("wall", "cpu"))
            all_b += b
            all_a += a
            feasible = f"{sum(r['feasible'] for r in b)}, {sum(r['feasible'] for r in a)}"
            print(f"| {name} | {bw:.3f} ({bc:.3f}) | {aw:.3f} ({ac:.3f}) | {bw / aw:.2f}x | "
                  f"{bc / ac:.2f}x | {same}/{len(runs)} | {feasible} | {ratios(runs)} |",
                  flush=True)
    finally:
        before.close()
        after.close()
    bw, bc = (statistics.median(r[k] for r in all_b) for k in ("wall", "cpu"))
    aw, ac = (statistics.median(r[k] for r in all_a) for k in ("wall", "cpu"))
    feasible = f"{sum(r['feasible'] for r in all_b)}, {sum(r['feasible'] for r in all_a)}"
    print(f"| all plans (median) | {bw:.3f} ({bc:.3f}) | {aw:.3f} ({ac:.3f}) | {bw / aw:.2f}x | "
          f"{bc / ac:.2f}x | | {feasible} | {ratios(list(zip(all_b, all_a, strict=True)))} |")


def ratios(runs: list[tuple[dict, dict]]) -> str:
    """Median and worst after/before length over the runs both made feasible."""
    both = [y["length"] / x["length"] for x, y in runs if x["feasible"] and y["feasible"]]
    if not both:
        return "-"
    return f"{statistics.median(both):.4f}, {max(both):.4f}"


if __name__ == "__main__":
    main()
