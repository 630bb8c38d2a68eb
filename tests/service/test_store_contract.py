"""One contract, two implementations: the in-memory and the Redis job store and queue."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
import uuid
from collections.abc import AsyncIterator

import pytest
from redis.exceptions import ConnectionError as RedisConnectionError

from service.backends import Backends, backends
from service.queue import Claim, JobQueue, NodeBeat
from service.settings import ServiceSettings
from service.store import JobState, LoggedEvent, StoreUnavailable
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

pytestmark = pytest.mark.anyio


JOBS = {"job_ttl_s": 1.0, "max_jobs_kept": 2}
SHARED = {"claim_idle_s": 0.3, "heartbeat_s": 0.1}


@contextlib.asynccontextmanager
async def on_redis() -> AsyncIterator[tuple[Backends, ServiceSettings]]:
    sync = redis_or_skip()
    prefix = fresh_prefix()
    settings = ServiceSettings(jobs=JOBS, shared={**SHARED, "redis_prefix": prefix},
                               redis_url=REDIS_URL)
    chosen = backends(settings)
    try:
        yield chosen, settings
    finally:
        await chosen.queue.close()
        await chosen.store.close()
        delete_prefix(sync, prefix)
        sync.close()


@pytest.fixture
async def redis_parts(anyio_backend) -> AsyncIterator[tuple[Backends, ServiceSettings]]:
    async with on_redis() as found:
        yield found


@pytest.fixture(params=["memory", "redis"])
async def parts(request, anyio_backend) -> AsyncIterator[tuple[Backends, ServiceSettings]]:
    if request.param == "redis":
        async with on_redis() as found:
            yield found
        return
    settings = ServiceSettings(jobs=JOBS, shared=SHARED)
    yield backends(settings), settings


def job(client: str = "alice", *, listed: bool = True, created: float | None = None) -> JobState:
    request = {"algorithm": "gwo", "search": "1d", "map": {}, "settings": {},
               "progress_path": False}
    return JobState(id=uuid.uuid4().hex, client=client, request=request, time_limit_s=5.0,
                    listed=listed, created=time.time() if created is None else created)


async def test_a_job_round_trips_and_updates_keep_other_fields(parts):
    (chosen, _) = parts
    store = chosen.store
    j = job()
    await store.add(j)
    assert await store.get(j.id) == j
    await store.update(j.id, status="running", started=12.5, progress={"iteration": 3})
    got = await store.get(j.id)
    assert (got.status, got.started, got.progress, got.client) == (
        "running", 12.5, {"iteration": 3}, "alice")
    assert await store.get("nope") is None
    await store.update("nope", status="running")  # an unknown job stays unknown
    assert await store.get("nope") is None


async def test_events_are_numbered_from_one_and_end_with_the_final_one(parts):
    store = parts[0].store
    j = job()
    await store.add(j)
    assert await store.last_event_id(j.id) == 0
    assert await store.append(j.id, "progress", {"i": 1}, progress={"i": 1}) == 1
    assert await store.append(j.id, "progress", {"i": 2}) == 2
    assert await store.last_event_id(j.id) == 2
    events, closed = await store.events_after(j.id, 0, timeout=0.1)
    assert [(e.id, e.event, e.data) for e in events] == [(1, "progress", {"i": 1}),
                                                         (2, "progress", {"i": 2})]
    assert not closed and (await store.get(j.id)).progress == {"i": 1}
    assert await store.append(j.id, "result", {"ok": True}, final=True, status="succeeded") == 3
    assert await store.append(j.id, "progress", {"i": 4}) == 0  # closed
    events, closed = await store.events_after(j.id, 2, timeout=0.1)
    assert [e.id for e in events] == [3] and closed and await store.last_event_id(j.id) == 3
    assert (await store.get(j.id)).status == "succeeded"
    assert await store.append("nope", "progress", {}) == 0
    assert await store.events_after("nope", 0, timeout=0.1) == ([], True)
    assert await store.last_event_id("nope") == 0


async def test_a_waiting_reader_wakes_for_the_next_event_and_times_out_without_one(parts):
    store = parts[0].store
    j = job()
    await store.add(j)
    t0 = time.monotonic()
    assert await store.events_after(j.id, 0, timeout=0.3) == ([], False)
    assert time.monotonic() - t0 >= 0.25
    reader = asyncio.ensure_future(store.events_after(j.id, 0, timeout=5))
    await asyncio.sleep(0.2)
    assert not reader.done()
    await store.append(j.id, "progress", {"i": 1})
    events, closed = await asyncio.wait_for(reader, 2)
    assert [e.id for e in events] == [1] and not closed


async def test_listing_is_per_client_newest_first_with_pages_and_a_status_filter(parts):
    store = parts[0].store
    now = time.time()
    mine = [job(created=now + i) for i in range(5)]
    for j in [*mine, job("bob", created=now + 10), job(listed=False, created=now + 11)]:
        await store.add(j)
    await store.update(mine[1].id, status="succeeded")
    first = await store.recent("alice", 3)
    assert [j.id for j in first] == [j.id for j in mine[::-1][:3]]
    rest = await store.recent("alice", 3, before=first[-1].created)
    assert [j.id for j in rest] == [mine[1].id, mine[0].id]
    assert [j.id for j in await store.recent("alice", 10, "succeeded")] == [mine[1].id]
    assert [j.client for j in await store.recent("bob", 10)] == ["bob"]
    many = await store.many([mine[3].id, "nope", mine[0].id])
    assert [j and j.id for j in many] == [mine[3].id, None, mine[0].id]
    assert many[0].status == "queued" and (await store.many([]) == [])


async def test_retention_caps_listed_finished_jobs_and_forgets_after_the_ttl(parts):
    store = parts[0].store
    unlisted = job(listed=False)
    done = [job(created=time.time() + i) for i in range(3)]
    for j in [unlisted, *done]:
        await store.add(j)
    for j in [unlisted, *done]:
        await store.end(j.id, "result", {}, status="succeeded", finished=time.time())
    # Cap 2: the oldest listed one goes; the unlisted sync job does not count.
    assert await store.get(done[0].id) is None
    assert await store.get(done[1].id) is not None and await store.get(unlisted.id)
    await asyncio.sleep(1.2)
    await store.sweep()
    for j in [unlisted, *done]:
        assert await store.get(j.id) is None
        assert await store.events_after(j.id, 0, timeout=0.1) == ([], True)


async def test_the_queue_is_bounded_fifo_and_a_waiting_job_can_be_withdrawn(parts):
    queue = parts[0].queue
    ids = [uuid.uuid4().hex for _ in range(3)]
    assert [await queue.put(i, "alice", 2, 2) for i in ids] == ["queued", "queued", "full"]
    assert await queue.depth() == 2
    assert await queue.withdraw(ids[0], "alice") and not await queue.withdraw(ids[0], "alice")
    claim = await queue.take("node-a", timeout=1)
    assert (claim.job_id, claim.client, claim.takeover) == (ids[1], "alice", False)
    assert await queue.depth() == 0 and not await queue.withdraw(ids[1], "alice")
    # The withdrawn one is skipped. A short wait: node-a beats for nothing here, and a take
    # past claim_idle_s (0.3 s) after the first would take the claim over (a CI run did).
    assert await queue.take("node-a", timeout=0.05) is None
    await queue.hand_back(claim)
    assert (await queue.take("node-a", timeout=1)).job_id == ids[1]


async def test_a_held_submission_wakes_as_soon_as_a_job_leaves_the_queue(parts):
    queue = parts[0].queue
    await queue.room(0.05)  # a Redis queue starts hearing of freed slots here
    await asyncio.sleep(0.2)
    ids = [uuid.uuid4().hex for _ in range(2)]
    for job_id in ids:
        assert await queue.put(job_id, "alice", 2, 2) == "queued"
    loop = asyncio.get_running_loop()

    async def after(delay: float, leave) -> None:
        await asyncio.sleep(delay)
        await leave()

    for leave in (lambda: queue.take("node-a", timeout=1),
                  lambda: queue.withdraw(ids[1], "alice")):
        t0 = loop.time()
        leaving = asyncio.create_task(after(0.05, leave))
        await queue.room(5.0)
        woke = loop.time() - t0
        await leaving
        # Redis's held submissions look again after 0.25 s even unwoken; memory's never.
        assert woke < 0.2, woke


async def test_a_lone_client_fills_the_queue_and_shares_apply_when_others_wait(parts):
    queue = parts[0].queue
    # Alone, Alice may fill the queue (limit 4, share 2)...
    assert [await queue.put(f"a{i}", "alice", 4, 2) for i in range(5)] == [
        "queued"] * 4 + ["full"]
    # ...and Bob, below his share, still gets in: into the reserve of one share.
    assert await queue.put("b0", "bob", 4, 2) == "queued"
    assert await queue.put("a4", "alice", 4, 2) == "client_full"  # Bob waits now
    assert await queue.put("b1", "bob", 4, 2) == "queued"
    assert await queue.put("c0", "carol", 4, 2) == "full"  # limit + share reached
    assert await queue.depth() == 6
    assert (await queue.take("node-a", timeout=1)).job_id == "a0"
    assert (await queue.take("node-a", timeout=1)).job_id == "b0"  # fair dispatch
    assert await queue.put("c0", "carol", 4, 2) == "queued"
    assert await queue.withdraw("b1", "bob")
    # Bob has none waiting, Carol one: Alice is past her share while Carol waits.
    assert await queue.put("a4", "alice", 4, 2) == "client_full"
    assert await queue.withdraw("c0", "carol")
    assert await queue.put("a4", "alice", 4, 2) == "queued"  # alone again, below the limit
    assert await queue.put("a5", "alice", 4, 2) == "full"


async def test_a_queue_without_a_reserve_stops_at_its_limit(parts):
    queue = parts[0].queue
    # Idle workers raise the limit to 2 and the share with it; a queue of 0 keeps no reserve.
    assert [await queue.put(f"a{i}", "alice", 2, 3, reserve=0) for i in range(3)] == [
        "queued", "queued", "full"]
    assert await queue.put("b0", "bob", 2, 3, reserve=0) == "full"


async def test_cancels_reach_every_listener_and_heartbeats_count_workers(parts):
    queue = parts[0].queue
    heard: list[str] = []

    async def listen() -> None:
        async for job_id in queue.cancels():
            heard.append(job_id)

    listener = asyncio.ensure_future(listen())
    await asyncio.sleep(0.3)  # subscribed
    await queue.cancel("job-1")
    for _ in range(40):
        if heard:
            break
        await asyncio.sleep(0.05)
    listener.cancel()
    assert heard == ["job-1"]
    await queue.keep("node-a", [], NodeBeat("node-a", 2, 1))
    await queue.keep("node-b", [], NodeBeat("node-b", 1, 0))
    assert await queue.live_workers() == (3, 1)
    assert (await queue.load()).seconds_per_work is None  # no job has run
    await queue.record_duration(2.0)
    await queue.record_duration(10.0, 3.0)
    load = await queue.load()
    assert load.seconds_per_work == 3.0  # their seconds over their work
    assert load.workers == 3


async def test_the_queue_knows_the_work_waiting(parts):
    queue = parts[0].queue

    async def waiting() -> tuple[int, float]:
        load = await queue.load()
        return load.depth, load.queued_work

    assert await waiting() == (0, 0)
    for job_id, work in (("a", 5.0), ("b", 7.0), ("c", 11.0)):
        assert await queue.put(job_id, "alice", 10, 10, work=work) == "queued"
    assert await waiting() == (3, 23.0)
    claim = await queue.take("node-a", timeout=1)
    assert claim.job_id == "a" and await waiting() == (2, 18.0)
    await queue.hand_back(claim)  # back in the queue, with its work
    assert await waiting() == (3, 23.0)
    assert await queue.withdraw("b", "alice")
    assert await waiting() == (2, 16.0)
    claim = await queue.take("node-a", timeout=1)
    await queue.done(claim)
    assert await waiting() == (1, 11.0)


async def test_an_admitted_job_is_kept_and_queued_and_a_refused_one_leaves_no_trace(parts):
    (chosen, _) = parts
    store, queue = chosen.store, chosen.queue
    first, second, sync_plan = job(), job(), job(listed=False)
    assert await queue.admit(first, 1, 1, reserve=0) == "queued"
    assert await queue.admit(second, 1, 1, reserve=0) == "full"
    assert await store.get(first.id) == first and await store.get(second.id) is None
    assert [j.id for j in await store.recent("alice", 10)] == [first.id]
    assert await queue.admit(sync_plan, 2, 2, reserve=0) == "queued"
    assert await store.get(sync_plan.id) == sync_plan  # kept, never listed
    assert [j.id for j in await store.recent("alice", 10)] == [first.id]
    taken = [await queue.take("node-a", timeout=1) for _ in range(2)]
    assert [c.job_id for c in taken] == [first.id, sync_plan.id]
    assert await queue.depth() == 0


async def test_an_admission_sent_twice_queues_the_job_once(parts):
    """redis-py resends a script whose reply timed out: the second run must not count the
    job against its own client's share (a 429 for a job kept and queued)."""
    (chosen, _) = parts
    store, queue = chosen.store, chosen.queue
    assert await queue.admit(job("bob"), 10, 1) == "queued"
    again = job()
    assert await queue.admit(again, 10, 1) == "queued"
    assert await queue.admit(again, 10, 1) == "queued"
    assert await queue.depth() == 2
    assert [j.id for j in await store.recent("alice", 10)] == [again.id]


