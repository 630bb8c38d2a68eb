"""The shared mode's job store: a hash per job, a Stream per job as its event log, TTLs.

Event ids are the Stream's own (``0-1``, ``0-2``, ...), so an SSE id means the same on
every replica and ``Last-Event-ID`` resumes anywhere.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import time
import uuid
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

from redis.asyncio import Redis

from service.lua import script
from service.settings import ServiceSettings
from service.store import JobState, LoggedEvent, from_text, to_text

log = logging.getLogger("service.store")
FIELDS = {f.name for f in dataclasses.fields(JobState)}
CLOSE_GRACE_S = 5.0
# Longest a chunk of a blocking read may take: well inside the socket timeout.
BLOCK_MS = 1000

# The scripts, and the keys and invariants they keep together: service/store/lua/README.md.
ADD = script("store/keep_job_fn", "store/add")
APPEND = script("store/append_fn", "store/append")
UPDATE = script("store/update")
END = script("store/append_fn", "store/retire_fn", "store/announce_fn", "store/end")
# Expired jobs a retire looks for at the old end of its client's listing.
PRUNE_PER_RETIRE = 16


@dataclass(frozen=True)
class Record:
    """A new job as keep_job (lua/keep_job_fn.lua) writes it: its keys (its hash, its
    listing or ''), and the arguments it reads from ARGV (the TTL, the creation time, the
    fields)."""

    keys: list[str]
    args: list[Any]


def _encode(fields: dict[str, Any], known: tuple[tuple[object, str], ...] = ()) -> list[str]:
    """Name and JSON of each field; ``known`` pairs values already encoded with their text
    (a job's end stores its result and last progress twice, as events and as fields)."""
    def text(value: object) -> str:
        for encoded, its_text in known:
            if value is encoded:
                return its_text
        return to_text(value)

    return [part for name, value in fields.items() for part in (name, text(value))]


class RedisJobStore:
    def __init__(self, redis: Redis, settings: ServiceSettings,
                 unavailable: Callable[[], AbstractContextManager[None]]) -> None:
        self._redis = redis
        self._settings = settings
        self._unavailable = unavailable
        self._p = settings.shared.redis_prefix
        self._add = redis.register_script(ADD)
        self._append = redis.register_script(APPEND)
        self._update = redis.register_script(UPDATE)
        self._end = redis.register_script(END)
        # A job nobody finishes (every node gone for good) still goes away eventually.
        self._safety_ttl = int(settings.jobs.job_ttl_s + settings.jobs.max_job_time_s
                               * settings.jobs.max_attempts + 86_400)

    @property
    def prefix(self) -> str:
        """The prefix of every job's record: ``prefix + id`` is its hash."""
        return f"{self._p}:job:"

    def _job(self, job_id: str) -> str:
        return f"{self.prefix}{job_id}"

    def _events(self, job_id: str) -> str:
        return f"{self._p}:job:{job_id}:events"

    def _listing(self, client: str) -> str:
        return f"{self._p}:jobs:{client}"

    def record(self, job: JobState) -> Record:
        """What keep_job writes of a new job."""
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
        return job_from_hash(raw)

    async def many(self, job_ids: list[str]) -> list[JobState | None]:
        with self._unavailable():
            async with self._redis.pipeline(transaction=False) as pipe:
                for job_id in job_ids:
                    pipe.hgetall(self._job(job_id))
                raws = await pipe.execute()
        return [job_from_hash(raw) for raw in raws]

    async def update(self, job_id: str, **fields: Any) -> None:
        with self._unavailable():
            await self._update(keys=[self._job(job_id)], args=_encode(fields))

    async def append(self, job_id: str, event: str, data: dict, *, final: bool = False,
                     **fields: Any) -> int:
        data_text = to_text(data)
        args = [event, data_text, "1" if final else "0",
                self._settings.events.max_event_log_bytes,
                *_encode(fields, ((data, data_text),))]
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
                  announce: tuple[str, str, dict] | None = None, progress: dict | None = None,
                  **fields: Any) -> int:
        s = self._settings
        client, feed_event, feed_data = announce or ("", "", None)
        feed = self._feed(client)
        data_text = to_text(data)
        progress_text = "" if progress is None else to_text(progress)
        known = ((data, data_text),) if progress is None else ((data, data_text),
                                                               (progress, progress_text))
        args = [event, data_text,
                max(1, int(s.jobs.job_ttl_s * 1000)), s.jobs.max_jobs_kept, time.time(), job_id,
                self.prefix, f"{self._p}:jobs:", PRUNE_PER_RETIRE,
                feed_event, to_text(feed_data), s.events.max_feed_events, self._safety_ttl,
                uuid.uuid4().hex, progress_text,
                s.events.max_event_log_bytes,
                *_encode(fields if progress is None else {**fields, "progress": progress},
                         known)]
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
                gone = []
                for job_id, job in zip(ids, await self.many(ids), strict=True):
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


def job_from_hash(raw: dict[str, str]) -> JobState | None:
    """The job a record's hash holds (JSON values), None for a gone or partial one."""
    if not raw or "id" not in raw:
        return None
    return JobState(**{k: from_text(v) for k, v in raw.items() if k in FIELDS})


def _sid(event_id: int) -> str:
    return f"0-{event_id}"


def _event(entry: tuple[str, dict[str, str]]) -> LoggedEvent:
    entry_id, values = entry
    return LoggedEvent(int(entry_id.split("-")[1]), values["e"], values["d"])
