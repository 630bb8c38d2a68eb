"""What a fleet manager with many jobs uses: a batch of plans in one request, a long-poll
that answers when a job ends, and one event stream for all its jobs."""

from __future__ import annotations

import json

import anyio
import httpx
import pytest
from httpx_sse import connect_sse

from service.app import create_app
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip
from tests.servers import start_server, stop_server
from tests.service.conftest import (
    API_KEYS,
    KEYS,
    keyed_client,
    limited_settings,
    problem_of,
    wait_ready,
)

pytestmark = pytest.mark.anyio


def plan(seed: int = 1, **settings) -> dict:
    return {"map": field_map(CASE1_OBSTACLES),
            "settings": {"population": 20, "iterations": 30, "seed": seed, **settings}}


async def test_a_batch_answers_each_plan_on_its_own_in_order(client_as):
    alice, bob = client_as("alice"), client_as("bob")
    occupied = {"map": field_map(CASE1_OBSTACLES, start=(50, 50))}
    crowded = {"map": field_map([(1, 1, 0.1)] * 501)}  # past this app's 500 obstacles
    r = await alice.post("/v1/jobs/batch", json={"jobs": [
        plan(1), {"map": {"start": [1, 1]}}, occupied, crowded, 1, plan(2)]})
    assert r.status_code == 202, r.text
    items = r.json()["jobs"]
    assert [bool(i["job"]) for i in items] == [True, False, False, False, False, True]
    assert items[1]["problem"]["code"] == "INVALID_REQUEST"
    assert ["body", "map", "goal"] in [e["loc"] for e in items[1]["problem"]["errors"]]
    assert items[2]["problem"]["code"] == "START_OCCUPIED"
    assert items[2]["problem"]["errors"][0]["loc"] == ["body", "map", "start"]
    assert items[3]["problem"]["code"] == "LIMIT_EXCEEDED"
    # Not an object at all: a problem of its own too, as POST /v1/jobs would answer.
    assert items[4]["problem"]["code"] == "INVALID_REQUEST"
    assert items[4]["problem"]["errors"][0]["loc"] == ["body"]
    ids = [items[0]["job"]["id"], items[5]["job"]["id"]]
    for job_id, seed in zip(ids, (1, 2), strict=True):
        job = (await alice.get(f"/v1/jobs/{job_id}", params={"wait": 30})).json()
        assert job["status"] == "succeeded" and job["result"]["feasible"]
        assert job["request"]["settings"]["seed"] == seed
        problem_of(await bob.get(f"/v1/jobs/{job_id}"), 404, "JOB_NOT_FOUND")
        problem_of(await bob.get(f"/v1/jobs/{job_id}", params={"wait": 1}), 404,
                   "JOB_NOT_FOUND")


async def test_a_batch_past_its_limit_or_empty_is_refused_whole(anyio_backend):
    app = create_app(limited_settings(limits={"max_batch_jobs": 3}))
    async with app.router.lifespan_context(app), keyed_client(app, None) as c:
        body = problem_of(await c.post("/v1/jobs/batch", json={"jobs": [plan()] * 4}), 422,
                          "LIMIT_EXCEEDED")
        assert body["errors"][0]["loc"] == ["body", "jobs"]
        problem_of(await c.post("/v1/jobs/batch", json={"jobs": []}), 422, "INVALID_REQUEST")
        problem_of(await c.post("/v1/jobs/batch", json={"jobs": "x"}), 422, "INVALID_REQUEST")
        # An unknown field is refused as POST /v1/jobs refuses one: it was queued unread.
        extra = problem_of(await c.post("/v1/jobs/batch", json={"jobs": [plan()],
                                                                "priority": "high"}),
                           422, "INVALID_REQUEST")
        assert extra["errors"][0]["loc"] == ["body", "priority"]
        assert (await c.get("/v1/jobs")).json()["jobs"] == []  # nothing was queued


async def test_a_batch_past_the_queue_says_when_to_retry_each_refused_plan(anyio_backend):
    app = create_app(ServiceSettings(workers=1, jobs={"max_queue": 2},
                                     access={"api_keys": API_KEYS}))
    async with app.router.lifespan_context(app), keyed_client(app, "alice") as c:
        await wait_ready(c)
        long = plan(**LONG_JOB)
        items = (await c.post("/v1/jobs/batch", json={"jobs": [long] * 5})).json()["jobs"]
        queued = [i["job"]["id"] for i in items if i["job"]]
        # The idle worker's one, then the queue's two; the rest each hear QUEUE_FULL.
        assert len(queued) == 3
        refused = [i for i in items if i["problem"]]
        assert [i["problem"]["code"] for i in refused] == ["QUEUE_FULL"] * 2
        assert all(i["retry_after"] >= 1 for i in refused)
        for job_id in queued:
            await c.delete(f"/v1/jobs/{job_id}")


async def test_a_long_poll_answers_at_the_end_or_when_its_wait_runs_out(client_as):
    alice = client_as("alice")
    job = (await alice.post("/v1/jobs", json=plan(**LONG_JOB))).json()
    with anyio.fail_after(20):
        running = (await alice.get(f"/v1/jobs/{job['id']}", params={"wait": 0.5})).json()
    assert running["status"] in ("queued", "running")
    await alice.delete(f"/v1/jobs/{job['id']}")
    ended = (await alice.get(f"/v1/jobs/{job['id']}", params={"wait": 30})).json()
    assert ended["status"] == "cancelled"
    for bad in ("-1", "nan", "soon"):
        problem_of(await alice.get(f"/v1/jobs/{job['id']}", params={"wait": bad}), 422,
                   "INVALID_REQUEST")


