"""The SVG of polygon and grid maps, and the result models' new fields."""

from __future__ import annotations

import base64
import xml.etree.ElementTree as ET

from planner_client.models import PlanResult, Scene
from planner_client.svg import render_svg

SVG = "{http://www.w3.org/2000/svg}"
TRIANGLE = {"type": "polygon", "points": [[1, 1], [4, 1], [2, 3]]}


def grid(rows: list[list[int]], **extra) -> dict:
    """A grid given top row first, as it reads on the page."""
    flat = [v for row in reversed(rows) for v in row]
    return {"resolution": 0.5, "origin": [1.0, 2.0], "width": len(rows[0]),
            "height": len(rows), "data": flat, **extra}


def rects(root: ET.Element, group: str) -> list[tuple[float, float, float, float]]:
    (g,) = [g for g in root.iter(f"{SVG}g") if g.get("class") == group]
    return [tuple(float(r.get(k)) for k in ("x", "y", "width", "height"))
            for r in g.iter(f"{SVG}rect")]


ROWS = [[100, 100, 0, -1, -1],   # top row
        [0, 65, 64, 100, 0],
        [100, 100, 100, 100, 100]]  # bottom row


def test_a_grid_draws_one_rect_per_run_and_unknown_apart():
    svg = render_svg({"grid": grid(ROWS), "start": [1.2, 2.2], "goal": [3.2, 3.2]})
    root = ET.fromstring(svg)
    # Without bounds the picture is the grid's extent: 2.5 x 1.5 from (1, 2).
    assert root.get("viewBox") == "0 0 2.5 1.5"
    # SVG y runs down from the top (y 3.5): the bottom row's rect is at y 1.0.
    assert sorted(rects(root, "occupied")) == sorted([
        (0.0, 0.0, 1.0, 0.5), (0.5, 0.5, 0.5, 0.5), (1.5, 0.5, 0.5, 0.5),
        (0.0, 1.0, 2.5, 0.5)])
    assert rects(root, "unknown") == [(1.5, 0.0, 1.0, 0.5)]
    lighter = [g for g in root.iter(f"{SVG}g") if g.get("class") == "unknown"][0].get("fill")
    darker = [g for g in root.iter(f"{SVG}g") if g.get("class") == "occupied"][0].get("fill")
    assert int(lighter[1:3], 16) > int(darker[1:3], 16)


def test_a_base64_grid_and_its_threshold_draw_the_same_cells():
    flat = [v for row in reversed(ROWS) for v in row]
    packed = {**grid(ROWS), "data": base64.b64encode(bytes(v & 0xFF for v in flat)).decode()}
    plain = render_svg({"grid": grid(ROWS), "start": [1.2, 2.2], "goal": [3.2, 3.2]})
    assert render_svg({"grid": packed, "start": [1.2, 2.2], "goal": [3.2, 3.2]}) == plain
    strict = ET.fromstring(render_svg({"grid": grid(ROWS, occupied_thresh=100),
                                       "start": [1.2, 2.2], "goal": [3.2, 3.2]}))
    assert (0.5, 0.5, 0.5, 0.5) not in rects(strict, "occupied")  # the 65 is free at 100


def test_a_large_grid_stays_small():
    rows = [[100 if (i // 10 + j // 10) % 2 else 0 for j in range(1000)] for i in range(1000)]
    svg = render_svg({"grid": grid(rows), "start": [1.2, 2.2], "goal": [3.2, 3.2]})
    assert len(rects(ET.fromstring(svg), "occupied")) == 1000 * 50
    assert len(svg) < 4_000_000


def test_polygons_and_their_inflation_are_drawn():
    area = {"bounds": {"x_min": 0, "x_max": 5, "y_min": 0, "y_max": 5}, "start": [0.5, 0.5],
            "goal": [4.5, 4.5], "robot_radius": 0.25,
            "obstacles": [{"x": 4, "y": 4, "r": 0.3}, TRIANGLE], "grid": grid(ROWS)}
    root = ET.fromstring(render_svg(area))
    (polygon,) = [p for p in root.iter(f"{SVG}polygon") if p.get("class") == "obstacle"]
    assert polygon.get("points") == "1,4 4,4 2,2"
    (inflated,) = [g for g in root.iter(f"{SVG}g") if g.get("class") == "inflated"]
    (rim,) = inflated.iter(f"{SVG}polygon")
    assert rim.get("stroke-width") == "0.5" and rim.get("stroke-linejoin") == "round"
    assert [c.get("class") for c in root.iter(f"{SVG}circle")].count("obstacle") == 1
    assert rects(root, "occupied") and root.get("viewBox") == "0 0 5 5"


def test_a_result_reads_its_scene_and_the_exact_route():
    data = {"feasible": True, "path": [[0, 0], [1, 1]], "headings": [0.7], "waypoints": [],
            "length": 1.41, "fitness": 1.41,
            "metrics": {"min_clearance": 0.1, "max_curvature": 0, "bending_energy": 0},
            "convergence": [1.41], "timing": {"total_s": 0.1, "optimize_s": 0.05, "queued_s": 0},
            "optimality": {"status": "exact", "detail": None, "shortest_length": 1.41,
                           "length_ratio": 1.0, "path": [[0, 0], [1, 1]]},
            "scene": {"discs": 1, "polygons": 2, "grid_cells": 30, "edges": 40, "vertices": 40,
                      "simplified": False, "detail": None},
            "algorithm": "gwo-woa", "search": "route", "seed": 1, "nodes": 3, "iterations": 10,
            "evaluations": 100, "cut_short": None}
    result = PlanResult.from_dict(data)
    assert result.scene == Scene(1, 2, 30, 40, 40, False, None)
    assert result.optimality.path == [(0, 0), (1, 1)]
    older = {k: v for k, v in data.items() if k != "scene"}
    assert PlanResult.from_dict(older).scene is None
