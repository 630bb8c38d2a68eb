"""Headings and turning radii on tests/generated_poses.py's maps: quality, time.

For every pose class (maps that admit a path, by the generator's rule): plans at default
settings on every seed, with the share the planner calls feasible and the share this
script's own judge finds drivable (no collision by tests/shape_yardstick.py's shapely
check, Menger curvature within (1/R)(1 + 1e-3), first and last segments within 1e-3 rad of
the headings), and the median and worst ``length / optimality.lower_bound``. For the
unreachable class, per reason: answers ``feasible: true`` (must be 0), answers that name
a violated constraint, and drivable plans of the same poses with radius 0 (the radius is
what rules them out). Then the timing comparison on the same maps: median plan time with
no pose, with headings only (radius 0) and with headings and radius, and their ratios
(the targets: headings add at most 20 %, a radius at most 2x).

Where a result has no ``optimality.lower_bound`` (the planner could not bound the map),
the bound is the exact shortest length, or OMPL's Dubins length between the poses when it
is longer (marked ``*``).

Run: python -m tests.bench.bench_poses [--maps N] [--seeds N] [--classes a,b] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass

import numpy as np

from planner import PlanResult, plan
from planner.geometry import menger_curvature
from planner.runtime import prepare_process
from tests.generated_poses import (
    POSE_CLASSES,
    POSE_MAPS_PER_CLASS,
    UNREACHABLE_KINDS,
    generate_pose,
    headings_only,
    without_pose,
)
from tests.shape_yardstick import collides

CURVATURE_TOL = 1e-3  # relative, as the contract's
HEADING_TOL = 1e-3  # rad


@dataclass(frozen=True)
class Verdict:
    """This script's own verdict on one path (independent of the planner's)."""

    clear: bool
    curvature: float  # max Menger curvature
    curvature_ok: bool
    start_error: float | None  # rad, None without a start heading
    goal_error: float | None

    @property
    def headings_ok(self) -> bool:
        return all(e is None or e <= HEADING_TOL for e in (self.start_error, self.goal_error))

    @property
    def drivable(self) -> bool:
        return self.clear and self.curvature_ok and self.headings_ok


def _angle(a: float, b: float) -> float:
    return abs(float(np.angle(np.exp(1j * (a - b)))))


def _end_direction(path: np.ndarray, end: int) -> float | None:
    """Direction of the path's first (end 0) or last (end -1) segment; None if it has no
    length (no direction to check)."""
    v = path[1] - path[0] if end == 0 else path[-1] - path[-2]
    return float(np.arctan2(v[1], v[0])) if np.any(v != 0) else None


def judge(m: dict, path) -> Verdict:
    """The path against the map's obstacles and bounds (shapely), its curvature bound and
    headings; the start and goal must be the path's ends."""
    p = np.asarray(path, float).reshape(-1, 2)
    ends_ok = (len(p) >= 2 and np.allclose(p[0], m["start"], rtol=0, atol=1e-9)
               and np.allclose(p[-1], m["goal"], rtol=0, atol=1e-9))
    clear = bool(ends_ok and np.isfinite(p).all() and not collides(m, p))
    # From the map's corner, so that a map far off the origin keeps the digits of closely
    # spaced samples.
    corner = np.min(p, axis=0) if len(p) else 0.0
    kappa = float(menger_curvature(p - corner).max()) if len(p) >= 3 else 0.0
    radius = float(m.get("min_turning_radius") or 0.0)
    # Three points that double back are collinear, of Menger curvature 0: a turn of a
    # quarter or more at one vertex is a cusp, whatever their curvature says.
    legs = np.diff(p, axis=0)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(legs[:, 1], legs[:, 0])))))
    cusp = bool(len(p) >= 3 and turn.max() >= np.pi / 2)
    ok = radius == 0.0 or (kappa <= (1.0 / radius) * (1.0 + CURVATURE_TOL) and not cusp)
    errors = []
    for key, end in (("start_heading", 0), ("goal_heading", -1)):
        if m.get(key) is None:
            errors.append(None)
            continue
        d = _end_direction(p, end)
        errors.append(np.pi if d is None else _angle(d, m[key]))
    return Verdict(clear, kappa, bool(ok), errors[0], errors[1])


def ompl_dubins(m: dict) -> float | None:
    """The obstacle-free Dubins length between the two poses (OMPL's DubinsStateSpace),
    or None without both headings, a radius or the ompl package."""
    radius = float(m.get("min_turning_radius") or 0.0)
    if radius <= 0 or m.get("start_heading") is None or m.get("goal_heading") is None:
        return None
    try:
        from ompl import base as ob
    except ImportError:
        return None
    space = ob.DubinsStateSpace(radius)
    a, b = space.allocState(), space.allocState()
    for state, key, heading in ((a, "start", "start_heading"), (b, "goal", "goal_heading")):
        state.setXY(*m[key])
        state.setYaw(m[heading])
    return float(space.distance(a, b))


def lower_bound(m: dict, r: PlanResult) -> tuple[float | None, bool]:
    """The result's lower bound, or (marked by True) the fallback the docstring names."""
    opt = r.optimality
    if opt.lower_bound is not None:
        return opt.lower_bound, False
    candidates = [v for v in (opt.shortest_length, ompl_dubins(m)) if v is not None]
    return (max(candidates) if candidates else None), True


def timed_plan(m: dict, seed: int) -> tuple[PlanResult, float]:
    t0 = time.perf_counter()
    r = plan(m, {"seed": seed})
    return r, time.perf_counter() - t0


def fmt(values: list[float], how=statistics.median, digits: int = 4) -> str:
    return f"{how(values):.{digits}f}" if values else "-"


