"""The shared mode's queue: per-client lines in Redis, handed out fairly by Lua scripts.

Each client's waiting jobs form a line (a sorted set by arrival), and a take gives the
next free worker to the waiting client with the fewest running jobs deployment-wide, the
least recently served first among equals, as the embedded queue does. A take is one
script, so two nodes never get the same job. A taken job is a claim with a lease on
Redis's clock: every heartbeat renews its node's leases, and a take hands out a job whose
lease lapsed (its node stopped answering) before any waiting one. A doorbell list, rung
once per queued job, lets idle nodes block in BLPOP instead of polling.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AbstractContextManager

from redis.asyncio import Redis

from service.queue import Admission, Claim, Load, NodeBeat, Wakeups
from service.settings import ServiceSettings
from service.store import JobState
from service.store.redis_store import KEEP_JOB_FN, RedisJobStore

log = logging.getLogger("service.queue")
# Shared by the queue's scripts. KEYS: every job waiting (by time), clients with a line
# (by their first job's place), running jobs per client, each client's last turn, claims
# (by lease expiry), claims' jobs, the sequence of places/turns/tokens, the doorbell, the
# work of each job waiting or running.
# ARGV[1]: the prefix of a client's line key.
LINES = """
local waiting, lines, running, served, claims, held, seq, doorbell, work = unpack(KEYS, 1, 9)
local function line_of(client) return ARGV[1] .. client end
local function now()
  local t = redis.call('TIME')
  return tonumber(t[1]) + tonumber(t[2]) / 1000000
end
-- A client with nothing waiting or running keeps no turn here.
local function forget_if_idle(client)
  if not redis.call('ZSCORE', lines, client) and redis.call('HEXISTS', running, client) == 0
  then redis.call('HDEL', served, client) end
end
-- A client's place among the lines is its first waiting job's place.
local function relist(client)
  local first = redis.call('ZRANGE', line_of(client), 0, 0, 'WITHSCORES')
  if first[2] then redis.call('ZADD', lines, first[2], client)
  else redis.call('ZREM', lines, client); forget_if_idle(client) end
end
-- At most one ring per waiting job: a ring left by a job another node took wakes a
-- node once for nothing, and never more often than jobs wait.
local function ring(more)
  if more then redis.call('RPUSH', doorbell, 1) end
  local depth = redis.call('ZCARD', waiting)
  if depth == 0 then redis.call('DEL', doorbell)
  else redis.call('LTRIM', doorbell, -depth, -1) end
end
-- End a claim of this job; the client's running count follows the claims exactly. False
-- if the token holds no claim of it: taken over since (a takeover issues a new token), or
-- a token of before Redis lost its data.
local function release(token, job)
  local raw = redis.call('HGET', held, token)
  if not raw then return false end
  local claim = cjson.decode(raw)
  if claim.job ~= job then return false end
  redis.call('HDEL', held, token)
  redis.call('ZREM', claims, token)
  if redis.call('HINCRBY', running, claim.client, -1) <= 0 then
    redis.call('HDEL', running, claim.client)
  end
  forget_if_idle(claim.client)
  return true
end
"""
# ARGV: line prefix, limit, client limit, job, client, wall time, reserve ('' for the
# default), work. An admission (RedisQueue.admit) adds the job's hash and listing (KEYS[10],
# KEYS[11]) and KEEP_JOB_FN's arguments: the job is kept only if queued, so that a refusal
# leaves no trace of it.
PUT = LINES + KEEP_JOB_FN + """
-- service.queue.admission, in the script so that counts and queueing are one step.
-- redis-py resends a script whose reply timed out: a job already kept (or still waiting)
-- was queued by the first run, and must not count against its own client's share.
if (KEYS[10] and redis.call('EXISTS', KEYS[10]) == 1)
    or redis.call('ZSCORE', waiting, ARGV[4]) then
  return 'queued'
end
local total, limit, share = redis.call('ZCARD', waiting), tonumber(ARGV[2]), tonumber(ARGV[3])
local reserve = tonumber(ARGV[7]) or math.min(share, limit)
if total >= limit + reserve then return 'full' end
local client = ARGV[5]
local own = redis.call('ZCARD', line_of(client))
if own >= share then
  if total > own then return 'client_full' end
  if total >= limit then return 'full' end
