"""The API over HTTP (httpx on the ASGI app, real process pool): plans, jobs, bad inputs."""

from __future__ import annotations

import json
from datetime import datetime

import anyio
import httpx
import pytest

from service.app import create_app
from service.schemas import AlgorithmSettings
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.service.conftest import wait_ready

pytestmark = pytest.mark.anyio

SMALL = {"population": 30, "iterations": 60, "seed": 5}
LONG = {**LONG_JOB, "seed": 1}


def body(**overrides) -> dict:
    request = {"map": field_map(CASE1_OBSTACLES), "settings": dict(SMALL)}
    request.update(overrides)
    return request


async def test_plan_returns_a_feasible_smoothed_path(client):
    r = await client.post("/v1/plan", json=body())
    assert r.status_code == 200, r.text
    result = r.json()
    assert result["feasible"] is True
    assert result["path"][0] == [20, 80] and result["path"][-1] == [80, 20]
    assert result["length"] > 84.85
    assert result["timing"]["queued_s"] >= 0 and result["seed"] == 5
    again = (await client.post("/v1/plan", json=body())).json()
    assert again["path"] == result["path"]


async def test_a_sync_plan_keeps_a_time_limit_below_the_queueing_grace(client):
    """/v1/plan ran every plan at least 0.05 s (the moment a plan that queued past its
    limit gets), so a limit below it was ignored where /v1/jobs kept it."""
    request = body(settings={**SMALL, "iterations": 2000, "stall_iterations": 0,
                             "time_limit_s": 0.001})
    planned = (await client.post("/v1/plan", json=request)).json()
    queued = (await client.post("/v1/jobs", json=request)).json()
    job = (await client.get(f"/v1/jobs/{queued['id']}", params={"wait": 30})).json()
    # The route search alone takes about a millisecond; 0.05 s ran over a hundred.
    for result in (planned, job["result"]):
        assert result["cut_short"] == "time_limit" and result["iterations"] <= 10


@pytest.mark.parametrize("algorithm", ["gwo", "woa", "pso"])
@pytest.mark.parametrize("search", ["1d", "2d"])
async def test_every_algorithm_and_search(client, algorithm, search):
    r = await client.post("/v1/plan", json=body(algorithm=algorithm, search=search))
    assert r.status_code == 200, r.text
    assert r.json()["algorithm"] == algorithm and r.json()["search"] == search


def raw(text: str) -> dict:
    return {"content": text, "headers": {"content-type": "application/json"}}


BAD = [
    ("malformed json", raw('{"map": '), 400, "INVALID_JSON", None),
    ("wrong type", {"json": body(settings={"population": "many"})}, 422, "INVALID_REQUEST",
     ["body", "settings", "population"]),
    ("NaN", raw(json.dumps(body()).replace('"robot_radius": 0.5', '"robot_radius": NaN')),
     422, "INVALID_REQUEST", ["body", "map", "robot_radius"]),
    ("infinite", raw(json.dumps(body()).replace("[20.0, 80.0]", "[Infinity, 80.0]")), 422,
     "INVALID_REQUEST", ["body", "map", "start", 0]),
    ("negative radius", {"json": body(map=field_map([(50, 50, -1)]))}, 422, "INVALID_REQUEST",
     ["body", "map", "obstacles", 0, "r"]),
    ("empty bounds", {"json": body(map=field_map(bounds=(0, 0, 0, 100)))}, 422, "INVALID_MAP",
     ["body", "map", "bounds"]),
    ("inverted bounds", {"json": body(map=field_map(bounds=(100, 0, 0, 100)))}, 422,
     "INVALID_MAP", ["body", "map", "bounds"]),
    ("start occupied", {"json": body(map=field_map([(21, 80, 2)]))}, 422, "START_OCCUPIED",
     ["body", "map", "start"]),
    ("goal outside", {"json": body(map=field_map(goal=(80, 120)))}, 422, "GOAL_OUTSIDE_MAP",
     ["body", "map", "goal"]),
    ("unknown algorithm", {"json": body(algorithm="aco")}, 422, "INVALID_PLANNER",
     ["body", "algorithm"]),
    ("unknown search", {"json": body(search="3d")}, 422, "INVALID_PLANNER", ["body", "search"]),
    ("setting out of range", {"json": body(settings={"population": 1})}, 422,
     "INVALID_REQUEST", ["body", "settings", "population"]),
    ("unknown setting", {"json": body(settings={"populaton": 10})}, 422, "INVALID_REQUEST",
     ["body", "settings", "populaton"]),
    ("missing map", {"json": {"algorithm": "gwo"}}, 422, "INVALID_REQUEST", ["body", "map"]),
    ("over a limit", {"json": body(map=field_map([(1, 1, 0.1)] * 501))}, 422, "LIMIT_EXCEEDED",
     ["body", "map", "obstacles"]),
    ("body not an object", raw("[1, 2]"), 422, "INVALID_REQUEST", None),
    ("too many samples", {"json": body(settings={"population": 2000, "nodes": 50,
                                                 "samples_per_segment": 200})}, 422,
     "LIMIT_EXCEEDED", ["body", "settings"]),
    ("too many samples, auto nodes", {"json": body(settings={"population": 2000,
                                                             "samples_per_segment": 200})},
     422, "LIMIT_EXCEEDED", ["body", "settings"]),
]


