"""Polygon and grid maps over HTTP: what is accepted, and every 422 with its code and location."""

from __future__ import annotations

import base64
import json

import pytest

from tests.maps import CASE1_OBSTACLES, field_map

pytestmark = pytest.mark.anyio

SMALL = {"population": 30, "iterations": 60, "seed": 5}
SQUARE = {"type": "polygon", "points": [[45, 45], [55, 45], [55, 55], [45, 55]]}


def grid(width: int = 4, height: int = 3, data: list[int] | str | None = None, **extra) -> dict:
    cells = [0] * (width * height) if data is None else data
    return {"resolution": 1.0, "origin": [0.0, 0.0], "width": width, "height": height,
            "data": cells, **extra}


def body(obstacles: list[dict] | None = None, **map_fields) -> dict:
    area = field_map(CASE1_OBSTACLES)
    if obstacles is not None:
        area["obstacles"] = obstacles
    area.update(map_fields)
    return {"map": {k: v for k, v in area.items() if v is not None}, "settings": dict(SMALL)}


def raw(text: str) -> dict:
    return {"content": text, "headers": {"content-type": "application/json"}}


DISC = {"x": 50, "y": 50, "r": 10}
BAD = [
    # Strict numbers: a string is not read as a number anywhere in the map.
    ("string coordinate", body(start=["20", 80]), "INVALID_REQUEST", ["body", "map", "start", 0]),
    ("string radius", body([{"x": 50, "y": 50, "r": "10"}]), "INVALID_REQUEST",
     ["body", "map", "obstacles", 0, "r"]),
    ("string bound", body(bounds={"x_min": 0, "x_max": "100", "y_min": 0, "y_max": 100}),
     "INVALID_REQUEST", ["body", "map", "bounds", "x_max"]),
    ("boolean robot radius", body(robot_radius=True), "INVALID_REQUEST",
     ["body", "map", "robot_radius"]),
    ("no bounds and no grid", body(bounds=None), "INVALID_REQUEST", ["body", "map", "bounds"]),
    ("disc of the wrong type name", body([{**DISC, "type": "circle"}, {**DISC, "type": "disc"}]),
     "INVALID_OBSTACLE", ["body", "map", "obstacles", 1]),
    ("disc with a polygon's field", body([{**DISC, "points": [[0, 0]] * 3}]),
     "INVALID_REQUEST", ["body", "map", "obstacles", 0, "points"]),
    ("polygon of two points", body([DISC, {"type": "polygon", "points": [[0, 0], [1, 1]]}]),
     "INVALID_OBSTACLE", ["body", "map", "obstacles", 1, "points"]),
    ("polygon without points", body([{"type": "polygon"}]), "INVALID_OBSTACLE",
     ["body", "map", "obstacles", 0, "points"]),
    ("polygon point of three numbers",
     body([{"type": "polygon", "points": [[0, 0], [1, 0], [1, 1, 1]]}]), "INVALID_OBSTACLE",
     ["body", "map", "obstacles", 0, "points", 2]),
    ("polygon point as a string",
     body([{"type": "polygon", "points": [[0, 0], [1, "0"], [1, 1]]}]), "INVALID_OBSTACLE",
     ["body", "map", "obstacles", 0, "points", 1, 1]),
    ("polygon with a radius", body([{**SQUARE, "r": 1}]), "INVALID_OBSTACLE",
     ["body", "map", "obstacles", 0, "r"]),
    ("grid resolution zero", body(grid=grid(resolution=0)), "INVALID_GRID",
     ["body", "map", "grid", "resolution"]),
    ("grid width zero", body(grid=grid(width=0, data=[])), "INVALID_GRID",
     ["body", "map", "grid", "width"]),
    ("grid height as a string", body(grid={**grid(), "height": "3"}), "INVALID_GRID",
     ["body", "map", "grid", "height"]),
    ("grid data too short", body(grid=grid(data=[0] * 11)), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid data too long as base64", body(grid=grid(data=base64.b64encode(bytes(13)).decode())),
     "INVALID_GRID", ["body", "map", "grid", "data"]),
    ("grid value 101", body(grid=grid(data=[0] * 11 + [101])), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid value -2 in base64", body(grid=grid(data=base64.b64encode(bytes([0] * 11 + [254]))
                                               .decode())), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid value as a string", body(grid=grid(data=[0] * 11 + ["1"])), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid value as a float", body(grid=grid(data=[0] * 11 + [1.0])), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid value as a boolean", body(grid=grid(data=[0] * 11 + [True])), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid value past int64", body(grid=grid(data=[0] * 11 + [2**70])), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid data not base64", body(grid=grid(data="not base64!")), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid data an object", body(grid=grid(data={"0": 1})), "INVALID_GRID",
     ["body", "map", "grid", "data"]),
    ("grid threshold 101", body(grid=grid(occupied_thresh=101)), "INVALID_GRID",
     ["body", "map", "grid", "occupied_thresh"]),
    ("grid unknown maybe", body(grid=grid(unknown="maybe")), "INVALID_GRID",
     ["body", "map", "grid", "unknown"]),
    ("grid without data", body(grid={k: v for k, v in grid().items() if k != "data"}),
     "INVALID_GRID", ["body", "map", "grid", "data"]),
    ("grid with an extra field", body(grid=grid(frame="map")), "INVALID_GRID",
     ["body", "map", "grid", "frame"]),
    ("grid not an object", body(grid=[0, 1]), "INVALID_GRID", ["body", "map", "grid"]),
]


