"""The shared mode's queue: a Redis Stream read by a consumer group of worker nodes.

XREADGROUP hands each job to one node; the entry stays pending until XACK, and a node
refreshes its pending entries' idle time with every heartbeat, so XAUTOCLAIM finds exactly
the jobs of nodes that stopped answering. A sorted set holds the jobs still waiting: it
bounds the queue across the deployment (checked and filled in one script) and lets a
cancel take a waiting job out before any node reads it. Another sorted set holds each
node's heartbeat expiry, so counting live workers reads a range, not the keyspace.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractContextManager

from redis.asyncio import Redis
from redis.exceptions import RedisError, ResponseError

from service.queue import Admission, Claim, NodeBeat
from service.settings import ServiceSettings

log = logging.getLogger("service.queue")
GROUP = "workers"
PUT = """
if redis.call('ZCARD', KEYS[1]) >= tonumber(ARGV[1]) then return 'full' end
if redis.call('ZCARD', KEYS[2]) >= tonumber(ARGV[2]) then return 'client_full' end
redis.call('ZADD', KEYS[1], ARGV[4], ARGV[3])
redis.call('ZADD', KEYS[2], ARGV[4], ARGV[3])
redis.call('XADD', KEYS[3], '*', 'job', ARGV[3], 'client', ARGV[5])
return 'queued'
"""
# A node's heartbeat: its own key (read by operators) and its expiry in the set of nodes,
# both on Redis's clock so replicas with skewed clocks agree on who is alive.
BEAT = """
local t = redis.call('TIME')
local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2])
redis.call('ZREMRANGEBYSCORE', KEYS[2], '-inf', now)
redis.call('ZADD', KEYS[2], now + tonumber(ARGV[2]) / 1000, ARGV[3])
redis.call('PEXPIRE', KEYS[2], ARGV[2])
return 1
"""
# The heartbeats of live nodes: a range of the set of nodes, never a SCAN of the keyspace.
LIVE = """
local t = redis.call('TIME')
local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
redis.call('ZREMRANGEBYSCORE', KEYS[1], '-inf', now)
local nodes = redis.call('ZRANGEBYSCORE', KEYS[1], now, '+inf')
if #nodes == 0 then return {} end
for i, node in ipairs(nodes) do nodes[i] = ARGV[1] .. node end
return redis.call('MGET', unpack(nodes))
"""


class RedisQueue:
    def __init__(self, redis: Redis, settings: ServiceSettings,
                 unavailable: Callable[[], AbstractContextManager[None]]) -> None:
        self._redis = redis
        self._settings = settings
        self._unavailable = unavailable
        p = settings.redis_prefix
        self._p = p
        self._stream, self._waiting = f"{p}:queue", f"{p}:waiting"
        self._channel, self._durations = f"{p}:cancel", f"{p}:durations"
        self._nodes = f"{p}:nodes"
        self._put = redis.register_script(PUT)
        self._beat = redis.register_script(BEAT)
        self._live = redis.register_script(LIVE)
        self._group_ready = False
        self._last_sweep = 0.0

    async def _ensure_group(self) -> None:
        if self._group_ready:
            return
        try:
            await self._redis.xgroup_create(self._stream, GROUP, id="0", mkstream=True)
        except ResponseError as exc:
            if "BUSYGROUP" not in str(exc):
                raise
        self._group_ready = True

    def _client_waiting(self, client: str) -> str:
        return f"{self._waiting}:{client}"

    async def put(self, job_id: str, client: str, limit: int, client_limit: int) -> Admission:
        with self._unavailable():
            await self._ensure_group()
            return await self._put(
                keys=[self._waiting, self._client_waiting(client), self._stream],
                args=[limit, client_limit, job_id, time.time(), client])

    async def _unwait(self, job_id: str, client: str) -> bool:
        async with self._redis.pipeline(transaction=True) as pipe:
            pipe.zrem(self._waiting, job_id)
            pipe.zrem(self._client_waiting(client), job_id)
            removed, _ = await pipe.execute()
        return bool(removed)

    async def withdraw(self, job_id: str, client: str) -> bool:
        with self._unavailable():
            return await self._unwait(job_id, client)

    async def take(self, node: str, timeout: float) -> Claim | None:
        with self._unavailable():
            await self._ensure_group()
            try:
                return await self._take(node, timeout)
            except ResponseError as exc:
                if "NOGROUP" not in str(exc):
                    raise
                self._group_ready = False  # Redis lost its data: make the group again
                return None

    async def _take(self, node: str, timeout: float) -> Claim | None:
        now = time.monotonic()
        if now - self._last_sweep >= self._settings.heartbeat_s:
            self._last_sweep = now
            _, entries, _ = await self._redis.xautoclaim(
                self._stream, GROUP, node, int(self._settings.claim_idle_s * 1000), "0-0",
                count=1)
            if entries:
                entry_id, values = entries[0]
                log.warning("taking over job %s from a node that stopped answering",
                            values["job"])
                return Claim(values["job"], values["client"], entry_id, takeover=True)
        deadline = now + timeout
        while True:
            block = max(1, int(min(deadline - time.monotonic(), 1.0) * 1000))
            found = await self._redis.xreadgroup(GROUP, node, {self._stream: ">"}, count=1,
                                                 block=block)
            if not found or not found[0][1]:
                return None
            entry_id, values = found[0][1][0]
            claim = Claim(values["job"], values["client"], entry_id)
            if await self._unwait(claim.job_id, claim.client):
                return claim
            await self.done(claim)  # cancelled while it waited: read on
            if time.monotonic() >= deadline:
                return None

    async def done(self, claim: Claim) -> None:
        if not claim.token:
            return
        with self._unavailable():
            async with self._redis.pipeline(transaction=True) as pipe:
                pipe.xack(self._stream, GROUP, claim.token)
                pipe.xdel(self._stream, claim.token)
                await pipe.execute()

    async def hand_back(self, claim: Claim) -> None:
        with self._unavailable():
            async with self._redis.pipeline(transaction=True) as pipe:
                pipe.zadd(self._waiting, {claim.job_id: time.time()})
                pipe.zadd(self._client_waiting(claim.client), {claim.job_id: time.time()})
                pipe.xadd(self._stream, {"job": claim.job_id, "client": claim.client})
                if claim.token:
                    pipe.xack(self._stream, GROUP, claim.token)
                    pipe.xdel(self._stream, claim.token)
                await pipe.execute()

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        ttl_ms = int(max(3 * self._settings.heartbeat_s, 1.0) * 1000)
        tokens = [c.token for c in claims if c.token]
        with self._unavailable():
            if tokens:
                await self._redis.xclaim(self._stream, GROUP, node, 0, tokens, justid=True)
            await self._beat(keys=[f"{self._p}:node:{node}", self._nodes],
                             args=[json.dumps({"processes": beat.processes, "busy": beat.busy}),
                                   ttl_ms, node])

    async def depth(self) -> int:
        with self._unavailable():
            return int(await self._redis.zcard(self._waiting))

    async def live_workers(self) -> tuple[int, int]:
        with self._unavailable():
            raw = await self._live(keys=[self._nodes], args=[f"{self._p}:node:"])
        beats = [json.loads(v) for v in raw if v]
        return sum(b["processes"] for b in beats), sum(b["busy"] for b in beats)

    async def cancel(self, job_id: str) -> None:
        with self._unavailable():
            await self._redis.publish(self._channel, job_id)

    async def cancels(self) -> AsyncIterator[str]:
        while True:
            try:
                async with self._redis.pubsub() as pubsub:
                    await pubsub.subscribe(self._channel)
                    while True:
                        message = await pubsub.get_message(ignore_subscribe_messages=True,
                                                           timeout=1.0)
                        if message is not None and message["type"] == "message":
                            yield message["data"]
            except (RedisError, OSError) as exc:
                log.warning("cancel channel lost (%s); resubscribing", type(exc).__name__)
                await asyncio.sleep(1.0)

    async def record_duration(self, seconds: float) -> None:
        with self._unavailable():
            async with self._redis.pipeline(transaction=True) as pipe:
                pipe.lpush(self._durations, seconds)
                pipe.ltrim(self._durations, 0, 49)
                await pipe.execute()

    async def mean_duration(self) -> float | None:
        with self._unavailable():
            values = [float(v) for v in await self._redis.lrange(self._durations, 0, -1)]
        return sum(values) / len(values) if values else None

    async def close(self) -> None:
        return None  # the store closes the shared connection