async def test_a_job_ends_once_retired_and_announced_to_its_client_s_feed(parts):
    store = parts[0].store
    j = job()
    await store.add(j)
    before = await store.feed_last_id("alice")
    ended = ("alice", "ended", {"id": j.id})
    assert await store.end(j.id, "result", {"ok": True}, announce=ended,
                           status="succeeded", finished=12.5) == 1
    got = await store.get(j.id)
    assert (got.status, got.finished, got.closed) == ("succeeded", 12.5, True)
    assert await store.events_after(j.id, 0, timeout=0.1) == (
        [LoggedEvent(1, "result", '{"ok":true}')], True)
    feed = await store.feed_after("alice", before, timeout=0.1)
    assert [(e.event, e.data) for e in feed] == [("ended", {"id": j.id})]
    # Ended already: nothing is appended, set or announced again.
    assert await store.end(j.id, "error", {}, announce=ended, status="failed") == 0
    assert (await store.get(j.id)).status == "succeeded"
    assert await store.feed_last_id("alice") == feed[-1].id
    assert await store.end("nope", "result", {}, announce=ended) == 0
    assert await store.feed_last_id("alice") == feed[-1].id


async def test_a_job_held_by_a_silent_node_is_taken_over(redis_parts):
    """Redis only: in memory, the one node is this process and cannot fall silent alone."""
    chosen, settings = redis_parts
    queue = chosen.queue
    await queue.put("job-x", "alice", 5, 5)
    held = await queue.take("node-a", timeout=1)
    await queue.keep("node-a", [held], NodeBeat("node-a", 1, 1))
    assert await queue.take("node-b", timeout=0.1) is None  # still kept alive
    await asyncio.sleep(settings.shared.claim_idle_s + 0.2)  # node-a falls silent
    taken = None
    for _ in range(20):
        taken = await queue.take("node-b", timeout=0.1)
        if taken:
            break
    assert (taken.job_id, taken.client, taken.takeover) == ("job-x", "alice", True)
    assert taken.token != held.token  # the silent node's token no longer holds it


