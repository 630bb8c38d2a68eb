"""Limits of polygon and grid maps: vertices, cells, the sync budget, and the body a
1000 x 1000 grid needs."""

from __future__ import annotations

import base64
import json
from collections.abc import AsyncIterator

import httpx
import numpy as np
import pytest

from service.app import create_app
from service.limits import boundary_cells, check_request
from service.problems import ServiceError
from service.schemas import MapModel, PlanRequest
from service.settings import ServiceSettings
from tests.maps import field_map

pytestmark = pytest.mark.anyio


def square(x: float, y: float, side: float = 2.0) -> dict:
    return {"type": "polygon",
            "points": [[x, y], [x + side, y], [x + side, y + side], [x, y + side]]}


def grid_map(cells: np.ndarray, resolution: float = 1.0, **extra) -> dict:
    """A map of ``cells`` (row 0 the bottom row) with its end points in the two upper corners."""
    height, width = cells.shape
    top = (height - 0.5) * resolution
    return {"start": [0.5 * resolution, top], "goal": [(width - 0.5) * resolution, top],
            "robot_radius": 0.0,
            "grid": {"resolution": resolution, "origin": [0.0, 0.0], "width": width,
                     "height": height, "data": base64.b64encode(cells.astype(np.int8).tobytes())
                     .decode(), **extra}}