@pytest.mark.parametrize(("case", "kwargs", "status", "code", "loc"), BAD, ids=[b[0] for b in BAD])
async def test_bad_input_gets_a_clear_4xx(client, case, kwargs, status, code, loc):
    r = await client.post("/v1/plan", **kwargs)
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    problem = r.json()
    assert problem["code"] == code and problem["status"] == status and problem["detail"]
    if loc is not None:
        assert loc in [e["loc"] for e in problem["errors"]]


@pytest.mark.parametrize("name", ["algorithm", "search", "progress_path"])
async def test_a_request_field_sent_among_the_settings_is_told_where_it_belongs(client, name):
    r = await client.post("/v1/plan", json=body(settings={name: "gwo"}))
    assert r.status_code == 422, r.text
    error = next(e for e in r.json()["errors"] if e["loc"] == ["body", "settings", name])
    assert "a field of the request itself, beside map and settings" in error["msg"]


async def test_a_turning_radius_past_a_million_maps_is_a_422_at_its_field(client):
    m = {**field_map(), "start_heading": 0.0, "min_turning_radius": 1e9}
    r = await client.post("/v1/plan", json=body(map=m))
    assert r.status_code == 422 and r.json()["code"] == "INVALID_MAP", r.text
    assert ["body", "map", "min_turning_radius"] in [e["loc"] for e in r.json()["errors"]]


async def test_sync_budget_points_to_jobs(client):
    r = await client.post("/v1/plan", json=body(settings={"population": 1000,
                                                          "iterations": 1000}))
    assert r.status_code == 422 and r.json()["code"] == "SYNC_BUDGET_EXCEEDED"
    assert "/v1/jobs" in r.json()["detail"]


async def test_body_too_large_is_413(client):
    r = await client.post("/v1/plan", content=b"{" + b" " * 300_000 + b"}",
                          headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.json()["code"] == "PAYLOAD_TOO_LARGE"


async def test_unknown_job_and_route(client):
    r = await client.get("/v1/jobs/nope")
    assert r.status_code == 404 and r.json()["code"] == "JOB_NOT_FOUND"
    assert (await client.delete("/v1/jobs/nope")).status_code == 404
    assert (await client.get("/v1/jobs/nope/events")).status_code == 404
    assert (await client.get("/v2/plan")).json()["code"] == "NOT_FOUND"


async def test_an_unknown_job_s_id_is_echoed_cut_to_200_characters(client):
    """The 404 echoed the whole id: 60 kB of answer for 60 kB of path. (A path that long is
    now 431 with the headers; 10 kB is within that limit.)"""
    long_id = "a" * 10_000
    for method, path in (("GET", f"/v1/jobs/{long_id}"), ("DELETE", f"/v1/jobs/{long_id}"),
                         ("GET", f"/v1/jobs/{long_id}/events")):
        r = await client.request(method, path)
        assert r.status_code == 404 and r.json()["code"] == "JOB_NOT_FOUND"
        detail = r.json()["detail"]
        assert "a" * 200 in detail and "a" * 201 not in detail and len(r.content) < 1_000


async def test_job_lifecycle_over_http(client):
    r = await client.post("/v1/jobs", json=body())
    assert r.status_code == 202
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}"
    assert job["status"] in ("queued", "running")
    for _ in range(200):
        job = (await client.get(r.headers["location"])).json()
        if job["status"] == "succeeded":
            break
        await anyio.sleep(0.05)
    assert job["status"] == "succeeded" and job["result"]["feasible"]
    assert job["progress"]["iteration"] == SMALL["iterations"]
    listed = (await client.get("/v1/jobs", params={"limit": 5})).json()["jobs"]
    assert job["id"] in [j["id"] for j in listed]
    done = (await client.get("/v1/jobs", params={"status": "succeeded"})).json()["jobs"]
    assert job["id"] in [j["id"] for j in done]
    assert all(j["status"] == "succeeded" for j in done)
    assert (await client.get("/v1/jobs", params={"status": "bogus"})).status_code == 422


