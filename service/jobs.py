"""The job manager: the one place that holds state (store, queue, pool) and moves jobs along."""

from __future__ import annotations

import asyncio
import logging
import math
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Protocol

from service.errors import ServiceError, problem
from service.events import EventLog
from service.metrics import Metrics
from service.pool import Worker, WorkerPool
from service.schemas import Job, PlanRequest, Problem
from service.settings import ServiceSettings

log = logging.getLogger("service.jobs")
FINISHED = ("succeeded", "failed", "cancelled")
# Why a worker went away -> (job status, HTTP status of the job's problem).
ENDINGS = {"WORKER_DIED": ("failed", 500), "TIMEOUT": ("failed", 504),
           "CANCELLED": ("cancelled", 409), "SHUTTING_DOWN": ("cancelled", 503)}


@dataclass(eq=False)
class JobRecord:
    id: str
    request: PlanRequest
    time_limit_s: float
    listed: bool
    created: float = field(default_factory=time.time)
    status: str = "queued"
    started: float | None = None
    finished: float | None = None
    progress: dict | None = None
    result: dict | None = None
    error: Problem | None = None
    cancel_requested: bool = False
    kill_reason: str | None = None
    events: EventLog = field(default_factory=EventLog)
    done: asyncio.Event = field(default_factory=asyncio.Event)

    def view(self) -> Job:
        stamp = lambda t: None if t is None else datetime.fromtimestamp(t, UTC)  # noqa: E731
        return Job(id=self.id, status=self.status, algorithm=self.request.algorithm,
                   search=self.request.search, created_at=stamp(self.created),
                   started_at=stamp(self.started), finished_at=stamp(self.finished),
                   progress=self.progress, result=self.result, error=self.error)


class JobStore(Protocol):
    """Where jobs and their event logs live; in memory here, a shared store later."""

    def add(self, job: JobRecord) -> None: ...
    def get(self, job_id: str) -> JobRecord | None: ...
    def remove(self, job_id: str) -> None: ...
    def recent(self, limit: int) -> list[JobRecord]: ...
    def all(self) -> list[JobRecord]: ...


class MemoryJobStore:
    def __init__(self) -> None:
        self._jobs: dict[str, JobRecord] = {}

    def add(self, job: JobRecord) -> None:
        self._jobs[job.id] = job

    def get(self, job_id: str) -> JobRecord | None:
        return self._jobs.get(job_id)

    def remove(self, job_id: str) -> None:
        self._jobs.pop(job_id, None)

    def recent(self, limit: int) -> list[JobRecord]:
        listed = [j for j in self._jobs.values() if j.listed]
        return listed[::-1][:limit]

    def all(self) -> list[JobRecord]:
        return list(self._jobs.values())