def _infinite_origin() -> dict:
    text = json.dumps(body(grid=grid())).replace('"origin": [0.0, 0.0]', '"origin": [Infinity, 0]')
    return raw(text)


@pytest.mark.parametrize(("case", "request_body", "code", "loc"), BAD, ids=[b[0] for b in BAD])
async def test_a_bad_map_gets_its_code_and_location(client, case, request_body, code, loc):
    r = await client.post("/v1/plan", json=request_body)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert problem["code"] == code, problem
    assert loc in [e["loc"] for e in problem["errors"]], problem["errors"]


@pytest.mark.parametrize(("settings", "top", "loc"), [
    ({"seed": "7"}, {}, ["body", "settings", "seed"]),
    ({"population": 80.0}, {}, ["body", "settings", "population"]),
    ({"penalty_weight": "100"}, {}, ["body", "settings", "penalty_weight"]),
    ({}, {"progress_path": "yes"}, ["body", "progress_path"]),
    ({}, {"progress_path": 1}, ["body", "progress_path"]),
])
async def test_settings_are_not_coerced_either(client, settings, top, loc):
    """As in the map, a number is a JSON number and a flag a JSON boolean."""
    request_body = body()
    request_body["settings"].update(settings)
    r = await client.post("/v1/plan", json={**request_body, **top})
    assert r.status_code == 422 and r.json()["code"] == "INVALID_REQUEST", r.text
    assert loc in [e["loc"][:len(loc)] for e in r.json()["errors"]], r.json()["errors"]


async def test_an_infinite_grid_origin_is_invalid_grid(client):
    r = await client.post("/v1/plan", **_infinite_origin())
    assert r.status_code == 422 and r.json()["code"] == "INVALID_GRID"
    assert ["body", "map", "grid", "origin", 0] in [e["loc"] for e in r.json()["errors"]]


async def test_a_grid_error_names_the_bad_cell(client):
    r = await client.post("/v1/plan", json=body(grid=grid(data=[0] * 7 + [-5] + [0] * 4)))
    (error,) = r.json()["errors"]
    assert "data[7] = -5" in error["msg"] and error["type"] == "invalid_grid"
    r = await client.post("/v1/plan", json=body(grid=grid(data=[0] * 5)))
    assert "5 cells" in r.json()["detail"] and "12" in r.json()["detail"]


async def test_the_union_tag_stays_out_of_every_location(client):
    bad = [{"x": "1", "y": 2, "r": -1}, {"type": "polygon", "points": [[0, 0], ["a", 0]]}]
    locs = [e["loc"] for e in (await client.post("/v1/plan", json=body(bad))).json()["errors"]]
    assert ["body", "map", "obstacles", 0, "x"] in locs
    assert ["body", "map", "obstacles", 0, "r"] in locs
    assert ["body", "map", "obstacles", 1, "points", 1, 0] in locs
    assert not any(tag in loc for loc in locs for tag in ("circle", "polygon"))


# --- through the planner's map checks (Map.validate) ---

def occupied_block(width: int, height: int, rows: range, cols: range) -> list[int]:
    return [100 if i in rows and j in cols else 0 for i in range(height) for j in range(width)]


