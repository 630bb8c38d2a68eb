"""Reading a job: the JSON of a finished one is encoded once and served as stored, within a
bound on the bytes kept."""

from __future__ import annotations

from collections.abc import AsyncIterator

import anyio
import httpx
import pytest
from fastapi.encoders import jsonable_encoder

from service.app import create_app
from service.schemas import Job
from service.settings import ServiceSettings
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
    assert manager._encoded_bytes == sum(map(len, manager._encoded.values()))


async def test_a_running_job_is_not_kept(served):
    c, manager = served
    slow = {**plan_body(20), "settings": {"population": 50, "iterations": 5_000, "seed": 20,
                                               "stall_iterations": 0}}
    job = (await c.post("/v1/jobs", json=slow)).json()
    with anyio.fail_after(30):
        while (await c.get(f"/v1/jobs/{job['id']}")).json()["status"] != "running":
            await anyio.sleep(0.05)
    assert all(key[0] != job["id"] for key in manager._encoded)
    cancelled = await c.delete(f"/v1/jobs/{job['id']}")
    assert cancelled.status_code == 200
    with anyio.fail_after(30):
        while (r := await c.get(f"/v1/jobs/{job['id']}")).json()["status"] != "cancelled":
            await anyio.sleep(0.05)
    assert r.json()["status"] == "cancelled"
