"""Route guidance: the exact shortest route as a yardstick, and what it tells the optimiser.

The route decides the ``auto`` search (1-D only when the route never runs backwards along
the start-goal axis) and ``auto`` node count (more nodes for more wraps around discs), and
seeds part of the population with spline nodes laid along a route that keeps a small
margin, so that the swarm starts in the right corridor of a cluttered map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.encoding import Encoding
from planner.geometry import to_frame
from planner.maps import Map
from planner.shortest import Route, shortest_route

# Margins (fractions of the map's longer side) tried for the seeding route, widest first.
SEED_MARGINS = (5e-3, 1e-3, 0.0)
MIN_NODES, MAX_AUTO_NODES = 3, 12


@dataclass(frozen=True)
class Guidance:
    status: str  # "exact", "skipped" or "no_path"
    detail: str | None
    route: Route | None
    seed_route: Route | None


def guide(local: Map, obstacles: np.ndarray, max_obstacles: int,
          with_seed_route: bool = True) -> Guidance:
    """Shortest routes on the normalised map ``local`` among inflated ``obstacles``."""
    if len(obstacles) > max_obstacles:
        return Guidance("skipped", f"the exact shortest path is computed for at most "
                        f"{max_obstacles} obstacles; this map has {len(obstacles)}", None, None)
    route = shortest_route(local.start, local.goal, obstacles, local.bounds)
    if route is None:
        return Guidance("no_path", "no collision-free path exists between start and goal "
                        "among the inflated obstacles within the bounds", None, None)
    seed_route = route
    for margin in SEED_MARGINS if with_seed_route else ():
        grown = obstacles.copy()
        grown[:, 2] += margin
        clear_ends = all(np.all(np.hypot(*(grown[:, :2] - p).T) >= grown[:, 2])
                         for p in (local.start, local.goal))
        candidate = shortest_route(local.start, local.goal, grown, local.bounds) \
            if clear_ends else None
        if candidate is not None:
            seed_route = candidate
            break
    return Guidance("exact", None, route, seed_route)


def runs_forward(route: Route, start: np.ndarray, theta: float) -> bool:
    """Whether the route's X' coordinate never decreases (a 1-D encoding can follow it)."""
    x = to_frame(route.polyline, start, theta)[:, 0]
    return bool(np.all(np.diff(x) >= -1e-9))


def auto_nodes(guidance: Guidance, obstacle_count: int) -> int:
    """Free spline nodes for the route: three, two more per disc it wraps, one per quarter
    turn; measured on tests/hard_maps.py, where more nodes only slowed the search."""
    route = guidance.seed_route
    if route is None:
        return MIN_NODES if obstacle_count < 10 else 2 * MIN_NODES
    wanted = 3 + 2 * route.arcs + int(route.turning / (np.pi / 2))
    return int(np.clip(wanted, MIN_NODES, MAX_AUTO_NODES))


def route_position(route: Route, encoding: Encoding) -> np.ndarray | None:
    """The wolf position whose spline nodes lie on ``route``, or None if it cannot."""
    line = route.polyline
    if encoding.search == "1d":
        if not runs_forward(route, encoding.start, encoding.theta):
            return None
        local = to_frame(line, encoding.start, encoding.theta)
        x, order = np.maximum.accumulate(local[:, 0]), np.arange(len(line))
        keep = np.concatenate([[True], np.diff(x) > 0])
        return np.interp(encoding.stations[1:-1], x[keep], local[order[keep], 1])
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    t = encoding.stations[1:-1]
    nodes = np.stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])], axis=1)
    return nodes.ravel()


def seed_rows(position: np.ndarray, count: int, spread: float,
              rng: np.random.Generator) -> np.ndarray:
    """``count`` wolves around ``position``: the first on it, the rest jittered."""
    rows = np.repeat(position[None], count, axis=0)
    rows[1:] += rng.normal(0.0, spread, size=rows[1:].shape)
    return rows
