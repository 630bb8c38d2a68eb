"""``/v1/jobs``: queue a plan, read, list, cancel it, and follow its events over SSE."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Depends, Header, Query, Response
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import ValidationError

from service.auth import ClientId
from service.errors import invalid_request
from service.jobs import FeedStart, JobManager
from service.limits import check_request
from service.middleware import BodyShape, object_keys
from service.problems import ServiceError, store_unavailable
from service.routers import ERRORS, Manager
from service.schemas import (
    BatchAnswer,
    BatchItem,
    BatchRequest,
    Job,
    JobList,
    JobStatus,
    PlanRequest,
    ProblemDetails,
)
from service.store import FINISHED, JobState, LoggedEvent, StoreUnavailable

router = APIRouter(tags=["jobs"])
# Ids one listing may name: 100 of them keep the request line near 4 kB, well inside the
# header limit (HTTP__MAX_HEADER_BYTES, 16 kB by default).
MAX_LISTED_IDS = 100
DEFAULT_LISTED = 50  # recent jobs a listing gives unless asked for more
log = logging.getLogger("service.jobs")


async def owned_job(job_id: str, jobs: Manager, client: ClientId) -> JobState:
    """The caller's job (a dependency, so a 404 comes before any stream starts)."""
    return await jobs.get(job_id, client)


OwnedJob = Annotated[JobState, Depends(owned_job)]


async def resume_after(
    job: OwnedJob, jobs: Manager,
    last_event_id: Annotated[int | None, Header(alias="Last-Event-ID", ge=0)] = None,
) -> int:
    """The event id a stream starts after (0: the whole history), checked against the
    job's log here, so that a 422 comes before the stream starts."""
    if last_event_id:
        await jobs.check_resume(job.id, last_event_id)
    return last_event_id or 0


async def streamable_job(job: OwnedJob, jobs: Manager) -> AsyncIterator[JobState]:
    """The caller's job, if it has room for one more event stream: the slot is taken here,
    with no await between check and count, and freed once the response has been sent."""
    jobs.check_subscribers(job.id)
    with jobs.subscribed(job.id):
        yield job


@router.post("/v1/jobs", status_code=202, response_model=Job, responses=ERRORS)
async def submit(body: PlanRequest, jobs: Manager, client: ClientId, response: Response) -> Job:
    """Queue a plan; follow it with ``GET /v1/jobs/{id}`` or its event stream."""
    check_request(body, jobs.settings)
    job = await jobs.submit(body, client, hold=True)
    response.headers["Location"] = f"/v1/jobs/{job.id}"
    return job.view()


@router.post("/v1/jobs/batch", status_code=202, response_model=BatchAnswer, responses=ERRORS)
async def submit_batch(body: BatchRequest, jobs: Manager, client: ClientId) -> BatchAnswer:
    """Queue up to LIMITS__MAX_BATCH_JOBS plans at once. Each is validated and queued on its own,
    in order: the answer holds, per request, its job or the problem ``POST /v1/jobs`` would
    have answered (a 429's ``retry_after`` with it), so one bad or refused plan costs only
    itself."""
    # A batch past MAX_BATCH_JOBS never gets here (middleware.BodyShape refuses it unread).
    settings = jobs.settings
    shape = BodyShape(settings.limits.max_obstacles, settings.limits.max_polygon_vertices)

    def validated(raw: dict) -> PlanRequest | ProblemDetails:
        """The plan ``raw`` as POST /v1/jobs would validate it, or its problem."""
        if (fault := shape.fault(raw, object_keys(raw))) is not None:
            return fault.problem()
        try:
            request = PlanRequest.model_validate(raw)
            check_request(request, settings)
        except ValidationError as exc:
            errors = [{**e, "loc": ("body", *e["loc"])} for e in exc.errors()]
            return invalid_request(errors, settings.limits.max_validation_errors)
        except ServiceError as exc:
            return exc.problem
        return request

    # Validation and the maps' checks are CPU work: a thread's, not the event loop's.
    checked = await anyio.to_thread.run_sync(lambda: [validated(raw) for raw in body.jobs])
    items = []
    for request in checked:
        if isinstance(request, ProblemDetails):
            items.append(BatchItem(problem=request))
            continue
        try:
            try:
                items.append(BatchItem(job=(await jobs.submit(request, client)).summary()))
            except StoreUnavailable as exc:
                raise store_unavailable(exc) from exc
        except ServiceError as exc:
            # Each refused plan has its own answer, a shutdown's too: the plans before it
            # stay queued, and a resent batch would queue them twice.
            items.append(BatchItem(problem=exc.problem, retry_after=None if exc.retry_after
                                   is None else round(exc.retry_after, 3)))
    return BatchAnswer(jobs=items)


@router.get("/v1/jobs", response_model=JobList, responses=ERRORS)
async def list_jobs(jobs: Manager, client: ClientId,
                    limit: Annotated[int | None, Query(ge=1, le=1000, description=(
                        f"at most this many (default {DEFAULT_LISTED}; with id, all named)"
                    ))] = None,
                    status: JobStatus | None = None,
                    before: Annotated[float | None, Query(allow_inf_nan=False)] = None,
                    ids: Annotated[list[str] | None, Query(
                        alias="id", max_length=MAX_LISTED_IDS, description=(
                            "only these jobs (repeat the parameter), in the order given; "
                            "those unknown, another client's or no longer kept are left "
                            "out"))] = None) -> JobList:
    """The caller's recent jobs as summaries, newest first, optionally only those in one
    ``status``; ``next_before`` pages on to older ones. With ``id``, the state of up to
    100 given jobs in one read (what a fleet manager following many jobs polls), filtered
    by ``status``, ``before`` and ``limit`` alike."""
    if ids is not None:
        picked = [j for j in await jobs.many(ids, client)
                  if (status is None or j.status == status)
                  and (before is None or j.created < before)][:limit]
        return JobList(jobs=[j.summary() for j in picked], next_before=None)
    limit = limit or DEFAULT_LISTED
    picked = await jobs.recent(client, limit, status, before)
    more = picked[-1].created if len(picked) == limit else None
    return JobList(jobs=[j.summary() for j in picked], next_before=more)


