"""HTTP routes of the v1 API, operator endpoints, and the SSE stream of a job."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Annotated, get_args

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from fastapi.responses import PlainTextResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from service.errors import ServiceError
from service.jobs import JobManager, JobRecord
from service.limits import check_request, check_sync_budget
from service.schemas import (
    Algorithm,
    AlgorithmSettings,
    Catalog,
    Job,
    JobList,
    JobStatus,
    PlanRequest,
    PlanResult,
    Problem,
    Search,
    SettingInfo,
)

router = APIRouter()
ERRORS = {status: {"model": Problem, "content": {"application/problem+json": {}}}
          for status in (400, 404, 413, 422, 429, 503)}


def manager(request: Request) -> JobManager:
    return request.app.state.manager


Manager = Annotated[JobManager, Depends(manager)]


def job_of(job_id: str, jobs: Manager) -> JobRecord:
    return jobs.get(job_id)


@router.post("/v1/plan", response_model=PlanResult, responses=ERRORS, tags=["plan"])
async def plan_now(body: PlanRequest, jobs: Manager) -> dict:
    """Plan synchronously (small jobs); larger ones belong to ``POST /v1/jobs``."""
    check_request(body, jobs.settings)
    check_sync_budget(body, jobs.settings)
    job = jobs.submit(body, listed=False, time_limit_s=jobs.settings.sync_time_limit_s)
    await job.done.wait()
    if job.status == "succeeded":
        return job.result
    raise ServiceError(job.error.status, job.error.code, job.error.detail)


@router.post("/v1/jobs", status_code=202, response_model=Job, responses=ERRORS, tags=["jobs"])
async def submit(body: PlanRequest, jobs: Manager, response: Response) -> Job:
    """Queue a plan; follow it with ``GET /v1/jobs/{id}`` or its event stream."""
    check_request(body, jobs.settings)
    job = jobs.submit(body)
    response.headers["Location"] = f"/v1/jobs/{job.id}"
    return job.view()


@router.get("/v1/jobs", response_model=JobList, tags=["jobs"])
async def list_jobs(jobs: Manager, limit: Annotated[int, Query(ge=1, le=1000)] = 50,
                    status: JobStatus | None = None) -> JobList:
    """Recent jobs, newest first, optionally only those in one ``status``."""
    recent = jobs.store.recent(jobs.settings.max_jobs_kept + jobs.settings.max_queue)
    picked = [j for j in recent if status is None or j.status == status][:limit]
    return JobList(jobs=[j.view() for j in picked])


@router.get("/v1/jobs/{job_id}", response_model=Job, responses=ERRORS, tags=["jobs"])
async def get_job(job: Annotated[JobRecord, Depends(job_of)]) -> Job:
    return job.view()


@router.delete("/v1/jobs/{job_id}", response_model=Job, responses=ERRORS, tags=["jobs"])
async def cancel_job(job_id: str, jobs: Manager) -> Job:
    """Cancel: a queued job at once, a running one within an iteration (its best so far
    stays in ``result``). A finished job is returned as it is."""
    job = jobs.cancel(job_id)
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(job.done.wait(), jobs.settings.kill_grace_s + 1.0)
    return job.view()


@router.get("/v1/jobs/{job_id}/events", response_class=EventSourceResponse, responses=ERRORS,
            tags=["jobs"])
async def job_events(
    job: Annotated[JobRecord, Depends(job_of)],
    last_event_id: Annotated[int | None, Header(alias="Last-Event-ID", ge=0)] = None,
) -> AsyncIterator[ServerSentEvent]:
    """``progress`` events, then one ``result`` or ``error``; the stream then ends.

    Ids increase from 1: reconnect with ``Last-Event-ID`` to get only what was missed.
    A late subscriber gets the whole history. Leaving does not cancel the job.
    """
    last = last_event_id or 0
    while True:
        for event in await job.events.after(last):
            yield ServerSentEvent(data=event.data, event=event.event, id=str(event.id))
            last = event.id
        if job.events.closed and last >= job.events.last_id:
            return


@router.get("/v1/algorithms", response_model=Catalog, tags=["plan"])
async def algorithms(jobs: Manager) -> Catalog:
    """What a client may send: algorithms, searches, settings with defaults and limits."""
    schema = AlgorithmSettings.model_json_schema()["properties"]
    infos = []
    for name, field in AlgorithmSettings.model_fields.items():
        prop = schema[name]
        options = prop.get("anyOf", [prop])
        bounds = next((o for o in options if "minimum" in o or "exclusiveMinimum" in o), {})
        choices = [c for o in options for c in o.get("enum", [o["const"]] if "const" in o else [])]
        infos.append(SettingInfo(
            name=name, default=field.default, description=field.description,
            minimum=bounds.get("minimum", bounds.get("exclusiveMinimum")),
            maximum=bounds.get("maximum", bounds.get("exclusiveMaximum")), choices=choices or None))
    s = jobs.settings
    limits = {"max_obstacles": s.max_obstacles, "max_population": s.max_population,
              "max_iterations": s.max_iterations, "max_nodes": s.max_nodes,
              "max_samples_per_segment": s.max_samples_per_segment,
              "max_path_samples": s.max_path_samples,
              "max_body_bytes": s.max_body_bytes, "sync_budget": s.sync_budget,
              "sync_time_limit_s": s.sync_time_limit_s, "max_job_time_s": s.max_job_time_s,
              "max_queue": s.max_queue}
    return Catalog(algorithms=list(get_args(Algorithm)), searches=list(get_args(Search)),
                   settings=infos, limits=limits)


@router.get("/healthz", tags=["operations"])
async def healthz() -> dict:
    return {"status": "ok"}


@router.get("/readyz", tags=["operations"], responses={503: ERRORS[503]})
async def readyz(jobs: Manager) -> dict:
    if not jobs.ready:
        raise ServiceError(503, "NOT_READY", "no worker process is ready yet",
                           headers={"Retry-After": "1"})
    return {"status": "ready", "workers": jobs.pool.ready, "busy": jobs.pool.busy,
            "queued": len(jobs.queue)}


@router.get("/metrics", response_class=PlainTextResponse, tags=["operations"])
async def metrics(request: Request) -> PlainTextResponse:
    registry = request.app.state.metrics.registry
    return PlainTextResponse(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