PLANNER_BAD = [
    ("self-intersecting polygon",
     body([DISC, {"type": "polygon", "points": [[30, 30], [40, 40], [40, 30], [30, 40]]}]),
     "INVALID_OBSTACLE", ["body", "map", "obstacles", 1]),
    ("zero-area polygon", body([{"type": "polygon", "points": [[30, 30], [35, 35], [40, 40]]}]),
     "INVALID_OBSTACLE", ["body", "map", "obstacles", 0]),
    ("polygon of two distinct points",
     body([{"type": "polygon", "points": [[30, 30], [30, 30], [40, 40], [40, 40]]}]),
     "INVALID_OBSTACLE", ["body", "map", "obstacles", 0]),
    ("start inside a polygon",
     body([DISC, {"type": "polygon", "points": [[15, 75], [25, 75], [25, 85], [15, 85]]}]),
     "START_OCCUPIED", ["body", "map", "start"]),
    ("goal within the robot radius of a polygon",
     body([{"type": "polygon", "points": [[80.3, 10], [90, 10], [90, 30], [80.3, 30]]}]),
     "GOAL_OCCUPIED", ["body", "map", "goal"]),
    ("start in an occupied cell",
     body([], grid=grid(10, 10, occupied_block(10, 10, range(7, 9), range(1, 3)),
                        resolution=10.0)),
     "START_OCCUPIED", ["body", "map", "start"]),
    # The goal (80, 20) is the corner of cell (row 2, column 8), an unknown one.
    ("goal at an unknown cell", body([], grid=grid(10, 10, [0] * 28 + [-1] + [0] * 71,
                                                   resolution=10.0)),
     "GOAL_OCCUPIED", ["body", "map", "goal"]),
]


@pytest.mark.parametrize(("case", "request_body", "code", "loc"), PLANNER_BAD,
                         ids=[b[0] for b in PLANNER_BAD])
async def test_the_planners_map_checks_answer_with_their_code(client, case, request_body, code,
                                                              loc):
    r = await client.post("/v1/plan", json=request_body)
    assert r.status_code == 422, r.text
    problem = r.json()
    assert problem["code"] == code, problem
    # The obstacle's index at least; the planner may name its field further on.
    assert loc in [e["loc"][:len(loc)] for e in problem["errors"]], problem["errors"]


async def test_an_occupied_start_names_the_polygon_or_the_cell(client):
    polygon = {"type": "polygon", "points": [[15, 75], [25, 75], [25, 85], [15, 85]]}
    r = await client.post("/v1/plan", json=body([DISC, DISC, polygon]))
    assert r.json()["code"] == "START_OCCUPIED" and "2" in r.json()["detail"]
    cells = grid(10, 10, occupied_block(10, 10, range(8, 9), range(2, 3)), resolution=10.0)
    r = await client.post("/v1/plan", json=body([], grid=cells, start=[25.0, 85.0]))
    detail = r.json()["detail"]
    assert r.json()["code"] == "START_OCCUPIED" and "8" in detail and "2" in detail


async def test_a_grid_map_without_bounds_plans_and_reports_its_scene(client):
    # Cells of 10 m over the case-1 field, a wall across the middle with a gap at the right.
    wall = occupied_block(10, 10, range(5, 6), range(0, 7))
    request = body([SQUARE], bounds=None, grid=grid(10, 10, wall, resolution=10.0))
    r = await client.post("/v1/plan", json=request)
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["feasible"] and result["path"][0] == [20, 80]
    scene = result["scene"]
    assert scene["polygons"] == 1 and scene["discs"] == 0 and scene["grid_cells"] == 7
    assert scene["edges"] >= 4 + 4 and scene["vertices"] >= 8


async def test_discs_with_a_type_and_base64_grids_plan_like_their_plain_spelling(client):
    cells = occupied_block(10, 10, range(5, 6), range(0, 7))
    packed = base64.b64encode(bytes(v & 0xFF for v in cells)).decode()
    plain = body(grid=grid(10, 10, cells, resolution=10.0))
    spelled = body([{**o, "type": "circle"} for o in plain["map"]["obstacles"]],
                   grid=grid(10, 10, packed, resolution=10.0))
    first = await client.post("/v1/plan", json=plain)
    second = await client.post("/v1/plan", json=spelled)
    assert first.status_code == 200 and second.status_code == 200, (first.text, second.text)
    assert first.json()["path"] == second.json()["path"]
