"""The live viewer in a real browser: Debian's chromium driven by Playwright against uvicorn."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import httpx
import pytest

from tests.browser.viewer_page import RUN_TIMEOUT_MS, job, parse_points


def test_example_link_runs_and_redraws_the_path_as_it_converges(browser_page, server):
    page = browser_page
    page.open("?example=warehouse&run=1")
    page.status("succeeded")
    result = job(server, page.job_id())["result"]
    assert page.points() == [tuple(p) for p in result["path"]]
    drawn_before = {v for v in page.page.evaluate("window.__replaced") if v}
    progress = drawn_before - {page.page.get_attribute("#best-path", "points")}
    assert len(progress) >= 2, "the path was not redrawn while the job ran"
    assert page.page.text_content("#length") == str(round(result["length"], 4))
    ratio = result["optimality"]["length_ratio"]
    assert page.page.text_content("#ratio") == str(round(ratio, 4))
    assert page.page.locator("#waypoints li").count() == len(result["waypoints"])
    # The exact shortest route is drawn when the result carries one, and only then.
    shortest = parse_points(page.page.get_attribute("#shortest-path", "points"))
    assert shortest == [tuple(p) for p in result["optimality"].get("path") or []]
    chart = parse_points(page.page.get_attribute("#convergence-line", "points"))
    assert len(chart) >= 3
    # The warehouse map: eight discs, each with its inflation ring.
    assert page.page.locator("#obstacles circle").count() == 8
    assert page.page.locator("#inflations circle").count() == 8
    r_disc = float(page.page.get_attribute("#obstacles circle >> nth=0", "r"))
    r_ring = float(page.page.get_attribute("#inflations circle >> nth=0", "r"))
    assert r_ring == pytest.approx(r_disc + 0.6)
    page.shot("warehouse-1280x800")
    assert page.errors == []


def test_a_map_drawn_by_clicks_is_planned_round_the_disc(browser_page, server):
    page = browser_page
    page.open()
    page.page.click("#new-map")
    for x, y in ((10, 10), (90, 90)):  # start, then goal: the tool moves on by itself
        page.page.mouse.click(*page.screen_point(x, y))
    cx, cy = page.screen_point(50, 50)
    edge = page.screen_point(62, 50)
    page.page.mouse.move(cx, cy)
    page.page.mouse.down()
    page.page.mouse.move(*edge, steps=5)
    page.page.mouse.up()
    page.page.fill("#setting-iterations", "80")
    page.page.fill("#setting-seed", "3")
    with page.page.expect_download() as download:
        page.page.click("#export")
    exported = json.loads(Path(download.value.path()).read_text())
    m = exported["map"]
    assert m["start"] == pytest.approx([10, 10], abs=0.5)
    assert m["goal"] == pytest.approx([90, 90], abs=0.5)
    [disc] = m["obstacles"]
    assert [disc["x"], disc["y"], disc["r"]] == pytest.approx([50, 50, 12], abs=0.5)
    assert exported["settings"]["iterations"] == 80 and exported["settings"]["seed"] == 3
    # The exported file uploads back into the same map.
    page.page.click("#new-map")
    assert page.page.text_content("#obstacle-count") == "0"
    page.page.set_input_files("#upload", download.value.path())
    # The page reads the file asynchronously (FileReader): wait for it, bounded.
    page.page.wait_for_function(
        "document.querySelector('#obstacle-count').textContent === '1'", timeout=10_000)
    assert page.page.input_value("#goal_x") == str(m["goal"][0])
    page.page.click("#run")
    page.status("succeeded")
    result = job(server, page.job_id())["result"]
    assert result["feasible"] and result["seed"] == 3
    assert page.points() == [tuple(p) for p in result["path"]]
    clear = disc["r"] + m["robot_radius"]
    assert min(math.hypot(x - disc["x"], y - disc["y"]) for x, y in page.points()) > clear
    page.shot("drawn-map")
    assert page.errors == []


def test_an_invalid_pasted_map_shows_the_services_error(browser_page, server):
    page = browser_page
    page.open()
    bad = {"bounds": {"x_min": 0, "x_max": 50, "y_min": 0, "y_max": 50},
           "start": [5, 5], "goal": [80, 40], "obstacles": [], "robot_radius": 0.5}
    answer = httpx.post(f"{server.url}/v1/jobs", json={"map": bad}, timeout=10)
    assert answer.status_code == 422
    problem = answer.json()
    page.page.fill("#json", json.dumps(bad))
    page.page.click("#load-json")
    page.page.click("#run")
    error = page.page.locator("#error")
    error.wait_for(state="visible")
    text = error.text_content()
    assert problem["code"] == "GOAL_OUTSIDE_MAP"
    assert problem["code"] in text and problem["detail"] in text
    # Chromium logs the refused request itself; nothing else may be logged.
    assert all("status of 422" in e for e in page.errors), page.errors
    # A pasted request's misspelt setting and unknown algorithm reach the service as typed.
    page.page.fill("#json", json.dumps({"map": bad | {"goal": [40, 40]}, "algorithm": "gwo-wao",
                                        "settings": {"populaton": 30}}))
    page.page.click("#load-json")
    page.page.click("#run")
    page.page.wait_for_function(
        "document.getElementById('error').textContent.includes('INVALID_PLANNER')")
    text = error.text_content()
    assert "algorithm" in text and "settings.populaton" in text, text
    page.page.fill("#json", "{not json")
    page.page.click("#load-json")
    assert "could not load the JSON" in error.text_content()


def test_a_job_link_replays_its_history_in_a_fresh_browser(browser_page, server):
    request = json.loads((Path(__file__).resolve().parents[2]
                          / "service/static/examples/case1.json").read_text())
    request.update(progress_path=True, settings={"seed": 11, "iterations": 120})
    job_id = httpx.post(f"{server.url}/v1/jobs", json=request, timeout=10).json()["id"]
    deadline = time.monotonic() + 60
    while job(server, job_id)["status"] != "succeeded" and time.monotonic() < deadline:
        time.sleep(0.1)
    result = job(server, job_id)["result"]
    page = browser_page
    page.open(f"?job={job_id}")
    page.status("succeeded")
    assert page.points() == [tuple(p) for p in result["path"]]
    # The job's own request brings its map, though this browser never submitted it.
    assert page.page.text_content("#obstacle-count") == str(len(request["map"]["obstacles"]))
    assert len({v for v in page.page.evaluate("window.__replaced") if v}) >= 2
    assert page.page.text_content("#length") == str(round(result["length"], 4))
    assert page.errors == []


def test_cancel_from_the_page_keeps_the_best_so_far(browser_page, server):
    page = browser_page
    page.open("?example=clutter-30")
    page.page.fill("#setting-iterations", "10000")
    page.page.fill("#setting-population", "300")
    page.page.fill("#setting-stall_iterations", "0")  # the whole budget: long enough to cancel
    page.page.click("#run")
    page.status("running")
    page.page.click("#cancel")
    page.status("cancelled")
    final = job(server, page.job_id())
    assert final["status"] == "cancelled" and final["result"] is not None
    assert page.points() == [tuple(p) for p in final["result"]["path"]]
    assert page.errors == []


def test_narrow_screen_keyboard_labels_and_api_key(browser_page, server):
    page = browser_page
    page.page.set_viewport_size({"width": 390, "height": 844})
    page.open()
    assert page.page.evaluate(
        "document.documentElement.scrollWidth <= window.innerWidth"), "page scrolls sideways"
    unlabelled = page.page.evaluate("""() => [...document.querySelectorAll(
        "input, select, textarea")].filter((e) => !e.labels || e.labels.length === 0)
        .map((e) => e.id || e.name)""")
    assert unlabelled == []
    # The form is the catalog's: one field per setting, with its default.
    catalog = httpx.get(f"{server.url}/v1/algorithms", timeout=10).json()
    names = page.page.eval_on_selector_all("#planner [name]", "els => els.map(e => e.name)")
    assert sorted(names) == sorted(s["name"] for s in catalog["settings"])
    page.page.focus("#api-key")
    page.page.keyboard.type("secret-key")
    page.page.keyboard.press("Tab")
    seen: list[str | None] = []
    page.page.on("request", lambda r: r.url.endswith("/v1/algorithms")
                 and seen.append(r.headers.get("authorization")))
    page.open("?example=case2")
    assert seen == ["Bearer secret-key"]
    # case2 sets no settings: every field shows the catalog's default.
    for setting in catalog["settings"]:
        shown = page.page.input_value(f"#setting-{setting['name']}")
        default = setting["default"]
        if isinstance(default, int | float):
            assert float(shown) == default, setting
        else:
            assert shown == ("" if default is None else default), setting
    # Run is reachable from the keyboard: focus it and press Enter.
    page.page.focus("#run")
    page.page.keyboard.press("Enter")
    page.status("succeeded")
    # A random seed is up to 2^63: the page shows it exactly, beyond a double's precision.
    seed = job(server, page.job_id())["result"]["seed"]
    assert page.page.text_content("#seed") == str(seed)
    page.shot("case2-narrow")
    assert page.errors == []


def test_a_job_link_follows_a_running_job_live(browser_page, server):
    request = json.loads((Path(__file__).resolve().parents[2]
                          / "service/static/examples/clutter-30.json").read_text())
    request.update(progress_path=True, settings={"seed": 2, "iterations": 10000,
                                                 "population": 200, "stall_iterations": 0})
    job_id = httpx.post(f"{server.url}/v1/jobs", json=request, timeout=10).json()["id"]
    page = browser_page
    try:
        page.open(f"?job={job_id}")
        page.status("running")
        page.page.wait_for_function("window.__replaced.filter((v) => v).length >= 2",
                                    timeout=RUN_TIMEOUT_MS)
    finally:
        httpx.delete(f"{server.url}/v1/jobs/{job_id}", timeout=30)
    page.status("cancelled")
    assert page.points() == [tuple(p) for p in job(server, job_id)["result"]["path"]]
    assert page.errors == []


def test_an_unknown_job_link_shows_the_services_404(browser_page, server):
    page = browser_page
    page.page.goto(f"{server.url}/?job=no-such-job")
    error = page.page.locator("#error")
    error.wait_for(state="visible")
    assert "JOB_NOT_FOUND" in error.text_content()