def quality(classes: list[str], maps: int, seeds: int) -> dict[str, list[tuple]]:
    """Per class the table's row; returns the runs (case, seed, seconds) for the timing."""
    print("| class | runs | feasible (planner) | drivable (judged) | feasible, not drivable "
          "| median ratio | worst ratio | median s | Dubins bound differs |")
    print("|---|---|---|---|---|---|---|---|---|")
    runs: dict[str, list[tuple]] = {}
    fallback = False
    for name in classes:
        feasible = drivable = false_ok = dubins_off = 0
        ratios, times, rows = [], [], []
        for index in range(maps):
            case = generate_pose(name, index)
            ours = ompl_dubins(case.map)
            for seed in range(seeds):
                r, t = timed_plan(case.map, seed)
                v = judge(case.map, r.path)
                feasible += r.feasible
                drivable += v.drivable
                false_ok += r.feasible and not v.drivable
                times.append(t)
                rows.append((case, seed, t))
                reported = r.optimality.dubins_length
                if ours is not None and reported is not None and \
                        abs(reported - ours) > 1e-6 * max(1.0, ours):
                    dubins_off += 1
                bound, marked = lower_bound(case.map, r)
                fallback |= marked
                if r.feasible and bound:
                    ratios.append(r.length / bound)
        runs[name] = rows
        n = maps * seeds
        print(f"| {name} | {n} | {feasible}/{n} | {drivable}/{n} | {false_ok} | {fmt(ratios)} "
              f"| {fmt(ratios, max)} | {fmt(times, digits=2)} | {dubins_off} |", flush=True)
    if fallback:
        print("\n(* no optimality.lower_bound in the results: ratios to the exact shortest "
              "or OMPL's Dubins length, whichever is longer)")
    return runs


def unreachable(maps: int, seeds: int) -> None:
    print("\n| unreachable: reason | runs | feasible: true (must be 0) | judged drivable "
          "| a violation named | median s | radius 0: drivable |")
    print("|---|---|---|---|---|---|---|")
    per = {k: [0, 0, 0, 0, [], 0] for k in UNREACHABLE_KINDS}
    for index in range(maps):
        case = generate_pose("unreachable", index)
        row = per[case.headings]
        for seed in range(seeds):
            r, t = timed_plan(case.map, seed)
            row[0] += 1
            row[1] += r.feasible
            row[2] += judge(case.map, r.path).drivable
            named = {v.constraint for v in r.violations}
            row[3] += bool(named & {"curvature", "start_heading", "goal_heading", "collision",
                                    "bounds"})
            row[4].append(t)
            # The same poses turning on the spot: a path, so the radius is the reason.
            spot = headings_only(case.map)
            row[5] += judge(spot, plan(spot, {"seed": seed}).path).drivable
    for kind, (n, false_ok, driven, named, times, spot) in per.items():
        print(f"| {kind} | {n} | {false_ok} | {driven} | {named}/{n} | "
              f"{fmt(times, digits=2)} | {spot}/{n} |")


def timing(runs: dict[str, list[tuple]]) -> None:
    """The same maps and seeds with no pose, with headings only and posed, timed in turn."""
    print("\n| class | runs | no pose s | headings only s | headings + radius s "
          "| headings / none | radius / none | headings-only drivable |")
    print("|---|---|---|---|---|---|---|---|")
    every = {"none": [], "headings": [], "radius": []}
    for name, rows in runs.items():
        none, heads, posed, driven = [], [], [], 0
        # The three variants of a run in turn, so that a change in the machine's load
        # falls on all three alike.
        for case, seed, _ in rows:
            none.append(timed_plan(without_pose(case.map), seed)[1])
            m = headings_only(case.map)
            r, t_heads = timed_plan(m, seed)
            heads.append(t_heads)
            driven += judge(m, r.path).drivable
            posed.append(timed_plan(case.map, seed)[1])
        for key, values in (("none", none), ("headings", heads), ("radius", posed)):
            every[key] += values
        base = statistics.median(none)
        print(f"| {name} | {len(rows)} | {base:.3f} | {statistics.median(heads):.3f} | "
              f"{statistics.median(posed):.3f} | {statistics.median(heads) / base:.2f} | "
              f"{statistics.median(posed) / base:.2f} | {driven}/{len(rows)} |", flush=True)
    if every["none"]:
        base = statistics.median(every["none"])
        print(f"| all | {len(every['none'])} | {base:.3f} | "
              f"{statistics.median(every['headings']):.3f} | "
              f"{statistics.median(every['radius']):.3f} | "
              f"{statistics.median(every['headings']) / base:.2f} | "
              f"{statistics.median(every['radius']) / base:.2f} | |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=POSE_MAPS_PER_CLASS,
                        help="cases per class (default %(default)s)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--classes", default=None,
                        help="comma-separated, of " + ",".join(POSE_CLASSES))
    parser.add_argument("--no-timing", action="store_true",
                        help="skip the no-pose and headings-only runs")
    parser.add_argument("--quick", action="store_true", help="3 cases per class, 1 seed")
    args = parser.parse_args()
    if args.quick:
        args.maps, args.seeds = 3, 1
    prepare_process()
    classes = args.classes.split(",") if args.classes else list(POSE_CLASSES)
    reachable = [c for c in classes if c != "unreachable"]
    runs = quality(reachable, args.maps, args.seeds) if reachable else {}
    if "unreachable" in classes:
        unreachable(max(args.maps, len(UNREACHABLE_KINDS)), args.seeds)
    if runs and not args.no_timing:
        timing(runs)


if __name__ == "__main__":
    main()
