"""Who hands a job to a worker: takes jobs from the queue, runs them on the local pool, and
writes what the workers send back into the job store."""

from __future__ import annotations

import asyncio
import logging
import os
import socket
import time
import uuid
from collections import deque
from dataclasses import dataclass

from service.endings import ending, finish
from service.messages import Failure, FromWorker, ProgressMessage, Ready, Result, Task
from service.metrics import ServiceMetrics
from service.pool import Worker, WorkerPool
from service.problems import problem
from service.queue import Claim, JobQueue, NodeBeat
from service.settings import ServiceSettings
from service.store import FINISHED, JobState, JobStore, StoreUnavailable

log = logging.getLogger("service.dispatch")
TASK_STOP_GRACE_S = 5.0
SYNC_GRACE_S = 0.05  # a sync plan whose time queueing ate its limit still runs this long


@dataclass(eq=False)
class Running:
    job: JobState
    claim: Claim
    worker: Worker
    kill_reason: str | None = None
    cancelling: bool = False


@dataclass(frozen=True)
class Death:
    worker: Worker


class Dispatcher:
    """Runs jobs from ``queue`` on a pool of ``settings.workers`` processes."""

    def __init__(self, settings: ServiceSettings, store: JobStore, queue: JobQueue,
                 metrics: ServiceMetrics) -> None:
        self.settings = settings
        self.store = store
        self.queue = queue
        self.metrics = metrics
        self.node = f"{socket.gethostname()}-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.pool = WorkerPool(settings.workers, self._on_message, self._on_death,
                               settings.pool.worker_memory_mb, settings.pool.worker_nice)
        self.running: dict[str, Running] = {}
        self._retries: deque[Claim] = deque()
        self._starting: dict[str, bool] = {}  # jobs being started: whether a cancel came
        self._inbox: asyncio.Queue[tuple[Worker, FromWorker] | Death] = asyncio.Queue()
        self._slot = asyncio.Event()
        self._stopping = False
        self._tasks: list[asyncio.Task] = []

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        self.pool.start()
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._handle_inbox()), loop.create_task(self._feed()),
                       loop.create_task(self._listen_for_cancels()),
                       loop.create_task(self._beat())]

    @property
    def ready(self) -> int:
        return self.pool.ready

    @property
    def busy(self) -> int:
        return self.pool.busy

    @property
    def spawn_error(self) -> str | None:
        """Why the last worker could not be started, while none is ready."""
        return self.pool.spawn_error

    @property
    def idle_workers(self) -> int:
        return 0 if self._stopping else self.pool.idle

    def pause(self) -> None:
        """Take no more jobs from the queue."""
        self._stopping = True
        self._slot.set()

    async def shutdown(self, grace: float, *, hand_back: bool) -> None:
        """Take no more jobs; running ones are cancelled (embedded: the whole service stops)
        or finish within ``grace`` and are then handed back to the queue (a node leaves)."""
        self.pause()
        for claim in self._retries:
            await self._safely(self.queue.hand_back(claim))
        self._retries.clear()
        self.pool.begin_close()
        if not hand_back:
            for run in self.running.values():
                run.kill_reason = "SHUTTING_DOWN"
                run.worker.cancel.set()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + grace
        while self.running and loop.time() < deadline:
            await asyncio.sleep(0.05)
        if hand_back:
            for run in list(self.running.values()):
                self.running.pop(run.job.id, None)
                await self._safely(self.store.append(
                    run.job.id, "requeued", {"reason": "its worker node shut down"},
                    status="queued", started=None, attempts=run.job.attempts - 1))
                await self._safely(self.queue.hand_back(run.claim))
        await self.pool.close(max(0.5, deadline - loop.time()), cancel=not hand_back)
        await self._drain_inbox()
        for task in self._tasks:
            task.cancel()
        # A task inside a library's teardown that waits out a cancellation (redis-py's
        # pub/sub close waits for its lock and socket, shielded) must not hold the shutdown
        # forever: past a grace it is left behind, and said so.
        done, pending = (await asyncio.wait(self._tasks, timeout=TASK_STOP_GRACE_S)
                         if self._tasks else (set(), set()))
        for task in done:
            if not task.cancelled() and task.exception() is not None:
                log.warning("dispatch task %s ended with %r", task.get_name(),
                            task.exception())
        for task in pending:
            log.warning("dispatch task %s did not stop within %.0f s; left behind",
                        task.get_name(), TASK_STOP_GRACE_S)

    # -- taking jobs -------------------------------------------------------------------
    async def _feed(self) -> None:
        while not self._stopping:
            if self.pool.idle_worker() is None:
                self._slot.clear()
                await self._slot.wait()
                continue
            claim = self._retries.popleft() if self._retries else await self._take()
            if claim is None:
                continue
            worker = self.pool.idle_worker()
            if worker is None or self._stopping:
                self._retries.appendleft(claim)
                continue
            await self._safely(self._start(worker, claim))

    async def _take(self) -> Claim | None:
        try:
            return await self.queue.take(self.node, timeout=1.0)
        except StoreUnavailable:
            await asyncio.sleep(1.0)  # the store is down: try again, without a busy loop
            return None

    async def _start(self, worker: Worker, claim: Claim) -> None:
        # A cancel is seen either in the job as read (asked for before) or, heard while the
        # job is not yet in self.running, noted in _starting: no second read is needed.
        self._starting[claim.job_id] = False
        try:
            run = await self._begin(worker, claim)
        finally:
            heard = self._starting.pop(claim.job_id)
        if run is not None and (heard or run.job.cancel_requested):
            self.cancel(run.job.id)

    async def _begin(self, worker: Worker, claim: Claim) -> Running | None:
        """Run the claimed job on ``worker``, or end it (finished, out of attempts)."""
        job = await self.store.get(claim.job_id)
        if job is None or job.status in FINISHED:
            await self.queue.done(claim)
            return None
        attempts = job.attempts + 1
        if attempts > 1:
            if attempts > self.settings.jobs.max_attempts:
                await self._end(job, claim, *ending(
                    "WORKER_DIED", f"the worker running the job stopped, {job.attempts} "
                    f"time(s); no attempts left (PLANNER_JOBS__MAX_ATTEMPTS="
                    f"{self.settings.jobs.max_attempts})"))
                return None
            await self.store.append(job.id, "retry", {"attempt": attempts,
                                                      "reason": "its worker stopped"})
        started = time.time()
        await self.store.update(job.id, status="running", started=started, attempts=attempts)
        job.status, job.started, job.attempts = "running", started, attempts
        request = job.request
        # A sync plan's deadline runs from its arrival, so time in the queue counts; one
        # that queued past it still gets a moment to answer, but never more than it asked.
        remaining = job.time_limit_s if job.listed else max(
            min(SYNC_GRACE_S, job.time_limit_s), job.time_limit_s - (started - job.created))
        settings = dict(request["settings"], algorithm=request["algorithm"],
                        search=request["search"], time_limit_s=remaining)
        task = Task(job.id, request["map"], settings, self.settings.events.progress_interval_s,
                    request["progress_path"], self.settings.events.max_progress_points)
        run = Running(job, claim, worker)
        self.running[job.id] = run
        self.pool.run(worker, task)
        self.pool.later(worker, remaining + self.settings.jobs.kill_grace_s,
                        lambda: self._kill(run, "TIMEOUT"))
        return run

    # -- cancels -----------------------------------------------------------------------
    async def _listen_for_cancels(self) -> None:
        async for job_id in self.queue.cancels():
            self.cancel(job_id)

    def cancel(self, job_id: str) -> None:
        """Stop a job running here at its next iteration; kill it past the grace."""
        run = self.running.get(job_id)
        if run is None and job_id in self._starting:
            self._starting[job_id] = True  # _start cancels it once it runs
        if run is None or run.cancelling:
            return
        run.cancelling = True
        run.worker.cancel.set()
        self.pool.later(run.worker, self.settings.jobs.kill_grace_s,
                        lambda: self._kill(run, "CANCELLED"))

    def _kill(self, run: Running, reason: str) -> None:
        if self.running.get(run.job.id) is run and not run.worker.gone:
            run.kill_reason = run.kill_reason or reason
            log.warning("job %s: stopping worker pid %s (%s)", run.job.id,
                        run.worker.process.pid, reason)
            self.pool.kill(run.worker)

    # -- what workers send back --------------------------------------------------------
    def _on_message(self, worker: Worker, message: FromWorker) -> None:
        self._inbox.put_nowait((worker, message))

    def _on_death(self, worker: Worker) -> None:
        self._inbox.put_nowait(Death(worker))

    async def _handle_inbox(self) -> None:
        while True:
            item = await self._inbox.get()
            await self._safely(self._handle(item))

    async def _drain_inbox(self) -> None:
        while not self._inbox.empty():
            await self._safely(self._handle(self._inbox.get_nowait()))

    async def _handle(self, item: tuple[Worker, FromWorker] | Death) -> None:
        if isinstance(item, Death):
            await self._died(item.worker)
        else:
            worker, message = item
            if isinstance(message, Ready):
                self._slot.set()
                return
            run = self.running.get(message.job_id)
            if run is None:
                return
            if isinstance(message, ProgressMessage):
                run.job.progress = message.payload
                await self.store.append(run.job.id, "progress", message.payload,
                                        progress=message.payload)
                return
            self.running.pop(run.job.id, None)
            self.pool.finish(worker)
            self._slot.set()
            if isinstance(message, Result):
                await self._complete(run, message.result)
            elif isinstance(message, Failure):
                await self._failed(run, message)

    async def _complete(self, run: Running, result: dict) -> None:
        job = run.job
        result["timing"]["queued_s"] = job.started - job.created
        last = job.progress["iteration"] if job.progress else 0
        if last < result["iterations"]:
            final = {"iteration": result["iterations"],
                     "iterations": job.request["settings"]["iterations"],
                     "best_fitness": result["fitness"], "best_length": result["length"],
                     "feasible": result["feasible"]}
            if job.request["progress_path"]:
                final["path"] = result["path"]
            await self.store.append(job.id, "progress", final, progress=final)
        if run.cancelling or run.kill_reason:
            code = run.kill_reason or "CANCELLED"
            status, error = ending(code, "cancelled while running; result holds the best "
                                   "so far" if code == "CANCELLED" else
                                   "the service shut down while the job ran; result holds "
                                   "the best so far")
            await self._end(job, run.claim, status, error, result=result)
        else:
            await self._end(job, run.claim, "succeeded", None, result=result)

    async def _failed(self, run: Running, failure: Failure) -> None:
        if failure.code == "OUT_OF_MEMORY":
            status, error = ending(failure.code, failure.detail)
        else:
            status = "failed"
            error = problem(422 if failure.code != "INTERNAL" else 500, failure.code,
                            failure.detail)
        await self._end(run.job, run.claim, status, error)

    async def _died(self, worker: Worker) -> None:
        self._slot.set()
        run = next((r for r in self.running.values() if r.worker is worker), None)
        expected = worker.stopping or self._stopping
        if not expected:
            self.metrics.worker_deaths.inc()
        if run is None:
            return
        self.running.pop(run.job.id, None)
        job = run.job
        code = run.kill_reason or ("CANCELLED" if run.cancelling else "WORKER_DIED")
        if code == "WORKER_DIED" and job.attempts < self.settings.jobs.max_attempts:
            self._retries.append(run.claim)  # a seeded plan is safe to run again
            self._slot.set()
            return
        detail = {
            "TIMEOUT": f"the job overran its time limit of {job.time_limit_s:g} s "
                       "and its worker was stopped",
            "CANCELLED": "cancelled; the worker did not stop in time and was stopped",
            "SHUTTING_DOWN": "the service shut down while the job ran",
        }.get(code, f"the worker process running the job exited unexpectedly "
                    f"(exit code {worker.process.exitcode}; killed or out of memory)")
        await self._end(job, run.claim, *ending(code, detail))

    async def _end(self, job: JobState, claim: Claim, status: str, error,
                   result: dict | None = None) -> None:
        await finish(self.store, self.queue, self.metrics, job, status, result=result,
                     error=error)
        await self.queue.done(claim)

    # -- liveness ----------------------------------------------------------------------
    async def _beat(self) -> None:
        while True:
            beat = NodeBeat(self.node, self.pool.ready, self.pool.busy)
            # Claims waiting for a respawned worker are this node's too: kept alive, no other
            # node takes them over while the replacement loads.
            claims = [r.claim for r in self.running.values()] + list(self._retries)
            await self._safely(self.queue.keep(self.node, claims, beat))
            await self._safely(self._recheck_cancels())
            await asyncio.sleep(self.settings.shared.heartbeat_s)

    async def _recheck_cancels(self) -> None:
        """The cancel flag in the store, for a cancel whose message was lost (an outage)."""
        for job_id in list(self.running):
            job = await self.store.get(job_id)
            if job is not None and job.cancel_requested:
                self.cancel(job_id)

    async def _safely(self, step) -> None:
        """Run a store step; a store outage is logged, and the loop carries on."""
        try:
            await step
        except StoreUnavailable as exc:
            log.warning("dispatch step failed: %s", exc)
