"""How a job ends, the same in every mode: its final event, retention, metrics and log line."""

from __future__ import annotations

import logging
import time

from service.metrics import ServiceMetrics
from service.problems import SHUTDOWN_RETRY_AFTER, problem
from service.schemas import JobEnded, ProblemDetails
from service.store import JobState, JobStore

log = logging.getLogger("service.jobs")

# Why a job ended early -> (job status, HTTP status of the job's problem).
ENDINGS = {"WORKER_DIED": ("failed", 500), "TIMEOUT": ("failed", 504),
           "CANCELLED": ("cancelled", 409), "SHUTTING_DOWN": ("cancelled", 503),
           "OUT_OF_MEMORY": ("failed", 422)}


def ending(code: str, detail: str) -> tuple[str, ProblemDetails]:
    status, http = ENDINGS[code]
    # A job the shutdown ended says when to submit it again, as every 503 does.
    retry = SHUTDOWN_RETRY_AFTER if http == 503 else None
    return status, problem(http, code, detail, retry_after=retry)


async def finish(store: JobStore, metrics: ServiceMetrics, job: JobState, status: str, *,
                 result: dict | None = None, error: ProblemDetails | None = None,
                 progress: dict | None = None) -> bool:
    """Close the job's log with its result or error (after a last ``progress`` event, if
    given), let retention take it, and tell the client's feed; False if another worker or
    replica ended it first."""
    now = time.time()
    error_doc = None if error is None else error.model_dump(exclude_none=True)
    event, data = ("error", error_doc) if error is not None else ("result", result)
    announce = None
    if job.listed:
        ended = JobEnded(id=job.id, status=status,
                         feasible=None if result is None else result["feasible"],
                         length=None if result is None else result["length"],
                         error_code=None if error is None else error.code)
        announce = (job.client, "ended", ended.model_dump())
    if not await store.end(job.id, event, data, announce=announce, progress=progress,
                           status=status, finished=now, result=result, error=error_doc):
        return False
    metrics.jobs.labels(status).inc()
    if job.started is not None:
        metrics.job_duration.observe(now - job.started)
    log.info("job %s client=%s %s%s%s", job.id, job.client, status,
             f" code={error.code}" if error else "",
             f" feasible={result['feasible']} length={result['length']:.6g} "
             f"iterations={result['iterations']} seconds={result['timing']['total_s']:.3f}"
             if result else "")
    return True
