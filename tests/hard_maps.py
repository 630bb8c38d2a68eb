"""A suite of hard maps (clutter, narrow gaps, walls, detours, odd scales), built in code.

Each entry is (name, map dict, solvable). The exact shortest length of each comes from
planner.shortest and is checked against analytic values in tests/unit/test_shortest.py.
"""

from __future__ import annotations

import numpy as np

from tests.maps import field_map


def clutter(count: int = 30, seed: int = 0) -> dict:
    """Discs scattered over the field, many of them across the straight line."""
    rng = np.random.default_rng(seed)
    start, goal = np.array([5.0, 5.0]), np.array([95.0, 95.0])
    discs = []
    while len(discs) < count:
        t = rng.uniform(0.1, 0.9)
        centre = start + t * (goal - start) + rng.normal(0, 18, 2)
        r = rng.uniform(2.0, 6.0)
        if all(np.hypot(*(centre - p)) > r + 2.0 for p in (start, goal)) and \
                np.all((centre > 0) & (centre < 100)):
            discs.append((*centre, r))
    return field_map(discs, start=start, goal=goal, robot_radius=0.5)


def narrow_passage() -> dict:
    """Two large discs leave a gap 1.3 robot diameters wide on the straight line."""
    robot, gap = 0.5, 1.3
    r = 20.0
    offset = r + robot + gap * robot  # centre distance from the line, each side
    return field_map([(50, 50 + offset, r), (50, 50 - offset, r)], start=(5, 50),
                     goal=(95, 50), robot_radius=robot)


def wall_with_door() -> dict:
    """A wall of overlapping discs across the field with one opening near an end."""
    discs = [(x, 50.0, 3.5) for x in np.arange(0.0, 80.0, 5.0)]
    discs += [(x, 50.0, 3.5) for x in np.arange(90.0, 101.0, 5.0)]
    return field_map(discs, start=(40, 10), goal=(40, 90), robot_radius=0.5)


def away_first() -> dict:
    """The start sits in a cup that opens away from the goal: the route first backs off."""
    cup = [(60 + 14 * np.cos(a), 50 + 14 * np.sin(a), 3.0)
           for a in np.linspace(-np.pi / 2 - 0.3, np.pi / 2 + 0.3, 15)]
    return field_map(cup, start=(60, 50), goal=(95, 50), robot_radius=0.5)


def robot_closes_the_gap() -> dict:
    """A gap wide enough for a point but not for the robot: the route goes round."""
    robot = 1.0
    discs = [(50, 50 + 6.0 + 0.8, 6.0), (50, 50 - 6.0 - 0.8, 6.0)]
    return field_map(discs, start=(20, 50), goal=(80, 50), robot_radius=robot)


def hairline_overlap() -> dict:
    """Two discs overlapping by a hair across the line: samples may see a gap that is not."""
    r = 10.0
    return field_map([(50, 50 + r - 1e-3, r), (50, 50 - r + 1e-3, r)], start=(10, 50),
                     goal=(90, 50), robot_radius=0.0)


def bounds_force_the_long_way() -> dict:
    """The short way round the big disc leaves the field, so the route takes the long one."""
    return field_map([(50, 58, 15)], start=(10, 60), goal=(90, 60), robot_radius=0.5,
                     bounds=(0, 100, 0, 70))


def big_field() -> dict:
    """A 10 km field at negative coordinates with 50 m obstacles."""
    rng = np.random.default_rng(3)
    centres = rng.uniform([-9000, -4000], [-1000, 0], (25, 2))
    discs = [(x, y, 50.0 + 100 * rng.random()) for x, y in centres]
    return field_map(discs, start=(-9800, -3900), goal=(-200, -100), robot_radius=2.0,
                     bounds=(-10000, 0, -4000, 0))


def sealed() -> dict:
    """A ring of overlapping discs around the goal: no path exists."""
    ring = [(70 + 12 * np.cos(a), 50 + 12 * np.sin(a), 3.0)
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
    return field_map(ring, start=(10, 50), goal=(70, 50), robot_radius=0.5)


SUITE = [
    ("clutter-30", clutter(30, 0), True),
    ("clutter-40", clutter(40, 1), True),
    ("narrow-passage", narrow_passage(), True),
    ("wall-with-door", wall_with_door(), True),
    ("away-first", away_first(), True),
    ("robot-closes-gap", robot_closes_the_gap(), True),
    ("hairline-overlap", hairline_overlap(), True),
    ("bounds-long-way", bounds_force_the_long_way(), True),
    ("big-field", big_field(), True),
    ("sealed", sealed(), False),
]
