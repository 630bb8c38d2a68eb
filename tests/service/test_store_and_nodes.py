"""The store and the worker nodes at their edges: secrets out of the settings, JSON logs,
dead workers, sync plans' records, stream caps, and Redis reads that stay bounded."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator, Iterator

import httpx
import pytest

import service.pool
from service.app import create_app
from service.jobs import JobManager
from service.pool import WorkerPool
from service.queue import NodeBeat
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, field_map
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip
from tests.service.conftest import wait_ready
from tests.service.test_store_contract import job, on_redis, parts  # noqa: F401 (parts: a fixture)

pytestmark = pytest.mark.anyio


def test_a_password_in_the_redis_url_stays_out_of_the_settings_repr():
    settings = ServiceSettings(redis_url="redis://:s3cret-pw@127.0.0.1:6379/0")
    assert "s3cret-pw" not in repr(settings) and "s3cret-pw" not in str(settings)


def test_a_worker_node_logs_one_json_object_a_line_when_asked(tmp_path):
    sync = redis_or_skip()
    prefix = fresh_prefix()
    log = tmp_path / "node.log"
    env = {**os.environ, "PLANNER_REDIS_URL": REDIS_URL, "PLANNER_SHARED__REDIS_PREFIX": prefix,
           "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "info", "PLANNER_LOG_FORMAT": "json"}
    with log.open("w") as out:
        process = subprocess.Popen([sys.executable, "-m", "service.worker"], env=env,
                                   stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while "worker node" not in log.read_text():
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
    finally:
        process.terminate()
        process.wait(timeout=30)
        delete_prefix(sync, prefix)
        sync.close()
    lines = [line for line in log.read_text().splitlines() if "worker node" in line]
    record = json.loads(lines[0])
    assert record["logger"] == "service.worker" and record["level"] == "INFO"



def close_pipe_then_linger(conn, cancel, memory_limit_mb, nice) -> None:
    """A worker whose pipe closes well before its process exits."""
    conn.close()
    time.sleep(3)


async def test_a_worker_is_reported_dead_once_its_process_has_exited(monkeypatch):
    """EOF on the pipe used to end the worker at once, joining it on the event loop for up
    to 1 s and then reporting a death whose process was still running."""
    monkeypatch.setattr(service.pool, "worker_main", close_pipe_then_linger)
    deaths: list[int | None] = []
    lags: list[float] = []
    pool = WorkerPool(1, lambda worker, message: None,
                      lambda worker: deaths.append(worker.process.exitcode))
    pool.start()
    loop = asyncio.get_running_loop()
    try:
        deadline = loop.time() + 30
        while not deaths and loop.time() < deadline:
            before = loop.time()
            await asyncio.sleep(0.01)
            lags.append(loop.time() - before)
    finally:
        await pool.close(0)
    assert deaths and deaths[0] is not None, deaths
    print(f"longest event-loop pause while the worker exited: {max(lags):.3f} s")


def body(**settings) -> dict:
    return {"map": field_map(CASE1_OBSTACLES), "settings": {"population": 30,
                                                            "iterations": 60, **settings}}


@contextlib.asynccontextmanager
async def app_client(**settings) -> AsyncIterator[tuple[httpx.AsyncClient, JobManager]]:
    """An app of a test's own (its settings) with its real pool, over ASGI, and its manager."""
    app = create_app(ServiceSettings(**settings))
    async with app.router.lifespan_context(app), httpx.AsyncClient(
            transport=httpx.ASGITransport(app=app), base_url="http://planner") as c:
        await wait_ready(c)
        yield c, app.state.manager


@contextlib.contextmanager
def redis_prefix() -> Iterator[tuple[object, str]]:
    """The test Redis and a key prefix of this test's own, deleted afterwards."""
    sync = redis_or_skip()
    prefix = fresh_prefix()
    try:
        yield sync, prefix
    finally:
        delete_prefix(sync, prefix)
        sync.close()


def queued_ids(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.args[0] for r in caplog.records
            if r.name == "service.jobs" and "queued" in r.getMessage()]


@pytest.mark.parametrize("mode", ["embedded", "shared"])
async def test_an_answered_sync_plan_leaves_nothing_in_the_store(mode, caplog):
    """Sync plans used to stay for job_ttl_s, their logs counting toward the byte cap."""
    with redis_prefix() if mode == "shared" else contextlib.nullcontext((None, None)) as (
            sync, prefix):
        shared = ({"redis_url": REDIS_URL, "shared": {"redis_prefix": prefix}}
                  if mode == "shared" else {})
        async with app_client(workers=1, **shared) as (c, manager):
            ok = await c.post("/v1/plan", json=body(seed=1))
            assert ok.status_code == 200, ok.text
            ids = queued_ids(caplog)
            assert len(ids) == 1
            for job_id in ids:
                assert await manager.store.get(job_id) is None
            if sync is not None:
                assert not [k for k in sync.scan_iter(match=f"{prefix}:job*")]


