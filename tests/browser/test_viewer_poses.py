"""The live viewer's start and goal poses and turning radius in a real browser."""

from __future__ import annotations

import json
import math

import pytest

from tests.browser.viewer_page import RUN_TIMEOUT_MS, job
from tests.viewer_maps import POSE_TURNING_RADIUS, pose_warehouse


def exported(page) -> dict:
    """The request as "Export JSON" writes it."""
    with page.page.expect_download():
        page.page.click("#export")
    return json.loads(page.page.input_value("#json"))


def arrow(page, end: str) -> dict:
    """The drawn arrow of one end: whether it shows, its heading and its shaft's direction."""
    return page.page.evaluate("""(end) => {
        const g = document.getElementById(`${end}-heading-arrow`);
        const line = g.querySelector("line");
        const v = (k) => Number(line.getAttribute(k));
        const head = g.querySelector("polygon").getAttribute("points") || "";
        return {shown: !g.hasAttribute("hidden"), heading: g.dataset.heading ?? null,
                direction: Math.atan2(v("y2") - v("y1"), v("x2") - v("x1")),
                length: Math.hypot(v("x2") - v("x1"), v("y2") - v("y1")),
                from: [v("x1"), v("y1")], head: head.trim().split(/\\s+/).length};
    }""", end)


def same_angle(a: float, b: float) -> bool:
    return abs(math.remainder(a - b, 2 * math.pi)) < 1e-9


def test_typed_headings_and_radius_go_into_the_request_as_radians(browser_page):
    page = browser_page
    page.open("?example=warehouse")
    assert not arrow(page, "start")["shown"] and not arrow(page, "goal")["shown"]
    assert "start_heading" not in exported(page)["map"]
    page.page.fill("#start_heading", "90")
    page.page.fill("#goal_heading", "-45")
    page.page.fill("#min_turning_radius", "2.5")
    m = exported(page)["map"]
    assert m["start_heading"] == pytest.approx(math.pi / 2, abs=1e-12)
    assert m["goal_heading"] == pytest.approx(-math.pi / 4, abs=1e-12)
    assert m["min_turning_radius"] == 2.5
    # Each arrow leaves its marker along its heading, a fixed share of the 60 x 40 map long.
    for end, heading in (("start", math.pi / 2), ("goal", -math.pi / 4)):
        drawn = arrow(page, end)
        assert drawn["shown"] and drawn["head"] == 3
        assert same_angle(float(drawn["heading"]), heading)
        assert same_angle(drawn["direction"], heading)
        assert drawn["from"] == pytest.approx(m[end])
        assert 0.02 * 60 < drawn["length"] < 0.1 * 60
    # The tightest turns either way at both posed ends, of the turning radius.
    assert page.page.locator("#start-heading-arrow").is_visible()
    radii = page.page.eval_on_selector_all("#turn-circles circle",
                                           "els => els.map((e) => e.getAttribute('r'))")
    assert radii == ["2.5"] * 4
    page.shot("poses-typed")
    # An empty field frees the heading and drops the radius: the keys leave the request.
    page.page.fill("#start_heading", "")
    page.page.fill("#min_turning_radius", "")
    m = exported(page)["map"]
    assert "start_heading" not in m and "min_turning_radius" not in m
    assert m["goal_heading"] == pytest.approx(-math.pi / 4, abs=1e-12)
    assert not arrow(page, "start")["shown"] and arrow(page, "goal")["shown"]
    assert page.page.locator("#turn-circles circle").count() == 0
    assert page.errors == []


def test_a_pasted_or_uploaded_request_fills_the_pose_fields_and_round_trips(browser_page,
                                                                          tmp_path):
    page = browser_page
    page.open()
    request = {"map": {"bounds": {"x_min": 0, "x_max": 20, "y_min": 0, "y_max": 10},
                       "start": [2, 5], "goal": [18, 5], "obstacles": [], "robot_radius": 0.2,
                       "start_heading": 1.5707963, "goal_heading": -3.0,
                       "min_turning_radius": 1.25},
               "settings": {"seed": 4}}
    page.page.fill("#json", json.dumps(request))
    page.page.click("#load-json")
    assert page.page.input_value("#start_heading") == "90"  # degrees, to 4 places
    assert page.page.input_value("#goal_heading") == str(round(math.degrees(-3.0), 4))
    assert page.page.input_value("#min_turning_radius") == "1.25"
    assert same_angle(float(arrow(page, "goal")["heading"]), -3.0)
    # Untouched, the fields send back what came in, to the last digit.
    assert exported(page)["map"] == request["map"]
    # Typing into one pose field changes that key alone.
    page.page.fill("#goal_heading", "180")
    m = exported(page)["map"]
    assert m == request["map"] | {"goal_heading": math.pi}
    # An uploaded file fills them the same way; a request without poses empties them.
    upload = tmp_path / "posed.json"
    upload.write_text(json.dumps(pose_warehouse()))
    page.page.set_input_files("#upload", str(upload))
    page.page.wait_for_function(
        "document.getElementById('goal_heading').value === '180'", timeout=10_000)
    assert page.page.input_value("#start_heading") == "0"
    assert page.page.input_value("#min_turning_radius") == f"{POSE_TURNING_RADIUS:g}"
    page.page.fill("#json", json.dumps({"map": request["map"] | {
        "start_heading": None, "goal_heading": None, "min_turning_radius": 0}}))
    page.page.click("#load-json")
    assert [page.page.input_value(f"#{k}") for k in ("start_heading", "goal_heading")] == \
        ["", ""]
    assert not arrow(page, "start")["shown"]
    assert page.page.locator("#turn-circles circle").count() == 0
    assert page.errors == []