async def taken_over(queue: JobQueue, settings: ServiceSettings) -> tuple[Claim, Claim]:
    """Alice's job a0 as node-a took it before it fell silent, and as node-b took it over."""
    await queue.put("a0", "alice", 10, 10)
    held = await queue.take("node-a", timeout=1)
    await asyncio.sleep(settings.shared.claim_idle_s + 0.2)
    taken = await queue.take("node-b", timeout=1)
    assert taken.takeover and taken.job_id == "a0"
    return held, taken


async def test_a_silent_node_that_wakes_up_cannot_end_or_requeue_a_job_taken_over(
        redis_parts):
    """Redis only. The late node's done and hand-back are of a claim it no longer holds:
    the job stays the new node's, counted for its client, and is not queued twice."""
    chosen, settings = redis_parts
    queue = chosen.queue
    held, taken = await taken_over(queue, settings)
    await queue.hand_back(held)  # node-a wakes up and hands its job back, too late
    await queue.done(held)
    assert await queue.depth() == 0  # not queued again while node-b runs it
    await queue.put("a1", "alice", 10, 10)
    await queue.put("b0", "bob", 10, 10)
    # Alice still runs one (node-b's claim survived): Bob's goes first.
    assert (await queue.take("node-c", timeout=1)).job_id == "b0"
    await queue.done(taken)
    assert (await queue.take("node-c", timeout=1)).job_id == "a1"


