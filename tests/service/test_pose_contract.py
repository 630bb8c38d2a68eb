"""Headings and a turning radius over HTTP: each 422 at its field, and results that keep them."""

from __future__ import annotations

import json
import math

import anyio
import pytest

from planner.dubins import dubins_from_point, dubins_shortest, dubins_to_point
from service.schemas import Job, PlanResult
from tests.maps import CASE1_OBSTACLES, field_map

pytestmark = pytest.mark.anyio

SMALL = {"population": 30, "iterations": 60, "seed": 5}
# Poses are planned well at default settings: population and iterations left alone.
DEFAULT = {"seed": 3}
CONSTRAINTS = {"collision", "bounds", "curvature", "start_heading", "goal_heading"}
HEADING_TOL = 1e-3
CURVATURE_RTOL = 1e-3


def body(settings: dict | None = None, area: dict | None = None, **map_fields) -> dict:
    area = dict(area or field_map(CASE1_OBSTACLES))
    area.update(map_fields)
    return {"map": area, "settings": dict(SMALL if settings is None else settings)}


def raw(request: dict, field: str, token: str) -> dict:
    """``request`` as JSON text with the map's ``field`` set to a bare token (NaN, Infinity),
    which json.dumps would not write for a finite placeholder."""
    text = json.dumps(request).replace(f'"{field}": 12345.0', f'"{field}": {token}')
    assert token in text, text
    return {"content": text, "headers": {"content-type": "application/json"}}


def placeholder(field: str) -> dict:
    return body(**{field: 12345.0})


BAD = [
    ("NaN start heading", raw(placeholder("start_heading"), "start_heading", "NaN"),
     "start_heading"),
    ("infinite goal heading", raw(placeholder("goal_heading"), "goal_heading", "Infinity"),
     "goal_heading"),
    ("minus infinite start heading",
     raw(placeholder("start_heading"), "start_heading", "-Infinity"), "start_heading"),
    ("string start heading", {"json": body(start_heading="1.57")}, "start_heading"),
    ("string goal heading", {"json": body(goal_heading="north")}, "goal_heading"),
    ("boolean goal heading", {"json": body(goal_heading=True)}, "goal_heading"),
    ("heading as a list", {"json": body(start_heading=[0.0])}, "start_heading"),
    ("negative turning radius", {"json": body(min_turning_radius=-1.0)}, "min_turning_radius"),
    ("NaN turning radius", raw(placeholder("min_turning_radius"), "min_turning_radius", "NaN"),
     "min_turning_radius"),
    ("infinite turning radius",
     raw(placeholder("min_turning_radius"), "min_turning_radius", "Infinity"),
     "min_turning_radius"),
    ("string turning radius", {"json": body(min_turning_radius="5")}, "min_turning_radius"),
    ("null turning radius", {"json": body(min_turning_radius=None)}, "min_turning_radius"),
]


@pytest.mark.parametrize("endpoint", ["/v1/plan", "/v1/jobs"])
@pytest.mark.parametrize(("case", "kwargs", "field"), BAD, ids=[b[0] for b in BAD])
async def test_a_bad_pose_is_422_at_its_field(client, endpoint, case, kwargs, field):
    r = await client.post(endpoint, **kwargs)
    assert r.status_code == 422, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    problem = r.json()
    assert problem["code"] == "INVALID_REQUEST", problem
    assert [e["loc"] for e in problem["errors"]] == [["body", "map", field]], problem["errors"]


def direction(a: list[float], b: list[float]) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def angle_error(angle: float, heading: float) -> float:
    """The unsigned angle between two directions, modulo 2 pi."""
    return abs(math.remainder(angle - heading, 2 * math.pi))


def menger_curvatures(path: list[list[float]]) -> list[float]:
    """4 * area / (|ab| |bc| |ca|) of each consecutive triple (0 where two points coincide,
    as the planner counts it), computed here rather than trusted from the result."""
    out = []
    for (ax, ay), (bx, by), (cx, cy) in zip(path, path[1:], path[2:], strict=False):
        ab, bc, ca = math.dist((ax, ay), (bx, by)), math.dist((bx, by), (cx, cy)), \
            math.dist((cx, cy), (ax, ay))
        cross = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        out.append(0.0 if min(ab, bc, ca) < 1e-12 else 2 * abs(cross) / (ab * bc * ca))
    return out