end
if KEYS[10] then keep_job(KEYS[10], KEYS[11], ARGV[4], 9) end
local place = redis.call('INCR', seq)
redis.call('ZADD', waiting, ARGV[6], ARGV[4])
redis.call('ZADD', line_of(client), place, ARGV[4])
redis.call('HSET', work, ARGV[4], ARGV[8])
if not redis.call('ZSCORE', lines, client) then redis.call('ZADD', lines, place, client) end
ring(true)
return 'queued'
"""
# ARGV: line prefix, node, lease seconds, the room channel (told of each job that leaves the
# queue, for the submissions held on a full one). Returns job, client, token, 1 if a
# takeover.
TAKE = LINES + """
local t = now()
local node, lease = ARGV[2], t + tonumber(ARGV[3])
local lapsed = redis.call('ZRANGEBYSCORE', claims, '-inf', t, 'LIMIT', 0, 1)[1]
local raw = lapsed and redis.call('HGET', held, lapsed)
-- A lease without its claim (no script leaves one) would stop every later takeover.
if lapsed and not raw then redis.call('ZREM', claims, lapsed) end
if raw then
  -- A new token: the node that stopped answering may yet wake up, and its done or
  -- hand-back must not end the claim that is now another node's.
  local claim = cjson.decode(raw)
  claim.node = node
  local token = tostring(redis.call('INCR', seq))
  redis.call('HDEL', held, lapsed)
  redis.call('ZREM', claims, lapsed)
  redis.call('HSET', held, token, cjson.encode(claim))
  redis.call('ZADD', claims, lease, token)
  return {claim.job, claim.client, token, 1}
end
-- Lines come in the order of their first jobs, so among equals the earliest wins; there
-- are at most as many as jobs wait (PLANNER_MAX_QUEUE).
local found = redis.call('ZRANGE', lines, 0, -1)
local best, fewest, longest
for _, client in ipairs(found) do
  local r = tonumber(redis.call('HGET', running, client) or 0)
  local s = tonumber(redis.call('HGET', served, client) or -1)
  if not best or r < fewest or (r == fewest and s < longest) then
    best, fewest, longest = client, r, s
  end
end
if not best then return false end
local job = redis.call('ZRANGE', line_of(best), 0, 0)[1]
redis.call('ZREM', line_of(best), job)
redis.call('ZREM', waiting, job)
redis.call('HINCRBY', running, best, 1)
redis.call('HSET', served, best, redis.call('INCR', seq))
relist(best)
local token = tostring(redis.call('INCR', seq))
redis.call('HSET', held, token, cjson.encode({job = job, client = best, node = node}))
redis.call('ZADD', claims, lease, token)
ring(false)
redis.call('PUBLISH', ARGV[4], job)
return {job, best, token, 0}
"""
# ARGV: line prefix, job, client, the room channel.
WITHDRAW = LINES + """
if redis.call('ZREM', line_of(ARGV[3]), ARGV[2]) == 0 then return 0 end
redis.call('ZREM', waiting, ARGV[2])
redis.call('HDEL', work, ARGV[2])
relist(ARGV[3])
ring(false)
redis.call('PUBLISH', ARGV[4], ARGV[2])
return 1
"""
# ARGV: line prefix, token, job.
DONE = LINES + """
if release(ARGV[2], ARGV[3]) then redis.call('HDEL', work, ARGV[3]) end
return 1
"""
# ARGV: line prefix, token (may be empty), job, client, wall time. Back to the front of
# its client's line, as the embedded queue does; a job already waiting stays as it is.
HAND_BACK = LINES + """
local job, client = ARGV[3], ARGV[4]
if ARGV[2] ~= '' and not release(ARGV[2], job) then return 0 end  -- not this node's now
if redis.call('ZSCORE', waiting, job) then return 0 end
local first = redis.call('ZRANGE', line_of(client), 0, 0, 'WITHSCORES')[2]
redis.call('ZADD', waiting, ARGV[5], job)
redis.call('ZADD', line_of(client), first and tonumber(first) - 1 or 0, job)
relist(client)
ring(true)
return 1
"""
# ARGV: line prefix, node, lease seconds, tokens: renew the leases the node still holds
# (a claim another node took over stays with it).
KEEP = LINES + """
local node, lease = ARGV[2], now() + tonumber(ARGV[3])
for i = 4, #ARGV do
  local raw = redis.call('HGET', held, ARGV[i])
  if raw and cjson.decode(raw).node == node then
    redis.call('ZADD', claims, 'XX', lease, ARGV[i])
  end
