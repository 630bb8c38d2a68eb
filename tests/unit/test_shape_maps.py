"""Polygon and grid maps planned end to end: exact yardstick, exact verdict, clear errors."""

import base64

import numpy as np
import pytest

from planner import MapError, plan
from planner.maps import Map
from planner.objectives import path_metrics
from planner.scene import build_scene

FIELD = {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100}
SQUARE = {"type": "polygon", "points": [[40, 40], [60, 40], [60, 60], [40, 60]]}
U_TRAP = {"type": "polygon", "points": [[30, 30], [70, 30], [70, 70], [30, 70], [30, 65],
                                        [65, 65], [65, 35], [30, 35]]}


def square_detour(r0: float) -> float:
    """Start (20, 50) to goal (80, 50) round the square [40, 60]^2 inflated by r0: two
    tangents to the corner circles, two arcs, the top edge."""
    d = np.hypot(20.0, 10.0)
    turn = np.arctan2(10.0, 20.0) + np.arcsin(r0 / d)
    return 2.0 * (np.sqrt(d * d - r0 * r0) + r0 * turn) + 20.0


def grid_map(occupied: np.ndarray, resolution: float = 1.0, origin=(0.0, 0.0), **extra) -> dict:
    h, w = occupied.shape
    cells = np.where(occupied, 100, 0).astype(np.int8)
    return {"resolution": resolution, "origin": list(origin), "width": w, "height": h,
            "data": base64.b64encode(cells.tobytes()).decode(), **extra}


@pytest.mark.parametrize("r0", [1.0, 0.25, 0.0])
def test_the_yardstick_round_a_square_is_the_hand_computed_length(r0):
    result = plan({"bounds": FIELD, "start": [20, 50], "goal": [80, 50], "robot_radius": r0,
                   "obstacles": [SQUARE]}, {"seed": 1})
    # A point robot keeps 1e-7 of the map (1e-5 here) from polygons.
    want = square_detour(max(r0, 1e-5))
    assert result.optimality.status == "exact"
    assert result.optimality.shortest_length == pytest.approx(want, rel=1e-12)
    assert result.feasible and result.length <= want * 1.01


def test_a_grid_square_and_a_polygon_square_are_the_same_obstacle():
    occupied = np.zeros((100, 100), bool)
    occupied[40:60, 40:60] = True
    result = plan({"start": [20, 50], "goal": [80, 50], "robot_radius": 1.0,
                   "grid": grid_map(occupied)}, {"seed": 1})
    assert result.optimality.shortest_length == pytest.approx(square_detour(1.0),
                                                                    rel=1e-12)
    assert result.scene.grid_cells == 400 and result.scene.edges == 4
    assert result.feasible


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("name", ["u-trap", "office", "mixed", "far"])
def test_polygon_and_grid_maps_are_planned_feasible_and_near_the_shortest(name, seed):
    result = plan(SHAPE_MAPS[name], {"seed": seed})
    assert result.feasible
    assert result.optimality.status == "exact"
    assert result.optimality.length_ratio <= 1.02
    # The verdict, again, from the map's own obstacles: no path reported clear collides.
    m = Map.from_dict(SHAPE_MAPS[name])
    assert path_metrics(np.array(result.path), build_scene(m).capsules, m.bounds)[
        "feasible"]


@pytest.mark.parametrize("search", ["1d", "2d"])
def test_the_paper_searches_run_on_polygons(search):
    result = plan({"bounds": FIELD, "start": [20, 50], "goal": [80, 50], "robot_radius": 1.0,
                   "obstacles": [SQUARE]}, {"seed": 3, "search": search})
    assert result.search == search
    assert result.feasible and result.optimality.length_ratio < 1.05


