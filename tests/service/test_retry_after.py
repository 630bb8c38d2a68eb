"""Retry-After under overload: each 429 is promised its own freeing slot, not all the same;
and on every 503."""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator

import anyio
import httpx
import pytest
from fastapi import FastAPI

from service.app import create_app
from service.limits import plan_work
from service.schemas import PlanRequest
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.service.conftest import API_KEYS, keyed_client, wait_ready

pytestmark = pytest.mark.anyio
LONG = {"map": field_map(CASE1_OBSTACLES),
        "settings": {**LONG_JOB, "seed": 1}}
LONG_WORK = plan_work(PlanRequest.model_validate(LONG))


async def both_workers_up(c: httpx.AsyncClient) -> None:
    with anyio.fail_after(60):
        while (await c.get("/readyz")).json().get("workers") != 2:
            await anyio.sleep(0.05)


async def test_successive_429s_are_spread_over_the_slots_as_they_free(anyio_backend):
    app = create_app(ServiceSettings(workers=2, jobs={"max_queue": 6, "queue_share": 0.34},
                                     access={"api_keys": API_KEYS}))
    async with app.router.lifespan_context(app):
        alice, bob = keyed_client(app, "alice"), keyed_client(app, "bob")
        await both_workers_up(alice)
        await app.state.manager.queue.record_duration(10.0, LONG_WORK)  # they take 10 s
        ids = []
        for who in (alice, bob):
            r = await who.post("/v1/jobs", json=LONG)
            assert r.status_code == 202, r.text
            ids.append((who, r.json()["id"]))
            await anyio.sleep(0.3)  # each reaches a worker
        for who in (alice, alice, bob, bob):  # two queued each: both shares (2 of 6) full
            r = await who.post("/v1/jobs", json=LONG)
            assert r.status_code == 202, r.text
            ids.append((who, r.json()["id"]))
        waits = []
        for _ in range(3):
            r = await alice.post("/v1/jobs", json=LONG)
            assert r.status_code == 429 and r.json()["code"] == "CLIENT_QUEUE_FULL"
            waits.append(int(r.headers["retry-after"]))
            # The problem says the same wait to the millisecond.
            assert math.ceil(r.json()["retry_after"]) == waits[-1]
        # A slot frees every 10 s / 2 workers; two clients share them fairly: one of
        # Alice's every 10 s, and each retry gets the next one.
        assert waits == [10, 20, 30]
        r = await bob.post("/v1/jobs", json=LONG)
        assert r.status_code == 429 and r.headers["retry-after"] == "10"  # his own line
        for who, job_id in ids:
            await who.delete(f"/v1/jobs/{job_id}")
        await alice.aclose()
        await bob.aclose()


async def test_retry_after_reckons_with_the_waiting_jobs_sizes_not_the_last_runs(
        anyio_backend):
    app = create_app(ServiceSettings(workers=2, jobs={"max_queue": 4, "queue_share": 1.0}))
    async with app.router.lifespan_context(app):
        c = httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://p")
        await both_workers_up(c)
        # Small jobs ran last: a thousandth of a LONG job's work took 0.01 s.
        await app.state.manager.queue.record_duration(0.01, LONG_WORK / 1000)
        ids = []
        for _ in range(8):
            r = await c.post("/v1/jobs", json=LONG)
            if r.status_code == 429:
                break
            ids.append(r.json()["id"])
            await anyio.sleep(0.05)
        # What waits is LONG jobs, 10 s each at that pace: a slot frees every 5 s, where
        # the last runs' mean (0.01 s) would have said 1.
        assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
        assert r.headers["retry-after"] == "5"
        for job_id in ids:
            await c.delete(f"/v1/jobs/{job_id}")
        await c.aclose()


async def test_the_promised_slots_never_reach_past_what_waits_now(anyio_backend):
    """Each refusal is promised the slot after the last one promised, but no later than the
    slots of the jobs waiting now: a refused client that comes back is promised again, and
    a chain grown past the backlog had fleets sleeping for ten seconds while the workers,
    the queue drained, had nothing to do."""
    app = create_app(ServiceSettings(workers=2, jobs={"max_queue": 2, "queue_share": 1.0}))
    async with app.router.lifespan_context(app):
        c = httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://p")
        await both_workers_up(c)
        await app.state.manager.queue.record_duration(10.0, LONG_WORK)  # they take 10 s
        ids = []
        for _ in range(4):  # two running, two waiting
            r = await c.post("/v1/jobs", json=LONG)
            assert r.status_code == 202, r.text
            ids.append(r.json()["id"])
            await anyio.sleep(0.3)
        waits = []
        for _ in range(6):
            r = await c.post("/v1/jobs", json=LONG)
            assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL", r.text
            waits.append(int(r.headers["retry-after"]))
        # A slot every 5 s; the two jobs waiting are taken within 10 s, so no one is told
        # to come back past the slot after theirs.
        assert waits == [5, 10, 15, 15, 15, 15]
        for job_id in ids:
            await c.delete(f"/v1/jobs/{job_id}")
        await c.aclose()


async def test_a_sync_plan_cut_short_by_shutdown_gets_503_with_retry_after(anyio_backend):
    """/v1/plan re-raised its job's SHUTTING_DOWN error without the job's headers: the
    one 503 without Retry-After."""
    app = create_app(ServiceSettings(workers=1, shutdown_grace_s=3, limits={"sync_budget": 10**9}))
    async with app.router.lifespan_context(app), httpx.AsyncClient(
            transport=httpx.ASGITransport(app=app), base_url="http://planner") as c:
        await wait_ready(c)
        manager = app.state.manager
        plan = asyncio.ensure_future(c.post("/v1/plan", json=LONG))
        with anyio.fail_after(30):
            while not manager.dispatcher.running:
                await anyio.sleep(0.02)
        await manager.end_jobs()  # what the server does first when it is told to stop
        r = await plan
    assert r.status_code == 503 and r.json()["code"] == "SHUTTING_DOWN", r.text
    assert r.headers["retry-after"] == "5" and r.json()["retry_after"] == 5.0