@router.get("/v1/jobs/{job_id}", response_model=Job, responses=ERRORS)
async def get_job(
    job: OwnedJob, jobs: Manager, client: ClientId,
    wait: Annotated[float | None, Query(ge=0, allow_inf_nan=False, description=(
        "long-poll: answer once the job has ended, or after this many seconds (at most "
        "the service's EVENTS__MAX_WAIT_S), whichever comes first"))] = None,
) -> Response:
    """The job: status, progress, and ``result`` or ``error`` once it has ended."""
    if wait and job.status not in FINISHED:
        job = await jobs.wait_for(job, client, min(wait, jobs.settings.events.max_wait_s))
    return Response(await jobs.job_json(job), media_type="application/json")


@router.delete("/v1/jobs/{job_id}", response_model=Job, responses=ERRORS)
async def cancel_job(job_id: str, jobs: Manager, client: ClientId) -> Job:
    """Cancel: a queued job at once, a running one within an iteration (its best so far
    stays in ``result``). A finished job is returned as it is."""
    return (await jobs.cancel(job_id, client)).view()


@router.get("/v1/jobs/{job_id}/events", response_class=EventSourceResponse, responses=ERRORS)
async def job_events(
    last: Annotated[int, Depends(resume_after)],
    job: Annotated[JobState, Depends(streamable_job)], jobs: Manager,
) -> AsyncIterator[ServerSentEvent]:
    """``progress`` events, then one ``result`` or ``error``; the stream then ends.

    Ids increase from 1: reconnect with ``Last-Event-ID`` to get only what was missed.
    A late subscriber gets the whole history. Leaving does not cancel the job. A job
    whose worker stopped and that another worker took over says so in a ``retry`` event.
    An id past the job's last event is a 422.
    """
    while True:
        try:
            events, closed = await jobs.events_after(job.id, last)
        except StoreUnavailable as exc:
            log.warning("event stream of job %s ended: %s", job.id, exc)
            return  # the answer has begun: the client resumes with Last-Event-ID
        for event in events:
            yield ServerSentEvent(raw_data=event.text, event=event.event, id=str(event.id))
            last = event.id
        if closed:
            return


async def feed_start(
    jobs: Manager, client: ClientId,
    last_event_id: Annotated[int | None, Header(alias="Last-Event-ID", ge=0)] = None,
) -> AsyncIterator[FeedStart]:
    """Where the caller's feed stream starts, fixed before the answer's headers go out (a
    client that has them misses nothing that ends later), and a stream slot: at most
    MAX_SUBSCRIBERS_PER_JOB feed streams per client here."""
    start = await jobs.feed_start(client, last_event_id)
    slot = f"feed:{client}"
    jobs.check_subscribers(slot, "this client's feed")
    with jobs.subscribed(slot):
        yield start


@router.get("/v1/events", response_class=EventSourceResponse, responses=ERRORS)
async def client_events(
    start: Annotated[FeedStart, Depends(feed_start)], jobs: Manager, client: ClientId,
    with_jobs: Annotated[bool, Query(
        description="each ended event of a job ending while the stream is open also carries "
        "the whole job as ``job``, as GET /v1/jobs/{id} gives it (events resumed with "
        "Last-Event-ID come without it)")] = False,
) -> AsyncIterator[ServerSentEvent]:
    """One stream for all the caller's jobs: an ``ended`` event (a JobEnded: id, status,
    feasible, length, error_code; with ``with_jobs``, the job too) as each one ends, from
    the moment the stream starts.
    Ids increase (from 1 per client in shared mode; drawn service-wide embedded):
    reconnect with ``Last-Event-ID`` to get what was missed (the latest EVENTS__MAX_FEED_EVENTS
    are kept). The stream stays open until the client leaves or the service stops (after
    the ends of the jobs it stops)."""
    last = start.after
    while True:
        stopped = jobs.stopped  # read first: then the events read next hold every last one
        try:
            events = await jobs.feed_after(client, last, timeout=0.0 if stopped else 1.0)
        except StoreUnavailable as exc:
            log.warning("event feed of client %s ended: %s", client, exc)
            return  # the answer has begun: the client resumes with Last-Event-ID
        for event in events:
            # Resumed events come as they are: their jobs may have ended long ago, and a
            # replay of thousands would read every one of them.
            text = (await _with_job(jobs, client, event)
                    if with_jobs and event.event == "ended" and event.id > start.newest
                    else event.text)
            yield ServerSentEvent(raw_data=text, event=event.event, id=str(event.id))
            last = event.id
        if stopped:
            return


async def _with_job(jobs: JobManager, client: str, event: LoggedEvent) -> str:
    """An ended event's data with the job as ``job``: what a fleet would read next, sent
    without its round trip. A job no longer kept or not finished, a store that does not
    answer, or a job that fails to encode leaves the event as it is (the client reads the
    job itself): the stream must not end over one job."""
    text = event.text.rstrip()
    try:
        body = await jobs.ended_json(event.data["id"], client)
    except Exception:
        log.exception("ended event %s of client %s sent without its job", event.id, client)
        return event.text
    if body is None or not text.endswith("}") or text == "{}":
        return event.text
    return f'{text[:-1]},"job":{body.decode()}}}'