async def test_a_sync_plan_whose_record_left_redis_gets_a_503_not_a_500(caplog):
    with redis_prefix() as (sync, prefix):
        async with app_client(workers=1, redis_url=REDIS_URL, shared={"redis_prefix": prefix},
                              limits={"sync_budget": 10**9}) as (c, _):
            plan = asyncio.ensure_future(c.post("/v1/plan", json=body(
                population=200, iterations=10_000, seed=1, time_limit_s=10, stall_iterations=0)))
            key = None
            for _ in range(600):
                ids = queued_ids(caplog)
                key = f"{prefix}:job:{ids[0]}" if ids else None
                if key and sync.hget(key, "status") == b'"running"':
                    break
                await asyncio.sleep(0.05)
            sync.delete(key, f"{key}:events")  # as if it had expired or been evicted
            r = await plan
            assert r.status_code == 503, r.text
            assert r.json()["code"] == "STORE_UNAVAILABLE" and int(r.headers["retry-after"]) >= 1


async def test_an_unlisted_job_logs_only_its_final_event(parts):  # noqa: F811 (the fixture)
    store = parts[0].store
    sync_plan = job(listed=False)
    await store.add(sync_plan)
    progress = {"iteration": 1}
    assert await store.append(sync_plan.id, "progress", progress, progress=progress) == 0
    assert (await store.get(sync_plan.id)).progress == progress  # GET still shows it
    assert await store.append(sync_plan.id, "result", {"ok": 1}, final=True) == 1
    events, closed = await store.events_after(sync_plan.id, 0, 0.1)
    assert [e.event for e in events] == ["result"] and closed


async def test_simultaneous_event_streams_of_a_job_stay_within_the_cap(caplog):
    """The cap was checked before the count rose (in the stream), so connects at the same
    moment all got in."""
    async with app_client(workers=1, events={"max_subscribers_per_job": 2}) as (c, _):
        job = (await c.post("/v1/jobs", json=body(population=200, iterations=10_000,
                                                  seed=1, stall_iterations=0))).json()
        url = f"/v1/jobs/{job['id']}/events"
        streams = [asyncio.ensure_future(c.get(url)) for _ in range(5)]
        for _ in range(200):
            if sum(s.done() for s in streams) >= 3:
                break
            await asyncio.sleep(0.05)
        await c.delete(f"/v1/jobs/{job['id']}")  # ends the streams that got in
        codes = sorted(r.status_code for r in await asyncio.gather(*streams))
        assert codes == [200, 200, 429, 429, 429], codes
        again = await c.get(url)  # the slots were freed when their streams ended
        assert again.status_code == 200 and "event: error" in again.text


async def test_live_workers_reads_the_node_set_and_never_scans_the_keyspace(anyio_backend):
    async with on_redis() as (chosen, settings):
        queue, prefix = chosen.queue, settings.shared.redis_prefix
        monitor_client = redis_or_skip()
        heard: list[str] = []
        done = f"{prefix}:done"

        def watch(ready: threading.Event) -> None:
            with monitor_client.monitor() as monitor:
                ready.set()
                while done not in (command := monitor.next_command()["command"]):
                    if prefix in command:
                        heard.append(command)

        ready = threading.Event()
        watcher = threading.Thread(target=watch, args=(ready,), daemon=True)
        watcher.start()
        ready.wait(5)
        await queue.keep("node-a", [], NodeBeat("node-a", 2, 1))
        await queue.keep("node-b", [], NodeBeat("node-b", 1, 0))
        assert await queue.live_workers() == (3, 1)
        await asyncio.sleep(max(3 * settings.shared.heartbeat_s, 1.0) + 0.2)
        assert await queue.live_workers() == (0, 0)  # their heartbeats ran out
        sync = redis_or_skip()
        sync.echo(done)
        watcher.join(10)
        sync.close()
        monitor_client.close()
        assert heard and not [c for c in heard if c.upper().startswith("SCAN")], heard


async def test_a_client_s_listing_in_redis_is_trimmed_without_the_client_listing(anyio_backend):
    """jobs:{client} had no expiry and lost entries only when its client listed."""
    async with on_redis() as (chosen, settings):
        store, sync = chosen.store, redis_or_skip()
        listing = f"{settings.shared.redis_prefix}:jobs:alice"

        async def finished() -> str:
            j = job()
            await store.add(j)
            await store.end(j.id, "result", {}, status="succeeded", finished=time.time())
            return j.id

        first = await finished()
        assert sync.ttl(listing) > 0
        await asyncio.sleep(settings.jobs.job_ttl_s + 0.2)  # the first job's keys expire
        kept = [await finished() for _ in range(3)]  # the cap (2) takes the oldest
        assert await store.get(first) is None and await store.get(kept[0]) is None
        assert sorted(m.decode() for m in sync.zrange(listing, 0, -1)) == sorted(kept[1:])
        sync.close()


