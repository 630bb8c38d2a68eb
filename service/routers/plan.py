"""``POST /v1/plan``: a small plan answered in the same request."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, Request

from service.auth import ClientId
from service.jobs import JobManager
from service.limits import check_request, check_sync_budget
from service.problems import SHUTDOWN_RETRY_AFTER, STORE_RETRY_AFTER_S, ServiceError
from service.routers import ERRORS, Manager
from service.schemas import PlanRequest, PlanResult
from service.store import JobState, StoreUnavailable

router = APIRouter(tags=["plan"])


async def _disconnected(request: Request) -> None:
    while not await request.is_disconnected():
        await asyncio.sleep(0.5)


@router.post("/v1/plan", response_model=PlanResult, responses=ERRORS)
async def plan_now(body: PlanRequest, jobs: Manager, client: ClientId, request: Request) -> dict:
    """Plan synchronously (small jobs); larger ones belong to ``POST /v1/jobs``.

    The time limit counts from arrival, queue included; a client that goes away
    cancels its plan."""
    s = jobs.settings
    check_request(body, s)
    work = check_sync_budget(body, s)
    job = await jobs.submit(body, client, listed=False, time_limit_s=s.jobs.sync_time_limit_s,
                            work=work)
    try:
        return await _answer(job.id, jobs, client, request)
    finally:
        await jobs.forget(job.id)


async def _settled(job_id: str, jobs: JobManager, client: str) -> JobState | None:
    """The plan once it ends. A plan still queued at the time limit is past it (TimeoutError
    then); one running gets the kill grace more to hand in its best path."""
    s = jobs.settings
    try:
        return await jobs.wait(job_id, s.jobs.sync_time_limit_s)
    except TimeoutError:
        if (await jobs.get(job_id, client)).status == "queued":
            raise
    return await jobs.wait(job_id, s.jobs.kill_grace_s)


async def _answer(job_id: str, jobs: JobManager, client: str, request: Request) -> dict:
    s = jobs.settings
    waiting = asyncio.ensure_future(_settled(job_id, jobs, client))
    gone = asyncio.ensure_future(_disconnected(request))
    try:
        await asyncio.wait([waiting, gone], return_when=asyncio.FIRST_COMPLETED)
    finally:
        gone.cancel()
    if not waiting.done():
        waiting.cancel()
        with contextlib.suppress(asyncio.CancelledError, ServiceError, StoreUnavailable):
            await jobs.cancel(job_id, client)
        raise ServiceError(499, "CLIENT_CLOSED", "the client went away; the plan was cancelled")
    try:
        done = waiting.result()
    except TimeoutError:
        await jobs.cancel(job_id, client)
        raise ServiceError(504, "TIMEOUT", "the plan did not finish within the synchronous "
                           f"time limit of {s.jobs.sync_time_limit_s:g} s") from None
    if done is None:
        await jobs.stop_orphan(job_id)
        raise ServiceError(503, "STORE_UNAVAILABLE", "the plan's record left the job store "
                           "before it finished; retry", retry_after=STORE_RETRY_AFTER_S)
    if done.status == "succeeded":
        return done.result
    error = done.error
    # The job's own 503 (SHUTTING_DOWN) needs the Retry-After every 503 of the API carries.
    retry = SHUTDOWN_RETRY_AFTER if error["status"] == 503 else None
    raise ServiceError(error["status"], error["code"], error["detail"], retry_after=retry)
