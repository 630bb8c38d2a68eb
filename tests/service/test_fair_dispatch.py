"""Fair dispatch, embedded and shared alike: a free worker goes to the waiting client with
the fewest running jobs."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator, Iterator
from datetime import datetime

import anyio
import pytest

from service.app import create_app
from service.backends import backends
from service.queue import JobQueue
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, field_map
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip
from tests.service.conftest import API_KEYS, keyed_client, wait_ready
from tests.service.test_store_contract import on_redis

pytestmark = pytest.mark.anyio


@pytest.fixture(params=["memory", "redis"])
async def queue(request, anyio_backend) -> AsyncIterator[JobQueue]:
    if request.param == "memory":
        yield backends(ServiceSettings(workers=1)).queue
        return
    async with on_redis() as (chosen, _):
        yield chosen.queue


@contextlib.contextmanager
def mode_settings(mode: str, **fields) -> Iterator[ServiceSettings]:
    """Settings of an embedded or a shared (real Redis, a prefix of its own) service."""
    if mode == "embedded":
        yield ServiceSettings(**fields)
        return
    sync = redis_or_skip()
    prefix = fresh_prefix()
    try:
        yield ServiceSettings(**fields, redis_url=REDIS_URL,
                              shared={"redis_prefix": prefix, "heartbeat_s": 0.2})
    finally:
        delete_prefix(sync, prefix)
        sync.close()


async def test_the_queue_serves_the_client_with_fewest_running_then_round_robin(queue):
    for i in range(4):
        assert await queue.put(f"a{i}", "alice", 10, 10) == "queued"
    first = await queue.take("n", timeout=0)
    assert first.job_id == "a0"
    await queue.put("b0", "bob", 10, 10)
    await queue.put("b1", "bob", 10, 10)
    # Alice runs one, Bob none: Bob's job goes first although Alice's waited longer.
    assert (await queue.take("n", timeout=0)).job_id == "b0"
    # One each running: alice, served longer ago, is next; then they alternate.
    await queue.done(first)
    order = [(await queue.take("n", timeout=0)).job_id for _ in range(3)]
    assert order == ["a1", "b1", "a2"]
    assert await queue.depth() == 1


@pytest.mark.parametrize("mode", ["embedded", "shared"])
async def test_one_client_s_queued_jobs_do_not_delay_another_s_single_job(anyio_backend, mode):
    # Each job runs for a tenth of a second or so: far longer than a submission takes in
    # either mode, so that the count below is about the dispatch, not about timing.
    job = {"map": field_map(CASE1_OBSTACLES), "settings": {"population": 60,
                                                           "iterations": 300,
                                                           "stall_iterations": 0}}
    with mode_settings(mode, workers=1, jobs={"max_queue": 16, "queue_share": 1.0},
                       access={"api_keys": API_KEYS}) as settings:
        await _one_job_among_many(create_app(settings), job)


async def _one_job_among_many(app, job: dict) -> None:
    async with app.router.lifespan_context(app):
        alice, bob = keyed_client(app, "alice"), keyed_client(app, "bob")
        await wait_ready(alice)
        theirs = []
        for seed in range(10):
            r = await alice.post("/v1/jobs", json={**job, "settings": {
                **job["settings"], "seed": seed}})
            assert r.status_code == 202, r.text
            theirs.append(r.json()["id"])
        r = await bob.post("/v1/jobs", json=job)
        assert r.status_code == 202, r.text
        mine = r.json()["id"]
        ended = {}
        with anyio.fail_after(120):
            for who, job_id in [(bob, mine)] + [(alice, j) for j in theirs]:
                while (view := (await who.get(f"/v1/jobs/{job_id}")).json())["status"] in (
                        "queued", "running"):
                    await anyio.sleep(0.05)
                assert view["status"] == "succeeded", view
                ended[job_id] = datetime.fromisoformat(view["started_at"])
        bob_started = ended[mine]
        started = [ended[j] for j in theirs]
        before = sum(s < bob_started for s in started)
        # One of Alice's was running when Bob's arrived, and at most one more may have been
        # taken meanwhile; without fairness all ten ran first.
        assert before <= 2, (before, started, bob_started)
        await alice.aclose()
        await bob.aclose()