async def test_a_resume_past_the_last_event_is_422_naming_the_header(client):
    """Last-Event-ID beyond the log's last id was a 200 that sent nothing and ended without
    the final event (a running job's stream skipped the events up to it)."""
    job_id = (await client.post("/v1/jobs", json=body())).json()["id"]
    url = f"/v1/jobs/{job_id}/events"
    history = (await client.get(url)).text  # the whole stream, once the job has ended
    last = max(int(line[3:]) for line in history.splitlines() if line.startswith("id:"))
    for beyond in (last + 1, 100_000, 99999999999999999999999):
        r = await client.get(url, headers={"Last-Event-ID": str(beyond)})
        assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"
        problem = r.json()
        assert problem["code"] == "INVALID_REQUEST" and problem["errors"][0]["loc"] == [
            "header", "Last-Event-ID"]
        assert "Last-Event-ID" in problem["detail"] and f"id {last}" in problem["detail"]
    rest = await client.get(url, headers={"Last-Event-ID": str(last - 1)})
    assert rest.status_code == 200 and rest.text.count("id:") == 1 and "event: result" in rest.text
    at_end = await client.get(url, headers={"Last-Event-ID": str(last)})
    assert at_end.status_code == 200 and "id:" not in at_end.text
    running = (await client.post("/v1/jobs", json=body(settings=LONG))).json()["id"]
    try:
        with anyio.fail_after(30):
            while (await client.get(f"/v1/jobs/{running}")).json()["progress"] is None:
                await anyio.sleep(0.02)
        with anyio.fail_after(5):  # it was a stream that waited for the job's end
            r = await client.get(f"/v1/jobs/{running}/events",
                                 headers={"Last-Event-ID": "100000"})
        assert r.status_code == 422 and r.json()["code"] == "INVALID_REQUEST"
        assert (await client.get(f"/v1/jobs/{running}")).json()["status"] == "running"
    finally:
        await client.delete(f"/v1/jobs/{running}")


async def test_cancel_a_queued_job_at_once(client):
    long = body(settings={"population": 200, "iterations": 10_000, "seed": 1,
                                   "stall_iterations": 0})
    running = [(await client.post("/v1/jobs", json=long)).json()["id"] for _ in range(2)]
    for job_id in running:  # both workers have reported an iteration: a best path exists
        with anyio.fail_after(30):
            while (await client.get(f"/v1/jobs/{job_id}")).json()["progress"] is None:
                await anyio.sleep(0.02)
    queued = (await client.post("/v1/jobs", json=long)).json()
    assert queued["status"] == "queued"
    cancelled = (await client.delete(f"/v1/jobs/{queued['id']}")).json()
    assert cancelled["status"] == "cancelled" and cancelled["error"]["code"] == "CANCELLED"
    for job_id in running:
        r = (await client.delete(f"/v1/jobs/{job_id}")).json()
        assert r["status"] == "cancelled"
        assert r["result"]["cut_short"] == "stopped"  # the best path so far is kept


async def test_queue_limit_answers_429_with_retry_after(client):
    long = body(settings={"population": 200, "iterations": 10_000, "seed": 1,
                                   "stall_iterations": 0})
    ids = []
    try:
        for _ in range(20):
            r = await client.post("/v1/jobs", json=long)
            if r.status_code == 429:
                break
            ids.append(r.json()["id"])
        assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
        assert int(r.headers["retry-after"]) >= 1
        assert len(ids) == 2 + 8  # two running, eight queued
    finally:
        for job_id in ids:
            await client.delete(f"/v1/jobs/{job_id}")


async def test_catalog_health_and_metrics(client):
    assert (await client.post("/v1/plan", json=body())).status_code == 200
    cat = (await client.get("/v1/algorithms")).json()
    assert cat["algorithms"] == ["gwo-woa", "gwo", "woa", "pso"]
    population = next(s for s in cat["settings"] if s["name"] == "population")
    assert population["default"] == 50 and population["minimum"] == 2
    # The maxima are what this service takes (its limits), not the model's own bounds.
    maxima = {s["name"]: s["maximum"] for s in cat["settings"]}
    for name in ("population", "iterations", "nodes", "samples_per_segment"):
        assert maxima[name] == cat["limits"][f"max_{name}"], name
    model = AlgorithmSettings.model_json_schema()["properties"]["population"]["maximum"]
    assert maxima["population"] < model
    assert cat["limits"]["max_obstacles"] == 500
    assert (await client.get("/healthz")).json() == {"status": "ok"}
    assert (await client.get("/readyz")).json()["workers"] == 2
    text = (await client.get("/metrics")).text
    assert 'planner_jobs_total{status="succeeded"}' in text
    assert "planner_queue_depth" in text and "planner_busy_workers" in text
    assert 'route="/v1/plan"' in text


