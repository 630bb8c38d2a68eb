"""Peer comparison on the pose maps: OMPL's BIT* and RRT* in a Dubins space beside ours.

On tests/generated_poses.py's maps with both headings and a radius (the same poses and
radius; pose-to-point cases are left out, as OMPL's Dubins space plans pose to pose),
``planner.plan.plan`` at default settings on every seed, then OMPL's ``og.BITstar`` and
``og.RRTstar`` (path length objective, OMPL's defaults otherwise) in an
``ob.DubinsStateSpace(R)`` over the map's bounds, with wall-clock budgets equal to our
median plan time on that map and 1 s.

OMPL's state validity checker tests the robot's centre exactly against the inflated
obstacles (planner.scene's capsules, and the bounds): a raster over the map answers for
cells wholly clear or wholly inside, and the capsules within reach of a cell are measured
for the rest. Motions are checked every ``step`` along the Dubins curve (a quarter of the
route's narrowest chord, at most 0.2 % of the map), and the obstacles grow by the most a
curve of curvature 1/R can bulge past a rim between two checks, so that a motion OMPL
accepts is clear. Each solution is interpolated densely (``og.PathGeometric.interpolate``,
at half that step, with one more state 1e-4 R from each end, so that the end segments show
the headings) and judged by this project's checks, as ours are (tests/bench/bench_poses.py's
``judge``: shapely collision, Menger curvature within (1/R)(1 + 1e-3), end headings within
1e-3 rad). Lengths are over the lower bound of our plan's result (bench_poses'
``lower_bound``). OMPL's seed is set once (ompl.util.RNG.setSeed), so a run is repeatable
as far as wall-clock budgets allow.

Run: python -m tests.bench.bench_peer_ompl [--maps N] [--seeds N] [--classes a,b] [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from dataclasses import dataclass, field

import numpy as np

from planner.kernels import segment_capsule_distance
from planner.maps import Map
from planner.runtime import prepare_process
from planner.scene import build_scene
from tests.bench.bench_poses import judge, lower_bound, timed_plan
from tests.generated_poses import BASES, POSE_MAPS_PER_CLASS, PoseCase, generate_pose, room

PLANNERS = ("BITstar", "RRTstar")
RASTER_CELLS = 256  # along the map's longer side
MAX_STEP = 2e-3  # of the map: the longest motion between two validity checks
END_STATE = 1e-4  # of R: how far from each end the extra interpolated state lies


class Checker:
    """Exact point validity against inflated capsules (radius + ``margin``) and bounds."""

    def __init__(self, capsules: np.ndarray, bounds, margin: float) -> None:
        self.bounds = bounds
        x0, x1, y0, y1 = bounds
        scale = max(x1 - x0, y1 - y0)
        self.h = h = scale / RASTER_CELLS
        self.nx, self.ny = int(math.ceil((x1 - x0) / h)), int(math.ceil((y1 - y0) / h))
        caps = capsules.copy()
        caps[:, 4] += margin
        ii, jj = np.meshgrid(np.arange(self.nx), np.arange(self.ny))
        centres = np.column_stack([x0 + (ii.ravel() + 0.5) * h, y0 + (jj.ravel() + 0.5) * h])
        half = h * math.sqrt(0.5)
        # Capsule rows for the exact test: a, b - a, (r + margin)^2, 1 / |b - a|^2.
        d = caps[:, 2:4] - caps[:, :2]
        len2 = np.einsum("ij,ij->i", d, d)
        self.rows = [(float(a[0]), float(a[1]), float(e[0]), float(e[1]), float(r * r),
                      float(1.0 / l2) if l2 > 0 else 0.0)
                     for a, e, r, l2 in zip(caps[:, :2], d, caps[:, 4], len2, strict=True)]
        self.state = np.ones(len(centres), np.int8)  # 1 clear, 0 inside, 2 measure
        self.near: dict[int, list[int]] = {}
        if len(caps):
            gap = room(caps, (-np.inf, np.inf, -np.inf, np.inf), centres)
            self.state[gap < -half] = 0
            edge = np.flatnonzero(np.abs(gap) <= half)
            self.state[edge] = 2
            for k in range(0, len(edge), 2048):
                part = edge[k:k + 2048]
                p = centres[part]
                dist = segment_capsule_distance(p, p, caps) - caps[:, 4:5]
                for col, cell in enumerate(part):
                    self.near[int(cell)] = np.flatnonzero(dist[:, col] <= half).tolist()
        self.state = self.state.tolist()

    def __call__(self, x: float, y: float) -> bool:
        x0, x1, y0, y1 = self.bounds
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            return False
        i = min(int((x - x0) / self.h), self.nx - 1)
        j = min(int((y - y0) / self.h), self.ny - 1)
        cell = j * self.nx + i
        kind = self.state[cell]
        if kind != 2:
            return kind == 1
        for k in self.near[cell]:
            ax, ay, ex, ey, r2, inv = self.rows[k]
            t = ((x - ax) * ex + (y - ay) * ey) * inv
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            px, py = x - ax - t * ex, y - ay - t * ey
            if px * px + py * py < r2:
                return False
        return True


@dataclass
class Tally:
    runs: int = 0
    found: int = 0  # OMPL's exact solutions (ours: results called feasible)
    drivable: int = 0
    ratios: list[float] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)

    def cell(self) -> str:
        med = f"{statistics.median(self.ratios):.4f}" if self.ratios else "-"
        return f"{self.drivable}/{self.runs} ({self.found} found) | {med}"


def ompl_run(case: PoseCase, planner: str, budget: float, checker: Checker,
             step: float) -> tuple[bool, np.ndarray | None]:
    """One OMPL plan within ``budget`` seconds: whether it found an exact solution, and
    the solution densely interpolated (world units), if any."""
    from ompl import base as ob
    from ompl import geometric as og

    m, radius = case.map, case.radius
    space = ob.DubinsStateSpace(radius)
    x0, x1, y0, y1 = Map.from_dict(m).bounds
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: checker(s.getX(), s.getY()))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(step / space.getMaximumExtent())
    ends = []
    for key, heading in (("start", "start_heading"), ("goal", "goal_heading")):
        s = space.allocState()
        s.setX(float(m[key][0]))
        s.setY(float(m[key][1]))
        s.setYaw(float(m[heading]))
        ends.append(s)
    ss.setStartAndGoalStates(ends[0], ends[1])
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    ss.solve(budget)
    if not ss.haveExactSolutionPath():
        return False, None
    path = ss.getSolutionPath()
    path.interpolate(max(2, int(math.ceil(path.length() / (0.5 * step))) + 1))
    states = path.getStates()
    xy = [(s.getX(), s.getY()) for s in states]
    if len(states) >= 2:  # a state just past the start and one just before the goal
        out = space.allocState()
        for first, second, at in ((states[0], states[1], 1), (states[-1], states[-2], -1)):
            t = min(0.5, END_STATE * radius / max(space.distance(first, second), 1e-300))
            if at == 1:
                space.interpolate(first, second, t, out)
                xy.insert(1, (out.getX(), out.getY()))
            else:
                space.interpolate(second, first, 1.0 - t, out)
                xy.insert(len(xy) - 1, (out.getX(), out.getY()))
    return True, np.asarray(xy, float)


def polyline_length(p: np.ndarray) -> float:
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def compare(classes: list[str], maps: int, seeds: int) -> None:
    budgets = ("ours", "1 s")
    tallies = {(c, who, b): Tally() for c in classes for who in PLANNERS for b in budgets}
    ours = {c: Tally() for c in classes}
    skipped = dict.fromkeys(classes, 0)
    for name in classes:
        for index in range(maps):
            case = generate_pose(name, index)
            m = case.map
            if m.get("start_heading") is None or m.get("goal_heading") is None:
                skipped[name] += 1
                continue
            world = Map.from_dict(m)
            capsules = build_scene(world).capsules
            step = min(0.25 * case.narrowest, MAX_STEP * world.scale)
            r_min = float(capsules[:, 4].min()) if len(capsules) else np.inf
            # Between two checks a curve of curvature 1/R bulges at most step^2 / (8 R)
            # off its chord, and a rim of radius r curves away by step^2 / (8 r) more, but
            # never by more than r (a chord through the whole disc): a point robot's
            # polygon edges, capsules of radius 1e-5, would otherwise block every state.
            rim = min(step * step / (8 * r_min), r_min)
            margin = (step * step / (8 * case.radius) + rim) * 1.5
            checker = Checker(capsules, world.bounds, margin)
            bound, times = None, []
            for seed in range(seeds):
                r, t = timed_plan(m, seed)
                v = judge(m, r.path)
                bound = bound or lower_bound(m, r)[0]
                tally = ours[name]
                tally.runs += 1
                tally.found += r.feasible
                tally.drivable += v.drivable
                tally.seconds.append(t)
                times.append(t)
                if v.drivable and bound:
                    tally.ratios.append(r.length / bound)
            median = statistics.median(times)
            for who in PLANNERS:
                for label, budget in zip(budgets, (median, 1.0), strict=True):
                    tally = tallies[(name, who, label)]
                    for _ in range(seeds):
                        found, path = ompl_run(case, who, budget, checker, step)
                        tally.runs += 1
                        tally.found += found
                        if path is not None and judge(m, path).drivable:
                            tally.drivable += 1
                            if bound:
                                tally.ratios.append(polyline_length(path) / bound)
            print(f"  {name} {index}: ours {median:.3f} s", file=sys.stderr, flush=True)
    for label in budgets:
        what = "our median plan time on each map" if label == "ours" else "1 s"
        print(f"\nOMPL's budget: {what}. Cells: drivable/runs (exact solutions found) | "
              "median length / lower bound\n")
        print("| class | maps | ours: drivable | ours: ratio | ours: median s | "
              + " | ".join(f"{p}: drivable | {p}: ratio" for p in PLANNERS) + " |")
        print("|---|---|---|---|---|" + "---|---|" * len(PLANNERS))
        for name in classes:
            o = ours[name]
            med_s = f"{statistics.median(o.seconds):.3f}" if o.seconds else "-"
            cells = " | ".join(tallies[(name, p, label)].cell() for p in PLANNERS)
            print(f"| {name} | {maps - skipped[name]} | {o.cell()} | {med_s} | {cells} |")
    if any(skipped.values()):
        print(f"\n(left out, one heading only: {sum(skipped.values())} cases)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=POSE_MAPS_PER_CLASS)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--classes", default=None, help="comma-separated, of " + ",".join(BASES))
    parser.add_argument("--ompl-seed", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="2 cases per class, 1 seed")
    args = parser.parse_args()
    if args.quick:
        args.maps, args.seeds = 2, 1
    from ompl import util as ou

    # Before any OMPL object draws from it: later seeds would not take.
    ou.RNG.setSeed(args.ompl_seed)
    ou.setLogLevel(ou.LOG_ERROR)  # RRT* warns on every setup that Dubins is asymmetric
    prepare_process()
    compare(args.classes.split(",") if args.classes else list(BASES), args.maps, args.seeds)
    sys.stdout.flush()
    # nanobind reports every OMPL object still alive at exit (hundreds of lines) to stderr.
    os._exit(0)


if __name__ == "__main__":
    main()
