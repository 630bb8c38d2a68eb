"""The embedded mode's job store: job state and event logs in this process's memory."""

from __future__ import annotations

import dataclasses
import time
from collections import OrderedDict
from typing import Any

from service.store import FINISHED, JobState, LoggedEvent, to_text
from service.store.events import EventLog, Feed

MAX_FEEDS = 10_000  # clients whose feeds are kept at once, the longest quiet dropped first
FEEDS_SHARE = 10  # all feeds together keep at most this many times MAX_FEED_EVENTS


class MemoryJobStore:
    def __init__(self, job_ttl_s: float, max_jobs_kept: int, log_bytes: int,
                 all_logs_bytes: int, kept_bytes: int, feed_events: int) -> None:
        self._ttl = job_ttl_s
        self._cap = max_jobs_kept
        self._log_bytes = log_bytes
        self._all_logs_bytes = all_logs_bytes
        self._kept_cap = kept_bytes
        self._bytes = 0
        self._jobs: dict[str, JobState] = {}
        self._logs: dict[str, EventLog] = {}
        # Finished listed jobs, in the order they finished, by the size of their request and
        # final event as JSON: what retention is bounded by, and its running total.
        self._kept: dict[str, int] = {}
        self._kept_bytes = 0
        self._feed_events = feed_events
        self._feeds: OrderedDict[str, Feed] = OrderedDict()
        self._feed_total = 0  # events in all feeds
        # Feed ids are drawn store-wide: a client's feed dropped to bound memory and begun
        # again goes on above every id it had, so a stream resuming across it is not refused
        # and never sees an id twice.
        self._feed_id = 0

    async def add(self, job: JobState) -> None:
        self._jobs[job.id] = dataclasses.replace(job)
        self._logs[job.id] = EventLog()

    async def get(self, job_id: str) -> JobState | None:
        job = self._jobs.get(job_id)
        return None if job is None else dataclasses.replace(job)

    async def many(self, job_ids: list[str]) -> list[JobState | None]:
        return [await self.get(job_id) for job_id in job_ids]

    async def update(self, job_id: str, **fields: Any) -> None:
        job = self._jobs.get(job_id)
        if job is not None:
            for name, value in fields.items():
                setattr(job, name, value)

    async def append(self, job_id: str, event: str, data: dict, *, final: bool = False,
                     **fields: Any) -> int:
        log = self._logs.get(job_id)
        if log is None or log.closed:
            return 0
        await self.update(job_id, **fields, closed=final)
        if not final and not self._jobs[job_id].listed:
            return 0  # nobody follows a sync plan's log: it keeps only its final event
        text = to_text(data)
        if not final and (log.bytes + len(text) > self._log_bytes
                          or self._bytes + len(text) > self._all_logs_bytes):
            return 0  # progress past a byte cap is shown by GET, not kept in the log
        self._bytes += len(text)
        return log.append(event, text, final=final)

    async def events_after(self, job_id: str, last_id: int,
                           timeout: float) -> tuple[list[LoggedEvent], bool]:
        log = self._logs.get(job_id)
        if log is None:
            return [], True
        return await log.after(last_id, timeout)

    async def last_event_id(self, job_id: str) -> int:
        log = self._logs.get(job_id)
        return 0 if log is None else log.last_id

    def _feed(self, client: str) -> Feed:
        feed = self._feeds.pop(client, None) or Feed(self._feed_events, self._feed_id)
        self._feeds[client] = feed
        return feed

    async def end(self, job_id: str, event: str, data: dict, *,
                  announce: tuple[str, str, dict] | None = None, progress: dict | None = None,
                  **fields: Any) -> int:
        if progress is not None:
            await self.append(job_id, "progress", progress, progress=progress)
        event_id = await self.append(job_id, event, data, final=True, **fields)
        if event_id:
            await self.retire(job_id, self._logs[job_id].last_text)
            if announce is not None:
                await self.announce(*announce)
        return event_id

    async def announce(self, client: str, event: str, data: dict) -> int:
        """Add to the client's feed; returns the id, above every id its feed has had."""
        feed = self._feed(client)
        before = len(feed)
        self._feed_id += 1
        event_id = feed.append(self._feed_id, event, to_text(data))
        self._feed_total += len(feed) - before
        # At most MAX_FEEDS feeds, and FEEDS_SHARE feeds' worth of events in all of them:
        # the longest quiet go first.
        while len(self._feeds) > 1 and (len(self._feeds) > MAX_FEEDS or self._feed_total
                                        > FEEDS_SHARE * self._feed_events):
            self._feed_total -= len(self._feeds.popitem(last=False)[1])
        return event_id

    async def feed_after(self, client: str, last_id: int,
                         timeout: float) -> list[LoggedEvent]:
        return await self._feed(client).after(last_id, timeout)

    async def feed_last_id(self, client: str) -> int:
        feed = self._feeds.get(client)
        return self._feed_id if feed is None else feed.last_id

    async def retire(self, job_id: str, final_text: str) -> None:
        """Start the finished job's retention, within MAX_JOBS_KEPT and MAX_KEPT_JOBS_BYTES:
        the earliest finished go first, so a client sending the largest maps cannot make
        the store outgrow the process."""
        job = self._jobs.get(job_id)
        if job is not None and job.listed:
            size = len(to_text(job.request)) + len(final_text)
            self._kept[job_id] = size
            self._kept_bytes += size
        while self._kept and (len(self._kept) > self._cap or self._kept_bytes > self._kept_cap):
            await self.remove(next(iter(self._kept)))

    async def recent(self, client: str, limit: int, status: str | None = None,
                     before: float | None = None) -> list[JobState]:
        picked = []
        for job in reversed(self._jobs.values()):
            if len(picked) >= limit:
                break
            if (job.listed and job.client == client and (status is None or job.status == status)
                    and (before is None or job.created < before)):
                picked.append(dataclasses.replace(job))
        return picked

    async def remove(self, job_id: str) -> None:
        self._jobs.pop(job_id, None)
        self._kept_bytes -= self._kept.pop(job_id, 0)
        log = self._logs.pop(job_id, None)
        if log is not None:
            self._bytes -= log.bytes

    async def sweep(self) -> None:
        now = time.time()
        for job in list(self._jobs.values()):
            if job.status in FINISHED and now - job.finished > self._ttl:
                await self.remove(job.id)

    async def ping(self) -> None:
        return None

    async def close(self) -> None:
        return None
