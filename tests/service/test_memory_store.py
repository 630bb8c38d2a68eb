"""The embedded store's retention is bounded by bytes as well as by count, and its feeds by
events."""

import asyncio
import time

from service.store import JobState, to_text
from service.store.memory import FEEDS_SHARE, MemoryJobStore
from tests.maps import field_map


def _job(job_id: str, obstacles: int) -> JobState:
    discs = [(1.0 + 0.001 * k, 50.0, 0.1) for k in range(obstacles)]
    request = {"map": field_map(discs), "settings": {}, "algorithm": "gwo-woa",
               "search": "auto", "progress_path": False}
    return JobState(job_id, "alice", request, 10.0, True, time.time())


async def _finish(store: MemoryJobStore, job_id: str) -> None:
    await store.end(job_id, "result", {"feasible": True}, status="succeeded",
                    finished=time.time(), result={"feasible": True})


def test_the_oldest_finished_jobs_go_once_their_json_exceeds_the_byte_cap():
    async def scenario() -> list[bool]:
        # The cap holds three of these jobs' JSON, the count ten.
        size = len(to_text(_job("x", 1000).request)) + len(to_text({"feasible": True}))
        store = MemoryJobStore(3600.0, 10, 1_000_000, 10_000_000, int(3.5 * size), 100)
        for k in range(6):
            await store.add(_job(f"j{k}", 1000))
            await _finish(store, f"j{k}")
        running = _job("live", 1000)
        await store.add(running)
        return [await store.get(f"j{k}") is not None for k in range(6)] + [
            await store.get("live") is not None]

    assert asyncio.run(scenario()) == [False, False, False, True, True, True, True]


def test_jobs_forgotten_early_give_their_bytes_back_to_the_cap():
    async def scenario() -> list[bool]:
        size = len(to_text(_job("x", 1000).request)) + len(to_text({"feasible": True}))
        store = MemoryJobStore(3600.0, 10, 1_000_000, 10_000_000, int(3.5 * size), 100)
        for k in range(3):
            await store.add(_job(f"j{k}", 1000))
            await _finish(store, f"j{k}")
        await store.remove("j0")
        await store.remove("j1")
        for k in range(3, 5):
            await store.add(_job(f"j{k}", 1000))
            await _finish(store, f"j{k}")
        return [await store.get(f"j{k}") is not None for k in range(5)]

    assert asyncio.run(scenario()) == [False, False, True, True, True]


def test_small_jobs_are_still_kept_up_to_the_count():
    async def scenario() -> list[bool]:
        store = MemoryJobStore(3600.0, 3, 1_000_000, 10_000_000, 50_000_000, 100)
        for k in range(5):
            await store.add(_job(f"j{k}", 3))
            await _finish(store, f"j{k}")
        return [await store.get(f"j{k}") is not None for k in range(5)]

    assert asyncio.run(scenario()) == [False, False, True, True, True]


def test_a_feed_dropped_to_bound_memory_goes_on_above_its_ids():
    async def scenario() -> tuple[list[int], int, list[int], list[int]]:
        store = MemoryJobStore(3600.0, 10, 1_000_000, 10_000_000, 10_000_000, 10)
        mine = [await store.announce("alice", "ended", {"id": f"a{k}"}) for k in range(3)]
        # Other clients' ends fill every feed's share: Alice's, the longest quiet, goes.
        for k in range(FEEDS_SHARE * 10 + 1):
            await store.announce(f"client{k % 20}", "ended", {"id": f"o{k}"})
        resumable = await store.feed_last_id("alice")
        later = [await store.announce("alice", "ended", {"id": f"b{k}"}) for k in range(2)]
        seen = [e.id for e in await store.feed_after("alice", mine[-1], timeout=0.0)]
        return mine, resumable, later, seen

    mine, resumable, later, seen = asyncio.run(scenario())
    assert resumable >= mine[-1]  # resuming after the last id she saw is not refused
    assert min(later) > mine[-1] and seen == later  # nor does she get an id twice


def test_a_stream_resuming_below_where_its_feed_begins_waits_for_news():
    # Alice's feed begins above the ids Bob's ends took: a stream of hers resuming from 0
    # has nothing to read, and must wait for it, not return at once (its loop would spin
    # and hold the event loop).
    async def scenario() -> tuple[list, float]:
        store = MemoryJobStore(3600.0, 10, 1_000_000, 10_000_000, 10_000_000, 10)
        for k in range(5):
            await store.announce("bob", "ended", {"id": f"b{k}"})
        t = time.perf_counter()
        found = await store.feed_after("alice", 0, timeout=0.3)
        return found, time.perf_counter() - t

    found, waited = asyncio.run(scenario())
    assert found == [] and waited >= 0.25
