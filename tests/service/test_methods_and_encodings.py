"""Methods, content codings and number fields at the HTTP edge: 405 with ``Allow`` for a
method a path does not take, HEAD on every GET route, compressed bodies refused as 415,
numbers never read from strings, and an out-of-range number located in the map."""

from __future__ import annotations

import gzip
import json
from collections.abc import AsyncIterator

import anyio
import httpx
import pytest

from service.app import create_app
from service.settings import ServiceSettings
from tests.maps import field_map
from tests.service.conftest import problem_of, wait_ready

pytestmark = pytest.mark.anyio
JSON = {"content-type": "application/json"}


def plan_body() -> dict:
    return {"map": field_map([(50, 50, 10)]),
            "settings": {"population": 10, "iterations": 10, "nodes": 4, "seed": 1}}


@pytest.fixture(scope="module")
async def client(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    app = create_app(ServiceSettings(workers=1, access={"rate_limit_per_s": 0}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app, raise_app_exceptions=False)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c


@pytest.mark.parametrize(("method", "path", "allow"), [
    ("PUT", "/v1/algorithms", "GET, HEAD"),
    ("PATCH", "/v1/jobs/0123", "GET, DELETE, HEAD"),
    ("PUT", "/v1/plan", "POST"),
    ("GET", "/v1/plan", "POST"),
    ("DELETE", "/healthz", "GET, HEAD"),
    ("POST", "/v1/jobs/0123/events", "GET, HEAD"),
    ("GET", "/v1/jobs/batch", "POST"),  # not the job "batch", which answered 404
    ("DELETE", "/v1/jobs/batch", "POST"),
])
async def test_a_method_the_path_does_not_take_is_405_with_allow(client, method, path, allow):
    # A body and a JSON type make no difference: the method is wrong before the body is.
    r = await client.request(method, path, content=json.dumps(plan_body()), headers=JSON)
    body = problem_of(r, 405, "METHOD_NOT_ALLOWED")
    assert r.headers["allow"] == allow
    assert method in body["detail"] and allow in body["detail"]


async def test_a_put_without_a_body_type_is_405_not_415(client):
    problem_of(await client.put("/v1/algorithms", content=b"x"), 405, "METHOD_NOT_ALLOWED")


async def test_an_unknown_path_stays_404_whatever_the_method(client):
    for method in ("GET", "PUT", "PATCH", "HEAD"):
        r = await client.request(method, "/v1/nowhere", content=b"x")
        assert r.status_code == 404, (method, r.text)


@pytest.mark.parametrize("path", ["/healthz", "/v1/algorithms", "/openapi.json", "/v1/jobs"])
async def test_head_answers_as_get_without_the_body(client, path):
    got, head = await client.get(path), await client.head(path)
    assert head.status_code == got.status_code == 200
    assert head.content == b""
    assert head.headers["content-type"] == got.headers["content-type"]


async def test_head_on_an_event_stream_ends_after_its_headers(client):
    job = (await client.post("/v1/jobs", json=plan_body())).json()
    with anyio.fail_after(10):
        r = await client.head(f"/v1/jobs/{job['id']}/events")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/event-stream")
    assert r.content == b""
    # The GET stream of the same job still reaches its end.
    with anyio.fail_after(60):
        async with client.stream("GET", f"/v1/jobs/{job['id']}/events") as s:
            text = "".join([chunk async for chunk in s.aiter_text()])
    assert "event: result" in text


@pytest.mark.parametrize("coding", ["gzip", "deflate", "br", "gzip, identity"])
async def test_a_compressed_body_is_415_naming_the_coding(client, coding):
    data = json.dumps(plan_body()).encode()
    payload = gzip.compress(data) if coding.startswith("gzip") else data
    r = await client.post("/v1/plan", content=payload,
                          headers={**JSON, "content-encoding": coding})
    body = problem_of(r, 415, "UNSUPPORTED_MEDIA_TYPE")
    assert "Content-Encoding" in body["detail"]


async def test_identity_coding_is_an_uncompressed_body(client):
    r = await client.post("/v1/plan", content=json.dumps(plan_body()),
                          headers={**JSON, "content-encoding": "identity"})
    assert r.status_code == 200, r.text


@pytest.mark.parametrize(("where", "loc"), [
    (lambda b: b["map"].__setitem__("start", ["1", 1]), ["body", "map", "start", 0]),
    (lambda b: b["map"]["obstacles"][0].__setitem__("x", "50"),
     ["body", "map", "obstacles", 0, "x"]),
    (lambda b: b["map"].__setitem__("robot_radius", "0.5"), ["body", "map", "robot_radius"]),
])
async def test_numbers_in_the_map_are_never_read_from_strings(client, where, loc):
    body = plan_body()
    where(body)
    problem = (await client.post("/v1/plan", json=body)).json()
    assert problem["status"] == 422, problem
    assert [e["loc"] for e in problem["errors"]] == [loc]


async def test_an_out_of_range_coordinate_names_its_obstacle(client):
    body = plan_body()
    body["map"]["obstacles"] = [{"x": 50, "y": 50, "r": 10}, {"x": 1e300, "y": 5, "r": 1}]
    problem = problem_of(await client.post("/v1/plan", json=body), 422, "INVALID_MAP")
    assert problem["errors"][0]["loc"] == ["body", "map", "obstacles", 1]
    assert "obstacle 1" in problem["detail"]
    body["map"]["start"] = [1e200, 5]
    problem = problem_of(await client.post("/v1/plan", json=body), 422, "INVALID_MAP")
    assert problem["errors"][0]["loc"] == ["body", "map", "start"]
