"""Jobs at their edges: cancels racing the worker, sync deadlines, listing, progress
thinning, shutdown, out-of-memory, queue fairness, event-log caps, Retry-After, respawns."""

from __future__ import annotations

import asyncio
import json
import logging
import multiprocessing as mp
import os
import time

import anyio
import httpx
import pytest

from service.app import create_app
from service.limits import plan_work
from service.messages import Ready, Result, Task
from service.pool import WorkerPool
from service.schemas import PlanRequest
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.servers import start_server, stop_server
from tests.service.conftest import API_KEYS, keyed_client, wait_ready

pytestmark = pytest.mark.anyio
LONG = {**LONG_JOB, "seed": 1}


def body(**settings) -> dict:
    return {"map": field_map(CASE1_OBSTACLES), "settings": {"population": 30,
                                                            "iterations": 60, **settings}}


class app_client:
    """An app of a test's own (its settings) with its real pool, over ASGI."""

    def __init__(self, **settings) -> None:
        self.app = create_app(ServiceSettings(**settings))

    async def __aenter__(self) -> httpx.AsyncClient:
        self._life = self.app.router.lifespan_context(self.app)
        await self._life.__aenter__()
        self._client = httpx.AsyncClient(transport=httpx.ASGITransport(app=self.app),
                                         base_url="http://planner")
        await wait_ready(self._client)
        return self._client

    async def __aexit__(self, *exc) -> None:
        await self._client.aclose()
        await self._life.__aexit__(*exc)


async def test_a_cancel_sent_before_the_worker_reads_its_task_still_stops_it(anyio_backend):
    """The flag used to be cleared after the worker's recv, so the cancel was lost."""
    inbox: asyncio.Queue = asyncio.Queue()
    pool = WorkerPool(1, lambda w, m: inbox.put_nowait(m), lambda w: inbox.put_nowait(None))
    pool.start()
    try:
        assert isinstance(await asyncio.wait_for(inbox.get(), 60), Ready)
        (worker,) = pool.workers
        settings = {**LONG, "algorithm": "gwo", "search": "1d", "nodes": 3}
        pool.run(worker, Task("j1", field_map(CASE1_OBSTACLES), settings, 10.0, False, 200))
        worker.cancel.set()  # before the worker has read the task
        while not isinstance(message := await asyncio.wait_for(inbox.get(), 10), Result):
            pass
        assert message.result["cut_short"] == "stopped"
        assert message.result["iterations"] < 10
    finally:
        await pool.close(1.0)


async def test_a_sync_plan_s_deadline_counts_its_time_in_the_queue(anyio_backend):
    async with app_client(workers=1, jobs={"sync_time_limit_s": 1.0, "kill_grace_s": 0.5}) as c:
        blocker = (await c.post("/v1/jobs", json=body(**LONG))).json()
        t0 = time.monotonic()
        r = await c.post("/v1/plan", json=body(seed=3))
        assert time.monotonic() - t0 < 4
        assert r.status_code == 504 and r.json()["code"] == "TIMEOUT"
        await c.delete(f"/v1/jobs/{blocker['id']}")


async def test_a_sync_plan_still_queued_at_its_limit_answers_504_then_not_a_grace_later(
        anyio_backend):
    """The kill grace is for a running plan to hand in its best path; a queued one has none
    (it was answered at limit + grace, 6 s here)."""
    async with app_client(workers=1, jobs={"sync_time_limit_s": 1.0, "kill_grace_s": 5.0}) as c:
        blocker = (await c.post("/v1/jobs", json=body(**LONG))).json()
        t0 = time.monotonic()
        r = await c.post("/v1/plan", json=body(seed=3))
        took = time.monotonic() - t0
        assert r.status_code == 504 and r.json()["code"] == "TIMEOUT"
        assert 0.9 < took < 2.5
        await c.delete(f"/v1/jobs/{blocker['id']}")