async def test_long_polls_past_the_clients_limit_answer_at_once(anyio_backend):
    app = create_app(limited_settings(access={"api_keys": API_KEYS},
                                      events={"max_waits_per_client": 2}))
    async with app.router.lifespan_context(app), keyed_client(app, "alice") as alice:
        await wait_ready(alice)
        job = (await alice.post("/v1/jobs", json=plan(**LONG_JOB))).json()
        url = f"/v1/jobs/{job['id']}"
        answered: list[tuple[str, float]] = []

        async def poll(who: str, client: httpx.AsyncClient, wait: float) -> None:
            started = anyio.current_time()
            await client.get(url, params={"wait": wait})
            answered.append((who, anyio.current_time() - started))

        async with anyio.create_task_group() as polls:
            polls.start_soon(poll, "first", alice, 3)
            polls.start_soon(poll, "second", alice, 3)
            await anyio.sleep(0.5)
            polls.start_soon(poll, "third", alice, 3)
        await alice.delete(url)
    assert answered[0][0] == "third" and answered[0][1] < 1.0
    assert sorted(who for who, took in answered if took >= 2.5) == ["first", "second"]


async def test_a_batch_in_shared_mode(shared_client):
    items = (await shared_client.post("/v1/jobs/batch",
                                      json={"jobs": [plan(s) for s in range(4)]})).json()["jobs"]
    assert all(i["job"] for i in items)
    for item in items:
        job = (await shared_client.get(f"/v1/jobs/{item['job']['id']}",
                                       params={"wait": 30})).json()
        assert job["status"] == "succeeded" and job["result"]["feasible"]


@pytest.fixture(params=["embedded", "shared"])
def live(request):
    """A real service on loopback with alice's and bob's keys: embedded, or in shared mode
    on the real Redis (a key prefix of its own)."""
    env = {"PLANNER_WORKERS": "2", "PLANNER_ACCESS__API_KEYS": API_KEYS}
    redis = None
    if request.param == "shared":
        redis, prefix = redis_or_skip(), fresh_prefix()
        env.update(PLANNER_REDIS_URL=REDIS_URL, PLANNER_SHARED__REDIS_PREFIX=prefix)
    server = start_server(**env)
    try:
        yield server
    finally:
        stop_server(server)
        if redis is not None:
            delete_prefix(redis, prefix)
            redis.close()


def keyed(server, name: str) -> httpx.Client:
    return httpx.Client(base_url=server.url, timeout=30,
                        headers={"Authorization": f"Bearer {KEYS[name]}"})


def test_one_event_stream_carries_every_job_of_its_client_and_resumes(live):
    with keyed(live, "alice") as alice, keyed(live, "bob") as bob:
        with connect_sse(alice, "GET", "/v1/events") as source:
            # The stream starts when its headers arrive: every job ending later is in it.
            items = alice.post("/v1/jobs/batch",
                               json={"jobs": [plan(s) for s in range(3)]}).json()["jobs"]
            mine = {i["job"]["id"] for i in items}
            theirs = bob.post("/v1/jobs", json=plan(9)).json()["id"]
            bob.get(f"/v1/jobs/{theirs}", params={"wait": 30})
            events = []
            for sse in source.iter_sse():
                events.append(sse)
                if len(events) == 3:
                    break
        assert [e.event for e in events] == ["ended"] * 3
        ids = [int(e.id) for e in events]
        assert ids == sorted(set(ids)) and ids[0] >= 1
        ended = [json.loads(e.data) for e in events]
        assert {e["id"] for e in ended} == mine  # and never Bob's
        assert all(e["status"] == "succeeded" and e["feasible"] for e in ended)
        # Resumed after the first: the other two at once.
        with connect_sse(alice, "GET", "/v1/events",
                         headers={"Last-Event-ID": str(ids[0])}) as again:
            replay = [sse for _, sse in zip(range(2), again.iter_sse(), strict=False)]
        assert [json.loads(e.data)["id"] for e in replay] == [e["id"] for e in ended[1:]]
        late = alice.get("/v1/events", headers={"Last-Event-ID": str(ids[-1] + 1)})
        assert late.status_code == 422 and late.json()["errors"][0]["loc"] == [
            "header", "Last-Event-ID"]


def test_the_event_stream_sends_each_job_whole_as_it_ends_when_asked(live):
    with keyed(live, "alice") as alice:
        with connect_sse(alice, "GET", "/v1/events", params={"with_jobs": "true"}) as source:
            first = alice.post("/v1/jobs", json=plan(1)).json()["id"]
            sse = next(source.iter_sse())
            ended = json.loads(sse.data)
            # The job as a read gives it, which the client then need not make.
            assert ended["job"] == alice.get(f"/v1/jobs/{first}").json()
            assert (ended["id"], ended["job"]["status"]) == (first, "succeeded")
        # Resumed: what ended before the stream opened comes as the plain event (a replay
        # of thousands would read every job), what ends while it is open comes whole.
        with connect_sse(alice, "GET", "/v1/events", params={"with_jobs": "true"},
                         headers={"Last-Event-ID": str(int(sse.id) - 1)}) as again:
            events = again.iter_sse()
            replayed = json.loads(next(events).data)
            second = alice.post("/v1/jobs", json=plan(2)).json()["id"]
            later = json.loads(next(events).data)
        assert replayed["id"] == first and "job" not in replayed
        assert later["id"] == second
        assert later["job"] == alice.get(f"/v1/jobs/{second}").json()
        with connect_sse(alice, "GET", "/v1/events",
                         headers={"Last-Event-ID": str(int(sse.id))}) as plain:
            assert "job" not in json.loads(next(plain.iter_sse()).data)
