"""The token buckets' contract, in this process and in the real Redis alike, and the shared
mode's: one bucket for every replica, this process's while Redis is out."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator

import pytest

from service.backends import MAX_LIMITED_CLIENTS, limits
from service.buckets import Buckets, LocalBuckets, Policy
from service.redis_buckets import LEASE_TTL_S, lease_size
from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

pytestmark = pytest.mark.anyio
# Three at once, then one every 100 s: no refill to speak of within a test.
SLOW = Policy("submit", rate=0.01, burst=3)


@contextlib.asynccontextmanager
async def shared_buckets(count: int = 1,
                         url: str = REDIS_URL) -> AsyncIterator[list[Buckets]]:
    """``count`` replicas' rate buckets in Redis under one fresh prefix."""
    sync = redis_or_skip()
    settings = ServiceSettings(redis_url=url,
                               shared={"redis_prefix": fresh_prefix(), "redis_timeout_s": 0.5})
    made = [limits(settings) for _ in range(count)]
    try:
        yield [m.rate for m in made]
    finally:
        for m in made:
            await m.aclose()
        delete_prefix(sync, settings.shared.redis_prefix)
        sync.close()


@pytest.fixture(params=["memory", "redis"])
async def buckets(request, anyio_backend) -> AsyncIterator[Buckets]:
    if request.param == "memory":
        yield LocalBuckets(100)
        return
    async with shared_buckets() as (made,):
        yield made


async def test_a_bucket_lets_its_burst_through_then_says_when_the_next_token_comes(buckets):
    taken = [await buckets.take("alice", SLOW) for _ in range(4)]
    assert [t.wait for t in taken[:3]] == [0.0, 0.0, 0.0]
    assert [t.left for t in taken[:3]] == pytest.approx([2, 1, 0], abs=1e-3)
    assert taken[3].wait == pytest.approx(100.0, rel=1e-3)  # one token at 0.01 a second
    # Emptied is said once: by the take that left it without a whole token.
    assert [t.emptied for t in taken] == [False, False, True, False]
    assert (await buckets.take("bob", SLOW)).wait == 0.0  # each key its own bucket


async def test_a_look_takes_nothing_and_keeps_nothing_for_a_key_without_a_bucket(buckets):
    for _ in range(5):
        assert (await buckets.take("carol", SLOW, cost=0.0)).wait == 0.0
    assert [(await buckets.take("carol", SLOW)).wait for _ in range(3)] == [0.0] * 3
    assert (await buckets.take("carol", SLOW, cost=0.0)).wait > 0  # now it is empty
    if isinstance(buckets, LocalBuckets):
        assert len(buckets) == 1


async def test_the_replicas_of_a_deployment_take_from_one_bucket(anyio_backend):
    async with shared_buckets(2) as (a, b):
        waits = [(await (a, b)[k % 2].take("alice", SLOW)).wait for k in range(4)]
    assert waits[:3] == [0.0, 0.0, 0.0] and waits[3] > 0


async def test_while_redis_is_out_each_replica_limits_on_its_own(anyio_backend, caplog):
    # Nothing listens on port 1: every call to Redis fails at once.
    with caplog.at_level(logging.WARNING, "service.buckets"):
        async with shared_buckets(url="redis://127.0.0.1:1/0") as (made,):
            waits = [(await made.take("alice", SLOW)).wait for _ in range(4)]
    assert waits[:3] == [0.0, 0.0, 0.0] and waits[3] > 0
    assert "unreachable" in caplog.text


async def test_this_process_keeps_a_bounded_number_of_buckets(anyio_backend):
    local = LocalBuckets(MAX_LIMITED_CLIENTS)
    for k in range(MAX_LIMITED_CLIENTS + 500):
        await local.take(f"client{k}", SLOW)
    assert len(local) == MAX_LIMITED_CLIENTS
    assert (await local.take("client10499", SLOW)).left == pytest.approx(1)  # recent: kept


class _Counted:
    """A registered script that counts its calls."""

    def __init__(self, script) -> None:
        self.script, self.calls = script, 0

    async def __call__(self, **kwargs):
        self.calls += 1
        return await self.script(**kwargs)


