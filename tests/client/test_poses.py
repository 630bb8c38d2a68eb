"""Poses in the client: its models match the server's schema, the CLI sends headings and a
turning radius, and the SVG draws the headings."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import typing
import xml.etree.ElementTree as ET

import pytest
from planner_client import Map, PlannerClient, PlanResult, Violation, models
from planner_client.client import request_body
from planner_client.svg import render_svg

from tests.maps import CASE1_OBSTACLES, field_map

SVG = "{http://www.w3.org/2000/svg}"
HEADINGS = {"start_heading": 0.0, "goal_heading": -math.pi / 2, "min_turning_radius": 5.0}


# --- parity: a field on one side and not the other fails here ---

def component_refs(schema: object) -> set[str]:
    """The components a property's schema refers to, through anyOf, items and the rest."""
    if isinstance(schema, dict):
        found = {schema["$ref"].rsplit("/", 1)[1]} if "$ref" in schema else set()
        return found.union(*(component_refs(v) for v in schema.values()))
    if isinstance(schema, list):
        return set().union(*(component_refs(v) for v in schema))
    return set()


def type_args(hint: object) -> list[object]:
    """``hint`` and every type nested in it (list[X] | None gives list, X, None...)."""
    out = [hint]
    for arg in typing.get_args(hint):
        out += type_args(arg)
    return out


def dataclasses_in(hint: object) -> list[type]:
    return [t for t in type_args(hint) if dataclasses.is_dataclass(t)]


def kept_as_json(hint: object) -> bool:
    origins = {typing.get_origin(t) or t for t in type_args(hint)}
    return dict in origins


def mismatches(component: str, cls: type, schemas: dict, seen: set[str]) -> list[str]:
    """Fields of ``component`` the client class lacks or adds, here and in every nested
    component the client models as a class of its own."""
    seen.add(component)
    server = set(schemas[component]["properties"])
    client = {f.name for f in dataclasses.fields(cls)} - {"raw"}
    found = [f"{component}.{n}: not in the client's {cls.__name__}" for n in server - client]
    found += [f"{cls.__name__}.{n}: not in the server's {component}" for n in client - server]
    hints = typing.get_type_hints(cls, vars(models))
    for name in sorted(server & client):
        for ref in sorted(component_refs(schemas[component]["properties"][name]) - seen):
            nested = dataclasses_in(hints[name])
            if nested:
                found += mismatches(ref, nested[0], schemas, seen)
            elif not kept_as_json(hints[name]):
                found.append(f"{cls.__name__}.{name}: the server's {ref} is neither a client "
                             "model nor kept as JSON")
    return found


@pytest.fixture(scope="module")
def schemas() -> dict:
    from service.app import create_app

    return create_app().openapi()["components"]["schemas"]


@pytest.mark.parametrize(("component", "cls"), [
    ("PlanResult", models.PlanResult), ("MapModel", models.Map), ("Job", models.Job),
    ("ProgressEvent", models.ProgressEvent)])
def test_the_clients_models_carry_every_field_of_the_servers_schema(schemas, component, cls):
    assert mismatches(component, cls, schemas, set()) == []


def test_the_parity_check_sees_a_field_missing_on_either_side(schemas):
    lacking = {**schemas, "Violation": {"properties": {
        **schemas["Violation"]["properties"], "margin": {"type": "number"}}}}
    assert mismatches("PlanResult", models.PlanResult, lacking, set()) == [
        "Violation.margin: not in the client's Violation"]
    fewer = {**schemas, "PathMetrics": {"properties": {
        k: v for k, v in schemas["PathMetrics"]["properties"].items() if k != "curvature_bound"}}}
    assert mismatches("PlanResult", models.PlanResult, fewer, set()) == [
        "PathMetrics.curvature_bound: not in the server's PathMetrics"]


def test_the_cli_offers_every_search_and_algorithm_the_server_accepts(schemas):
    from planner_client import cli

    request = schemas["PlanRequest"]["properties"]
    assert request["search"]["enum"] == cli.SEARCHES
    assert request["algorithm"]["enum"] == cli.ALGORITHMS


# --- models ---

RESULT = {"feasible": False, "path": [[0, 0], [1, 1]], "headings": [0.7], "waypoints": [],
          "length": 1.41, "fitness": 3.0,
          "metrics": {"min_clearance": 0.1, "max_curvature": 0.5, "bending_energy": 0,
                      "curvature_bound": 0.25},
          "violations": [{"constraint": "curvature", "amount": 0.25,
                          "detail": "max curvature 0.5 exceeds 1/4"}],
          "convergence": [3.0], "timing": {"total_s": 0.1, "optimize_s": 0.05, "queued_s": 0},
          "optimality": {"status": "lower_bound", "detail": None, "shortest_length": 1.41,
                         "dubins_length": 2.5, "lower_bound": 2.5, "length_ratio": 0.564,
                         "path": [[0, 0], [1, 1]]},
          "algorithm": "gwo-woa", "search": "route", "seed": 1, "nodes": 3, "iterations": 10,
          "evaluations": 100, "cut_short": None}


def test_a_result_reads_its_violations_bound_and_lower_bounds():
    result = PlanResult.from_dict(RESULT)
    assert result.violations == [Violation("curvature", 0.25, "max curvature 0.5 exceeds 1/4")]
    assert result.metrics.curvature_bound == 0.25
    assert (result.optimality.dubins_length, result.optimality.lower_bound) == (2.5, 2.5)
    assert result.optimality.status == "lower_bound"


