"""Seeded polygon and grid map classes, drawn like tests/generated_maps.py's.

Each class is a function ``make(rng) -> map dict`` in the contract's shape (polygons,
occupancy grids, discs, combined); tests/generated_maps.py's ``generate(name, index)``
draws them from the same kind of seed. Start and goal keep at least 1e-3 of the robot's
radius clear of every inflated obstacle; some maps have no path at all (a door too narrow,
an unknown region taken as occupied) and tests/shape_yardstick.py says so.
"""

from __future__ import annotations

import base64
from collections.abc import Callable

import numpy as np

from tests.shape_yardstick import clearance, scene

Point = tuple[float, float]


def polygon(points) -> dict:
    return {"type": "polygon", "points": [[float(x), float(y)] for x, y in points]}


def rect(x0: float, y0: float, x1: float, y1: float) -> dict:
    return polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])


def grid(cells: np.ndarray, resolution: float, origin: Point, *, as_list: bool = False,
         unknown: str | None = None) -> dict:
    """An occupancy grid from an (H, W) array of -1..100, row 0 the bottom row."""
    cells = np.asarray(cells, dtype=np.int8)
    data = (cells.ravel().tolist() if as_list
            else base64.b64encode(cells.tobytes()).decode("ascii"))
    g = {"resolution": float(resolution), "origin": [float(origin[0]), float(origin[1])],
         "width": int(cells.shape[1]), "height": int(cells.shape[0]), "data": data}
    if unknown is not None:
        g["unknown"] = unknown
    return g


def shape_map(obstacles=(), *, robot: float, bounds=(0.0, 100.0, 0.0, 100.0), grid_=None,
              start: Point | None = None, goal: Point | None = None) -> dict:
    x0, x1, y0, y1 = bounds
    m = {"bounds": {"x_min": x0, "x_max": x1, "y_min": y0, "y_max": y1},
         "start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": list(obstacles)}
    if grid_ is not None:
        m["grid"] = grid_
    if start is not None:
        m["start"] = [float(v) for v in start]
    if goal is not None:
        m["goal"] = [float(v) for v in goal]
    return m


def _clear(m: dict, p) -> bool:
    s = scene(m)
    return clearance(s, np.asarray(p, float) - s.offset) >= 1e-3 * m["robot_radius"]


def place(m: dict, rng: np.random.Generator, which: str, box, wanted=None) -> dict:
    """Set ``m[which]`` to ``wanted`` if it is clear, else to a clear point drawn in box
    (x0, x1, y0, y1)."""
    for _ in range(2000):
        p = wanted if wanted is not None else (rng.uniform(box[0], box[1]),
                                               rng.uniform(box[2], box[3]))
        wanted = None
        if _clear(m, p):
            m[which] = [float(p[0]), float(p[1])]
            return m
    raise RuntimeError(f"no clear {which} in {box}")


def _spare(rng: np.random.Generator, lo: float = -3, hi: float = -0.5) -> float:
    """A relative spare width, log-uniform in 10^lo .. 10^hi."""
    return 10 ** rng.uniform(lo, hi)


def racks(rng: np.random.Generator) -> dict:
    """Rectangular racks in rows, 1-3 cross aisles; some aisles leave only 1e-3 to 0.3 of
    the robot's diameter to spare. Start and goal lie in two aisles."""
    robot = rng.uniform(0.3, 0.8)
    depth = rng.uniform(1.5, 3.0)
    y, aisles, obstacles = 5.0, [], []
    cross = np.sort(rng.uniform(15, 85, int(rng.integers(1, 4))))
    width = 2 * robot + rng.uniform(0.5, 3)
    cuts = [8.0, *np.ravel([(c - width / 2, c + width / 2) for c in cross]), 92.0]
    while y + depth < 95:
        for x0, x1 in zip(cuts[::2], cuts[1::2], strict=True):
            if x1 - x0 > 1:
                obstacles.append(rect(x0, y, x1, y + depth))
        y += depth
        aisle = (2 * robot * (1 + _spare(rng)) if rng.random() < 0.5
                 else rng.uniform(2.5, 6) * robot)
        aisles.append(y + aisle / 2)
        y += aisle
    aisles = aisles[:-1] if aisles[-1] + depth > 95 else aisles
    m = shape_map(obstacles, robot=robot)
    i, j = rng.choice(len(aisles), 2, replace=len(aisles) < 2)
    for which, k in (("start", i), ("goal", j)):
        place(m, rng, which, (0, 100, 0, 100), (rng.uniform(10, 90), aisles[k]))
    return m