def turn_angles(path: list[list[float]]) -> list[float]:
    """The angle each vertex turns by, 0 straight on to pi for a reversal (zero-length
    segments left out)."""
    steps = [(bx - ax, by - ay) for (ax, ay), (bx, by) in zip(path, path[1:], strict=False)
             if math.hypot(bx - ax, by - ay) > 1e-12]
    return [math.atan2(abs(ux * vy - uy * vx), ux * vx + uy * vy)
            for (ux, uy), (vx, vy) in zip(steps, steps[1:], strict=False)]


def drivable_faults(path: list[list[float]], radius: float) -> list[str]:
    """Why a forward vehicle of that turning radius could not follow the polyline. Menger
    curvature alone misses a cusp: three collinear points that double back have none."""
    faults = []
    bound = 1 / radius
    worst = max(menger_curvatures(path), default=0.0)
    if worst > bound * (1 + CURVATURE_RTOL):
        faults.append(f"Menger curvature {worst:.6g} over the bound {bound:.6g}")
    sharpest = max(turn_angles(path), default=0.0)
    if sharpest > math.pi / 2:
        faults.append(f"a vertex turns by {sharpest:.4f} rad: the path doubles back")
    return faults


def check_result(result: dict) -> PlanResult:
    """The result fits the response model, carries the pose keys, and its verdict and
    violations agree."""
    model = PlanResult.model_validate(result)
    assert "violations" in result and "curvature_bound" in result["metrics"]
    assert {"dubins_length", "lower_bound"} <= result["optimality"].keys()
    assert result["feasible"] == (result["violations"] == []), result["violations"]
    for v in result["violations"]:
        assert v["constraint"] in CONSTRAINTS and v["amount"] > 0 and v["detail"], v
    o = result["optimality"]
    known = [b for b in (o["shortest_length"], o["dubins_length"]) if b is not None]
    assert o["lower_bound"] == (max(known) if known else None)
    if o["lower_bound"]:
        assert o["length_ratio"] == pytest.approx(result["length"] / o["lower_bound"])
        # A lower bound: no feasible path is shorter, but for the slack of a polyline's
        # chords under a Dubins arc and the tolerances on curvature and headings.
        if result["feasible"]:
            assert result["length"] >= o["lower_bound"] * (1 - 1e-2)
    return model


async def test_a_map_without_poses_answers_today_s_result_with_the_new_keys(client):
    r = await client.post("/v1/plan", json=body())
    assert r.status_code == 200, r.text
    result = r.json()
    check_result(result)
    assert result["feasible"] and result["violations"] == []
    assert result["metrics"]["curvature_bound"] is None
    o = result["optimality"]
    assert o["dubins_length"] is None and o["status"] == "exact"
    assert o["lower_bound"] == o["shortest_length"]


async def test_null_headings_and_a_zero_radius_are_the_map_without_poses(client):
    plain = (await client.post("/v1/plan", json=body())).json()
    spelled = await client.post("/v1/plan", json=body(start_heading=None, goal_heading=None,
                                                      min_turning_radius=0))
    assert spelled.status_code == 200, spelled.text
    assert spelled.json()["path"] == plain["path"]


async def test_a_posed_job_keeps_its_fields_in_its_request_and_result(client):
    request = body(start_heading=0.0, goal_heading=-math.pi / 2, min_turning_radius=5.0)
    r = await client.post("/v1/jobs", json=request)
    assert r.status_code == 202, r.text
    job = r.json()
    area = job["request"]["map"]
    assert (area["start_heading"], area["goal_heading"], area["min_turning_radius"]) == (
        0.0, -math.pi / 2, 5.0)
    done = await wait_job(client, job["id"])
    Job.model_validate(done)
    assert done["status"] == "succeeded", done
    result = done["result"]
    check_result(result)
    assert result["metrics"]["curvature_bound"] == pytest.approx(1 / 5.0)


async def wait_job(client, job_id: str) -> dict:
    for _ in range(1200):
        job = (await client.get(f"/v1/jobs/{job_id}")).json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
        await anyio.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish: {job}")


# --- what the planner makes of them ---

