"""The live viewer's polygon and grid maps in a real browser."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import pytest
from PIL import Image

from tests.browser.viewer_page import RUN_TIMEOUT_MS, job, parse_points
from tests.viewer_maps import polygon_warehouse


def polygons(request: dict) -> list[list[list[float]]]:
    return [o["points"] for o in request["map"]["obstacles"] if o.get("type") == "polygon"]


def pixel(page, x: float, y: float) -> tuple[int, int, int]:
    """The colour drawn at world point (x, y)."""
    sx, sy = page.screen_point(x, y)
    shot = page.page.screenshot(clip={"x": sx - 0.5, "y": sy - 0.5, "width": 1, "height": 1})
    return Image.open(io.BytesIO(shot)).convert("RGB").getpixel((0, 0))


def test_a_polygon_example_draws_its_polygons_and_their_inflation(browser_page):
    page = browser_page
    page.open("?example=polygon-warehouse")
    expected = polygons(polygon_warehouse())
    assert len(expected) >= 30
    drawn = page.page.eval_on_selector_all(
        "#obstacles polygon", "els => els.map((e) => e.getAttribute('points'))")
    assert [parse_points(p) for p in drawn] == [[tuple(v) for v in p] for p in expected]
    rings = page.page.eval_on_selector_all(
        "#inflations polygon", "els => els.map((e) => e.getAttribute('stroke-width'))")
    assert rings == ["0.8"] * len(expected)  # twice the robot radius of 0.4
    assert page.page.text_content("#obstacle-count") == str(len(expected))
    # A rack's middle is the obstacle's colour; a point 0.3 m off its edge, within the robot
    # radius, the inflation's; one 0.6 m off, past it, the floor's.
    inside, near, far = (pixel(page, 13, 11.2), pixel(page, 13, 9.7), pixel(page, 13, 9.4))
    assert inside != near != far and far == pixel(page, 13, 9.0)
    page.shot("polygon-warehouse-map")
    assert page.errors == []


def test_a_grid_example_draws_its_image_over_the_grids_extent(browser_page):
    page = browser_page
    page.open("?example=grid-office")
    layer = page.page.locator("#grid-layer")
    assert layer.is_visible()
    box = [float(layer.get_attribute(k)) for k in ("x", "y", "width", "height")]
    assert box == pytest.approx([-5, -2, 30, 20])  # origin, 300 x 200 cells of 0.1 m
    # The map has no bounds: the grid's extent is drawn as them and the view fits it.
    bounds = page.page.locator("#bounds")
    assert bounds.get_attribute("data-from") == "grid"
    assert [float(bounds.get_attribute(k)) for k in ("x", "y", "width", "height")] == \
        pytest.approx(box)
    view = [float(v) for v in page.page.get_attribute("#scene", "viewBox").split()]
    assert view[0] < -5 and view[0] + view[2] > 25 and view[2] < 33
    assert page.page.input_value("#x_min") == ""
    # The image decodes the base64 signed bytes: -1 (unknown) outside the building, 100 on
    # its wall, 0 inside. Image row k is grid row k.
    cells = page.page.evaluate("""async () => {
        const img = new Image();
        img.src = document.getElementById("grid-layer").getAttribute("href");
        await img.decode();
        const c = Object.assign(document.createElement("canvas"), {width: 300, height: 200});
        const g = c.getContext("2d");
        g.drawImage(img, 0, 0);
        return [[0, 0], [9, 9], [50, 50], [100, 50]].map(
          ([row, col]) => g.getImageData(col, row, 1, 1).data[3]);
    }""")
    assert cells == [150, 255, 0, 0]  # unknown, occupied, free, 30 (below the threshold)
    outline = page.page.locator("#inflations path.grid-inflation")
    assert outline.get_attribute("stroke-width") == "0.5"
    page.shot("grid-office-map")
    assert page.errors == []


def test_the_polygon_tool_adds_a_polygon_to_the_request(browser_page):
    page = browser_page
    page.open()
    page.page.click("#new-map")
    for x, y in ((10, 10), (90, 90)):
        page.page.mouse.click(*page.screen_point(x, y))
    page.page.check("input[name=tool][value=polygon]")
    for x, y in ((30, 30), (70, 30), (70, 70)):
        page.page.mouse.click(*page.screen_point(x, y))
    assert page.page.locator("#draft-polygon").is_visible()
    page.page.mouse.dblclick(*page.screen_point(40, 60))
    assert page.page.text_content("#obstacle-count") == "1"
    assert page.page.locator("#draft-polygon").is_hidden()
    # Escape drops a polygon being drawn.
    for x, y in ((20, 80), (30, 80)):
        page.page.mouse.click(*page.screen_point(x, y))
    page.page.keyboard.press("Escape")
    assert page.page.locator("#draft-polygon").is_hidden()
    page.page.mouse.dblclick(*page.screen_point(5, 95))  # a lone double-click adds nothing
    assert page.page.text_content("#obstacle-count") == "1"
    with page.page.expect_download():
        page.page.click("#export")
    [polygon] = json.loads(page.page.input_value("#json"))["map"]["obstacles"]
    assert polygon["type"] == "polygon"
    corners = [v for point in polygon["points"] for v in point]
    assert corners == pytest.approx([30, 30, 70, 30, 70, 70, 40, 60], abs=0.5)
    assert page.page.locator("#obstacles polygon").count() == 1
    assert page.errors == []


def test_an_uploaded_grid_request_is_drawn_row_zero_at_the_bottom(browser_page, tmp_path):
    page = browser_page
    page.open()
    # 4 x 3 cells of 1 m from (10, 20): the bottom-left cell occupied, the top-right unknown.
    data = [0] * 12
    data[0] = 100
    data[2 * 4 + 3] = -1
    request = {"map": {"start": [11.5, 22.5], "goal": [12.5, 20.5], "robot_radius": 0.1,
                       "obstacles": [],
                       "grid": {"resolution": 1, "origin": [10, 20], "width": 4, "height": 3,
                                "data": data, "unknown": "free"}},
               "settings": {"seed": 5}}
    upload = tmp_path / "grid-request.json"
    upload.write_text(json.dumps(request))
    page.page.set_input_files("#upload", str(upload))
    page.page.wait_for_function(
        "document.getElementById('grid-layer').getAttribute('width') === '4'", timeout=10_000)
    layer = page.page.locator("#grid-layer")
    assert [layer.get_attribute(k) for k in ("x", "y", "height")] == ["10", "20", "3"]
    assert page.page.input_value("#setting-seed") == "5"
    occupied, unknown, free = (pixel(page, 10.5, 20.5), pixel(page, 13.5, 22.5),
                               pixel(page, 10.5, 22.5))
    assert sum(occupied) < 250 and sum(occupied) < sum(unknown) < sum(free), (
        occupied, unknown, free)
    # Unknown cells are free on this grid: only the occupied one is inflated.
    outline = page.page.get_attribute("#inflations path.grid-inflation", "d")
    assert outline == "M10 20h1v1h-1z"
    assert page.page.text_content("#grid-info").startswith("Occupancy grid 4 × 3")
    # A map alone, pasted, with its data as base64 signed bytes (0xff is -1, unknown).
    pasted = request["map"] | {"grid": request["map"]["grid"] | {
        "width": 2, "height": 1, "data": base64.b64encode(bytes([100, 0xFF])).decode()}}
    page.page.fill("#json", json.dumps(pasted))
    page.page.click("#load-json")
    assert layer.get_attribute("width") == "2" and layer.get_attribute("height") == "1"
    assert pixel(page, 11.5, 20.5) != pixel(page, 10.5, 20.5) == occupied
    assert page.page.input_value("#setting-seed") == "5"  # a map alone keeps the settings
    assert page.errors == []


@pytest.mark.parametrize("example", ["polygon-warehouse", "grid-office"])
def test_a_plan_of_a_polygon_or_grid_example_is_drawn(browser_page, server, example):
    page = browser_page
    page.open(f"?example={example}&run=1")
    # A refusal by the service shows at once in #error: fail on it, not on the run's timeout.
    page.page.wait_for_function(
        "document.getElementById('status').textContent === 'succeeded'"
        " || !document.getElementById('error').hidden", timeout=RUN_TIMEOUT_MS)
    assert page.page.locator("#error").is_hidden(), page.page.text_content("#error")
    page.status("succeeded")
    result = job(server, page.job_id())["result"]
    assert result["feasible"]
    assert page.points() == [tuple(p) for p in result["path"]]
    assert page.page.text_content("#length") == str(round(result["length"], 4))
    shot: Path = page.shot(f"{example}-plan")
    assert shot.stat().st_size > 0
    assert page.errors == []