def _jamb(x: float, t: float, c: float, lo: float, hi: float, tip_lo: bool,
          tip_hi: bool) -> dict:
    """A wall piece x +- t over [lo, hi], pointed (tip length c) at the ends beside doors."""
    pts = [(x, lo), (x + t, lo + c)] if tip_lo else [(x - t, lo), (x + t, lo)]
    pts += [(x + t, hi - c), (x, hi), (x - t, hi - c)] if tip_hi else [(x + t, hi), (x - t, hi)]
    if tip_lo:
        pts.append((x - t, lo + c))
    return polygon(pts)


def door_walls(rng: np.random.Generator) -> dict:
    """Polygon walls across the field with pointed jambs: each wall's door leaves 1e-3 to
    0.1 of the robot's diameter between the jambs' rounded tips; now and then a wall has a
    second door a little too narrow, and now and then the last wall only that (no path)."""
    robot = rng.uniform(0.3, 1.0)
    xs = np.linspace(0, 100, int(rng.integers(3, 6)) + 1)[1:-1]
    sealed = rng.random() < 0.15
    obstacles = []
    for x in xs:
        t, c = rng.uniform(0.3, 1.5), rng.uniform(0.2, 1.0)  # half thickness, tip length
        fits = 2 * robot * (1 + _spare(rng, -3, -1))
        narrow = 2 * robot * (1 - _spare(rng, -3, -1))
        doors = [(rng.uniform(15, 40), narrow if sealed and x == xs[-1] else fits)]
        if rng.random() < 0.4:
            doors.append((rng.uniform(60, 85), narrow))
        y, pointed = -1.0, False
        for centre, gap in doors:
            obstacles.append(_jamb(x, t, c, y, centre - gap / 2, pointed, True))
            y, pointed = centre + gap / 2, True
        obstacles.append(_jamb(x, t, c, y, 101.0, True, False))
    m = shape_map(obstacles, robot=robot)
    place(m, rng, "start", (2, xs[0] - 3, 5, 95))
    return place(m, rng, "goal", (xs[-1] + 3, 98, 5, 95))


def _turned(points, angle: float, at) -> list[Point]:
    c, s = np.cos(angle), np.sin(angle)
    p = np.asarray(points, float)
    return [(at[0] + c * x - s * y, at[1] + s * x + c * y) for x, y in p]


def u_shape(w: float, h: float, t: float) -> list[Point]:
    """A U opening towards +x: outer w x h, walls t thick, centred on the origin."""
    return [(w / 2, h / 2), (-w / 2, h / 2), (-w / 2, -h / 2), (w / 2, -h / 2),
            (w / 2, -h / 2 + t), (-w / 2 + t, -h / 2 + t), (-w / 2 + t, h / 2 - t),
            (w / 2, h / 2 - t)]


def l_shape(w: float, h: float, t: float) -> list[Point]:
    return [(0, 0), (w, 0), (w, t), (t, t), (t, h), (0, h)]


def traps(rng: np.random.Generator) -> dict:
    """The start inside a U (sometimes an L) whose opening faces away from the goal, and
    a few more Ls and Us about the field."""
    robot = rng.uniform(0.3, 0.8)
    start = np.array([rng.uniform(20, 40), rng.uniform(20, 80)])
    goal = np.array([rng.uniform(70, 90), rng.uniform(20, 80)])
    away = np.arctan2(*(start - goal)[::-1])
    w, h, t = rng.uniform(10, 20), rng.uniform(10, 25), rng.uniform(1, 3)
    obstacles = []
    if rng.random() < 0.7:  # the U's closed end between start and goal
        obstacles.append(polygon(_turned(u_shape(w, h, t), away, start)))
    else:  # an L whose corner points at the goal
        obstacles.append(polygon(_turned(l_shape(w, h, t), away - np.pi / 4,
                                         start - 0.4 * w * np.array([np.cos(away - np.pi / 4),
                                                                      np.sin(away - np.pi / 4)]))))
    for _ in range(int(rng.integers(1, 5))):
        shape = u_shape if rng.random() < 0.5 else l_shape
        at = rng.uniform(45, 65, 2) + rng.normal(0, 10, 2)
        pts = shape(rng.uniform(5, 15), rng.uniform(5, 15), rng.uniform(0.5, 2))
        obstacles.append(polygon(_turned(pts, rng.uniform(0, 2 * np.pi), at)))
    m = shape_map(obstacles, robot=robot)
    place(m, rng, "start", (0, 100, 0, 100), start)
    return place(m, rng, "goal", (60, 100, 0, 100), goal)


