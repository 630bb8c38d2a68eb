"""``/v1/jobs``: queue a plan, read, list, cancel it, and follow its events over SSE."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Depends, Header, Query, Response
from fastapi.sse import EventSourceResponse, ServerSentEvent

from service.auth import ClientId
from service.limits import check_request
from service.routers import ERRORS, Manager
from service.schemas import Job, JobList, JobStatus, PlanRequest
from service.store import JobState

router = APIRouter(tags=["jobs"])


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
    job = await jobs.submit(body, client)
    response.headers["Location"] = f"/v1/jobs/{job.id}"
    return job.view()


@router.get("/v1/jobs", response_model=JobList)
async def list_jobs(jobs: Manager, client: ClientId,
                    limit: Annotated[int, Query(ge=1, le=1000)] = 50,
                    status: JobStatus | None = None,
                    before: Annotated[float | None, Query(allow_inf_nan=False)] = None) -> JobList:
    """The caller's recent jobs as summaries, newest first, optionally only those in one
    ``status``; ``next_before`` pages on to older ones."""
    picked = await jobs.recent(client, limit, status, before)
    more = picked[-1].created if len(picked) == limit else None
    return JobList(jobs=[j.summary() for j in picked], next_before=more)


@router.get("/v1/jobs/{job_id}", response_model=Job, responses=ERRORS)
async def get_job(job: OwnedJob, jobs: Manager) -> Response:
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
        events, closed = await jobs.events_after(job.id, last)
        for event in events:
            yield ServerSentEvent(raw_data=event.text, event=event.event, id=str(event.id))
            last = event.id
        if closed:
            return