POSED = [
    # (case, start heading, goal heading, turning radius)
    ("headings only", 0.0, -math.pi / 2, 0.0),
    ("radius only", None, None, 5.0),
    ("both headings and a radius", 0.0, -math.pi / 2, 5.0),
    ("start heading and a radius (pose to point)", math.pi / 2, None, 4.0),
    ("goal heading and a radius (point to pose)", None, 0.0, 4.0),
    # A heading past 2 pi is read modulo 2 pi.
    ("a heading of several turns", 4 * math.pi, 3 * math.pi / 2 + 2 * math.pi, 3.0),
]


@pytest.mark.parametrize(("case", "start_heading", "goal_heading", "radius"), POSED,
                         ids=[p[0] for p in POSED])
async def test_a_feasible_posed_path_leaves_and_arrives_along_its_headings_and_turns_wide(
        client, case, start_heading, goal_heading, radius):
    request = body(DEFAULT, start_heading=start_heading, goal_heading=goal_heading,
                   min_turning_radius=radius)
    r = await client.post("/v1/plan", json=request)
    assert r.status_code == 200, r.text
    result = r.json()
    check_result(result)
    assert result["feasible"], result["violations"]
    path = result["path"]
    assert path[0] == [20, 80] and path[-1] == [80, 20]
    if start_heading is not None:
        assert angle_error(direction(path[0], path[1]), start_heading) <= HEADING_TOL
    if goal_heading is not None:
        assert angle_error(direction(path[-2], path[-1]), goal_heading) <= HEADING_TOL
    o = result["optimality"]
    if radius > 0:
        bound = 1 / radius
        assert result["metrics"]["curvature_bound"] == pytest.approx(bound)
        assert drivable_faults(path, radius) == []
        assert result["metrics"]["max_curvature"] <= bound * (1 + CURVATURE_RTOL)
        assert o["status"] in ("exact", "lower_bound")
        if start_heading is not None or goal_heading is not None:
            assert o["dubins_length"] == pytest.approx(
                dubins_length((20, 80), start_heading, (80, 20), goal_heading, radius),
                rel=1e-9)
            assert o["dubins_length"] >= math.dist((20, 80), (80, 20))
        else:
            assert o["dubins_length"] is None
    else:
        assert result["metrics"]["curvature_bound"] is None and o["dubins_length"] is None


def dubins_length(start, start_heading, goal, goal_heading, radius: float) -> float:
    """The planner's own exact Dubins length (checked against OMPL in tests/unit) for the
    poses given: the result must report that very number."""
    if start_heading is not None and goal_heading is not None:
        return dubins_shortest((*start, start_heading), (*goal, goal_heading), radius).length
    if start_heading is not None:
        return dubins_to_point((*start, start_heading), goal, radius)
    return dubins_from_point(start, (*goal, goal_heading), radius)


def walled(start: tuple[float, float], goal: tuple[float, float]) -> dict:
    return field_map([], start=start, goal=goal, robot_radius=0.0)


# Poses no path of that radius can join: never a false "feasible": true.
UNREACHABLE = [
    # Facing the wall 2 units away with a radius of 10: any turn away leaves the bounds.
    ("heading into a wall closer than the radius",
     walled((2.0, 50.0), (60.0, 50.0)), math.pi, None, 10.0),
    # A U-turn in a corridor 6 wide (y 47..53) with a radius of 10: it needs 20.
    ("U-turn in a corridor narrower than twice the radius",
     {**field_map([], start=(20.0, 50.0), goal=(10.0, 50.0), robot_radius=0.0,
                  bounds=(0.0, 100.0, 47.0, 53.0))}, 0.0, math.pi, 10.0),
]


@pytest.mark.parametrize(("case", "area", "start_heading", "goal_heading", "radius"),
                         UNREACHABLE, ids=[u[0] for u in UNREACHABLE])
async def test_unreachable_poses_answer_infeasible_with_the_reason(
        client, case, area, start_heading, goal_heading, radius):
    request = body(DEFAULT, area, start_heading=start_heading, goal_heading=goal_heading,
                   min_turning_radius=radius)
    r = await client.post("/v1/plan", json=request)
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["feasible"] is False, (
        f"a false feasible: true; the path itself: {drivable_faults(result['path'], radius)}")
    check_result(result)
    assert result["violations"], "an infeasible result names what it breaks"
    assert result["optimality"]["status"] != "exact"