class JobManager:
    def __init__(self, settings: ServiceSettings, metrics: Metrics,
                 store: JobStore | None = None) -> None:
        self.settings = settings
        self.metrics = metrics
        self.store = store or MemoryJobStore()
        self.queue: deque[JobRecord] = deque()
        self.pool = WorkerPool(settings.workers, self._on_message, self._on_death)
        self.accepting = False
        self._durations: deque[float] = deque(maxlen=50)
        self._janitor: asyncio.Task | None = None
        metrics.queue_depth.set_function(lambda: len(self.queue))
        metrics.busy_workers.set_function(lambda: self.pool.busy)
        metrics.workers.set_function(lambda: self.pool.ready)

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        self.pool.start()
        self.accepting = True
        self._janitor = asyncio.get_running_loop().create_task(self._sweep_forever())

    async def shutdown(self) -> None:
        """Cancel queued jobs, let running ones stop within the grace period, reap workers."""
        self.accepting = False
        if self._janitor:
            self._janitor.cancel()
        while self.queue:
            job = self.queue.popleft()
            self._finish(job, "cancelled", error=problem(503, "SHUTTING_DOWN",
                                                         "service shut down before the job ran"))
        for w in self.pool.workers:
            job = self.store.get(w.job_id) if w.job_id else None
            if job:
                job.cancel_requested = True
                job.kill_reason = "SHUTTING_DOWN"
        await self.pool.close(self.settings.shutdown_grace_s)

    @property
    def ready(self) -> bool:
        return self.accepting and self.pool.ready > 0

    # -- requests ----------------------------------------------------------------------
    def submit(self, request: PlanRequest, *, listed: bool = True,
               time_limit_s: float | None = None) -> JobRecord:
        if not self.accepting:
            raise ServiceError(503, "SHUTTING_DOWN", "the service is shutting down",
                               headers={"Retry-After": "5"})
        if len(self.queue) >= self.settings.max_queue and self.pool.idle_worker() is None:
            raise ServiceError(429, "QUEUE_FULL",
                               f"{len(self.queue)} jobs are already queued; retry later",
                               headers={"Retry-After": str(self._retry_after())})
        limit = min(time_limit_s or self.settings.max_job_time_s,
                    request.settings.time_limit_s or math.inf)
        job = JobRecord(id=uuid.uuid4().hex, request=request, time_limit_s=limit, listed=listed)
        self.store.add(job)
        self.queue.append(job)
        log.info("job %s queued algorithm=%s search=%s population=%d iterations=%d "
                 "nodes=%d obstacles=%d", job.id, request.algorithm, request.search,
                 request.settings.population, request.settings.iterations,
                 request.settings.nodes, len(request.map.obstacles))
        self._dispatch()
        return job

    def get(self, job_id: str) -> JobRecord:
        job = self.store.get(job_id)
        if job is None:
            raise ServiceError(404, "JOB_NOT_FOUND", f"no job with id {job_id!r} "
                               "(unknown, or finished longer ago than the retention time)")
        return job

    def cancel(self, job_id: str) -> JobRecord:
        job = self.get(job_id)
        if job.status == "queued":
            self.queue.remove(job)
            self._finish(job, "cancelled", error=problem(409, "CANCELLED",
                                                         "cancelled before it ran"))
        elif job.status == "running" and not job.cancel_requested:
            job.cancel_requested = True
            worker = self._worker_of(job)
            if worker:
                worker.cancel.set()
                self.pool.later(worker, self.settings.kill_grace_s,
                                lambda: self._kill(worker, job, "CANCELLED"))
        return job

    # -- worker traffic ----------------------------------------------------------------
    def _dispatch(self) -> None:
        while self.queue and self.accepting:
            worker = self.pool.idle_worker()
            if worker is None:
                return
            job = self.queue.popleft()
            job.status, job.started = "running", time.time()
            request = job.request
            settings = request.settings.model_dump()
            settings.update(algorithm=request.algorithm, search=request.search,
                            time_limit_s=job.time_limit_s)
            task = {"map": request.map.model_dump(), "settings": settings,
                    "progress_interval_s": self.settings.progress_interval_s,
                    "progress_path": request.progress_path}
            self.pool.run(worker, job.id, task)
            self.pool.later(worker, job.time_limit_s + self.settings.kill_grace_s,
                            lambda w=worker, j=job: self._kill(w, j, "TIMEOUT"))

    def _on_message(self, worker: Worker, message: tuple) -> None:
        kind = message[0]
        if kind == "ready":
            self._dispatch()
            return
        job = self.store.get(message[1])
        if job is None or job.status != "running":
            return
        if kind == "progress":
            job.progress = message[2]
            job.events.append("progress", message[2])
            return
        self.pool.finish(worker)
        if kind == "result":
            self._complete(job, message[2])
        else:
            _, _, code, detail = message
            status = 422 if code != "INTERNAL" else 500
            self._finish(job, "failed", error=problem(status, code, detail))
        self._dispatch()

    def _on_death(self, worker: Worker) -> None:
        self.metrics.worker_deaths.inc()
        job = self.store.get(worker.job_id) if worker.job_id else None
        if job is not None and job.status == "running":
            code = job.kill_reason or "WORKER_DIED"
            status, http = ENDINGS[code]
            detail = {
                "TIMEOUT": f"the job overran its time limit of {job.time_limit_s:g} s "
                           "and its worker was stopped",
                "CANCELLED": "cancelled; the worker did not stop in time and was stopped",
                "SHUTTING_DOWN": "the service shut down while the job ran",
            }.get(code, f"the worker process running the job exited unexpectedly "
                        f"(exit code {worker.process.exitcode}; killed or out of memory)")
            self._finish(job, status, error=problem(http, code, detail))
        self._dispatch()

    def _kill(self, worker: Worker, job: JobRecord, reason: str) -> None:
        if worker.job_id == job.id and not worker.gone:
            job.kill_reason = reason
            log.warning("job %s: stopping worker pid %s (%s)", job.id, worker.process.pid, reason)
            worker.process.kill()

    def _worker_of(self, job: JobRecord) -> Worker | None:
        return next((w for w in self.pool.workers if w.job_id == job.id), None)

    # -- endings -----------------------------------------------------------------------
    def _complete(self, job: JobRecord, result: dict) -> None:
        result["timing"]["queued_s"] = job.started - job.created
        last = job.progress["iteration"] if job.progress else 0
        if last < result["iterations"]:
            final = {"iteration": result["iterations"],
                     "iterations": job.request.settings.iterations,
                     "best_fitness": result["fitness"], "best_length": result["length"],
                     "feasible": result["feasible"]}
            if job.request.progress_path:
                final["path"] = result["path"]
            job.progress = final
            job.events.append("progress", final)
        if job.cancel_requested:
            self._finish(job, "cancelled", result=result,
                         error=problem(409, job.kill_reason or "CANCELLED",
                                       "cancelled while running; result holds the best so far"))
        else:
            self._finish(job, "succeeded", result=result)

    def _finish(self, job: JobRecord, status: str, *, result: dict | None = None,
                error: Problem | None = None) -> None:
        job.status, job.finished = status, time.time()
        job.result, job.error = result, error
        if error is not None:
            job.events.append("error", error.model_dump(exclude_none=True), final=True)
        else:
            job.events.append("result", result, final=True)
        job.done.set()
        self.metrics.jobs.labels(status).inc()
        if job.started is not None:
            duration = job.finished - job.started
            self._durations.append(duration)
            self.metrics.job_duration.observe(duration)
        log.info("job %s %s%s%s", job.id, status,
                 f" code={error.code}" if error else "",
                 f" feasible={result['feasible']} length={result['length']:.6g} "
                 f"iterations={result['iterations']} seconds={result['timing']['total_s']:.3f}"
                 if result else "")

    def _retry_after(self) -> int:
        mean = sum(self._durations) / len(self._durations) if self._durations else 1.0
        return max(1, math.ceil(mean * len(self.queue) / max(1, self.pool.size)))

    async def _sweep_forever(self) -> None:
        while True:
            await asyncio.sleep(min(30.0, self.settings.job_ttl_s / 2))
            self.sweep()

    def sweep(self) -> None:
        """Forget finished jobs past their retention time, and the oldest past the cap."""
        now = time.time()
        finished = [j for j in self.store.all() if j.status in FINISHED]
        for job in finished:
            if now - job.finished > self.settings.job_ttl_s:
                self.store.remove(job.id)
        finished = [j for j in self.store.all() if j.status in FINISHED]
        for job in finished[: max(0, len(finished) - self.settings.max_jobs_kept)]:
            self.store.remove(job.id)