async def test_a_fast_policy_is_taken_from_redis_a_lease_at_a_time(anyio_backend):
    fast = Policy("read", rate=400.0, burst=400)
    size = lease_size(fast)
    assert size == 20 and lease_size(SLOW) == 1
    async with shared_buckets() as (made,):
        made._take = counted = _Counted(made._take)
        taken = [await made.take("alice", fast) for _ in range(200)]
        assert all(t.wait == 0.0 for t in taken)
        assert counted.calls == 200 // size
        # What is left counts the lease's spare tokens: one fewer each take.
        assert taken[1].left == pytest.approx(taken[0].left - 1, abs=0.5)
        # Looks and refunds still go to Redis one by one, and a look sees the lease taken.
        look = await made.take("alice", fast, cost=0.0)
        assert counted.calls == 200 // size + 1 and look.left < fast.burst - 190


async def test_leases_never_let_the_replicas_past_the_bucket(anyio_backend):
    fast = Policy("read", rate=400.0, burst=400)
    async with shared_buckets(2) as (a, b):
        began = time.monotonic()
        waits = [(await (a, b)[k % 2].take("alice", fast)).wait for k in range(700)]
        took = time.monotonic() - began
    admitted = sum(1 for w in waits if w == 0.0)
    # Every token spent was taken from the one bucket in Redis; a replica may hold back a
    # lease's worth that the other then finds missing.
    assert fast.burst - 2 * lease_size(fast) <= admitted <= fast.burst + fast.rate * took


async def test_takes_that_come_while_a_lease_is_taken_wait_for_it(anyio_backend):
    fast = Policy("read", rate=400.0, burst=400)
    async with shared_buckets() as (made,):
        made._take = counted = _Counted(made._take)
        taken = await asyncio.gather(*(made.take("alice", fast) for _ in range(60)))
        assert all(t.wait == 0.0 for t in taken)
        assert counted.calls == 60 // lease_size(fast)  # one lease after another


async def test_a_lease_left_idle_goes_back_and_lets_none_past_the_burst(anyio_backend):
    """Leases held while the bucket in Redis fills up again would let each replica past
    the burst by a lease; they lapse after LEASE_TTL_S and go back with the next take."""
    fast = Policy("read", rate=400.0, burst=400)
    async with shared_buckets(2) as (a, b):
        for replica in (a, b):
            await replica.take("alice", fast)  # each holds a lease's spare tokens
        await asyncio.sleep(0.5)  # the bucket in Redis is full again
        began = time.monotonic()
        waits = [(await (a, b)[k % 2].take("alice", fast)).wait for k in range(1000)]
        took = time.monotonic() - began
    assert sum(1 for w in waits if w == 0.0) <= fast.burst + fast.rate * took


async def test_a_lapsed_lease_gives_its_tokens_back_with_the_next_one(anyio_backend):
    fast = Policy("read", rate=400.0, burst=4000)
    async with shared_buckets() as (made,):
        await made.take("alice", fast, cost=3000.0)  # 1,000 left: refills do not hide it
        await made.take("alice", fast)  # a lease: one spent, 19 held here
        await asyncio.sleep(LEASE_TTL_S * 1.5)
        refilled = (await made.take("alice", fast, cost=0.0)).left
        await made.take("alice", fast)  # the lapsed 19 back, a new lease of 20 out
        after = (await made.take("alice", fast, cost=0.0)).left
    assert after == pytest.approx(refilled + 19 - lease_size(fast), abs=3)


async def test_a_lease_that_came_slowly_is_still_spent(anyio_backend):
    """A lease's time to be spent runs from its arrival: counted from the request, a reply
    slower than LEASE_TTL_S came lapsed, and every take went to Redis in turn."""
    fast = Policy("read", rate=400.0, burst=400)
    async with shared_buckets() as (made,):
        take = made._take

        async def slow(**kwargs):
            await asyncio.sleep(LEASE_TTL_S * 1.5)
            return await take(**kwargs)

        made._take = counted = _Counted(slow)
        taken = [await made.take("alice", fast) for _ in range(2 * lease_size(fast))]
    assert all(t.wait == 0.0 for t in taken) and counted.calls == 2