def test_a_sync_plan_is_cancelled_when_its_client_goes_away():
    # A plan of some ten seconds, over the default sync budget: at 100 x 10,000 (the most
    # the budget allowed) a fast moment of this machine answered within the client's 1 s.
    server = start_server(PLANNER_WORKERS="1", PLANNER_LIMITS__SYNC_BUDGET="50000000")
    try:
        slow = body(population=1000, iterations=10_000, seed=4, stall_iterations=0)
        with pytest.raises(httpx.ReadTimeout):
            httpx.post(f"{server.url}/v1/plan", json=slow, timeout=1.0)
        deadline = time.monotonic() + 3
        while httpx.get(f"{server.url}/readyz").json()["busy"]:
            assert time.monotonic() < deadline, "the abandoned plan still runs"
            time.sleep(0.1)
    finally:
        stop_server(server)


async def test_listing_returns_summaries_in_pages(client):
    ids = [(await client.post("/v1/jobs", json=body(seed=i))).json()["id"] for i in range(3)]
    page = (await client.get("/v1/jobs", params={"limit": 2})).json()
    assert [j["id"] for j in page["jobs"]] == ids[::-1][:2]
    assert not {"result", "request", "progress"} & set(page["jobs"][0])
    more = (await client.get("/v1/jobs", params={"limit": 2,
                                                 "before": page["next_before"]})).json()
    assert more["jobs"][0]["id"] == ids[0]


async def test_progress_paths_are_thinned_and_the_result_is_not(anyio_backend):
    async with app_client(workers=1, events={"max_progress_points": 50}) as c:
        request = body(nodes=20, samples_per_segment=100, population=4, iterations=5)
        # The paper's 1-D search samples every interval alike: a path of known length.
        job = (await c.post("/v1/jobs", json={**request, "search": "1d",
                                              "progress_path": True})).json()
        for _ in range(200):
            job = (await c.get(f"/v1/jobs/{job['id']}")).json()
            if job["status"] == "succeeded":
                break
            await anyio.sleep(0.05)
        r = await c.get(f"/v1/jobs/{job['id']}/events")
        progress = [json.loads(line[len("data: "):]) for line in r.text.splitlines()
                    if line.startswith("data: ") and '"iteration"' in line]
        full = job["result"]["path"]
        assert len(full) == 21 * 100 + 1
        assert progress
        for p in progress:
            assert 2 <= len(p["path"]) <= 50
            assert p["path"][0] == pytest.approx(full[0])
            assert p["path"][-1] == pytest.approx(full[-1])


