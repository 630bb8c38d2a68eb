"""The shared mode's job store: a hash per job, a Stream per job as its event log, TTLs.

Event ids are the Stream's own (``0-1``, ``0-2``, ...), so an SSE id means the same on
every replica and ``Last-Event-ID`` resumes anywhere.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

from redis.asyncio import Redis

from service.settings import ServiceSettings
from service.store import JobState, LoggedEvent

log = logging.getLogger("service.store")
FIELDS = {f.name for f in dataclasses.fields(JobState)}
CLOSE_GRACE_S = 5.0
# Longest a chunk of a blocking read may take: well inside the socket timeout.
BLOCK_MS = 1000

# Keeps a new job: its hash and, if listed, its place in its client's listing (or ''), both
# for the safety TTL. ARGV from ``at``: that TTL, the job's creation time, then its fields.
# The queue's admission runs it too (RedisQueue.admit).
KEEP_JOB_FN = """
local function keep_job(job, listing, id, at)
  redis.call('HSET', job, unpack(ARGV, at + 2))
  redis.call('EXPIRE', job, ARGV[at])
  if listing ~= '' then
    redis.call('ZADD', listing, ARGV[at + 1], id)
    -- Outlives each of its jobs; a client gone that long leaves nothing.
    redis.call('EXPIRE', listing, ARGV[at])
  end
end
"""
# KEYS: the job, its listing or ''. ARGV: the job's id, then KEEP_JOB_FN's.
ADD = KEEP_JOB_FN + "keep_job(KEYS[1], KEYS[2], ARGV[1], 2) return 1"
# Appends to the job's event log and sets fields (JobStore.append); the fields are ARGV's
# from ``at``.
APPEND_FN = """
local function append(job, events, event, data, final, cap, at)
  if redis.call('EXISTS', job) == 0 then return 0 end
  if redis.call('HGET', job, 'closed') == 'true' then return 0 end
  if #ARGV >= at then redis.call('HSET', job, unpack(ARGV, at)) end
  if not final and redis.call('HGET', job, 'listed') ~= 'true' then return 0 end
  local size = string.len(data)
  local used = tonumber(redis.call('HGET', job, 'bytes') or '0')
  if not final and used + size > tonumber(cap) then return 0 end
  redis.call('HINCRBY', job, 'bytes', size)
  local n = redis.call('HINCRBY', job, 'events', 1)
  redis.call('XADD', events, '0-' .. n, 'e', event, 'd', data)
  local ttl = redis.call('PTTL', job)
  if ttl > 0 then redis.call('PEXPIRE', events, ttl) end
  if final then redis.call('HSET', job, 'closed', 'true') end
  return n
end
"""
# KEYS: the job and its events. ARGV: event, data, '1' if final, the byte cap, fields.
APPEND = APPEND_FN + """
return append(KEYS[1], KEYS[2], ARGV[1], ARGV[2], ARGV[3] == '1', ARGV[4], 5)
"""
# A client's feed: its stream, its counter. The latest ``kept`` events stay, for ``ttl`` s.
ANNOUNCE_FN = """
local function announce(feed, count, event, data, kept, ttl)
  local n = redis.call('INCR', count)
  redis.call('XADD', feed, 'MAXLEN', '~', kept, '0-' .. n, 'e', event, 'd', data)
  redis.call('EXPIRE', feed, ttl)
  redis.call('EXPIRE', count, ttl)
  return n
end
"""
UPDATE = """
if redis.call('EXISTS', KEYS[1]) == 0 then return 0 end
redis.call('HSET', KEYS[1], unpack(ARGV))
return 1
"""
# Finished: keep for the TTL (ms); listed jobs count toward the cap (``most`` in the set
# ``kept``, by finish time ``now``), the oldest go first. A client's listing loses the jobs
# the cap took and the oldest few whose keys expired, so it does not grow for a client that
# never lists. ``jobs`` and ``listings`` are the prefixes of job and listing keys.
RETIRE_FN = """
local function listing(job, listings)
  local client = redis.call('HGET', job, 'client')
  if client then return listings .. cjson.decode(client) end