def test_a_path_through_a_polygon_is_infeasible_and_one_grazing_its_rounded_corner_is_not():
    m = Map.from_dict({"bounds": FIELD, "start": [20, 50], "goal": [80, 50],
                       "robot_radius": 1.0, "obstacles": [SQUARE]})
    capsules = build_scene(m).capsules
    through = np.array([[20.0, 50.0], [80.0, 50.0]])
    assert not path_metrics(through, capsules, m.bounds)["feasible"]
    # Diagonal past the corner (60, 60) at exactly the robot radius.
    u = np.array([1.0, -1.0]) / np.sqrt(2.0)
    touch = np.array([60.0, 60.0]) + np.array([1.0, 1.0]) / np.sqrt(2.0)
    graze = np.array([touch - 30 * u, touch + 30 * u])
    assert path_metrics(graze, capsules, m.bounds)["feasible"]
    assert not path_metrics(graze - 1e-6, capsules, m.bounds)["feasible"]


def test_a_sealed_goal_is_no_path():
    walls = [[[30, 30], [70, 30], [70, 32], [30, 32]], [[30, 68], [70, 68], [70, 70], [30, 70]],
             [[30, 30], [32, 30], [32, 70], [30, 70]], [[68, 30], [70, 30], [70, 70], [68, 70]]]
    result = plan({"bounds": FIELD, "start": [50, 50], "goal": [90, 50], "robot_radius": 1.0,
                   "obstacles": [{"type": "polygon", "points": w} for w in walls]}, {"seed": 1})
    assert result.optimality.status == "no_path"
    assert not result.feasible


@pytest.mark.parametrize("resolution, door, radius, passes", [
    (0.1, 3, 0.15, False), (1.0, 3, 1.5, False), (0.05, 6, 0.15, False), (0.1, 4, 0.15, True)])
def test_a_door_exactly_the_robots_width_is_said_to_be_one(resolution, door, radius, passes):
    """A robot 1.5 cells in radius and a door three cells wide: the door's rims touch, the
    exact route squeezes through where the robot touches both jambs, and the planner,
    which keeps a clearance, cannot follow it. The answer says why instead of leaving an
    exact route beside an infeasible path unexplained."""
    occupied = np.zeros((20, 20), bool)
    occupied[:, 10] = True
    occupied[8:8 + door, 10] = False
    side = 20 * resolution
    m = {"start": [0.25 * side, 0.5 * side], "goal": [0.8 * side, 0.5 * side],
         "robot_radius": radius, "grid": grid_map(occupied, resolution)}
    result = plan(m, {"seed": 1})
    assert result.optimality.status == "exact"
    assert result.feasible == passes, result.violations
    if not passes:
        assert "all but touches both sides" in result.optimality.detail


