"""The Python client against a real service on a loopback port."""

from __future__ import annotations

import asyncio
import threading
import time
from urllib.parse import urlparse

import httpx
import pytest
from planner_client import AsyncPlannerClient, PlannerClient, PlannerError

from tests.client.proxy import DroppingProxy
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.servers import start_server, stop_server

MEDIUM = {"population": 40, "iterations": 300, "seed": 4, "stall_iterations": 0}
LONG = {**LONG_JOB, "seed": 2}


def test_plan_submit_get_wait_stream(live):
    with PlannerClient(live.url) as client:
        result = client.plan(field_map(CASE1_OBSTACLES), settings=MEDIUM)
        assert result.feasible and result.path[0] == (20, 80)
        assert result.metrics.min_clearance >= 0 and result.timing.total_s > 0
        job = client.submit(field_map(CASE1_OBSTACLES), algorithm="pso", search="2d",
                            settings=MEDIUM)
        assert job.status in ("queued", "running") and job.algorithm == "pso"
        events = list(client.stream(job.id))
        assert events[-1].event == "result" and events[-1].result.feasible
        assert [e.id for e in events] == list(range(1, len(events) + 1))
        finished = client.wait(job.id)
        assert finished.status == "succeeded"
        assert finished.result.path == events[-1].result.path
        assert client.get(job.id).progress.iteration == MEDIUM["iterations"]
        assert "gwo-woa" in client.algorithms()["algorithms"]


@pytest.mark.parametrize("kind", ["sync", "async"])
def test_summaries_give_many_jobs_states_in_the_order_asked(live, kind):
    with PlannerClient(live.url) as client:
        first, second = (client.submit(field_map(CASE1_OBSTACLES), settings=MEDIUM)
                         for _ in range(2))
        client.wait(first.id)
    asked = [second.id, "unknown", first.id, *[first.id] * 120]  # two listings
    if kind == "sync":
        with PlannerClient(live.url) as client:
            got = client.summaries(asked)
    else:
        async def read() -> list:
            async with AsyncPlannerClient(live.url) as client:
                return await client.summaries(asked)
        got = asyncio.run(read())
    assert [s.id for s in got] == [second.id, first.id, *[first.id] * 120]
    assert got[1].finished and got[1].status == "succeeded" and got[1].feasible
    assert got[1].algorithm == "gwo-woa" and got[1].created_at


def test_cancel(live):
    with PlannerClient(live.url) as client:
        job = client.submit(field_map(CASE1_OBSTACLES), settings=LONG)
        cancelled = client.cancel(job.id)
        assert cancelled.status == "cancelled"


def test_server_error_becomes_an_exception_with_its_message(live):
    with PlannerClient(live.url) as client, pytest.raises(PlannerError) as err:
        client.plan(field_map([(20, 80, 5)]))
    assert err.value.status == 422 and err.value.code == "START_OCCUPIED"
    assert "obstacle 0" in err.value.detail
    assert err.value.errors[0]["loc"] == ["body", "map", "start"]
    with PlannerClient(live.url) as client, pytest.raises(PlannerError) as err:
        client.get("missing")
    assert err.value.code == "JOB_NOT_FOUND"


def test_stream_survives_the_connection_dropping(live):
    port = urlparse(live.url).port
    proxy = DroppingProxy(("127.0.0.1", port), drops=2, after_bytes=600)
    try:
        with PlannerClient(proxy.url, backoff=0.05) as client:
            job = client.submit(field_map(CASE1_OBSTACLES),
                                settings={**MEDIUM, "iterations": 2000})
            events = list(client.stream(job.id))
        assert proxy.dropped == 2
        assert [e.id for e in events] == list(range(1, len(events) + 1))
        assert events[-1].event == "result"
    finally:
        proxy.close()


def test_submit_retries_a_full_queue_after_retry_after():
    server = start_server(PLANNER_WORKERS="1", PLANNER_JOBS__MAX_QUEUE="0")
    try:
        with PlannerClient(server.url, retries=0) as impatient, \
                PlannerClient(server.url, retries=5) as patient:
            blocker = impatient.submit(field_map(CASE1_OBSTACLES), settings=LONG)
            with pytest.raises(PlannerError) as err:
                impatient.submit(field_map(CASE1_OBSTACLES), settings=MEDIUM)
            assert err.value.status == 429 and err.value.code == "QUEUE_FULL"
            threading.Timer(1.5, impatient.cancel, args=(blocker.id,)).start()
            t0 = time.monotonic()
            job = patient.submit(field_map(CASE1_OBSTACLES), settings=MEDIUM)
            assert time.monotonic() - t0 >= 1.0  # waited as told, then got in
            assert patient.wait(job.id, timeout=60).status == "succeeded"
    finally:
        stop_server(server)


