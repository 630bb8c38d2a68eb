"""Where a job's state and its event log live: the JobStore contract both modes implement."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any, Protocol

from pydantic_core import from_json, to_json

from service.schemas import Job, JobSummary

FINISHED = ("succeeded", "failed", "cancelled")


class StoreUnavailable(Exception):
    """The shared store (Redis) of the jobs and the queue did not answer; the HTTP layer
    answers it as a 503 a client may retry."""


def to_text(value: Any) -> str:
    """``value`` (plain JSON data) as JSON text, by pydantic's compiled encoder: a result's
    hundreds of floats take a tenth of json.dumps's time."""
    return to_json(value).decode()


def from_text(text: str | bytes) -> Any:
    """JSON text as plain data, by pydantic's compiled parser (exact to the last bit for
    floats, as json.loads; a result parses in a third of json.loads's time)."""
    return from_json(text)


def _stamp(t: float | None) -> datetime | None:
    return None if t is None else datetime.fromtimestamp(t, UTC)


@dataclass
class JobState:
    """Plain data (JSON-able), so any replica can read and write it in a shared store."""

    id: str
    client: str
    request: dict
    time_limit_s: float
    listed: bool
    created: float
    status: str = "queued"
    started: float | None = None
    finished: float | None = None
    progress: dict | None = None
    result: dict | None = None
    error: dict | None = None
    attempts: int = 0
    cancel_requested: bool = False
    closed: bool = field(default=False)  # its event log has its final event
    work: float = 1.0  # its size (limits.plan_work): Retry-After reckons with it

    def fields(self) -> dict[str, Any]:
        """The fields by name, their values shared, not copied: each is encoded at once (a
        deep copy of the request, as dataclasses.asdict makes, was a tenth of a shared-mode
        API's CPU under a fleet's retried submissions)."""
        return {name: getattr(self, name) for name in _FIELD_NAMES}

    def view(self) -> Job:
        return Job(id=self.id, status=self.status, request=self.request,
                   algorithm=self.request["algorithm"],
                   search=self.request["search"], created_at=_stamp(self.created),
                   started_at=_stamp(self.started), finished_at=_stamp(self.finished),
                   progress=self.progress, result=self.result, error=self.error)

    def summary(self) -> JobSummary:
        progress = self.progress or {}
        return JobSummary(
            id=self.id, status=self.status, algorithm=self.request["algorithm"],
            search=self.request["search"], created_at=_stamp(self.created),
            started_at=_stamp(self.started), finished_at=_stamp(self.finished),
            iteration=progress.get("iteration"), best_length=progress.get("best_length"),
            feasible=None if self.result is None else self.result["feasible"],
            error_code=None if self.error is None else self.error["code"])


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(JobState))


@dataclass(frozen=True)
class LoggedEvent:
    """One event; ``text`` is its data as JSON, encoded once for every subscriber."""

    id: int
    event: str
    text: str

    @property
    def data(self) -> dict:
        return from_text(self.text)


class JobStore(Protocol):
    """Job state and event logs. Every call may raise StoreUnavailable if the store is down."""

    async def add(self, job: JobState) -> None:
        """Keep a new job (its id is fresh)."""

    async def get(self, job_id: str) -> JobState | None:
        """A snapshot of the job, or None if unknown or forgotten."""

    async def many(self, job_ids: list[str]) -> list[JobState | None]:
        """``get`` of each of the jobs, in one round trip."""

    async def update(self, job_id: str, **fields: Any) -> None:
        """Set some fields of a known job (other fields are left as they are)."""

    async def append(self, job_id: str, event: str, data: dict, *, final: bool = False,
                     **fields: Any) -> int:
        """Append to the job's event log and set ``fields``, at once; returns the event id
        (1, 2, ...), or 0 if the job is unknown, its log closed, or (for a non-final
        event, whose fields are still set) the log is at its byte cap or the job is
        unlisted (a sync plan, whose log nobody follows)."""

    async def events_after(self, job_id: str, last_id: int,
                           timeout: float) -> tuple[list[LoggedEvent], bool]:
        """Events with id > last_id (waiting up to ``timeout`` while there are none), and
        whether those are all the job will ever have."""

    async def last_event_id(self, job_id: str) -> int:
        """The id of the job's latest logged event; 0 if it has none or is unknown."""

    async def end(self, job_id: str, event: str, data: dict, *,
                  announce: tuple[str, str, dict] | None = None, progress: dict | None = None,
                  **fields: Any) -> int:
        """The job has finished: in one step, ``append`` its final event with ``fields``
        (after a last ``progress`` event, if given, which becomes the job's progress) and,
        if that closed its log, start its retention time (at most MAX_JOBS_KEPT
        finished listed jobs are kept, the oldest go first) and add ``announce`` (client,
        event, data) to that client's feed (its latest MAX_FEED_EVENTS kept, each id above
        every id the feed has had). Returns the event id, or 0 if the job is unknown or its
        log was closed already (nothing else is done then)."""

    async def feed_after(self, client: str, last_id: int,
                         timeout: float) -> list[LoggedEvent]:
        """The client's feed events with id > last_id, waiting up to ``timeout`` while
        there are none."""

    async def feed_last_id(self, client: str) -> int:
        """The id of the client's latest feed event (where a new stream starts; a resumption
        may give any id up to it)."""

    async def recent(self, client: str, limit: int, status: str | None = None,
                     before: float | None = None) -> list[JobState]:
        """The client's listed jobs, newest first, created before ``before``."""

    async def remove(self, job_id: str) -> None:
        """Forget the job and its events."""

    async def sweep(self) -> None:
        """Forget finished jobs past their retention time (a no-op where keys expire)."""

    async def ping(self) -> None:
        """Raise StoreUnavailable unless the store answers."""

    async def close(self) -> None:
        """Release connections."""