async def test_several_nodes_taking_at_once_get_each_job_once(parts):
    queue = parts[0].queue
    ids = {f"j{i}" for i in range(12)}
    for i, job_id in enumerate(sorted(ids)):
        assert await queue.put(job_id, ("alice", "bob", "carol")[i % 3], 20, 20) == "queued"
    # No waiting: the leases (0.3 s here) would lapse, unrenewed, and be taken over.
    claims = await asyncio.gather(*(queue.take(f"node-{i}", timeout=0) for i in range(16)))
    taken = [c.job_id for c in claims if c is not None]
    assert sorted(taken) == sorted(ids) and await queue.depth() == 0


async def test_a_handed_back_job_goes_first_in_its_client_s_line(parts):
    queue = parts[0].queue
    for job_id in ("a0", "a1", "a2"):
        await queue.put(job_id, "alice", 10, 10)
    first = await queue.take("node-a", timeout=1)
    await queue.hand_back(first)
    assert await queue.depth() == 3
    order = [(await queue.take("node-a", timeout=1)).job_id for _ in range(3)]
    assert order == ["a0", "a1", "a2"]


async def test_a_taken_over_job_still_counts_as_its_client_s_running_job(redis_parts):
    """Fairness holds across a takeover, and the silent node's late heartbeat does not
    take the job back."""
    chosen, settings = redis_parts
    queue = chosen.queue
    held, taken = await taken_over(queue, settings)
    await queue.keep("node-a", [held], NodeBeat("node-a", 1, 1))  # back, too late
    await queue.put("a1", "alice", 10, 10)
    await queue.put("b0", "bob", 10, 10)
    # Alice still runs one (on node-b), Bob none: Bob's goes first.
    assert (await queue.take("node-c", timeout=1)).job_id == "b0"
    await asyncio.sleep(settings.shared.claim_idle_s + 0.2)  # node-b renews nothing either
    again = await queue.take("node-c", timeout=1)
    assert again.takeover and again.job_id in ("a0", "b0")