# About a second on this machine's kind (30 agents x 2,000 iterations, 7 discs).
BRIEF = {"map": field_map(CASE1_OBSTACLES),
         "settings": {"population": 30, "iterations": 2000, "seed": 1,
                      "stall_iterations": 0}}
BRIEF_WORK = plan_work(PlanRequest.model_validate(BRIEF))


@contextlib.asynccontextmanager
async def one_slot_service(admission_wait_s: float, **settings: object
                           ) -> AsyncIterator[tuple[FastAPI, httpx.AsyncClient]]:
    """A service of one worker and a queue of one slot, ready, and a client of it."""
    app = create_app(ServiceSettings(workers=1, jobs={"max_queue": 1, "queue_share": 1.0,
                                                      "admission_wait_s": admission_wait_s},
                                     **settings))
    transport = httpx.ASGITransport(app=app)
    async with (app.router.lifespan_context(app),
                httpx.AsyncClient(transport=transport, base_url="http://p") as c):
        with anyio.fail_after(60):
            while (await c.get("/readyz")).json().get("workers") != 1:
                await anyio.sleep(0.05)
        yield app, c


async def running_job(c: httpx.AsyncClient, body: dict) -> str:
    """Submit ``body`` and wait until a worker runs it; its id."""
    job_id = (await c.post("/v1/jobs", json=body)).json()["id"]
    with anyio.fail_after(30):
        while (await c.get(f"/v1/jobs/{job_id}")).json()["status"] != "running":
            await anyio.sleep(0.01)
    return job_id


@pytest.mark.parametrize("wait_s", [5.0, 0.0])
async def test_a_full_queue_holds_a_submission_whose_slot_is_due_soon(anyio_backend, wait_s):
    async with one_slot_service(wait_s) as (app, c):
        await app.state.manager.queue.record_duration(1.0, BRIEF_WORK)
        running = await running_job(c, BRIEF)
        assert (await c.post("/v1/jobs", json=BRIEF)).status_code == 202  # the queue is full
        r = await c.post("/v1/jobs", json=BRIEF)
        first = (await c.get(f"/v1/jobs/{running}")).json()["status"]
        if wait_s:
            # Its slot (about a second away) was due within the wait: it got in only once
            # the running job had ended and the queued one had taken the worker.
            assert r.status_code == 202, r.text
            assert first == "succeeded"
            with anyio.fail_after(60):
                while (await c.get(f"/v1/jobs/{r.json()['id']}")).json()["status"] != (
                        "succeeded"):
                    await anyio.sleep(0.05)
        else:
            # Refused at once: the first job was still running.
            assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
            assert first == "running"
        for job in (await c.get("/v1/jobs")).json()["jobs"]:
            await c.delete(f"/v1/jobs/{job['id']}")


async def test_a_submission_refused_without_a_hold_reads_the_queue_s_load_once(anyio_backend):
    """The hold's estimate and the Retry-After come from one read of the load (a round
    trip in shared mode, on the path a flood of refusals takes)."""
    async with one_slot_service(1.0) as (app, c):
        queue = app.state.manager.queue
        await queue.record_duration(30.0, LONG_WORK)  # a slot frees in 30 s: no hold
        await running_job(c, LONG)
        assert (await c.post("/v1/jobs", json=LONG)).status_code == 202  # the queue is full
        reads, load = [], queue.load

        async def counted():
            reads.append(1)
            return await load()

        queue.load = counted
        r = await c.post("/v1/jobs", json=LONG)
        assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
        assert int(r.headers["retry-after"]) >= 10 and len(reads) == 1
        for job in (await c.get("/v1/jobs")).json()["jobs"]:
            await c.delete(f"/v1/jobs/{job['id']}")


async def test_a_submission_held_at_shutdown_is_told_503_and_nothing_is_left_queued(
        anyio_backend):
    async with one_slot_service(5.0, shutdown_grace_s=1.0) as (app, c):
        manager = app.state.manager
        await running_job(c, LONG)
        assert (await c.post("/v1/jobs", json=LONG)).status_code == 202  # the queue is full
        await manager.queue.record_duration(0.01, LONG_WORK)  # slots seem to free at once
        held = asyncio.ensure_future(c.post("/v1/jobs", json=LONG))
        await asyncio.sleep(0.3)
        assert not held.done()  # waiting for a slot
        await manager.end_jobs()  # the drain frees the slot and wakes it
        r = await held
        assert r.status_code == 503 and r.json()["code"] == "SHUTTING_DOWN", r.text
        assert await manager.queue.depth() == 0


async def test_before_any_job_ran_small_jobs_are_not_told_to_wait_a_second_each(
        anyio_backend):
    async with one_slot_service(0.0) as (app, c):
        running = await running_job(c, LONG)  # nothing ends
        small = {"map": field_map(CASE1_OBSTACLES),
                 "settings": {"population": 30, "iterations": 50, "seed": 1}}
        queued = (await c.post("/v1/jobs", json=small)).json()["id"]
        waits = []
        for _ in range(5):
            r = await c.post("/v1/jobs", json=small)
            assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
            waits.append(r.headers["retry-after"])
        # Five slots of a 10,500-work job each at the prior pace: well under a second in
        # all (a second a job would have said 1, 2, 3, 4, 5).
        assert waits == ["1"] * 5
        for job_id in (queued, running):
            await c.delete(f"/v1/jobs/{job_id}")