def test_a_drag_from_the_start_aims_its_heading(browser_page):
    page = browser_page
    page.open("?example=warehouse")  # start (3, 3), goal (57, 36)
    page.page.check("input[name=tool][value=start_heading]")
    page.page.mouse.move(*page.screen_point(3, 3))
    page.page.mouse.down()
    page.page.mouse.move(*page.screen_point(13, 3), steps=4)
    page.page.mouse.move(*page.screen_point(13, 13), steps=4)
    # While dragging the arrow follows; the map takes the heading on release.
    assert same_angle(float(arrow(page, "start")["heading"]), math.pi / 4)
    assert page.page.input_value("#start_heading") == ""
    page.page.mouse.up()
    assert page.page.input_value("#start_heading") == "45"
    assert exported(page)["map"]["start_heading"] == pytest.approx(math.pi / 4, abs=1e-12)
    # The tool moves on to the goal's heading: a click points it at the clicked spot.
    assert page.page.is_checked("input[name=tool][value=goal_heading]")
    page.page.mouse.click(*page.screen_point(57, 26))
    assert page.page.input_value("#goal_heading") == "-90"
    assert page.errors == []


def run_to_the_end(page) -> None:
    # A refusal by the service shows at once in #error: fail on it, not on the run's timeout.
    page.page.wait_for_function(
        "document.getElementById('status').textContent === 'succeeded'"
        " || !document.getElementById('error').hidden", timeout=RUN_TIMEOUT_MS)
    assert page.page.locator("#error").is_hidden(), page.page.text_content("#error")
    page.status("succeeded")


def test_a_plan_without_poses_has_no_curvature_bound_and_names_its_status(browser_page,
                                                                          server):
    page = browser_page
    page.open("?example=case1&run=1")
    run_to_the_end(page)
    result = job(server, page.job_id())["result"]
    assert result["feasible"]
    verdict = page.page.locator("#curvature-bound")
    assert verdict.get_attribute("data-verdict") == "none"
    assert verdict.text_content().startswith("none")
    assert page.page.locator("#violations-cell").is_hidden()
    assert page.page.text_content("#optimality").startswith(result["optimality"]["status"])
    assert page.page.text_content("#curvature") == str(round(result["metrics"]["max_curvature"], 4))
    assert page.errors == []


def test_the_pose_example_plans_a_drivable_path_and_says_so(browser_page, server):
    page = browser_page
    page.open("?example=pose-warehouse&run=1")
    run_to_the_end(page)
    result = job(server, page.job_id())["result"]
    m, o = result["metrics"], result["optimality"]
    assert result["feasible"] and result["violations"] == []
    assert m["curvature_bound"] == pytest.approx(1 / POSE_TURNING_RADIUS)
    assert m["max_curvature"] <= m["curvature_bound"] * (1 + 1e-3)
    # The path leaves and arrives along the example's headings.
    (x0, y0), (x1, y1) = result["path"][:2]
    (xa, ya), (xb, yb) = result["path"][-2:]
    assert abs(math.remainder(math.atan2(y1 - y0, x1 - x0) - 0, 2 * math.pi)) < 1e-3
    assert abs(math.remainder(math.atan2(yb - ya, xb - xa) - math.pi, 2 * math.pi)) < 1e-3
    assert page.points() == [tuple(p) for p in result["path"]]
    verdict = page.page.locator("#curvature-bound")
    assert verdict.get_attribute("data-verdict") == "within"
    assert verdict.text_content().endswith("within")
    assert page.page.text_content("#feasible") == "yes"
    assert page.page.locator("#violations-cell").is_hidden()
    line = page.page.text_content("#optimality")
    assert line.startswith(o["status"]) and o["status"] in ("exact", "lower_bound")
    assert f"lower bound {round(o['lower_bound'], 4)}" in line
    assert f"Dubins {round(o['dubins_length'], 4)}" in line
    assert page.page.text_content("#ratio") == str(round(o["length_ratio"], 4))
    assert arrow(page, "start")["shown"] and arrow(page, "goal")["shown"]
    page.shot("pose-warehouse-plan")
    assert page.errors == []


def test_a_turn_too_tight_for_the_corridor_is_shown_with_its_violations(browser_page,
                                                                       server):
    page = browser_page
    page.open()
    # A dead-end corridor 2 units wide: heading east, the robot must come back west to a
    # goal behind it, a U-turn that a turning radius of 3 cannot make in it.
    request = {"map": {"bounds": {"x_min": 0, "x_max": 30, "y_min": 0, "y_max": 2},
                       "start": [5, 1], "goal": [3, 1], "obstacles": [], "robot_radius": 0.1,
                       "start_heading": 0, "goal_heading": math.pi, "min_turning_radius": 3},
               "settings": {"seed": 3, "iterations": 60}}
    page.page.fill("#json", json.dumps(request))
    page.page.click("#load-json")
    page.page.click("#run")
    run_to_the_end(page)
    result = job(server, page.job_id())["result"]
    assert not result["feasible"] and result["violations"]
    items = page.page.locator("#violations li")
    assert page.page.locator("#violations-cell").is_visible()
    assert items.count() == len(result["violations"])
    for k, v in enumerate(result["violations"]):
        assert items.nth(k).get_attribute("data-constraint") == v["constraint"]
        assert f"by {round(v['amount'], 4)}" in items.nth(k).text_content()
    assert page.page.text_content("#feasible") == "no"
    curvature = [v for v in result["violations"] if v["constraint"] == "curvature"]
    verdict = page.page.get_attribute("#curvature-bound", "data-verdict")
    assert verdict == ("exceeded" if curvature else "within")
    page.shot("pose-too-tight")
    assert page.errors == []