def test_a_result_of_an_older_server_still_reads():
    older = {k: v for k, v in RESULT.items() if k != "violations"}
    older["metrics"] = {k: v for k, v in RESULT["metrics"].items() if k != "curvature_bound"}
    older["optimality"] = {k: v for k, v in RESULT["optimality"].items()
                           if k not in ("dubins_length", "lower_bound")}
    result = PlanResult.from_dict(older)
    assert result.violations == [] and result.metrics.curvature_bound is None
    assert result.optimality.lower_bound is None


def test_a_map_round_trips_and_leaves_free_headings_out():
    area = Map(start=(20, 80), goal=(80, 20), bounds={"x_min": 0, "x_max": 100, "y_min": 0,
                                                      "y_max": 100},
               start_heading=0.5, min_turning_radius=2.0)
    data = area.to_dict()
    assert data["start"] == [20, 80] and data["start_heading"] == 0.5
    assert "goal_heading" not in data and "grid" not in data
    assert data["min_turning_radius"] == 2.0
    assert Map.from_dict(data) == area
    assert request_body(area, settings={"seed": 1}) == {"map": data, "settings": {"seed": 1}}


# --- SVG ---

def arrow(root: ET.Element, name: str) -> tuple[float, float, float, float] | None:
    groups = [g for g in root.iter(f"{SVG}g") if g.get("class") == f"{name}-heading"]
    if not groups:
        return None
    (line,) = groups[0].iter(f"{SVG}line")
    return tuple(float(line.get(k)) for k in ("x1", "y1", "x2", "y2"))


def test_the_svg_draws_heading_arrows_pointing_their_way():
    area = {**field_map(CASE1_OBSTACLES), "start_heading": 0.0, "goal_heading": math.pi / 2}
    root = ET.fromstring(render_svg(area))
    x1, y1, x2, y2 = arrow(root, "start")
    assert (x1, y1) == (20, 20) and x2 > x1 and y2 == pytest.approx(y1)  # east, at (20, 80)
    x1, y1, x2, y2 = arrow(root, "goal")
    # North on the map is up in the picture: SVG y falls.
    assert (x1, y1) == (80, 80) and y2 < y1 and x2 == pytest.approx(x1)


def test_the_svg_has_no_arrow_without_a_heading_and_says_the_curvature_verdict():
    root = ET.fromstring(render_svg(field_map(CASE1_OBSTACLES), RESULT))
    assert arrow(root, "start") is None and arrow(root, "goal") is None
    (polyline,) = root.iter(f"{SVG}polyline")
    title = polyline.find(f"{SVG}title").text
    assert "over the bound 0.25" in title and "curvature violated by 0.25" in title


# --- the command line against a real server ---

def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planner_client", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.fixture
def map_file(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"map": field_map(CASE1_OBSTACLES), "settings": {"seed": 3}}))
    return path


def test_cli_rejects_a_heading_that_is_not_a_finite_number(map_file):
    for option, value in (("--start-heading", "nan"), ("--goal-heading", "inf"),
                          ("--turning-radius", "north")):
        run = cli("plan", str(map_file), option, value)
        assert run.returncode == 2 and option in run.stderr, run.stderr


def test_cli_reports_a_negative_turning_radius_at_its_field(live, map_file):
    run = cli("plan", str(map_file), "--url", live.url, "--turning-radius", "-1")
    assert run.returncode == 1
    assert "INVALID_REQUEST" in run.stderr and "map.min_turning_radius" in run.stderr


# Through the planner: the result's pose keys, headings and curvature kept.

@pytest.mark.parametrize("mode", [[], ["--job"]])
def test_cli_sends_the_pose_and_draws_its_arrows(live, map_file, tmp_path, mode):
    out, svg = tmp_path / "result.json", tmp_path / "path.svg"
    # A negative heading after its option is a value, not an option.
    run = cli("plan", str(map_file), "--url", live.url, "--start-heading", "0",
              "--goal-heading", str(-math.pi / 2), "--turning-radius", "5", "--out", str(out),
              "--svg", str(svg), *mode)
    assert run.returncode in (0, 2), run.stderr
    result = json.loads(out.read_text())
    assert result["metrics"]["curvature_bound"] == pytest.approx(0.2)
    assert result["optimality"]["dubins_length"] is not None
    assert run.returncode == 0 and result["feasible"], run.stderr
    path = result["path"]
    assert abs(math.atan2(path[1][1] - path[0][1], path[1][0] - path[0][0])) <= 1e-3
    root = ET.parse(svg).getroot()
    assert arrow(root, "start") is not None and arrow(root, "goal") is not None


def test_the_client_plans_a_map_model_with_a_pose(live):
    area = Map.from_dict({**field_map(CASE1_OBSTACLES), **HEADINGS})
    with PlannerClient(live.url) as client:
        result = client.plan(area, settings={"seed": 3})
        job = client.wait(client.submit(area, settings={"seed": 3}).id)
    assert result.metrics.curvature_bound == pytest.approx(0.2)
    assert result.optimality.lower_bound >= result.optimality.shortest_length
    assert result.feasible == (result.violations == [])
    assert job.request["map"]["min_turning_radius"] == 5.0
    assert job.result.path == result.path
