"""The viewer's polygon, grid and pose example maps, built in code.

`python -m tests.viewer_maps` writes them to service/static/examples (polygon-warehouse.json,
grid-office.json, pose-warehouse.json); tests/browser/test_static.py checks the shipped files
are what this builds.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "service" / "static" / "examples"


def rect(x0: float, y0: float, x1: float, y1: float) -> dict:
    return {"type": "polygon", "points": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


def rotated_rect(cx: float, cy: float, w: float, h: float, degrees: float) -> dict:
    a = np.radians(degrees)
    u, v = np.array([np.cos(a), np.sin(a)]) * w / 2, np.array([-np.sin(a), np.cos(a)]) * h / 2
    corners = [np.array([cx, cy]) + su * u + sv * v for su, sv in ((-1, -1), (1, -1), (1, 1),
                                                                   (-1, 1))]
    return {"type": "polygon", "points": [[round(float(x), 3), round(float(y), 3)]
                                          for x, y in corners]}


def polygon_warehouse() -> dict:
    """A 60 x 40 m hall in metres: walls with three dock doors, trucks on the apron outside,
    fifteen back-to-back rack pairs in three blocks, pillars, an L-shaped office and stray
    pallets; the robot comes in from the apron and goes to a far aisle."""
    t = 0.4  # wall thickness
    walls = [rect(0, 0, 6, t), rect(10, 0, 14, t), rect(18, 0, 22, t), rect(26, 0, 60, t),
             rect(0, t, t, 40), rect(60 - t, t, 60, 40), rect(t, 40 - t, 60 - t, 40)]
    # Trucks backed up to the second and third doors; the first door is free for the robot.
    dock = [rect(14.6, -8, 17.4, -1.2), rect(22.6, -8, 25.4, -1.2),
            {"type": "polygon", "points": [[44, t], [60 - t, t], [60 - t, 8], [52, 8], [52, 5],
                                           [44, 5]]}]
    racks = [rect(x0, y0, x0 + 14, y0 + 2.4)
             for x0 in (6, 24, 42) for y0 in (10, 15.4, 20.8, 26.2, 31.6)]
    pillars = [rect(x - 0.25, y - 0.25, x + 0.25, y + 0.25)
               for x in (22, 40) for y in (14.1, 24.7, 35.3)]
    strays = [rotated_rect(30, 5, 1.2, 1.0, 25), rotated_rect(36, 6.5, 1.2, 1.0, -40),
              {"type": "polygon", "points": [[3, 33], [5, 33], [3, 36]]}]
    return {
        "map": {
            "bounds": {"x_min": 0, "x_max": 60, "y_min": -8, "y_max": 40},
            "start": [8, -4], "goal": [50, 30.1], "robot_radius": 0.4,
            "obstacles": walls + dock + racks + pillars + strays,
        },
        "settings": {"seed": 7, "iterations": 150},
    }


def office_cells() -> np.ndarray:
    """The office's cells (row 0 at the bottom): unknown outside the building, walls,
    rooms off a corridor with a door each, and desks."""
    height, width = 200, 300
    cells = np.full((height, width), -1, dtype=np.int8)
    cells[8:192, 8:292] = 100  # the outer wall, 3 cells thick, round the inside
    cells[11:189, 11:289] = 0
    # The corridor runs along y in [rows 90, 110); rooms lie below and above it.
    for wall_row in (88, 110):
        cells[wall_row:wall_row + 2, 11:289] = 100
    for column in (80, 150, 220):
        cells[11:88, column:column + 2] = 100
        cells[112:189, column:column + 2] = 100
    # One door of 10 cells (1 m) from each room onto the corridor.
    for left, right in ((11, 80), (82, 150), (152, 220), (222, 289)):
        door = (left + right) // 2 - 5
        cells[88:90, door:door + 10] = 0
        cells[110:112, door:door + 10] = 0
    # Desks in every room, and a cabinet half-seen by the sensor (unknown cells).
    for left in (11, 82, 152, 222):
        for bottom in (25, 140):
            cells[bottom:bottom + 8, left + 15:left + 45] = 100
    cells[150:165, 262:280] = -1
    # Readings below the threshold are free space however dark a sensor thought them.
    cells[95:105, 40:60] = 30
    return cells


def grid_office() -> dict:
    """A 30 x 20 m office as a 300 x 200 occupancy grid of 0.1 m cells, base64, no bounds."""
    cells = office_cells()
    height, width = cells.shape
    return {
        "map": {
            "start": [0.0, 2.5], "goal": [20.5, 14.0], "robot_radius": 0.25,
            "obstacles": [],
            "grid": {"resolution": 0.1, "origin": [-5.0, -2.0], "width": width,
                     "height": height,
                     "data": base64.b64encode(cells.tobytes()).decode("ascii"),
                     "occupied_thresh": 65, "unknown": "occupied"},
        },
        "settings": {"seed": 7, "iterations": 150},
    }


# The pose warehouse's aisles: racks 1.5 m deep with 3 m between them, and cross aisles of
# 6 m at both ends. The turning radius is a third of an aisle's width.
POSE_AISLE = 3.0
POSE_TURNING_RADIUS = POSE_AISLE / 3


def pose_warehouse() -> dict:
    """A 30 x 20 m hall with four rack rows: a tugger that cannot turn tighter than 1 m
    leaves an aisle heading east and must arrive two aisles up heading west, so it drives
    out, round the end of the racks through the cross aisle and back in."""
    depth = 1.5
    rows = [3.0 + k * (depth + POSE_AISLE) for k in range(4)]  # racks' lower edges
    racks = [rect(6, y0, 24, y0 + depth) for y0 in rows]
    # Pallets parked along the far wall of the cross aisles, clear of the turns.
    pallets = [rect(0.3, 9.6, 1.5, 10.6), rect(28.5, 1.0, 29.7, 2.0)]
    aisle = [rows[k] + depth + POSE_AISLE / 2 for k in range(3)]  # aisles' centre lines
    return {
        "map": {
            "bounds": {"x_min": 0, "x_max": 30, "y_min": 0, "y_max": 20},
            "start": [10.0, aisle[0]], "goal": [18.0, aisle[2]], "robot_radius": 0.3,
            "start_heading": 0.0, "goal_heading": math.pi,
            "min_turning_radius": POSE_TURNING_RADIUS,
            "obstacles": racks + pallets,
        },
        "settings": {"seed": 7, "iterations": 150},
    }


VIEWER_MAPS = {"polygon-warehouse": polygon_warehouse, "grid-office": grid_office,
               "pose-warehouse": pose_warehouse}


def main() -> None:
    for name, build in VIEWER_MAPS.items():
        (EXAMPLES / f"{name}.json").write_text(json.dumps(build(), indent=1) + "\n")


if __name__ == "__main__":
    main()