def star(at, spikes: int, outer: float, inner: float, phase: float) -> list[Point]:
    a = phase + np.arange(2 * spikes) * np.pi / spikes
    r = np.where(np.arange(2 * spikes) % 2 == 0, outer, inner)
    return list(zip(at[0] + r * np.cos(a), at[1] + r * np.sin(a), strict=True))


def comb(teeth: int, length: float, tooth: float, gap: float, back: float) -> list[Point]:
    """A comb along +x with its teeth pointing +y, lower-left corner at the origin."""
    pts = [(0.0, 0.0), (teeth * (tooth + gap) - gap, 0.0)]
    for k in reversed(range(teeth)):
        x1 = k * (tooth + gap) + tooth
        pts += [(x1, back + length), (x1 - tooth, back + length)]
        if k:
            pts += [(x1 - tooth, back), (x1 - tooth - gap, back)]
    return pts[:2] + pts[2:]


def concave(rng: np.random.Generator) -> dict:
    """Stars and combs (concave polygons) between start and goal."""
    robot = rng.uniform(0.2, 0.8)
    obstacles = []
    for _ in range(int(rng.integers(3, 9))):
        at = rng.uniform(15, 85, 2)
        if rng.random() < 0.5:
            outer = rng.uniform(4, 12)
            obstacles.append(polygon(star(at, int(rng.integers(4, 10)), outer,
                                          outer * rng.uniform(0.2, 0.6), rng.uniform(0, 7))))
        else:
            pts = comb(int(rng.integers(3, 8)), rng.uniform(3, 10), rng.uniform(0.5, 2),
                       rng.uniform(1, 3) * robot, rng.uniform(1, 3))
            obstacles.append(polygon(_turned(pts, rng.uniform(0, 2 * np.pi), at)))
    m = shape_map(obstacles, robot=robot)
    place(m, rng, "start", (0, 12, 0, 100))
    return place(m, rng, "goal", (88, 100, 0, 100))


def blob(rng: np.random.Generator, at, size: float) -> list[Point]:
    """A random star-shaped polygon (concave), or the hull of random points (convex)."""
    n = int(rng.integers(3, 10))
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    a = a if np.diff(np.r_[a, a[0] + 2 * np.pi]).max() < np.pi else np.linspace(0, 2 * np.pi,
                                                                               n, False)
    r = size * (rng.uniform(0.3, 1.0, n) if rng.random() < 0.5 else np.ones(n))
    return list(zip(at[0] + r * np.cos(a), at[1] + r * np.sin(a), strict=True))


def yard(rng: np.random.Generator) -> dict:
    """30-120 small convex and concave polygons scattered over the field."""
    robot = rng.uniform(0.1, 0.5)
    count = int(rng.integers(30, 121))
    size = 20 / np.sqrt(count)
    obstacles = [polygon(blob(rng, rng.uniform(0, 100, 2), size * rng.uniform(0.4, 1)))
                 for _ in range(count)]
    m = shape_map(obstacles, robot=robot)
    place(m, rng, "start", (0, 100, 0, 100))
    return place(m, rng, "goal", (0, 100, 0, 100))