async def test_an_end_resent_after_a_lost_reply_still_counts_as_the_one_that_ended(
        redis_parts):
    """redis-py resends a script whose reply timed out: the END that closed the log must
    hear its own event's number again (else its caller skips the job's metrics as if
    another node had ended it), and nothing is appended or announced twice."""
    store = redis_parts[0].store
    real = store._end

    async def reply_lost_then_resent(**call):
        await real(**call)
        return await real(**call)

    store._end = reply_lost_then_resent
    j = job()
    await store.add(j)
    before = await store.feed_last_id("alice")
    ended = ("alice", "ended", {"id": j.id})
    assert await store.end(j.id, "result", {}, announce=ended, status="succeeded") == 1
    assert await store.feed_last_id("alice") == before + 1
    assert await store.events_after(j.id, 0, timeout=0.1) == (
        [LoggedEvent(1, "result", "{}")], True)
    # A different end, though, finds the job ended by another.
    store._end = real
    assert await store.end(j.id, "error", {}, announce=ended, status="failed") == 0


async def test_a_start_takes_the_next_job_and_marks_it_running_in_one_step(parts):
    (chosen, _) = parts
    store, queue = chosen.store, chosen.queue
    first, second, gone = job(), job(), job()
    for j in (first, second, gone):
        assert await queue.admit(j, 10, 10) == "queued"
    before = time.time()
    started = await queue.start("node-a", timeout=1)
    assert started.claim.job_id == first.id and started.claim.client == "alice"
    marked = started.job
    assert (marked.id, marked.status, marked.attempts) == (first.id, "running", 1)
    assert before <= marked.started <= time.time()
    assert await store.get(first.id) == marked  # the record says what the start returned
    # A job that finished meanwhile comes as it was; one the store lost comes as None.
    await store.end(second.id, "error", {}, status="cancelled")
    ended = await queue.start("node-a", timeout=1)
    assert (ended.job.status, ended.job.attempts, ended.job.started) == ("cancelled", 0, None)
    await store.remove(gone.id)
    lost = await queue.start("node-a", timeout=1)
    assert lost.claim.job_id == gone.id and lost.job is None
    assert await queue.start("node-a", timeout=0.1) is None
    # Handed back and started again: one more attempt.
    await queue.hand_back(started.claim)
    again = await queue.start("node-b", timeout=1)
    assert (again.job.id, again.job.attempts) == (first.id, 2)