@pytest.mark.parametrize("obstacle, code, loc", [
    ({"type": "polygon", "points": [[0, 0], [1, 1]]}, "INVALID_OBSTACLE", ("obstacles", 1)),
    ({"type": "polygon", "points": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "INVALID_OBSTACLE",
     ("obstacles", 1)),
    ({"type": "polygon", "points": [[0, 0], [1, 0], [2, 0]]}, "INVALID_OBSTACLE",
     ("obstacles", 1)),
    ({"type": "polygon", "points": [[0, 0], [1, 0], [np.nan, 1]]}, "INVALID_OBSTACLE",
     ("obstacles", 1)),
    ({"type": "hexagon"}, "INVALID_OBSTACLE", ("obstacles", 1)),
    ({"type": "polygon", "points": [[15, 75], [25, 75], [25, 85]]}, "START_OCCUPIED",
     ("start",)),
    ({"type": "polygon", "points": [[81, 10], [90, 10], [90, 19], [81, 19]]}, "GOAL_OCCUPIED",
     ("goal",)),
])
def test_bad_polygons_and_occupied_ends_are_map_errors_naming_where(obstacle, code, loc):
    m = {"bounds": FIELD, "start": [20, 80], "goal": [80, 20], "robot_radius": 1.5,
         "obstacles": [{"x": 5, "y": 5, "r": 1}, obstacle]}
    with pytest.raises(MapError) as err:
        Map.from_dict(m).validate()
    assert err.value.code == code
    assert err.value.location[:len(loc)] == loc
    if code == "START_OCCUPIED":
        assert "obstacle 1" in err.value.message


def test_an_end_in_or_near_an_occupied_cell_names_its_row_and_column():
    occupied = np.zeros((10, 20), bool)
    occupied[3, 7] = True
    for start, words in (([7.5, 3.5], "row 3, column 7"), ([6.8, 3.5], "row 3, column 7")):
        with pytest.raises(MapError) as err:
            Map.from_dict({"start": start, "goal": [19, 9], "robot_radius": 0.3,
                           "grid": grid_map(occupied)}).validate()
        assert err.value.code == "START_OCCUPIED" and words in err.value.message


def _office() -> dict:
    h = w = 200
    occupied = np.zeros((h, w), bool)
    for k in (50, 100, 150):
        occupied[k:k + 2, :] = True
        door = k - 20
        occupied[k:k + 2, door:door + 8] = False
    rng = np.random.default_rng(5)
    occupied |= rng.random((h, w)) < 0.002
    occupied[:6, :6] = occupied[-6:, -6:] = False
    return {"start": [0.5, 0.5], "goal": [19.5, 19.5], "robot_radius": 0.2,
            "grid": grid_map(occupied, resolution=0.1)}


def _far() -> dict:
    occupied = np.zeros((50, 100), bool)
    occupied[:, 48:52] = True
    occupied[:4, 48:52] = False
    return {"start": [1e6 + 10, 1e6 + 25], "goal": [1e6 + 90, 1e6 + 25], "robot_radius": 0.5,
            "grid": grid_map(occupied, origin=(1e6, 1e6))}


SHAPE_MAPS = {
    "u-trap": {"bounds": FIELD, "start": [50, 50], "goal": [90, 50], "robot_radius": 1.0,
               "obstacles": [U_TRAP]},
    "office": _office(),
    "mixed": {"bounds": FIELD, "start": [5, 5], "goal": [95, 90], "robot_radius": 0.5,
              "obstacles": [{"x": 30, "y": 30, "r": 6}, U_TRAP, SQUARE,
                            {"type": "polygon", "points": [[75, 60], [90, 75], [70, 80]]}],
              "grid": grid_map(np.eye(20, dtype=bool)[::-1] | np.eye(20, k=1, dtype=bool)[::-1],
                               resolution=1.0, origin=(70.0, 10.0))},
    "far": _far(),
}


def test_inside_tells_points_in_a_polygon_or_an_occupied_cell():
    """Map.inside: a point in the U-shaped polygon's walls or in an occupied cell is inside;
    one in the U's hollow or its mouth, on a free cell or off the grid is not; discs and
    the robot's radius are not its business."""
    polygon_map = Map.from_dict({"bounds": FIELD, "start": [5, 5], "goal": [95, 95],
                                 "robot_radius": 1.0, "obstacles": [U_TRAP,
                                                                    {"x": 90, "y": 10, "r": 3}]})
    points = [[50, 32], [68, 50], [50, 67], [50, 50], [32, 50], [90, 10]]
    assert polygon_map.inside(np.array(points)).tolist() == [True, True, True, False, False,
                                                             False]
    occupied = np.zeros((10, 20), bool)
    occupied[2:5, 3:8] = True
    grid = Map.from_dict({"grid": grid_map(occupied, resolution=0.5, origin=(1.0, 2.0)),
                          "start": [1.2, 2.2], "goal": [10.5, 6.5], "robot_radius": 0.1,
                          "obstacles": []})
    # Cell (row 3, column 4) is at x 3.0-3.5, y 3.5-4.0; row 2 starts at y 3.0.
    points = [[3.2, 3.7], [3.2, 3.05], [3.2, 2.95], [0.5, 3.7], [12.0, 4.0], [5.1, 3.7]]
    assert grid.inside(np.array(points)).tolist() == [True, True, False, False, False, False]