def _rooms(rng: np.random.Generator, cells: np.ndarray, x0: int, x1: int, y0: int, y1: int,
           wall: int, door: int, depth: int) -> None:
    """Split the free rectangle [x0, x1) x [y0, y1) of ``cells`` by walls with one door each;
    a new wall never ends in a door of the walls round it (that would narrow or shut it)."""
    w, h = x1 - x0, y1 - y0
    if depth == 0 or max(w, h) < 4 * door:
        return
    across = w >= h
    grid_ = cells if across else cells.T  # split along x; the transpose splits along y
    a0, a1, b0, b1 = (x0, x1, y0, y1) if across else (y0, y1, x0, x1)
    for _ in range(20):
        x = int(rng.integers(a0 + door, a1 - door - wall))
        if grid_[b0 - 1, x:x + wall].all() and grid_[b1, x:x + wall].all():
            break
    else:
        return
    grid_[b0:b1, x:x + wall] = 100
    d = int(rng.integers(b0, b1 - door + 1))
    grid_[d:d + door, x:x + wall] = 0
    first, second = ((x0, x, y0, y1), (x + wall, x1, y0, y1)) if across else \
        ((x0, x1, y0, x), (x0, x1, x + wall, y1))
    _rooms(rng, cells, *first, wall, door, depth - 1)
    _rooms(rng, cells, *second, wall, door, depth - 1)


def floor_plan(rng: np.random.Generator, width: int, height: int, wall: int, door: int,
               depth: int) -> np.ndarray:
    """Outer walls, then rooms split recursively ``depth`` deep."""
    cells = np.zeros((height, width), np.int8)
    cells[:wall], cells[-wall:], cells[:, :wall], cells[:, -wall:] = 100, 100, 100, 100
    _rooms(rng, cells, wall, width - wall, wall, height - wall, wall, door, depth)
    return cells


def office(rng: np.random.Generator) -> dict:
    """An office floor as an occupancy grid: rooms split by walls 1-3 cells thick, one
    door per wall; free cells carry values below the threshold, some maps as a list."""
    res = rng.uniform(0.05, 0.2)
    width, height = int(rng.integers(120, 260)), int(rng.integers(100, 200))
    robot = res * rng.uniform(1.5, 4)
    door = int(np.ceil(2 * robot / res * (1 + rng.uniform(0.05, 0.5)))) + 1
    cells = floor_plan(rng, width, height, int(rng.integers(1, 4)), door,
                       int(rng.integers(3, 6)))
    free = cells == 0
    cells[free] = rng.integers(0, 50, int(free.sum()))
    origin = tuple(rng.uniform(-50, 50, 2))
    g = grid(cells, res, origin, as_list=rng.random() < 0.3)
    m = {"start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": [], "grid": g}
    box = (origin[0], origin[0] + width * res, origin[1], origin[1] + height * res)
    place(m, rng, "start", box)
    return place(m, rng, "goal", box)


def maze_cells(rng: np.random.Generator, rows: int, cols: int, corridor: int,
               wall: int) -> np.ndarray:
    """A perfect maze (depth-first carving) of rows x cols rooms, corridor cells wide."""
    pitch = corridor + wall
    cells = np.full((rows * pitch + wall, cols * pitch + wall), 100, np.int8)
    seen = np.zeros((rows, cols), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        r, c = stack[-1]
        cells[wall + r * pitch: wall + r * pitch + corridor,
              wall + c * pitch: wall + c * pitch + corridor] = 0
        nxt = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
               if 0 <= r + dr < rows and 0 <= c + dc < cols and not seen[r + dr, c + dc]]
        if not nxt:
            stack.pop()
            continue
        r2, c2 = nxt[int(rng.integers(len(nxt)))]
        seen[r2, c2] = True
        lo_r, lo_c = wall + min(r, r2) * pitch, wall + min(c, c2) * pitch
        hi_r = wall + max(r, r2) * pitch + corridor
        hi_c = wall + max(c, c2) * pitch + corridor
        cells[lo_r:hi_r, lo_c:hi_c] = 0
        stack.append((r2, c2))
    return cells


def grid_maze(rng: np.random.Generator) -> dict:
    """A grid maze, corridors 2-4 cells wide, walls 1-2; start and goal in opposite corners."""
    rows, cols = int(rng.integers(5, 12)), int(rng.integers(5, 12))
    corridor, wall = int(rng.integers(2, 5)), int(rng.integers(1, 3))
    res = rng.uniform(0.2, 1.0)
    robot = 0.5 * corridor * res * (1 - _spare(rng, -1.5, -0.3))
    cells = maze_cells(rng, rows, cols, corridor, wall)
    m = {"start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": [], "grid": grid(cells, res, (0.0, 0.0))}
    centre = (wall + corridor / 2) * res
    m["start"] = [centre, centre]
    far = ((cols - 1) * (corridor + wall) + wall + corridor / 2) * res, \
        ((rows - 1) * (corridor + wall) + wall + corridor / 2) * res
    m["goal"] = [float(far[0]), float(far[1])]
    assert _clear(m, m["start"]) and _clear(m, m["goal"])
    return m