def test_async_client(live):
    async def scenario():
        async with AsyncPlannerClient(live.url) as client:
            result = await client.plan(field_map(CASE1_OBSTACLES), settings=MEDIUM)
            job = await client.submit(field_map(CASE1_OBSTACLES), settings=MEDIUM)
            events = [e async for e in client.stream(job.id)]
            finished = await client.wait(job.id, timeout=60)
            long = await client.submit(field_map(CASE1_OBSTACLES), settings=LONG)
            cancelled = await client.cancel(long.id)
            with pytest.raises(PlannerError):
                await client.get("missing")
            return result, events, finished, cancelled

    result, events, finished, cancelled = asyncio.run(scenario())
    assert result.feasible and events[-1].event == "result"
    assert finished.status == "succeeded" and cancelled.status == "cancelled"


@pytest.fixture(scope="module")
def small_queue():
    """A real service whose queue holds only four jobs: a fleet's batch must wait for room."""
    server = start_server(PLANNER_WORKERS="2", PLANNER_JOBS__MAX_QUEUE="4")
    yield server
    stop_server(server)


def _fleet(count: int) -> list[dict]:
    return [{"map": field_map(CASE1_OBSTACLES),
             "settings": {"population": 20, "iterations": 30, "seed": seed}}
            for seed in range(count)]


def test_submit_many_resends_what_the_queue_refused_and_as_completed_follows_all(small_queue):
    occupied = {"map": field_map(CASE1_OBSTACLES, start=(50, 50))}
    requests = _fleet(12)
    requests.insert(5, occupied)
    with PlannerClient(small_queue.url) as client:
        outcomes = client.submit_many(requests, batch_size=5, timeout=60)
        assert isinstance(outcomes[5], PlannerError) and outcomes[5].code == "START_OCCUPIED"
        jobs = [o for k, o in enumerate(outcomes) if k != 5]
        assert all(j.status in ("queued", "running", "succeeded") for j in jobs)
        ids = [j.id for j in jobs]
        assert len(set(ids)) == 12  # each plan queued once, in the end
        done = list(client.as_completed(ids, timeout=60))
    assert sorted(j.id for j in done) == sorted(ids)
    assert all(j.status == "succeeded" and j.result.feasible for j in done)
    assert sorted(j.request["settings"]["seed"] for j in done) == list(range(12))


def test_async_submit_many_and_as_completed(small_queue):
    async def run() -> tuple[list, list[str]]:
        async with AsyncPlannerClient(small_queue.url) as client:
            outcomes = await client.submit_many(_fleet(9), batch_size=4, timeout=60)
            ids = [o.id for o in outcomes]
            return [job async for job in client.as_completed(ids, timeout=60)], ids

    done, ids = asyncio.run(run())
    assert sorted(j.id for j in done) == sorted(ids)
    assert all(j.status == "succeeded" for j in done)


def test_as_completed_gives_up_at_its_timeout(small_queue):
    with PlannerClient(small_queue.url) as client:
        job = client.submit(field_map(CASE1_OBSTACLES), settings=LONG)
        with pytest.raises(TimeoutError):
            list(client.as_completed([job.id], timeout=1.0))
        client.cancel(job.id)


@pytest.fixture(scope="module")
def short_feed():
    """One worker, and feeds that keep only the latest ten ends."""
    server = start_server(PLANNER_WORKERS="1", PLANNER_EVENTS__MAX_FEED_EVENTS="10")
    yield server
    stop_server(server)


@pytest.mark.parametrize("kind", ["sync", "async"])
def test_as_completed_finds_the_ends_whose_events_were_lost(short_feed, kind):
    # The feed stalls after one event while 24 jobs end; it keeps ten of them, so resuming
    # cannot give the rest: the client must find them by reading the jobs.
    proxy = DroppingProxy(("127.0.0.1", urlparse(short_feed.url).port), drops=1,
                          stall_after_events=1)
    try:
        with PlannerClient(short_feed.url) as direct:
            blocker = direct.submit(field_map(CASE1_OBSTACLES), settings=LONG)
            ids = [j.id for j in direct.submit_many(_fleet(24), timeout=30)]

            def release() -> None:
                while not proxy.dropped:  # the feed is open: the blocker's end goes first
                    time.sleep(0.05)
                time.sleep(0.5)
                direct.cancel(blocker.id)

            threading.Thread(target=release, daemon=True).start()
            if kind == "sync":
                with PlannerClient(proxy.url) as client:
                    done = list(client.as_completed(ids, timeout=40, recheck_s=2.0))
            else:
                async def follow() -> list:
                    async with AsyncPlannerClient(proxy.url) as client:
                        return [j async for j in client.as_completed(ids, timeout=40,
                                                                     recheck_s=2.0)]
                done = asyncio.run(follow())
        assert sorted(j.id for j in done) == sorted(ids)
        assert all(j.status == "succeeded" for j in done)
    finally:
        proxy.close()