async def test_done_records_how_long_the_job_took_its_worker(parts):
    queue = parts[0].queue
    for job_id, work in (("a", 4.0), ("b", 2.0)):
        assert await queue.put(job_id, "alice", 10, 10, work=work) == "queued"
    a, b = [await queue.take("node-a", timeout=1) for _ in range(2)]
    await queue.done(a, 2.0)  # 2 s for 4 units of work
    assert (await queue.load()).seconds_per_work == 0.5
    await queue.done(b)  # ended without a run to count
    assert (await queue.load()).seconds_per_work == 0.5
    assert (await queue.load()).depth == 0


async def test_an_end_may_bring_a_last_progress_event_before_its_final_one(parts):
    store = parts[0].store
    listed, unlisted = job(), job(listed=False)
    for j in (listed, unlisted):
        await store.add(j)
    last = {"iteration": 50, "best_length": 88.2}
    assert await store.end(listed.id, "result", {"ok": True}, progress=last,
                           status="succeeded") == 2
    events, closed = await store.events_after(listed.id, 0, timeout=0.1)
    assert [(e.id, e.event, e.data) for e in events] == [
        (1, "progress", last), (2, "result", {"ok": True})] and closed
    assert (await store.get(listed.id)).progress == last
    # An unlisted job (a sync plan) logs no progress, but keeps it, as append does.
    assert await store.end(unlisted.id, "result", {}, progress=last, status="succeeded") == 1
    assert (await store.get(unlisted.id)).progress == last
    # Ended already: the progress is not appended either.
    assert await store.end(listed.id, "result", {}, progress={"iteration": 51}) == 0
    assert (await store.get(listed.id)).progress == last


async def test_a_start_is_stamped_when_its_job_is_taken_not_when_it_began_to_wait(parts):
    queue = parts[0].queue

    async def later() -> JobState:
        await asyncio.sleep(0.6)
        arrived = job()  # created now, while the start waits
        assert await queue.admit(arrived, 10, 10) == "queued"
        return arrived

    adding = asyncio.ensure_future(later())
    started = await queue.start("node-a", timeout=3)
    arrived = await adding
    assert started.job.id == arrived.id and started.job.started >= arrived.created


async def test_a_start_resent_after_a_lost_reply_answers_with_the_job_it_started(
        redis_parts):
    """redis-py resends a script whose reply timed out: the resend must not start a second
    job and leave the first claimed, marked with an attempt it never made."""
    chosen, settings = redis_parts
    queue = chosen.queue
    first, second = job(), job()
    for j in (first, second):
        assert await queue.admit(j, 10, 10) == "queued"
    run = [chosen.store.prefix, json.dumps(time.time()),
           f"{settings.shared.redis_prefix}:start:{uuid.uuid4().hex}"]
    answers = [await queue._run(queue._start, "node-a", settings.shared.claim_idle_s,
                                "room", *run) for _ in range(2)]
    assert answers[0][:4] == answers[1][:4] and answers[0][0] == first.id
    assert (await chosen.store.get(first.id)).attempts == 1  # counted once
    assert await queue.depth() == 1  # the second job still waits


async def test_a_start_whose_call_failed_is_answered_by_the_next_one(redis_parts):
    """A START that ran but whose reply never came (its call failed with the store
    unavailable) left its job claimed and marked: the next call answers with that job."""
    chosen, _ = redis_parts
    queue = chosen.queue
    first, second = job(), job()
    for j in (first, second):
        assert await queue.admit(j, 10, 10) == "queued"
    script = queue._start

    async def lost_reply(**kwargs):
        await script(**kwargs)
        raise RedisConnectionError("the reply was lost")

    queue._start = lost_reply
    with pytest.raises(StoreUnavailable):
        await queue.start("node-a", timeout=1)
    queue._start = script
    started = await queue.start("node-a", timeout=1)
    assert started.job.id == first.id and started.job.attempts == 1
    assert await queue.depth() == 1  # the second still waits