async def test_a_job_with_auto_nodes_logs_without_a_formatting_error(client):
    """``nodes=%d`` with nodes "auto" raised inside logging (a traceback per job)."""

    class Strict(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            record.getMessage()  # raises on a bad format, as the real handlers would report

    logger = logging.getLogger("service.jobs")
    handler, level = Strict(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        r = await client.post("/v1/jobs", json=body(nodes="auto"))
        assert r.status_code == 202
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    await client.delete(f"/v1/jobs/{r.json()['id']}")


async def test_shutdown_ends_jobs_with_503_and_counts_no_worker_deaths(anyio_backend):
    app = create_app(ServiceSettings(workers=2, shutdown_grace_s=3))
    async with app.router.lifespan_context(app):
        c = httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://p")
        await wait_ready(c)
        running = (await c.post("/v1/jobs", json=body(**LONG))).json()
        await c.post("/v1/jobs", json=body(**LONG))
        queued = (await c.post("/v1/jobs", json=body(**LONG))).json()
        for _ in range(100):
            if (await c.get(f"/v1/jobs/{running['id']}")).json()["status"] == "running":
                break
            await anyio.sleep(0.05)
        manager = app.state.manager
        await c.aclose()
    for job_id in (running["id"], queued["id"]):
        job = await manager.store.get(job_id)
        assert job.status == "cancelled"
        assert job.error["code"] == "SHUTTING_DOWN" and job.error["status"] == 503
        assert job.error["retry_after"] == 5.0  # as every 503 says when to retry
    assert (await manager.store.get(running["id"])).result["cut_short"] == "stopped"
    assert app.state.metrics.worker_deaths._value.get() == 0


async def test_an_oversized_job_fails_alone_with_out_of_memory(anyio_backend):
    # A worker with its compiled kernels loaded maps about 500 MB; the decoder of this
    # request's paths alone (100 coordinates x 510,001 points x 2, planner.encoding's
    # affine map) is 0.8 GB, built twice over on the way.
    async with app_client(workers=1, pool={"worker_memory_mb": 1000},
                          limits={"max_samples_per_segment": 10_000,
                                  "max_path_samples": 100_000_000}) as c:
        huge = body(population=10, nodes=50, samples_per_segment=10_000, iterations=2, seed=1)
        r = await c.post("/v1/jobs", json={**huge, "search": "2d"})
        assert r.status_code == 202, r.text
        job = r.json()
        for _ in range(600):
            job = (await c.get(f"/v1/jobs/{job['id']}")).json()
            if job["status"] in ("succeeded", "failed"):
                break
            await anyio.sleep(0.05)
        assert job["status"] == "failed" and job["error"]["code"] == "OUT_OF_MEMORY"
        after = await c.post("/v1/plan", json=body(seed=2))
        assert after.status_code == 200  # the same worker plans on


async def test_a_worker_on_two_threads_plans_what_one_plans(anyio_backend):
    # 120 agents x 80 segments is past planner.kernels.THREADED_SEGMENTS: a worker given two
    # threads splits each iteration's fitness over them.
    request = {**body(population=120, iterations=5, nodes=3, seed=3), "search": "1d"}
    answers = []
    for threads in (1, 2):
        async with app_client(workers=1, pool={"worker_threads": threads}) as c:
            r = await c.post("/v1/plan", json=request)
            assert r.status_code == 200, r.text
            answers.append(r.json())
    assert answers[0]["path"] == answers[1]["path"]
    assert answers[0]["fitness"] == answers[1]["fitness"]


def test_a_worker_hands_its_threads_to_every_plan(monkeypatch):
    """run_job (in this process, on a real plan) passes the worker's thread count on."""
    from service.worker import process

    calls, real = [], process.plan

    def spy(*args, **kwargs):
        calls.append(kwargs["threads"])
        return real(*args, **kwargs)

    monkeypatch.setattr(process, "plan", spy)
    sent = []

    class Conn:
        send = sent.append

    request = body(population=20, iterations=2, seed=1)
    task = Task("job-1", request["map"], request["settings"], 10.0, False, 10)
    process.run_job(Conn(), process.CancelFlag(mp.get_context("spawn")), task, os.getppid(), 3)
    assert calls == [3] and isinstance(sent[-1], Result)


async def test_a_lone_client_fills_the_queue_but_cannot_lock_out_another(anyio_backend):
    app = create_app(ServiceSettings(workers=1, jobs={"max_queue": 4, "queue_share": 0.5},
                                     access={"api_keys": API_KEYS}))
    async with app.router.lifespan_context(app):
        alice, bob = keyed_client(app, "alice"), keyed_client(app, "bob")
        await wait_ready(alice)
        ids = []
        for _ in range(6):
            r = await alice.post("/v1/jobs", json=body(**LONG))
            if r.status_code != 202:
                break
            ids.append((alice, r.json()["id"]))
            await anyio.sleep(0.2)  # the first one reaches the worker
        # Alone, she has the worker and the whole queue: no slot stays idle for a share.
        assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
        assert len(ids) == 1 + 4 and int(r.headers["retry-after"]) >= 1
        r = await bob.post("/v1/jobs", json=body(**LONG))
        assert r.status_code == 202, r.text  # below his share: into the reserve
        ids.append((bob, r.json()["id"]))
        r = await alice.post("/v1/jobs", json=body(**LONG))
        assert r.status_code == 429 and r.json()["code"] == "CLIENT_QUEUE_FULL"  # Bob waits
        for who, job_id in ids:
            await who.delete(f"/v1/jobs/{job_id}")
        await alice.aclose()
        await bob.aclose()


async def test_an_event_log_stops_growing_at_its_byte_cap_and_still_ends(anyio_backend):
    async with app_client(workers=1,
                          events={"max_event_log_bytes": 20_000, "progress_interval_s": 0}) as c:
        request = body(population=10, iterations=300, nodes=10, seed=3, stall_iterations=0)
        # The paper's 1-D search samples every interval alike: a path of known length.
        job = (await c.post("/v1/jobs", json={**request, "search": "1d",
                                              "progress_path": True})).json()
        r = await c.get(f"/v1/jobs/{job['id']}/events")
        data = [line[len("data: "):] for line in r.text.splitlines() if line.startswith("data: ")]
        assert sum(len(d) for d in data[:-1]) <= 20_000
        assert len(data) - 1 < 300  # progress stopped being logged...
        assert '"feasible"' in data[-1] and "event: result" in r.text  # ...the result was
        done = (await c.get(f"/v1/jobs/{job['id']}")).json()
        assert done["progress"]["iteration"] == 300  # and GET still shows the latest


def test_a_job_s_event_streams_are_capped():
    server = start_server(PLANNER_WORKERS="1", PLANNER_EVENTS__MAX_SUBSCRIBERS_PER_JOB="2")
    try:
        r = httpx.post(f"{server.url}/v1/jobs", json=body(**LONG), timeout=10)
        url = f"{server.url}/v1/jobs/{r.json()['id']}/events"
        with httpx.stream("GET", url, timeout=10) as one, \
                httpx.stream("GET", url, timeout=10) as two:
            # Both are streaming events (the line iterators are kept: dropping one closes
            # its response).
            lines = [stream.iter_lines() for stream in (one, two)]
            assert [next(it).startswith("event:") for it in lines] == [True, True]
            third = httpx.get(url, timeout=10)
            assert third.status_code == 429 and third.json()["code"] == "TOO_MANY_SUBSCRIBERS"
            assert third.headers["retry-after"] == "5" and third.json()["retry_after"] == 5.0
        httpx.delete(url.removesuffix("/events"), timeout=10)
    finally:
        stop_server(server)


async def test_retry_after_is_when_a_slot_frees_not_when_the_queue_drains(anyio_backend):
    app = create_app(ServiceSettings(workers=2, jobs={"max_queue": 8, "queue_share": 1.0}))
    async with app.router.lifespan_context(app):
        c = httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://p")
        for _ in range(600):
            if (await c.get("/readyz")).json().get("workers") == 2:
                break
            await anyio.sleep(0.05)
        work = plan_work(PlanRequest.model_validate(body(**LONG)))
        await app.state.manager.queue.record_duration(10.0, work)  # jobs here take 10 s
        ids = []
        for _ in range(12):
            r = await c.post("/v1/jobs", json=body(**LONG))
            if r.status_code == 429:
                break
            ids.append(r.json()["id"])
            await anyio.sleep(0.05)
        assert r.status_code == 429 and len(ids) == 10
        # Two workers, 10 s a job: a slot frees within 5 s (a drain of 8 would be 40 s).
        assert r.headers["retry-after"] == "5"
        for job_id in ids:
            await c.delete(f"/v1/jobs/{job_id}")
        await c.aclose()


async def test_a_failed_respawn_is_retried_and_reported(anyio_backend, monkeypatch):
    """A respawn that hit EMFILE used to raise out of the timer: the slot was lost."""
    inbox: asyncio.Queue = asyncio.Queue()
    pool = WorkerPool(1, lambda w, m: inbox.put_nowait(m), lambda w: inbox.put_nowait(None))
    pool.start()
    try:
        assert isinstance(await asyncio.wait_for(inbox.get(), 60), Ready)
        real = pool._ctx.Process
        failures = [OSError(24, "Too many open files")]

        def flaky(*args, **kwargs):
            if failures:
                raise failures.pop()
            return real(*args, **kwargs)

        monkeypatch.setattr(pool._ctx, "Process", flaky)
        pool.kill(pool.workers[0])
        assert await asyncio.wait_for(inbox.get(), 10) is None  # the death
        for _ in range(100):
            if pool.spawn_error:
                break
            await asyncio.sleep(0.05)
        assert "Too many open files" in pool.spawn_error and pool.ready == 0
        assert isinstance(await asyncio.wait_for(inbox.get(), 60), Ready)
        assert pool.ready == 1 and pool.spawn_error is None
    finally:
        await pool.close(1.0)