def _seen(request: httpx.Request) -> str:
    """What a request was: a listing of jobs (LIST), a job read (READ), or its path."""
    path = request.url.path
    if path == "/v1/jobs" and request.method == "GET":
        return "LIST"
    return "READ" if path.startswith("/v1/jobs/") else path


class Counting(httpx.HTTPTransport):
    """A transport that notes what each request was."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[str] = []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        self.seen.append(_seen(request))
        return super().handle_request(request)


class AsyncCounting(httpx.AsyncHTTPTransport):
    def __init__(self) -> None:
        super().__init__()
        self.seen: list[str] = []

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        self.seen.append(_seen(request))
        return await super().handle_async_request(request)


@pytest.mark.parametrize("kind", ["sync", "async"])
def test_as_completed_looks_at_its_jobs_a_hundred_a_listing_and_reads_only_the_ended(kind):
    """Opening its feed, as_completed read each awaited job whole, one GET apiece: 500
    jobs queued at once cost the service 500 requests (and the workers' CPU on a small
    machine) before the first had ended. A listing by id now says which have ended, and
    the feed brings each job whole as it ends."""
    server = start_server(PLANNER_WORKERS="1", PLANNER_JOBS__MAX_QUEUE="200",
                          PLANNER_ACCESS__RATE_LIMIT_PER_S="0")
    try:
        with PlannerClient(server.url) as direct:
            blocker = direct.submit(field_map(CASE1_OBSTACLES), settings=LONG)
            ids = [j.id for j in direct.submit_many(_fleet(150), timeout=30)]
            assert len(ids) == 150
            counting = Counting() if kind == "sync" else AsyncCounting()

            def release() -> None:
                while "LIST" not in counting.seen:
                    time.sleep(0.02)
                time.sleep(0.3)
                direct.cancel(blocker.id)

            threading.Thread(target=release, daemon=True).start()
            done: list = []
            with pytest.raises(PlannerError) as gone:  # once every other job is yielded
                if kind == "sync":
                    with PlannerClient(server.url, transport=counting) as client:
                        done.extend(client.as_completed(ids + ["unknown"], timeout=60))
                else:
                    async def follow() -> None:
                        async with AsyncPlannerClient(server.url, transport=counting) as c:
                            async for job in c.as_completed(ids + ["unknown"], timeout=60):
                                done.append(job)
                    asyncio.run(follow())
        assert gone.value.code == "JOB_NOT_FOUND" and "unknown" in gone.value.detail
        assert sorted(j.id for j in done) == sorted(ids)
        assert all(j.status == "succeeded" and j.result.feasible for j in done)
        # Two listings of the 151 ids at the start (and one per recheck, were any due);
        # each of the 150 jobs came whole in its event as it ended (no read of its own),
        # and the unknown id was read once (its 404 tells it from a job the listing missed).
        assert 2 <= counting.seen.count("LIST") <= 4
        assert counting.seen.count("READ") == 1
    finally:
        stop_server(server)


def test_submit_many_keeps_every_outcome_when_a_batch_is_refused_whole():
    # The second batch is past the body limit (a 413 for the whole request): its plans get
    # that error, and the first and third batches' jobs are still returned.
    server = start_server(PLANNER_WORKERS="1", PLANNER_LIMITS__MAX_BODY_BYTES="20000")
    try:
        corner = [(2.0 + 0.02 * k, 2.0, 0.01) for k in range(300)]
        heavy = {"map": field_map(corner), "settings": {"population": 10, "iterations": 5}}
        requests = _fleet(3) + [heavy] * 3 + _fleet(2)
        with PlannerClient(server.url) as client:
            outcomes = client.submit_many(requests, batch_size=3, timeout=30)
            assert [type(o).__name__ for o in outcomes] == ["Job"] * 3 + [
                "PlannerError"] * 3 + ["Job"] * 2
            assert {o.status for o in outcomes[3:6]} == {413}
            done = list(client.as_completed([o.id for o in outcomes if o not in
                                             outcomes[3:6]], timeout=30))
        assert len(done) == 5 and all(j.status == "succeeded" for j in done)
    finally:
        stop_server(server)