@pytest.mark.parametrize("shared", [False, True], ids=["embedded", "shared"])
async def test_a_cancel_heard_while_a_job_starts_stops_it_once_it_runs(shared):
    """Starting a job reads it once, as the queue marks it running: a cancel that comes
    after that read, before the job runs here, is noted and applied when it runs (the read
    cannot have seen it; in shared mode it is a copy the store never touches)."""
    with contextlib.ExitStack() as stack:
        mode = {}
        if shared:
            _, prefix = stack.enter_context(redis_prefix())
            mode = {"redis_url": REDIS_URL, "shared": {"redis_prefix": prefix}}
        await _cancel_while_starting(mode)


async def _cancel_while_starting(mode: dict) -> None:
    # No heartbeat within the test: its recheck of the store's cancel flags would stop the
    # job later whatever the start did.
    shared = {**mode.get("shared", {}), "heartbeat_s": 60}
    async with app_client(**{**mode, "workers": 1, "shared": shared}) as (c, manager):
        dispatcher = manager.dispatcher
        queue, started, release = dispatcher.queue, asyncio.Event(), asyncio.Event()
        start = queue.start

        async def slow_start(node: str, timeout: float):
            found = await start(node, timeout)
            if found is not None:
                started.set()
                await release.wait()
            return found

        queue.start = slow_start
        # The dispatcher's take in progress, from before the patch, waits at most 1 s.
        await asyncio.sleep(1.5)
        job_id = (await c.post("/v1/jobs", json=body(population=1000, iterations=10_000,
                                                     seed=1, stall_iterations=0))).json()["id"]
        await asyncio.wait_for(started.wait(), 30)
        deleting = asyncio.ensure_future(c.delete(f"/v1/jobs/{job_id}"))
        for _ in range(200):  # the cancel reaches the dispatcher before the job runs
            if job_id in dispatcher._heard:
                break
            await asyncio.sleep(0.01)
        assert job_id in dispatcher._heard, "the cancel never reached the dispatcher"
        release.set()
        answer = await asyncio.wait_for(deleting, 30)
        # A run of ten million evaluations that was not cancelled would still be running.
        assert answer.json()["status"] == "cancelled"


async def test_a_worker_takes_the_next_job_while_another_job_s_end_is_written():
    """What the workers send is heard in order: a worker whose answer came used to wait,
    idle, behind every store write for the answers before it (a few round trips each in
    shared mode). It is given the next job as soon as its answer is here."""
    async with app_client(workers=2) as (c, manager):
        store = manager.dispatcher.store
        end, writing, release = store.end, asyncio.Event(), asyncio.Event()

        async def slow_end(job_id: str, *args, **kwargs) -> int:
            if not writing.is_set():  # the first end to be written waits
                writing.set()
                await release.wait()
            return await end(job_id, *args, **kwargs)

        store.end = slow_end
        ids = [(await c.post("/v1/jobs", json=body(seed=k))).json()["id"] for k in range(4)]
        await asyncio.wait_for(writing.wait(), 30)
        try:
            # The worker whose end is held took the third job before, as it does now; the
            # other answers, and only a worker freed by its answer starts the fourth.
            async with asyncio.timeout(30):
                while (await c.get(f"/v1/jobs/{ids[3]}")).json()["status"] == "queued":
                    await asyncio.sleep(0.02)
        finally:
            release.set()
        for job_id in ids:
            assert (await c.get(f"/v1/jobs/{job_id}?wait=30")).json()["status"] == "succeeded"


async def test_a_job_started_as_its_node_leaves_is_handed_back_unattempted():
    """A node that leaves while a start is in flight gets that job after it stopped taking
    jobs: it goes back to the queue as it was, and another node runs it (counted as a
    start, it would have failed WORKER_DIED there, never having run)."""
    with redis_prefix() as (_, prefix):
        mode = {"redis_url": REDIS_URL, "workers": 1,
                "shared": {"redis_prefix": prefix, "heartbeat_s": 0.2, "claim_idle_s": 1.0}}
        async with app_client(**mode) as (c, manager):
            dispatcher = manager.dispatcher
            queue = dispatcher.queue
            start = queue.start

            async def late_start(node: str, timeout: float):
                while not dispatcher._stopping:
                    await asyncio.sleep(0.01)
                return await start(node, 0)

            queue.start = late_start
            await asyncio.sleep(1.5)  # the take in progress from before the patch ends
            job_id = (await c.post("/v1/jobs", json=body(seed=3))).json()["id"]
            await manager.end_jobs()
        async with app_client(**mode) as (c, _):
            job = (await c.get(f"/v1/jobs/{job_id}?wait=30")).json()
    assert job["status"] == "succeeded", job