async def test_openapi_is_generated_from_the_models(client):
    spec = (await client.get("/openapi.json")).json()
    assert "PlanRequest" in spec["components"]["schemas"]
    assert "/v1/jobs/{job_id}/events" in spec["paths"]


async def test_finished_jobs_are_forgotten_after_their_retention_time(anyio_backend):
    app = create_app(ServiceSettings(workers=1, jobs={"job_ttl_s": 0.3}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            job = (await c.post("/v1/jobs", json=body())).json()
            for _ in range(100):
                if (await c.get(f"/v1/jobs/{job['id']}")).json()["status"] == "succeeded":
                    break
                await anyio.sleep(0.05)
            seen_gone = False
            for _ in range(40):
                if (await c.get(f"/v1/jobs/{job['id']}")).status_code == 404:
                    seen_gone = True
                    break
                await anyio.sleep(0.05)
            assert seen_gone


async def test_a_listing_by_id_gives_the_callers_jobs_in_the_order_asked(client_as):
    alice, bob = client_as("alice"), client_as("bob")
    mine = [(await alice.post("/v1/jobs", json=body())).json()["id"] for _ in range(3)]
    theirs = (await bob.post("/v1/jobs", json=body())).json()["id"]
    asked = [mine[2], theirs, "unknown", mine[0], mine[1]]
    r = await alice.get("/v1/jobs", params={"id": asked})
    assert r.status_code == 200 and r.json()["next_before"] is None
    assert [j["id"] for j in r.json()["jobs"]] == [mine[2], mine[0], mine[1]]
    assert [j["id"] for j in (await alice.get("/v1/jobs", params={"id": asked, "limit": 2})
                              ).json()["jobs"]] == [mine[2], mine[0]]
    listed = (await bob.get("/v1/jobs", params={"id": asked})).json()["jobs"]
    assert [j["id"] for j in listed] == [theirs]
    for job_id in mine:
        await alice.get(f"/v1/jobs/{job_id}", params={"wait": 30})
    cancelled = (await alice.post("/v1/jobs", json=body(settings=LONG))).json()["id"]
    assert (await alice.delete(f"/v1/jobs/{cancelled}")).json()["status"] == "cancelled"
    done = (await alice.get("/v1/jobs", params={"id": [*mine, cancelled],
                                                "status": "succeeded"})).json()
    assert [j["id"] for j in done["jobs"]] == mine
    created = {j["id"]: j["created_at"] for j in (await alice.get("/v1/jobs")).json()["jobs"]}
    # Between the second and the third (created_at rounds to the microsecond).
    before = sum(datetime.fromisoformat(created[j]).timestamp() for j in mine[1:]) / 2
    older = (await alice.get("/v1/jobs", params={"id": mine, "before": before})).json()
    assert [j["id"] for j in older["jobs"]] == mine[:2]
    # Every job named is listed, not the 50 a listing of recent jobs gives by default.
    many = (await alice.get("/v1/jobs", params={"id": [*mine * 30]})).json()["jobs"]
    assert len(many) == 90
    r = await alice.get("/v1/jobs", params={"id": [f"j{k}" for k in range(101)]})
    assert r.status_code == 422 and r.json()["errors"][0]["loc"] == ["query", "id"]


async def test_each_client_sees_only_its_own_jobs(client_as):
    alice, bob, nobody = client_as("alice"), client_as("bob"), client_as(None)
    job = (await alice.post("/v1/jobs", json=body())).json()
    assert (await alice.get(f"/v1/jobs/{job['id']}")).status_code == 200
    for method, path in (("GET", ""), ("GET", "/events"), ("DELETE", "")):
        r = await bob.request(method, f"/v1/jobs/{job['id']}{path}")
        assert r.status_code == 404 and r.json()["code"] == "JOB_NOT_FOUND", (method, path)
        r = await nobody.request(method, f"/v1/jobs/{job['id']}{path}")
        assert r.status_code == 401 and r.json()["code"] == "UNAUTHORIZED", (method, path)
    listed = (await bob.get("/v1/jobs", params={"limit": 1000})).json()["jobs"]
    assert job["id"] not in [j["id"] for j in listed]
    listed = (await alice.get("/v1/jobs")).json()["jobs"]
    assert listed[0]["id"] == job["id"]  # her newest (the app is shared with other tests)
    done = (await alice.delete(f"/v1/jobs/{job['id']}")).json()
    assert done["status"] in ("succeeded", "cancelled")
