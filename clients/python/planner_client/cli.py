"""Command line: plan a map file against a service, show live progress, write JSON and SVG.

    planner-client plan MAP.json [--url URL] [--job] [--out RESULT.json] [--svg PATH.svg]
    planner-client plan --ros-map office.yaml --start X,Y --goal X,Y [--robot-radius R] ...
    planner-client plan MAP.json --start-heading 0 --goal-heading -1.5708 --turning-radius 2.5
    planner-client svg MAP.json RESULT.json --svg PATH.svg
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import httpx

from planner_client.client import API_KEY_ENV, DEFAULT_URL, PlannerClient, request_body
from planner_client.errors import PlannerError, StreamError
from planner_client.rosmap import RosMapError, load_ros_map
from planner_client.svg import render_svg

# As the server spells them (a test compares them with its OpenAPI schema).
ALGORITHMS = ["gwo-woa", "gwo", "woa", "pso"]
SEARCHES = ["auto", "1d", "2d", "route"]


def parse_setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected key=value, got {text!r}")
    try:
        return key, json.loads(value)
    except ValueError:
        return key, value


def parse_point(text: str) -> list[float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y, got {text!r}") from None
    return [x, y]


def parse_finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def read_map(args: argparse.Namespace) -> dict:
    """The map (or whole request) of a JSON file, or one built from a ROS map_server map;
    --start, --goal, --robot-radius and the pose options override either's."""
    if args.ros_map is not None:
        request: dict = {"map": {"grid": load_ros_map(args.ros_map)}}
    else:
        request = json.loads(Path(args.map).read_text())
        request = dict(request) if "map" in request else {"map": request}
    overrides = {"start": args.start, "goal": args.goal, "robot_radius": args.robot_radius,
                 "start_heading": args.start_heading, "goal_heading": args.goal_heading,
                 "min_turning_radius": args.turning_radius}
    request["map"] = {**request["map"], **{k: v for k, v in overrides.items() if v is not None}}
    return request


def progress_bar(iteration: int, total: int, best_length: float, feasible: bool,
                 width: int = 30) -> str:
    filled = int(width * iteration / max(1, total))
    state = "" if feasible else " (no clear path yet)"
    return (f"\r[{'#' * filled}{'-' * (width - filled)}] {iteration}/{total} "
            f"best length {best_length:.4f}{state}")


def run_plan(args: argparse.Namespace) -> int:
    request = read_map(args)
    settings = dict(args.set or [])
    if args.seed is not None:
        settings["seed"] = args.seed
    body = request_body(request, algorithm=args.algorithm, search=args.search,
                        settings=settings)
    with PlannerClient(args.url, api_key=args.api_key, timeout=args.timeout) as client:
        if args.job:
            job = client.submit(body)
            print(f"job {job.id} queued", file=sys.stderr)
            for event in client.stream(job.id):
                if event.progress is not None:
                    p = event.progress
                    print(progress_bar(p.iteration, p.iterations, p.best_length, p.feasible),
                          end="", file=sys.stderr, flush=True)
            print(file=sys.stderr)
            finished = client.get(job.id)
            if finished.result is None:
                print(f"job {finished.status}: {finished.error}", file=sys.stderr)
                return 1
            result = finished.result.raw
        else:
            result = client.plan(body).raw
    summary = (f"feasible={result['feasible']} length={result['length']:.4f} "
               f"iterations={result['iterations']} time={result['timing']['total_s']:.3f}s "
               f"seed={result['seed']}")
    print(summary, file=sys.stderr)
    for v in result.get("violations") or []:
        print(f"  violates {v['constraint']} by {v['amount']:.4g}: {v['detail']}",
              file=sys.stderr)
    text = json.dumps(result, indent=2)
    if args.out:
        Path(args.out).write_text(text + "\n")
    else:
        print(text)
    if args.svg:
        Path(args.svg).write_text(render_svg(body["map"], result))
    return 0 if result["feasible"] else 2


def run_svg(args: argparse.Namespace) -> int:
    request = json.loads(Path(args.map).read_text())
    result = json.loads(Path(args.result).read_text()) if args.result else None
    Path(args.svg).write_text(render_svg(request.get("map", request), result))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="planner-client", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan a map (or a whole request) read from a JSON file, "
                       "or a ROS map_server map")
    p.add_argument("map", nargs="?", help="a JSON map or request")
    p.add_argument("--ros-map", metavar="MAP.yaml",
                   help="a ROS map_server YAML file (and its PGM or PNG image) as the grid")
    p.add_argument("--start", type=parse_point, metavar="X,Y",
                   help="overrides the map's; --start=-1,2 when X is negative")
    p.add_argument("--goal", type=parse_point, metavar="X,Y", help="overrides the map's")
    p.add_argument("--robot-radius", type=parse_finite, metavar="R", help="overrides the map's")
    p.add_argument("--start-heading", type=parse_finite, metavar="RAD",
                   help="the direction the robot faces at the start: radians, "
                   "counter-clockwise from +x (overrides the map's)")
    p.add_argument("--goal-heading", type=parse_finite, metavar="RAD",
                   help="the direction it must face at the goal (overrides the map's)")
    p.add_argument("--turning-radius", type=parse_finite, metavar="R",
                   help="the robot's minimum turning radius in map units, forward driving "
                   "(the map's min_turning_radius; 0: turns on the spot)")
    p.add_argument("--url", default=DEFAULT_URL)
    p.add_argument("--api-key", help=f"the service's API key (default: ${API_KEY_ENV})")
    p.add_argument("--algorithm", choices=ALGORITHMS)
    p.add_argument("--search", choices=SEARCHES)
    p.add_argument("--seed", type=int)
    p.add_argument("--set", type=parse_setting, action="append", metavar="KEY=VALUE",
                   help="an algorithm setting, e.g. --set population=300")
    p.add_argument("--job", action="store_true", help="run as a job with live progress")
    p.add_argument("--out", help="write the result JSON here (default: stdout)")
    p.add_argument("--svg", help="draw the map and the path to this SVG file")
    p.add_argument("--timeout", type=float, default=120.0)
    p.set_defaults(run=run_plan)
    s = sub.add_parser("svg", help="draw a map and optionally a saved result")
    s.add_argument("map")
    s.add_argument("result", nargs="?")
    s.add_argument("--svg", required=True)
    s.set_defaults(run=run_svg)
    args = parser.parse_args(argv)
    if args.command == "plan":
        if (args.map is None) == (args.ros_map is None):
            parser.error("plan: give a map file or --ros-map, not both")
        if args.ros_map is not None and (args.start is None or args.goal is None):
            parser.error("plan: --ros-map needs --start X,Y and --goal X,Y")
    try:
        return args.run(args)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        for e in exc.errors:
            print(f"  at {'.'.join(map(str, e['loc']))}: {e['msg']}", file=sys.stderr)
        return 1
    except httpx.ConnectError as exc:
        print(f"error: cannot connect to {args.url}: {exc}", file=sys.stderr)
        return 1
    except httpx.TimeoutException as exc:
        print(f"error: {args.url} did not answer in time ({type(exc).__name__})",
              file=sys.stderr)
        return 1
    except httpx.HTTPError as exc:
        print(f"error: talking to {args.url} failed: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return 1
    except (StreamError, RosMapError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