end
return 1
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
# The heartbeats of live nodes (KEYS: the set of nodes; ARGV: the prefix of node keys): a
# range of the set of nodes, never a SCAN of the keyspace.
LIVE_FN = """
local function live(nodes, prefix)
  local t = redis.call('TIME')
  local now = tonumber(t[1]) + tonumber(t[2]) / 1000000
  redis.call('ZREMRANGEBYSCORE', nodes, '-inf', now)
  local found = redis.call('ZRANGEBYSCORE', nodes, now, '+inf')
  if #found == 0 then return {} end
  for i, node in ipairs(found) do found[i] = prefix .. node end
  return redis.call('MGET', unpack(found))
end
"""
LIVE = LIVE_FN + "return live(KEYS[1], ARGV[1])"

# What Retry-After is reckoned from (JobQueue.load): the jobs waiting, their work (read a
# thousand at a time: unpack has a limit of a few thousand; at most MAX_QUEUE and its
# reserve wait), the runs recorded and the heartbeats of live nodes. KEYS[10]: the runs,
# KEYS[11]: the set of nodes. ARGV: line prefix, the prefix of node keys.
LOAD = LINES + LIVE_FN + """
local jobs = redis.call('ZRANGE', waiting, 0, -1)
local total = 0
for first = 1, #jobs, 1000 do
  local last = math.min(first + 999, #jobs)
  for _, w in ipairs(redis.call('HMGET', work, unpack(jobs, first, last))) do
    total = total + (tonumber(w) or 1)
  end
end
return {#jobs, tostring(total), redis.call('LRANGE', KEYS[10], 0, -1), live(KEYS[11], ARGV[2])}
"""