@pytest.fixture(scope="module")
async def small_limits(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """An app with room for 10 polygon vertices and 100 grid cells. Its checks answer before
    any worker is needed, so the test does not wait for one."""
    app = create_app(ServiceSettings(workers=1,
                                     limits={"max_polygon_vertices": 10, "max_grid_cells": 100}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            yield c


@pytest.fixture(scope="module")
async def default_limits(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """An app with the default limits (body size above all)."""
    app = create_app(ServiceSettings(workers=1))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner",
                                     timeout=60) as c:
            yield c


async def test_the_catalog_lists_the_map_limits(small_limits):
    limits = (await small_limits.get("/v1/algorithms")).json()["limits"]
    assert limits["max_polygon_vertices"] == 10 and limits["max_grid_cells"] == 100
    defaults = ServiceSettings(workers=1).limits
    assert (defaults.max_polygon_vertices, defaults.max_grid_cells) == (100_000, 4_000_000)


async def test_polygon_vertices_over_the_limit_are_refused(small_limits):
    # 12 vertices in three polygons: none alone is over, all together are.
    area = field_map([], start=(1, 1), goal=(99, 99))
    area["obstacles"] = [square(10, 10), square(20, 20), square(30, 30)]
    r = await small_limits.post("/v1/plan", json={"map": area})
    assert r.status_code == 422 and r.json()["code"] == "LIMIT_EXCEEDED"
    (error,) = r.json()["errors"]
    assert error["loc"] == ["body", "map", "obstacles"] and "12" in error["msg"]


def test_check_request_counts_the_vertices_too():
    # The edge refuses such a body before the models; the check behind it counts the same.
    area = field_map([], start=(1, 1), goal=(99, 99))
    area["obstacles"] = [square(10, 10), square(20, 20), square(30, 30)]
    with pytest.raises(ServiceError) as caught:
        check_request(PlanRequest.model_validate({"map": area}),
                      ServiceSettings(workers=1, limits={"max_polygon_vertices": 10}))
    assert caught.value.problem.code == "LIMIT_EXCEEDED"
    assert caught.value.problem.errors[0].loc == ["body", "map", "obstacles"]


async def test_grid_cells_over_the_limit_are_refused(small_limits):
    r = await small_limits.post("/v1/plan", json={"map": grid_map(np.zeros((10, 11)))})
    assert r.status_code == 422 and r.json()["code"] == "LIMIT_EXCEEDED"
    (error,) = r.json()["errors"]
    assert error["loc"] == ["body", "map", "grid"] and "110" in error["msg"]


async def test_grid_cells_at_the_limit_pass_the_limit(small_limits):
    r = await small_limits.post("/v1/plan", json={"map": grid_map(np.zeros((10, 10)))})
    assert r.json().get("code") != "LIMIT_EXCEEDED", r.text


def _boundary_by_hand(occupied: np.ndarray) -> int:
    height, width = occupied.shape
    count = 0
    for i in range(height):
        for j in range(width):
            if not occupied[i, j]:
                continue
            neighbours = [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)]
            if any(not (0 <= a < height and 0 <= b < width) or not occupied[a, b]
                   for a, b in neighbours):
                count += 1
    return count


@pytest.mark.parametrize("unknown", ["occupied", "free"])
def test_boundary_cells_are_occupied_cells_with_a_free_side(unknown):
    rng = np.random.default_rng(7)
    values = rng.choice([-1, 0, 30, 64, 65, 100], size=(23, 31))
    values[5:15, 5:20] = 100  # a block with an interior
    area = MapModel.model_validate(grid_map(values, unknown=unknown))
    occupied = (values >= 65) | ((values == -1) & (unknown == "occupied"))
    assert boundary_cells(area) == _boundary_by_hand(occupied)
    assert boundary_cells(area) < np.count_nonzero(occupied)


async def test_the_sync_budget_counts_the_grids_boundary(client):
    # A 40 x 40 block: 156 boundary cells weigh 10; 1000 x 250 x 10 is over the tests'
    # 2,000,000.
    cells = np.zeros((60, 60))
    cells[10:50, 10:50] = 100
    request = {"map": grid_map(cells), "settings": {"population": 1000, "iterations": 250}}
    r = await client.post("/v1/plan", json=request)
    assert r.status_code == 422 and r.json()["code"] == "SYNC_BUDGET_EXCEEDED", r.text
    assert "grid boundary cells" in r.json()["detail"] and "2,500,000" in r.json()["detail"]


async def test_the_sync_budget_counts_polygon_vertices(client):
    area = field_map([(50, 50, 5)])
    area["obstacles"] += [square(10, 10), square(20, 20)]
    # 1 disc + 8 vertices: 9 x 1000 x 250 = 2,250,000 > 2,000,000, where 3 obstacles were not.
    r = await client.post("/v1/plan", json={"map": area,
                                            "settings": {"population": 1000, "iterations": 250}})
    assert r.status_code == 422 and r.json()["code"] == "SYNC_BUDGET_EXCEEDED", r.text
    assert "2,250,000" in r.json()["detail"]


def _big_grid(last: int) -> np.ndarray:
    cells = np.zeros((1000, 1000), np.int64)
    cells[400:600, 400:600] = 100
    cells[-1, -1] = last
    return cells


async def test_a_1000_by_1000_base64_grid_fits_the_default_body(default_limits):
    # A bad last cell: the answer shows the whole body was read and the data checked.
    request = {"map": grid_map(_big_grid(0))}
    request["map"]["grid"]["data"] = base64.b64encode(
        _big_grid(0).astype(np.int8).tobytes()[:-1] + bytes([0x80])).decode()  # -128
    r = await default_limits.post("/v1/plan", json=request)
    assert r.status_code == 422 and r.json()["code"] == "INVALID_GRID", r.text
    assert "data[999999] = -128" in r.json()["detail"]


async def test_a_1000_by_1000_list_grid_fits_the_default_body(default_limits):
    cells = np.full((1000, 1000), 100)
    cells[:, 0] = cells[-1, -1] = 101
    area = grid_map(cells)
    area["grid"]["data"] = cells.ravel().tolist()
    # As json.dumps writes it, "100, " a cell: the widest spelling a client library sends.
    content = json.dumps({"map": area}).encode()
    assert len(content) > 5_000_000
    r = await default_limits.post("/v1/plan", content=content,
                                  headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["code"] == "INVALID_GRID", r.text
    assert "data[0] = 101" in r.json()["detail"]


async def test_a_1000_by_1000_grid_with_the_start_in_a_wall_is_start_occupied(default_limits):
    # Map.validate of a grid, through the planner.
    area = grid_map(_big_grid(0))
    area["start"] = [500.5, 500.5]
    r = await default_limits.post("/v1/plan", json={"map": area})
    assert r.status_code == 422 and r.json()["code"] == "START_OCCUPIED", r.text
    assert r.json()["errors"][0]["loc"] == ["body", "map", "start"]