end
local function retire(job, events, kept, ttl, most, now, id, jobs, listings, prune)
  local mine = listing(job, listings)
  if mine then
    for _, other in ipairs(redis.call('ZRANGE', mine, 0, tonumber(prune) - 1)) do
      if redis.call('EXISTS', jobs .. other) == 0 then redis.call('ZREM', mine, other) end
    end
  end
  redis.call('PEXPIRE', job, ttl)
  redis.call('PEXPIRE', events, ttl)
  redis.call('ZREMRANGEBYSCORE', kept, '-inf', tonumber(now) - tonumber(ttl) / 1000)
  if redis.call('HGET', job, 'listed') ~= 'true' then return end
  redis.call('ZADD', kept, now, id)
  local over = redis.call('ZCARD', kept) - tonumber(most)
  if over <= 0 then return end
  local old = redis.call('ZPOPMIN', kept, over)
  for i = 1, #old, 2 do
    local theirs = listing(jobs .. old[i], listings)
    if theirs then redis.call('ZREM', theirs, old[i]) end
    redis.call('DEL', jobs .. old[i], jobs .. old[i] .. ':events')
  end
end
"""
# JobStore.end in one step. KEYS: the job, its events, the set of kept jobs, the client's
# feed and its counter. ARGV: event, data; RETIRE_FN's ttl, most, now, id, jobs, listings,
# prune; the feed's event ('' for none), its data, kept, ttl; then the fields.
END = APPEND_FN + RETIRE_FN + ANNOUNCE_FN + """
local n = append(KEYS[1], KEYS[2], ARGV[1], ARGV[2], true, 0, 14)
if n == 0 then return 0 end
retire(KEYS[1], KEYS[2], KEYS[3], unpack(ARGV, 3, 9))
if ARGV[10] ~= '' then announce(KEYS[4], KEYS[5], ARGV[10], ARGV[11], ARGV[12], ARGV[13]) end
return n
"""
# Expired jobs a retire looks for at the old end of its client's listing.
PRUNE_PER_RETIRE = 16


@dataclass(frozen=True)
class Record:
    """A new job as KEEP_JOB_FN writes it: its keys (its hash, its listing or ''), and the
    arguments KEEP_JOB_FN reads from ARGV (the TTL, the creation time, the fields)."""

    keys: list[str]
    args: list[Any]


def _encode(fields: dict[str, Any]) -> list[str]:
    return [part for name, value in fields.items() for part in (name, json.dumps(value))]


class RedisJobStore:
    def __init__(self, redis: Redis, settings: ServiceSettings,
                 unavailable: Callable[[], AbstractContextManager[None]]) -> None:
        self._redis = redis
        self._settings = settings
        self._unavailable = unavailable
        self._p = settings.redis_prefix
        self._add = redis.register_script(ADD)
        self._append = redis.register_script(APPEND)
        self._update = redis.register_script(UPDATE)
        self._end = redis.register_script(END)
        # A job nobody finishes (every node gone for good) still goes away eventually.
        self._safety_ttl = int(settings.job_ttl_s + settings.max_job_time_s
                               * settings.max_attempts + 86_400)

    def _job(self, job_id: str) -> str:
        return f"{self._p}:job:{job_id}"

    def _events(self, job_id: str) -> str:
        return f"{self._p}:job:{job_id}:events"

    def _listing(self, client: str) -> str:
        return f"{self._p}:jobs:{client}"

    def record(self, job: JobState) -> Record:
        """What KEEP_JOB_FN writes of a new job."""
        listing = self._listing(job.client) if job.listed else ""
        return Record([self._job(job.id), listing],
                      [self._safety_ttl, repr(job.created), *_encode(job.fields())])

    async def add(self, job: JobState) -> None:
        record = self.record(job)
        with self._unavailable():
            await self._add(keys=record.keys, args=[job.id, *record.args])

    async def get(self, job_id: str) -> JobState | None:
        with self._unavailable():
            raw = await self._redis.hgetall(self._job(job_id))
        return self._decode(raw)

    @staticmethod
    def _decode(raw: dict[str, str]) -> JobState | None:
        if not raw or "id" not in raw:
            return None
        return JobState(**{k: json.loads(v) for k, v in raw.items() if k in FIELDS})

    async def update(self, job_id: str, **fields: Any) -> None:
        with self._unavailable():
            await self._update(keys=[self._job(job_id)], args=_encode(fields))

    async def append(self, job_id: str, event: str, data: dict, *, final: bool = False,
                     **fields: Any) -> int:
        args = [event, json.dumps(data), "1" if final else "0",
                self._settings.max_event_log_bytes, *_encode(fields)]
        with self._unavailable():
            return int(await self._append(keys=[self._job(job_id), self._events(job_id)],
                                          args=args))

    async def events_after(self, job_id: str, last_id: int,
                           timeout: float) -> tuple[list[LoggedEvent], bool]:
        deadline = time.monotonic() + timeout
        key = self._events(job_id)
        with self._unavailable():
            while True:
                # Whether the log was closed is read first: then every event it has is in
                # the range read next.
                closed = await self._redis.hget(self._job(job_id), "closed")
                if closed is None:
                    return [], True  # unknown or forgotten
                entries = await self._redis.xrange(key, f"({_sid(last_id)}", "+")
                if entries or closed == "true":
                    return [_event(e) for e in entries], closed == "true"
                left = deadline - time.monotonic()
                if left <= 0:
                    return [], False
                block = max(1, min(BLOCK_MS, int(left * 1000)))
                found = await self._redis.xread({key: _sid(last_id)}, block=block)
                if found:
                    entries = found[0][1]
                    closed = await self._redis.hget(self._job(job_id), "closed")
                    tail = await self._redis.xrange(key, f"({entries[-1][0]}", "+")
                    every = [*entries, *tail]
                    return [_event(e) for e in every], closed == "true" and not tail

    def _feed(self, client: str) -> str:
        return f"{self._p}:feed:{client}"

    async def end(self, job_id: str, event: str, data: dict, *,
                  announce: tuple[str, str, dict] | None = None, **fields: Any) -> int:
        s = self._settings
        client, feed_event, feed_data = announce or ("", "", None)
        feed = self._feed(client)
        args = [event, json.dumps(data),
                max(1, int(s.job_ttl_s * 1000)), s.max_jobs_kept, time.time(), job_id,
                f"{self._p}:job:", f"{self._p}:jobs:", PRUNE_PER_RETIRE,
                feed_event, json.dumps(feed_data), s.max_feed_events, self._safety_ttl,
                *_encode(fields)]
        with self._unavailable():
            return int(await self._end(keys=[self._job(job_id), self._events(job_id),
                                             f"{self._p}:kept", feed, f"{feed}:count"],
                                       args=args))

    async def feed_after(self, client: str, last_id: int,
                         timeout: float) -> list[LoggedEvent]:
        key = self._feed(client)
        with self._unavailable():
            entries = await self._redis.xrange(key, f"({_sid(last_id)}", "+")
            if not entries and timeout > 0:
                block = max(1, int(min(timeout, BLOCK_MS / 1000) * 1000))
                found = await self._redis.xread({key: _sid(last_id)}, block=block)
                entries = found[0][1] if found else []
        return [_event(e) for e in entries]

    async def feed_last_id(self, client: str) -> int:
        with self._unavailable():
            count = await self._redis.get(f"{self._feed(client)}:count")
        return int(count or 0)

    async def last_event_id(self, job_id: str) -> int:
        with self._unavailable():
            count = await self._redis.hget(self._job(job_id), "events")  # APPEND's counter
        return int(count or 0)

    async def recent(self, client: str, limit: int, status: str | None = None,
                     before: float | None = None) -> list[JobState]:
        listing = self._listing(client)
        top = "+inf" if before is None else f"({before!r}"
        picked: list[JobState] = []
        offset, page = 0, max(limit, 100)
        with self._unavailable():
            while len(picked) < limit:
                ids = await self._redis.zrevrangebyscore(listing, top, "-inf", start=offset,
                                                         num=page)
                if not ids:
                    break
                offset += len(ids)
                async with self._redis.pipeline(transaction=False) as pipe:
                    for job_id in ids:
                        pipe.hgetall(self._job(job_id))
                    raws = await pipe.execute()
                gone = []
                for job_id, raw in zip(ids, raws, strict=True):
                    job = self._decode(raw)
                    if job is None:
                        gone.append(job_id)
                    elif (status is None or job.status == status) and len(picked) < limit:
                        picked.append(job)
                if gone:
                    await self._redis.zrem(listing, *gone)
                    offset -= len(gone)
        return picked

    async def remove(self, job_id: str) -> None:
        with self._unavailable():
            job = await self.get(job_id)
            await self._redis.delete(self._job(job_id), self._events(job_id))
            if job is not None:
                await self._redis.zrem(self._listing(job.client), job_id)

    async def sweep(self) -> None:
        return None  # keys expire by themselves

    async def ping(self) -> None:
        with self._unavailable():
            await self._redis.ping()

    async def close(self) -> None:
        # Closing waits for each socket; one held by a task that did not stop (see
        # Dispatcher.shutdown) could keep the service from ever exiting.
        try:
            await asyncio.wait_for(self._redis.aclose(), CLOSE_GRACE_S)
        except TimeoutError:
            log.warning("the Redis connections did not close within %.0f s", CLOSE_GRACE_S)


def _sid(event_id: int) -> str:
    return f"0-{event_id}"


def _event(entry: tuple[str, dict[str, str]]) -> LoggedEvent:
    entry_id, values = entry
    return LoggedEvent(int(entry_id.split("-")[1]), values["e"], values["d"])
