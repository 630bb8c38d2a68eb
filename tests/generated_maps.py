"""Seeded generator of map classes the planner was not tuned on (many kinds of disc maps).

Each class is a function ``make(rng) -> map dict``; ``generate(name, index)`` draws map
``index`` of class ``name`` from its own seed, so a map is the same on every machine.
The parameters are drawn from ranges that describe the kind of map, not the planner.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np

from tests.generated_shapes import SHAPES
from tests.maps import field_map

MAPS_PER_CLASS = 20
Disc = tuple[float, float, float]


def _wall(a: tuple[float, float], b: tuple[float, float], r: float) -> list[Disc]:
    """Discs of radius ``r`` overlapping along the segment a-b (centres 1.2 r apart)."""
    a_, b_ = np.asarray(a, float), np.asarray(b, float)
    count = max(2, int(np.ceil(np.linalg.norm(b_ - a_) / (1.2 * r))) + 1)
    return [(*(a_ + t * (b_ - a_)), r) for t in np.linspace(0.0, 1.0, count)]


def _clear_of(discs: list[Disc], points, robot: float, gap: float = 0.0) -> list[Disc]:
    """The discs whose inflated rim stays ``gap`` away from every point."""
    return [d for d in discs
            if all(np.hypot(d[0] - p[0], d[1] - p[1]) > d[2] + robot + gap for p in points)]


def maze(rng: np.random.Generator) -> dict:
    """Walls of discs across the field, each with one opening, alternating sides."""
    walls = int(rng.integers(3, 6))
    r, robot = rng.uniform(1.5, 3.0), 0.5
    width = rng.uniform(8.0, 14.0)
    discs: list[Disc] = []
    for k, y in enumerate(np.linspace(0, 100, walls + 2)[1:-1]):
        left = k % 2 == 0
        gap_at = rng.uniform(5, 25) if left else rng.uniform(75, 95)
        discs += _wall((-r, y), (gap_at - width / 2, y), r)
        discs += _wall((gap_at + width / 2, y), (100 + r, y), r)
    return field_map(discs, start=(rng.uniform(40, 60), 4), goal=(rng.uniform(40, 60), 96),
                     robot_radius=robot)


def s_corridor(rng: np.random.Generator) -> dict:
    """Two walls with openings at opposite ends: the route runs an S."""
    r, robot = rng.uniform(1.5, 3.0), 0.5
    opening = rng.uniform(8.0, 16.0)
    x1, x2 = rng.uniform(25, 40), rng.uniform(60, 75)
    discs = _wall((x1, -r), (x1, 100 - opening), r) + _wall((x2, opening), (x2, 100 + r), r)
    return field_map(discs, start=(5, rng.uniform(5, 30)), goal=(95, rng.uniform(70, 95)),
                     robot_radius=robot)


def spiral(rng: np.random.Generator) -> dict:
    """A spiral arm of overlapping discs; the goal sits at its centre."""
    turns = rng.uniform(1.5, 2.5)
    pitch = rng.uniform(10.0, 14.0)  # distance between successive arms
    r = rng.uniform(1.2, 2.0)
    phase = rng.uniform(0, 2 * np.pi)
    a0 = pitch * 0.8
    discs: list[Disc] = []
    theta = 0.0
    while theta < 2 * np.pi * turns:
        rho = a0 + pitch * theta / (2 * np.pi)
        discs.append((50 + rho * np.cos(theta + phase), 50 + rho * np.sin(theta + phase), r))
        theta += 1.2 * r / rho
    discs = [d for d in discs if 0 < d[0] < 100 and 0 < d[1] < 100]
    return field_map(discs, start=(rng.uniform(2, 10), rng.uniform(2, 10)), goal=(50, 50),
                     robot_radius=0.5)


def touching(rng: np.random.Generator) -> dict:
    """Start and goal each 1e-3 outside an inflated disc that lies towards the other end."""
    robot = 0.5
    start, goal = np.array([rng.uniform(10, 30), rng.uniform(20, 80)]), \
        np.array([rng.uniform(70, 90), rng.uniform(20, 80)])
    discs: list[Disc] = []
    for p, q in ((start, goal), (goal, start)):
        r = rng.uniform(3, 8)
        u = (q - p) / np.linalg.norm(q - p)
        turn = rng.uniform(-0.6, 0.6)
        u = np.array([np.cos(turn) * u[0] - np.sin(turn) * u[1],
                      np.sin(turn) * u[0] + np.cos(turn) * u[1]])
        centre = p + (r + robot + 1e-3) * u
        discs.append((*centre, r))
    middle = (start + goal) / 2 + rng.normal(0, 5, 2)
    discs += _clear_of([(*middle, rng.uniform(4, 10))], (start, goal), robot)
    return field_map(discs, start=start, goal=goal, robot_radius=robot)


def corners(rng: np.random.Generator) -> dict:
    """Start and goal exactly at opposite corners of the bounds, discs right beside them."""
    robot = 0.5
    start, goal = (0.0, 0.0), (100.0, 100.0)
    if rng.random() < 0.5:
        start, goal = (0.0, 100.0), (100.0, 0.0)
    discs: list[Disc] = []
    for p in (start, goal):
        for wall in rng.permutation(2)[:1]:  # one disc along one wall, close to the corner
            r = rng.uniform(2, 6)
            d = r + robot + rng.uniform(0.01, 3)
            a = rng.uniform(0, 0.3) if wall == 0 else rng.uniform(np.pi / 2 - 0.3, np.pi / 2)
            sx, sy = (1 if p[0] == 0 else -1), (1 if p[1] == 0 else -1)
            discs.append((p[0] + sx * d * np.cos(a), p[1] + sy * d * np.sin(a), r))
    discs += [(*rng.uniform(20, 80, 2), rng.uniform(3, 9)) for _ in range(int(rng.integers(2, 8)))]
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


CASE2 = [(20, 22, 5), (38, 34, 6), (50, 53, 5), (64, 60, 7), (80, 84, 6), (30, 60, 8),
         (70, 30, 9), (88, 70, 5)]


def case2_hug(rng: np.random.Generator) -> dict:
    """The paper's case-2 end points (0,0) -> (100,100) among a jittered copy of our case-2
    discs, one of them moved onto the diagonal near the start so the optimum hugs it."""
    discs = [(x + rng.normal(0, 3), y + rng.normal(0, 3), max(2.0, r + rng.normal(0, 1)))
             for x, y, r in CASE2]
    t, r = rng.uniform(4, 15), rng.uniform(2, 5)
    side = rng.normal(0, 1.5, 2)
    discs[0] = (t + side[0], t + side[1], r)
    return field_map(_clear_of(discs, ((0, 0), (100, 100)), 0.0), start=(0, 0),
                     goal=(100, 100), robot_radius=0.0)


def slalom(rng: np.random.Generator) -> dict:
    """A 12 x 200 strip with discs reaching in from alternate walls."""
    robot = rng.uniform(0.3, 0.8)
    discs: list[Disc] = []
    x = rng.uniform(15, 25)
    k = 0
    while x < 185:
        r = rng.uniform(3, 5)
        reach = rng.uniform(6.5, 8.0)  # how far the disc's rim reaches into the strip
        y = reach - r if k % 2 == 0 else 12 - reach + r
        discs.append((x, y, r))
        x += rng.uniform(18, 30)
        k += 1
    return field_map(discs, start=(2, 6), goal=(198, 6), robot_radius=robot,
                     bounds=(0, 200, 0, 12))


def forest(rng: np.random.Generator) -> dict:
    """200 small discs scattered over the field, robot radius 0.3."""
    robot = 0.3
    centres = rng.uniform(0, 100, (200, 2))
    discs = [(x, y, rng.uniform(0.5, 2.0)) for x, y in centres]
    start, goal = (rng.uniform(0, 10), rng.uniform(0, 100)), (rng.uniform(90, 100),
                                                              rng.uniform(0, 100))
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def wall_gap(rng: np.random.Generator) -> dict:
    """A wall of discs across the field with one gap the robot just fits through."""
    robot = 1.0
    r = rng.uniform(2, 4)
    x_gap = rng.uniform(20, 80)
    y = rng.uniform(40, 60)
    half = robot * (1 + rng.uniform(0.01, 0.1))  # gap between inflated rims: 2 * (half - robot)
    left = _wall((-r, y), (x_gap - half - r - robot, y), r)
    right = _wall((x_gap + half + r + robot, y), (100 + r, y), r)
    return field_map(left + right, start=(rng.uniform(10, 90), rng.uniform(5, 25)),
                     goal=(rng.uniform(10, 90), rng.uniform(75, 95)), robot_radius=robot)


def outside_discs(rng: np.random.Generator) -> dict:
    """Big discs centred outside the bounds reach in and leave one corridor."""
    robot = 0.5
    corridor = rng.uniform(4, 10)
    y = rng.uniform(30, 70)
    r = rng.uniform(40, 70)
    discs = [(rng.uniform(30, 70), y + corridor / 2 + r, r),
             (rng.uniform(30, 70), y - corridor / 2 - r, r)]
    discs += [(-r * 0.8, rng.uniform(0, 100), r * 0.5), (100 + r * 0.8, rng.uniform(0, 100),
                                                         r * 0.5)]
    start, goal = (rng.uniform(1, 10), y), (rng.uniform(90, 99), y + rng.uniform(-1, 1))
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def pocket(rng: np.random.Generator) -> dict:
    """The goal sits in a cup of discs whose opening faces away from the start."""
    robot = 0.5
    centre = np.array([rng.uniform(55, 75), rng.uniform(30, 70)])
    radius = rng.uniform(8, 15)
    start = np.array([rng.uniform(5, 20), rng.uniform(10, 90)])
    away = np.arctan2(*(centre - start)[::-1])
    spread = rng.uniform(0.4, 0.8)  # half-angle of the opening
    angles = np.linspace(away + spread, away + 2 * np.pi - spread, 24)
    r = rng.uniform(1.5, 2.5)
    cup = [(*(centre + radius * np.array([np.cos(a), np.sin(a)])), r) for a in angles]
    return field_map(cup, start=start, goal=centre, robot_radius=robot)


def clutter(rng: np.random.Generator) -> dict:
    """Random clutter of 5 to 200 discs, sized to the count."""
    count = int(rng.integers(5, 201))
    robot = 0.5
    scale = 12.0 / np.sqrt(count)
    discs = [(x, y, rng.uniform(0.5, 2.0) * scale * 3) for x, y in rng.uniform(0, 100, (count, 2))]
    start, goal = tuple(rng.uniform(0, 100, 2)), tuple(rng.uniform(0, 100, 2))
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def rooms(rng: np.random.Generator) -> dict:
    """A 3 x 3 grid of rooms walled by discs, one door in each inner wall piece."""
    robot, r = 0.5, rng.uniform(1.0, 2.0)
    door = rng.uniform(5, 9)
    cuts = [0.0, 100 / 3, 200 / 3, 100.0]
    discs: list[Disc] = []
    for c in cuts[1:-1]:
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            d = rng.uniform(a + door, b - door)
            discs += _wall((c, a), (c, d - door / 2), r) + _wall((c, d + door / 2), (c, b), r)
            d = rng.uniform(a + door, b - door)
            discs += _wall((a, c), (d - door / 2, c), r) + _wall((d + door / 2, c), (b, c), r)
    ends = rng.choice(9, 2, replace=False)
    pts = [((i % 3 + rng.uniform(0.3, 0.7)) * 100 / 3, (i // 3 + rng.uniform(0.3, 0.7)) * 100 / 3)
           for i in ends]
    return field_map(_clear_of(discs, pts, robot), start=pts[0], goal=pts[1], robot_radius=robot)


def mixed_sizes(rng: np.random.Generator) -> dict:
    """A few big discs among many small ones."""
    robot = 0.5
    big = [(*rng.uniform(15, 85, 2), rng.uniform(8, 18)) for _ in range(int(rng.integers(2, 5)))]
    small = [(*rng.uniform(0, 100, 2), rng.uniform(0.3, 2))
             for _ in range(int(rng.integers(10, 60)))]
    start, goal = (rng.uniform(0, 15), rng.uniform(0, 100)), (rng.uniform(85, 100),
                                                              rng.uniform(0, 100))
    return field_map(_clear_of(big + small, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def bent_walls(rng: np.random.Generator) -> dict:
    """Overlapping discs forming bent walls (polylines with 2-3 legs)."""
    robot = 0.5
    discs: list[Disc] = []
    for _ in range(int(rng.integers(2, 5))):
        r = rng.uniform(1.5, 3)
        p = rng.uniform(20, 80, 2)
        for _ in range(int(rng.integers(2, 4))):
            q = np.clip(p + rng.normal(0, 20, 2), 5, 95)
            discs += _wall(tuple(p), tuple(q), r)
            p = q
    start, goal = (rng.uniform(0, 10), rng.uniform(0, 100)), (rng.uniform(90, 100),
                                                              rng.uniform(0, 100))
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def channel(rng: np.random.Generator) -> dict:
    """A curved channel between a big disc and a wall of discs round it, with 2e-4 to 2e-2
    of the map to spare; start and goal lie in the channel, near its two ends."""
    robot = 0.5
    centre = rng.uniform(40, 60, 2)
    big, r = rng.uniform(10, 40), rng.uniform(2, 6)
    gap = 10 ** rng.uniform(np.log10(0.02), np.log10(2.0))  # between inflated rims
    first = rng.uniform(0, 2 * np.pi)
    span = np.deg2rad(rng.uniform(100, 300))
    ring = big + gap + r
    count = int(np.ceil(span * ring / (1.2 * r))) + 1
    discs: list[Disc] = [(*centre, big - robot)]
    discs += [(centre[0] + ring * np.cos(a), centre[1] + ring * np.sin(a), r - robot)
              for a in np.linspace(first, first + span, count)]
    inset = np.deg2rad(rng.uniform(10, 30, 2)) * 20 / big
    mid = big + 0.5 * gap

    def on_channel(a: float) -> tuple[float, float]:
        return centre[0] + mid * np.cos(a), centre[1] + mid * np.sin(a)

    return field_map(discs, start=on_channel(first + inset[0]),
                     goal=on_channel(first + span - inset[1]), robot_radius=robot)


def angled_slit(rng: np.random.Generator) -> dict:
    """Two big discs with a slit 1e-4 to 1e-2 of the map wider than the robot between
    them, turned at random; start and goal on opposite sides, so the route threads the
    slit at an angle (an S round both discs)."""
    robot, big = rng.uniform(0.2, 1.5), rng.uniform(15, 30)
    gap = 10 ** rng.uniform(-2, 0)  # between inflated rims, on a 100 m map
    a = rng.uniform(0, np.pi)
    across, along = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    centre = rng.uniform(47, 53, 2)
    half = big + robot + gap / 2
    off = rng.uniform(0.3, 0.8) * big
    reach = np.sqrt((big + robot + 1) ** 2 - (half - off) ** 2) + rng.uniform(2, 10)
    start = np.clip(centre - reach * along + off * across, 0.5, 99.5)
    goal = np.clip(centre + reach * along - off * across, 0.5, 99.5)
    discs = [(*(centre + half * across), big), (*(centre - half * across), big)]
    return field_map(_clear_of(discs, (start, goal), robot), start=tuple(start),
                     goal=tuple(goal), robot_radius=robot)


def big_robot(rng: np.random.Generator) -> dict:
    """A robot of radius 3-8 among 20-150 small discs: inflated, they merge into blobs
    with thin necks between them."""
    robot = rng.uniform(3, 8)
    discs = [(*rng.uniform(0, 100, 2), rng.uniform(0.05, 1))
             for _ in range(int(rng.integers(20, 151)))]
    start, goal = (rng.uniform(0, 15), rng.uniform(0, 100)), (rng.uniform(85, 100),
                                                              rng.uniform(0, 100))
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def warehouse(rng: np.random.Generator) -> dict:
    """Racks: rows of overlapping discs with 1-3 cross aisles; the robot is sized so that
    an aisle leaves 1e-3 to 0.3 of its width to spare. Start and goal lie in aisles."""
    r, aisle = rng.uniform(1.2, 2.5), rng.uniform(2.0, 5.0)
    robot = 0.5 * aisle * (1 - 10 ** rng.uniform(-3, np.log10(0.3)))
    rows = 10 + np.arange(int(rng.integers(4, 10))) * (2 * r + aisle)
    rows = rows[rows < 92]
    cross = np.sort(rng.uniform(15, 85, int(rng.integers(1, 4))))
    width = 2 * robot + rng.uniform(0.5, 3)
    cuts = [8.0, *np.ravel([(c - width / 2 - r - robot, c + width / 2 + r + robot)
                            for c in cross]), 92.0]
    discs: list[Disc] = []
    for y in rows:
        for x0, x1 in zip(cuts[::2], cuts[1::2], strict=True):
            if x1 - x0 > 2 * r:
                discs += _wall((x0, y), (x1, y), r)
    i, j = rng.choice(len(rows) - 1, 2, replace=len(rows) < 3)
    start = (rng.uniform(10, 90), (rows[i] + rows[i + 1]) / 2)
    goal = (rng.uniform(10, 90), (rows[j] + rows[j + 1]) / 2)
    return field_map(_clear_of(discs, (start, goal), robot), start=start, goal=goal,
                     robot_radius=robot)


def doors(rng: np.random.Generator) -> dict:
    """Rooms in a row: each wall has one door that leaves 3e-4 to 0.1 of the robot's
    diameter to spare, and now and then a pillar splitting it into a door that fits and
    one a little too narrow."""
    robot, r = rng.uniform(0.3, 1.0), rng.uniform(1.0, 2.0)
    walls = np.linspace(0.0, 100.0, int(rng.integers(3, 6)) + 1)[1:-1]
    discs: list[Disc] = []
    for x in walls:
        y = rng.uniform(20, 80)
        fits = 2 * robot * (1 + 10 ** rng.uniform(-3.5, -1))
        if rng.random() < 0.5:
            discs += _wall((x, -r), (x, y - fits / 2 - r), r)
            discs += _wall((x, y + fits / 2 + r), (x, 100 + r), r)
        else:
            pillar = rng.uniform(0.2, 1.5)
            narrow = 2 * robot * (1 - 10 ** rng.uniform(-4, -2))
            discs += _wall((x, -r), (x, y - pillar - fits - r), r) + [(x, y, pillar)]
            discs += _wall((x, y + pillar + narrow + r), (x, 100 + r), r)
    start = (rng.uniform(2, walls[0] - r - robot - 1), rng.uniform(5, 95))
    goal = (rng.uniform(walls[-1] + r + robot + 1, 98), rng.uniform(5, 95))
    return field_map(discs, start=start, goal=goal, robot_radius=robot)


def dead_end(rng: np.random.Generator) -> dict:
    """Racks hanging from the top wall, so every aisle is a dead end open at the bottom;
    start and goal deep in two aisles that leave 1e-3 to 0.3 of the robot's width to
    spare: down one, round the racks' ends, up the other (the yardstick needs 200-400
    discs)."""
    r, aisle = rng.uniform(0.8, 1.6), rng.uniform(2.0, 4.0)
    robot = 0.5 * aisle * (1 - 10 ** rng.uniform(-3, np.log10(0.3)))
    racks = 8 + np.arange(int(rng.integers(5, 12))) * (2 * r + aisle)
    racks = racks[racks < 95]
    bottom = rng.uniform(15, 35)
    discs: list[Disc] = []
    for x in racks:
        discs += _wall((x, bottom), (x, 100 + r), r)
    i, j = rng.choice(len(racks) - 1, 2, replace=False)
    middle = (racks[:-1] + racks[1:]) / 2
    return field_map(discs, start=(middle[i], rng.uniform(85, 99)),
                     goal=(middle[j], rng.uniform(85, 99)), robot_radius=robot)


BASES: dict[str, Callable[[np.random.Generator], dict]] = {
    "maze": maze, "s-corridor": s_corridor, "spiral": spiral, "touching": touching,
    "corners": corners, "case2-hug": case2_hug, "slalom": slalom, "forest": forest,
    "wall-gap": wall_gap, "outside-discs": outside_discs, "pocket": pocket,
    "clutter": clutter, "rooms": rooms, "mixed-sizes": mixed_sizes, "bent-walls": bent_walls,
}


def transformed(m: dict, scale: float, offset: np.ndarray, quarter_turns: int) -> dict:
    """``m`` turned by quarter turns about the origin, scaled, then moved by ``offset``."""
    c, s = np.round(np.cos(quarter_turns * np.pi / 2)), np.round(np.sin(quarter_turns * np.pi / 2))

    def move(p) -> np.ndarray:
        p = np.asarray(p, float)
        return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]]) * scale + offset

    b = m["bounds"]
    corners_ = np.array([move((b["x_min"], b["y_min"])), move((b["x_max"], b["y_max"]))])
    lo, hi = corners_.min(axis=0), corners_.max(axis=0)
    discs = [(*move((o["x"], o["y"])), o["r"] * scale) for o in m["obstacles"]]
    return field_map(discs, start=move(m["start"]), goal=move(m["goal"]),
                     robot_radius=m["robot_radius"] * scale, bounds=(lo[0], hi[0], lo[1], hi[1]))


def far_copy(rng: np.random.Generator) -> dict:
    """A map of another class, turned, scaled by 1e-3 or 1e5 and moved far off the origin."""
    names = sorted(BASES)
    base = BASES[names[int(rng.integers(len(names)))]](rng)
    scale = 1e-3 if rng.random() < 0.5 else 1e5
    offset = rng.uniform(-1e3, 1e3, 2) * 100 * scale
    return transformed(base, scale, offset, int(rng.integers(4)))


# Not among BASES: far_copy draws from BASES alone, so its maps stay fixed whatever classes
# are added here.
CLASSES: dict[str, Callable[[np.random.Generator], dict]] = {
    **BASES, "channel": channel, "angled-slit": angled_slit, "big-robot": big_robot,
    "warehouse": warehouse, "doors": doors, "dead-end": dead_end, "far-copy": far_copy}


# The disc classes and tests/generated_shapes.py's polygon and grid classes, kept apart so
# that the disc classes' tests and benchmarks draw the same maps whatever shapes are added.
ALL_CLASSES: dict[str, Callable[[np.random.Generator], dict]] = {**CLASSES, **SHAPES}


def generate(name: str, index: int) -> dict:
    """Map ``index`` of class ``name``, from a seed fixed by both."""
    seed = zlib.crc32(f"{name}/{index}".encode())
    return ALL_CLASSES[name](np.random.default_rng(seed))
