"""Reading a job: the JSON of a finished one is encoded once and served as stored, within a
bound on the bytes kept; only a small job's is encoded on the event loop."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator

import anyio
import httpx
import pytest
from fastapi.encoders import jsonable_encoder

from service.app import create_app
from service.jobs import _small
from service.routers.jobs import _with_job
from service.schemas import Job
from service.settings import ServiceSettings
from service.store import LoggedEvent
from tests.maps import field_map
from tests.service.conftest import wait_ready

pytestmark = pytest.mark.anyio
CAP = 12_000


def plan_body(seed: int) -> dict:
    return {"map": field_map([(50, 50, 10), (30, 60, 5)]),
            "settings": {"population": 10, "iterations": 10, "nodes": 4, "seed": seed}}


@pytest.fixture(scope="module")
async def served(anyio_backend) -> AsyncIterator[tuple[httpx.AsyncClient, object]]:
    app = create_app(ServiceSettings(workers=1, access={"rate_limit_per_s": 0},
                                     jobs={"job_json_cache_bytes": CAP}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c, app.state.manager


async def finished(c: httpx.AsyncClient, seed: int) -> httpx.Response:
    job = (await c.post("/v1/jobs", json=plan_body(seed))).json()
    with anyio.fail_after(60):
        while (r := await c.get(f"/v1/jobs/{job['id']}")).json()["status"] not in (
                "succeeded", "failed", "cancelled"):
            await anyio.sleep(0.05)
    return r


async def test_a_finished_job_reads_the_same_every_time_and_as_the_model_says(served):
    c, manager = served
    first = await finished(c, 1)
    again = await c.get(first.url)
    assert first.status_code == again.status_code == 200
    assert first.headers["content-type"] == "application/json"
    assert again.content == first.content
    state = await manager.store.get(first.json()["id"])
    assert first.json() == jsonable_encoder(state.view())
    Job.model_validate_json(first.content)


async def test_the_kept_json_stays_within_its_bound(served):
    c, manager = served
    sizes = [len((await finished(c, seed)).content) for seed in range(2, 9)]
    assert sum(sizes) > 2 * CAP  # more than the bound was read
    assert 0 < manager._encoded_bytes <= CAP
    assert manager._encoded_bytes == sum(len(body) for _, body in manager._encoded.values())


async def test_a_running_job_is_not_kept(served):
    c, manager = served
    slow = {**plan_body(20), "settings": {"population": 50, "iterations": 5_000, "seed": 20,
                                               "stall_iterations": 0}}
    job = (await c.post("/v1/jobs", json=slow)).json()
    with anyio.fail_after(30):
        while (await c.get(f"/v1/jobs/{job['id']}")).json()["status"] != "running":
            await anyio.sleep(0.05)
    assert job["id"] not in manager._encoded
    state = await manager.store.get(job["id"])
    assert await manager.ended_json(job["id"], state.client) is None  # not finished
    cancelled = await c.delete(f"/v1/jobs/{job['id']}")
    assert cancelled.status_code == 200
    with anyio.fail_after(30):
        while (r := await c.get(f"/v1/jobs/{job['id']}")).json()["status"] != "cancelled":
            await anyio.sleep(0.05)
    assert r.json()["status"] == "cancelled"


async def test_a_finished_job_is_given_to_its_own_client_only(served):
    c, manager = served
    read = await finished(c, 30)
    state = await manager.store.get(read.json()["id"])
    assert await manager.ended_json(state.id, state.client) == read.content
    assert await manager.ended_json(state.id, state.client + "-other") is None
    assert await manager.ended_json("no-such-job", state.client) is None


async def test_only_a_small_job_is_encoded_on_the_event_loop(served):
    """A few discs are not enough: a result of 50 nodes x 200 samples is half a megabyte
    of JSON, milliseconds of encoding that must not stall the loop."""
    c, manager = served
    small = await manager.store.get((await finished(c, 31)).json()["id"])
    assert _small(small)
    body = {**plan_body(32), "search": "1d",
            "settings": {"population": 2, "iterations": 2, "nodes": 50,
                         "samples_per_segment": 200, "seed": 32}}
    job = (await c.post("/v1/jobs", json=body)).json()
    with anyio.fail_after(60):
        while (r := await c.get(f"/v1/jobs/{job['id']}")).json()["status"] != "succeeded":
            await anyio.sleep(0.05)
    assert len(r.content) > 100_000
    assert not _small(await manager.store.get(job["id"]))


class Refusing:
    """A job manager whose reads of ended jobs fail as a record no model accepts would."""

    async def ended_json(self, job_id: str, client: str) -> bytes:
        raise ValueError(f"job {job_id} does not encode")


async def test_an_ended_event_whose_job_fails_to_encode_goes_out_as_it_is(served, caplog):
    """One job must not end a client's event stream: its event goes out plain (the client
    reads the job itself), and the failure is logged."""
    event = LoggedEvent(7, "ended", '{"id":"j1","status":"succeeded"}')
    assert await _with_job(Refusing(), "alice", event) == event.text
    assert "sent without its job" in caplog.text
    c, manager = served
    read = await finished(c, 33)
    state = await manager.store.get(read.json()["id"])
    whole = LoggedEvent(8, "ended", f'{{"id":"{state.id}"}} ')
    assert json.loads(await _with_job(manager, state.client, whole))["job"] == read.json()