class RedisQueue:
    def __init__(self, redis: Redis, settings: ServiceSettings,
                 unavailable: Callable[[], AbstractContextManager[None]]) -> None:
        self._redis = redis
        self._settings = settings
        self._unavailable = unavailable
        p = settings.redis_prefix
        self._p = p
        self._waiting, self._doorbell = f"{p}:waiting", f"{p}:doorbell"
        self._keys = [self._waiting, f"{p}:lines", f"{p}:running", f"{p}:served",
                      f"{p}:claims", f"{p}:held", f"{p}:seq", self._doorbell, f"{p}:work"]
        self._line = f"{p}:line:"
        self._channel, self._runs = f"{p}:cancel", f"{p}:runs"  # "seconds work" of the last 50
        self._room_channel = f"{p}:room"  # a job left the queue: a held submission may enter
        self._rooms = Wakeups()
        self._room_listener: asyncio.Task | None = None
        self._closed = False
        self._nodes, self._node_prefix = f"{p}:nodes", f"{p}:node:"
        self._put, self._take, self._withdraw, self._done, self._hand_back, self._keep = (
            redis.register_script(s) for s in (PUT, TAKE, WITHDRAW, DONE, HAND_BACK, KEEP))
        self._load = redis.register_script(LOAD)
        self._beat = redis.register_script(BEAT)
        self._live = redis.register_script(LIVE)
        # A BLPOP must end before the socket timeout; it also bounds how long a lapsed
        # claim waits for an idle node that has no new job to wake it.
        self._block_s = min(1.0, settings.redis_timeout_s / 2)

    async def _run(self, script, *args: object, extra_keys: Sequence[str] = ()):
        return await script(keys=[*self._keys, *extra_keys], args=[self._line, *args])

    async def put(self, job_id: str, client: str, limit: int, client_limit: int,
                  reserve: int | None = None, work: float = 1.0) -> Admission:
        with self._unavailable():
            return await self._run(self._put, limit, client_limit, job_id, client, time.time(),
                                   "" if reserve is None else reserve, work)

    async def admit(self, job: JobState, store: RedisJobStore, limit: int, client_limit: int,
                    reserve: int | None = None) -> Admission:
        # PUT with the store's own record of the job, written only if it is queued: the
        # store shares this Redis (service.shared.connect).
        record = store.record(job)
        with self._unavailable():
            return await self._run(self._put, limit, client_limit, job.id, job.client,
                                   time.time(), "" if reserve is None else reserve, job.work,
                                   *record.args, extra_keys=record.keys)

    async def withdraw(self, job_id: str, client: str) -> bool:
        with self._unavailable():
            return bool(await self._run(self._withdraw, job_id, client, self._room_channel))

    async def room(self, timeout: float) -> None:
        # Slots free on whichever node takes a job: its script says so on the room channel,
        # which one listener per process hears for all the submissions held here.
        listener = self._room_listener
        if not self._closed and (listener is None or listener.done()
                                 or listener.get_loop() is not asyncio.get_running_loop()):
            self._room_listener = asyncio.create_task(self._listen_rooms())
        await self._rooms.wait(timeout)

    async def _listen_rooms(self) -> None:
        async for _ in self._messages(self._room_channel, "room"):
            self._rooms.wake_one()

    async def _messages(self, channel: str, what: str) -> AsyncIterator[str]:
        """Every message published on ``channel``, resubscribing when the connection drops
        (the cancels in the meantime are lost; held submissions look again on their own)."""
        while True:
            try:
                async with self._redis.pubsub() as pubsub:
                    await pubsub.subscribe(channel)
                    while True:
                        message = await pubsub.get_message(ignore_subscribe_messages=True,
                                                           timeout=1.0)
                        if message is not None and message["type"] == "message":
                            yield message["data"]
            except Exception as exc:  # a listener that stopped would stop for good
                log.warning("%s channel lost (%s); resubscribing", what, type(exc).__name__)
                await asyncio.sleep(1.0)

    async def take(self, node: str, timeout: float) -> Claim | None:
        deadline = time.monotonic() + timeout
        with self._unavailable():
            while True:
                found = await self._run(self._take, node, self._settings.claim_idle_s,
                                        self._room_channel)
                if found:
                    job_id, client, token, takeover = found
                    if takeover:
                        log.warning("taking over job %s from a node that stopped answering",
                                    job_id)
                    return Claim(job_id, client, token, takeover=bool(takeover))
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                await self._redis.blpop([self._doorbell],
                                        timeout=round(max(0.01, min(left, self._block_s)), 3))

    async def done(self, claim: Claim) -> None:
        if not claim.token:
            return
        with self._unavailable():
            await self._run(self._done, claim.token, claim.job_id)

    async def hand_back(self, claim: Claim) -> None:
        with self._unavailable():
            await self._run(self._hand_back, claim.token or "", claim.job_id, claim.client,
                            time.time())

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        ttl_ms = int(max(3 * self._settings.heartbeat_s, 1.0) * 1000)
        tokens = [c.token for c in claims if c.token]
        with self._unavailable():
            if tokens:
                await self._run(self._keep, node, self._settings.claim_idle_s, *tokens)
            await self._beat(keys=[f"{self._node_prefix}{node}", self._nodes],
                             args=[json.dumps({"processes": beat.processes, "busy": beat.busy}),
                                   ttl_ms, node])

    async def depth(self) -> int:
        with self._unavailable():
            return int(await self._redis.zcard(self._waiting))

    async def live_workers(self) -> tuple[int, int]:
        with self._unavailable():
            return _workers(await self._live(keys=[self._nodes], args=[self._node_prefix]))

    async def cancel(self, job_id: str) -> None:
        with self._unavailable():
            await self._redis.publish(self._channel, job_id)

    def cancels(self) -> AsyncIterator[str]:
        return self._messages(self._channel, "cancel")

    async def load(self) -> Load:
        with self._unavailable():
            depth, work, runs, beats = await self._run(self._load, self._node_prefix,
                                                       extra_keys=(self._runs, self._nodes))
        return Load(int(depth), float(work), _seconds_per_work(runs), _workers(beats)[0])

    async def record_duration(self, seconds: float, work: float = 1.0) -> None:
        with self._unavailable():
            async with self._redis.pipeline(transaction=True) as pipe:
                pipe.lpush(self._runs, f"{seconds} {work}")
                pipe.ltrim(self._runs, 0, 49)
                await pipe.execute()

    async def close(self) -> None:
        # The store closes the shared connection.
        self._closed = True
        listener = self._room_listener
        if listener is not None and listener.get_loop() is asyncio.get_running_loop():
            listener.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await listener


def _workers(beats: list[str | None]) -> tuple[int, int]:
    """Worker processes and busy ones in the heartbeats of live nodes."""
    found = [json.loads(v) for v in beats if v]
    return sum(b["processes"] for b in found), sum(b["busy"] for b in found)


def _seconds_per_work(runs: list[str]) -> float | None:
    """The runs' seconds over their work ("seconds work" each), if any ran."""
    pairs = [v.split() for v in runs]
    work = sum(float(w) for _, w in pairs)
    return sum(float(s) for s, _ in pairs) / work if pairs and work > 0 else None