def noisy(rng: np.random.Generator) -> dict:
    """A grid of isolated occupied cells (sensor noise, 0.2-1.5 %) and a few blobs."""
    size = int(rng.integers(50, 90))
    res = rng.uniform(0.5, 1.5)
    cells = np.zeros((size, size), np.int8)
    noise = rng.random((size, size)) < rng.uniform(0.002, 0.015)
    cells[noise] = rng.integers(65, 101, int(noise.sum()))
    for _ in range(int(rng.integers(1, 5))):
        r0, c0 = rng.integers(0, size - 8, 2)
        h, w = rng.integers(2, 8, 2)
        cells[r0:r0 + h, c0:c0 + w] = 100
    robot = res * rng.uniform(0.2, 1.0)
    m = {"start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": [], "grid": grid(cells, res, (0.0, 0.0))}
    extent = size * res
    place(m, rng, "start", (0, 0.15 * extent, 0, extent))
    return place(m, rng, "goal", (0.85 * extent, extent, 0, extent))


def unknown(rng: np.random.Generator) -> dict:
    """A wall across the grid whose short way through is unknown (-1) cells and whose long
    way round is a door far off (sometimes none); "unknown": "occupied" closes the short way,
    "free" opens it."""
    width, height = int(rng.integers(80, 160)), int(rng.integers(60, 120))
    res = rng.uniform(0.1, 0.5)
    cells = np.zeros((height, width), np.int8)
    wall, x = int(rng.integers(2, 5)), int(rng.integers(width // 3, 2 * width // 3))
    cells[:, x:x + wall] = 100
    robot = res * rng.uniform(1, 3)
    gap = int(np.ceil(2 * robot / res * (1 + rng.uniform(0.1, 1)))) + 1
    y = int(rng.integers(height // 3, 2 * height // 3))
    cells[y:y + gap, x:x + wall] = -1
    cells[y - 3:y + gap + 3, x - 3:x] = np.where(rng.random((gap + 6, 3)) < 0.3, -1, 0)
    if rng.random() < 0.8:  # the long way: a door near the top or the bottom
        d = int(rng.integers(1, 4)) if rng.random() < 0.5 else height - gap - int(
            rng.integers(1, 4))
        cells[d:d + gap, x:x + wall] = 0
    for _ in range(int(rng.integers(1, 4))):  # unknown patches elsewhere
        r0, c0 = rng.integers(0, height - 10), rng.integers(0, width - 10)
        cells[r0:r0 + 6, c0:c0 + 6] = np.where(cells[r0:r0 + 6, c0:c0 + 6] == 0, -1,
                                               cells[r0:r0 + 6, c0:c0 + 6])
    m = {"start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": [], "grid": grid(cells, res, (0.0, 0.0),
                                       unknown="occupied" if rng.random() < 0.5 else "free")}
    mid = (y + gap / 2) * res
    place(m, rng, "start", (0, (x - 4) * res, 0, height * res), ((x - 10) * res, mid))
    return place(m, rng, "goal", ((x + wall + 4) * res, width * res, 0, height * res),
                 ((x + wall + 10) * res, mid))


def large_grid(rng: np.random.Generator) -> dict:
    """A 1000 x 1000 cell floor plan at 5 cm (now and then 600-999 cells square): rooms split
    3-4 deep by walls 4-10 cells thick with doors, and furniture; in base64."""
    size = 1000 if rng.random() < 0.6 else int(rng.integers(600, 1000))
    res = 0.05
    wall = int(rng.integers(4, 11))
    robot = rng.uniform(0.15, 0.4)
    door = int(np.ceil(2 * robot / res * (1 + rng.uniform(0.1, 0.5)))) + 1
    cells = floor_plan(rng, size, size, wall, door, int(rng.integers(3, 5)))
    for _ in range(int(rng.integers(5, 20))):  # furniture, a door's width clear all round
        r0, c0 = rng.integers(wall + door, size - 60, 2)
        h, w = rng.integers(10, 50, 2)
        if not cells[r0 - door:r0 + h + door, c0 - door:c0 + w + door].any():
            cells[r0:r0 + h, c0:c0 + w] = 100
    m = {"start": [0.0, 0.0], "goal": [0.0, 0.0], "robot_radius": float(robot),
         "obstacles": [], "grid": grid(cells, res, (0.0, 0.0))}
    extent = size * res
    place(m, rng, "start", (0, 0.3 * extent, 0, extent))
    return place(m, rng, "goal", (0.7 * extent, extent, 0, extent))


def moved(m: dict, offset) -> dict:
    """``m`` moved by ``offset``: bounds, end points, polygons, discs and the grid's origin."""
    dx, dy = float(offset[0]), float(offset[1])
    out = {**m, "start": [m["start"][0] + dx, m["start"][1] + dy],
           "goal": [m["goal"][0] + dx, m["goal"][1] + dy], "obstacles": []}
    if "bounds" in m:
        b = m["bounds"]
        out["bounds"] = {"x_min": b["x_min"] + dx, "x_max": b["x_max"] + dx,
                         "y_min": b["y_min"] + dy, "y_max": b["y_max"] + dy}
    for o in m["obstacles"]:
        if o.get("type") == "polygon":
            out["obstacles"].append(polygon([(x + dx, y + dy) for x, y in o["points"]]))
        else:
            out["obstacles"].append({**o, "x": o["x"] + dx, "y": o["y"] + dy})
    if "grid" in m:
        g = m["grid"]
        out["grid"] = {**g, "origin": [g["origin"][0] + dx, g["origin"][1] + dy]}
    return out


def far_offset(rng: np.random.Generator) -> dict:
    """A racks, concave, office or mixed map moved about 1e6 off the origin."""
    base = [racks, concave, office, mixed][int(rng.integers(4))](rng)
    return moved(base, rng.uniform(0.5e6, 2e6, 2) * rng.choice([-1, 1], 2))


def mixed(rng: np.random.Generator) -> dict:
    """Discs, polygons and a grid in one field: a floor-plan grid over part of it, polygons
    and discs about the rest."""
    robot = rng.uniform(0.2, 0.6)
    res = rng.uniform(0.2, 0.5)
    door = int(np.ceil(2 * robot / res * (1 + rng.uniform(0.1, 0.5)))) + 1
    width, height = int(rng.integers(80, 160)), int(rng.integers(60, 140))
    cells = floor_plan(rng, width, height, 2, door, 3)
    # Doors in the outer wall, so the rooms reach the rest of the field.
    for side in range(2):
        d = int(rng.integers(2, height - door - 2))
        cells[d:d + door, -2 if side else 0:None if side else 2] = 0
    origin = (rng.uniform(30, 100 - width * res), rng.uniform(0, 100 - height * res)) \
        if width * res < 70 else (30.0, rng.uniform(0, max(1e-9, 100 - height * res)))
    obstacles = [{"x": float(x), "y": float(y), "r": float(rng.uniform(1, 4))}
                 for x, y in rng.uniform([0, 0], [30, 100], (int(rng.integers(2, 8)), 2))]
    obstacles += [polygon(blob(rng, rng.uniform([0, 0], [30, 100]), rng.uniform(2, 6)))
                  for _ in range(int(rng.integers(2, 8)))]
    m = shape_map(obstacles, robot=robot, grid_=grid(cells, res, origin))
    place(m, rng, "start", (0, 25, 0, 100))
    return place(m, rng, "goal", (origin[0], origin[0] + width * res, origin[1],
                                  origin[1] + height * res))


SHAPES: dict[str, Callable[[np.random.Generator], dict]] = {
    "racks": racks, "door-walls": door_walls, "traps": traps, "concave": concave,
    "yard": yard, "office": office, "grid-maze": grid_maze, "noisy-grid": noisy,
    "unknown": unknown, "large-grid": large_grid, "far-offset": far_offset, "mixed": mixed,
}
