"""Who hands a job to a worker: takes jobs from the queue, runs them on the local pool, and
writes what the workers send back into the job store."""

from __future__ import annotations

import asyncio
import logging
import os
import socket
import time
import uuid
from collections import OrderedDict, deque
from dataclasses import dataclass

from service.endings import ending, finish
from service.messages import Failure, FromWorker, ProgressMessage, Ready, Result, Task
from service.metrics import ServiceMetrics
from service.pool import Worker, WorkerPool
from service.problems import problem
from service.queue import Claim, JobQueue, NodeBeat, Started
from service.settings import ServiceSettings
from service.store import FINISHED, JobState, JobStore, StoreUnavailable

log = logging.getLogger("service.dispatch")
TASK_STOP_GRACE_S = 5.0
MAX_HEARD = 1024  # cancels remembered for jobs not running here
SYNC_GRACE_S = 0.05  # a sync plan whose time queueing ate its limit still runs this long


@dataclass(eq=False)
class Running:
    job: JobState
    claim: Claim
    worker: Worker
    kill_reason: str | None = None
    cancelling: bool = False
    answered: float | None = None  # when its result or failure came

    def busy_s(self) -> float:
        """How long its worker was taken by it (until now if it never answered)."""
        return (self.answered or time.time()) - (self.job.started or time.time())


@dataclass(frozen=True)
class Death:
    worker: Worker


@dataclass(frozen=True)
class Heard:
    """What a worker sent about a job it runs; with a result or failure, the worker is
    free again already."""

    run: Running
    message: ProgressMessage | Result | Failure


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
                               settings.pool.worker_memory_mb, settings.pool.worker_nice,
                               settings.pool.worker_threads)
        self.running: dict[str, Running] = {}
        # Jobs whose answer came, until their end is written: their claims are still kept.
        self._ending: dict[str, Claim] = {}
        self._next: deque[Started] = deque()  # taken (or run again), waiting for a worker
        # Cancels heard for jobs not running here, the latest MAX_HEARD: one heard while
        # its job was being started applies once it runs.
        self._heard: OrderedDict[str, bool] = OrderedDict()
        self._inbox: asyncio.Queue[Heard | Death] = asyncio.Queue()
        self._slot = asyncio.Event()
        self._stopping = False
        self._tasks: list[asyncio.Task] = []
        self._feeder: asyncio.Task | None = None

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        self.pool.start()
        loop = asyncio.get_running_loop()
        self._feeder = loop.create_task(self._feed())
        self._tasks = [loop.create_task(self._handle_inbox()), self._feeder,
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
        if self._feeder is not None:
            # A start in flight ends within its 1 s take, its job then among self._next.
            await asyncio.wait({self._feeder}, timeout=TASK_STOP_GRACE_S)
        await self._put_aside_next(hand_back)
        self.pool.begin_close()
        if not hand_back:
            for run in self.running.values():
                run.kill_reason = "SHUTTING_DOWN"
                run.worker.cancel.set()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + grace
        while (self.running or self._ending) and loop.time() < deadline:
            await asyncio.sleep(0.05)
        if hand_back:
            for run in list(self.running.values()):
                if self.running.pop(run.job.id, None) is run:  # not answered meanwhile
                    await self._safely(self._requeue(run.job, run.claim))
        await self.pool.close(max(0.5, deadline - loop.time()), cancel=not hand_back)
        await self._drain_inbox()
        await self._put_aside_next(hand_back)  # retries of workers that died meanwhile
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

    async def _put_aside_next(self, hand_back: bool) -> None:
        """The started jobs no worker here will run: back to the queue (a node leaves) or
        ended (the service stops), and to done those that finished meanwhile."""
        while self._next:
            started = self._next.popleft()
            job = started.job
            if job is None or job.status in FINISHED:
                await self._safely(self.queue.done(started.claim))
            elif hand_back:
                await self._safely(self._requeue(job, started.claim))
            else:
                await self._safely(self._end(job, started.claim, *ending(
                    "SHUTTING_DOWN", "the service shut down before the job ran")))

    async def _requeue(self, job: JobState, claim: Claim) -> None:
        """Give a started job back to the queue, as it was before its start."""
        await self.store.append(job.id, "requeued", {"reason": "its worker node shut down"},
                                status="queued", started=None, attempts=job.attempts - 1)
        await self.queue.hand_back(claim)

    # -- taking jobs -------------------------------------------------------------------
    async def _feed(self) -> None:
        while not self._stopping:
            if self.pool.idle_worker() is None:
                self._slot.clear()
                await self._slot.wait()
                continue
            started = self._next.popleft() if self._next else await self._take()
            if started is None:
                continue
            worker = self.pool.idle_worker()
            if worker is None or self._stopping:
                self._next.appendleft(started)
                continue
            await self._safely(self._start(worker, started))

    async def _take(self) -> Started | None:
        try:
            return await self.queue.start(self.node, timeout=1.0)
        except StoreUnavailable:
            await asyncio.sleep(1.0)  # the store is down: try again, without a busy loop
            return None

    async def _start(self, worker: Worker, started: Started) -> None:
        # A cancel is seen either in the job as the start read it (asked for before) or,
        # heard before the job is in self.running, in _heard: no second read is needed.
        run = await self._begin(worker, started)
        heard = self._heard.pop(started.claim.job_id, False)
        if run is not None and (heard or run.job.cancel_requested):
            self.cancel(run.job.id)

    async def _begin(self, worker: Worker, started: Started) -> Running | None:
        """Run the started job on ``worker``, or end it (finished, out of attempts)."""
        claim, job = started.claim, started.job
        if job is None or job.status in FINISHED:
            await self.queue.done(claim)
            return None
        if job.attempts > 1:
            if job.attempts > self.settings.jobs.max_attempts:
                await self._end(job, claim, *ending(
                    "WORKER_DIED", f"the worker running the job stopped, {job.attempts - 1} "
                    f"time(s); no attempts left (PLANNER_JOBS__MAX_ATTEMPTS="
                    f"{self.settings.jobs.max_attempts})"))
                return None
            job.started = time.time()
            await self.store.append(job.id, "retry", {"attempt": job.attempts,
                                                      "reason": "its worker stopped"},
                                    started=job.started, attempts=job.attempts)
        request = job.request
        # A sync plan's deadline runs from its arrival, so time in the queue counts; one
        # that queued past it still gets a moment to answer, but never more than it asked.
        remaining = job.time_limit_s if job.listed else max(
            min(SYNC_GRACE_S, job.time_limit_s), job.time_limit_s - (job.started - job.created))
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
        """Stop a job running here at its next iteration; kill it past the grace. A job not
        running here is remembered, should it start here next."""
        run = self.running.get(job_id)
        if run is None:
            self._heard[job_id] = True
            self._heard.move_to_end(job_id)
            if len(self._heard) > MAX_HEARD:
                self._heard.popitem(last=False)
            return
        if run.cancelling:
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
        if isinstance(message, Ready):
            self._slot.set()
            return
        run = self.running.get(message.job_id)
        if run is None:
            return
        if isinstance(message, Result | Failure):
            # The worker is free once its answer is here: the next job starts on it while
            # this one's end is written to the store, a few round trips in shared mode.
            del self.running[run.job.id]
            self._ending[run.job.id] = run.claim
            run.answered = time.time()
            self.pool.finish(worker)
            self._slot.set()
        self._inbox.put_nowait(Heard(run, message))

    def _on_death(self, worker: Worker) -> None:
        self._inbox.put_nowait(Death(worker))

    async def _handle_inbox(self) -> None:
        while True:
            item = await self._inbox.get()
            await self._safely(self._handle(item))

    async def _drain_inbox(self) -> None:
        while not self._inbox.empty():
            await self._safely(self._handle(self._inbox.get_nowait()))

    async def _handle(self, item: Heard | Death) -> None:
        if isinstance(item, Death):
            await self._died(item.worker)
            return
        run, message = item.run, item.message
        if isinstance(message, ProgressMessage):
            run.job.progress = message.payload
            await self.store.append(run.job.id, "progress", message.payload,
                                    progress=message.payload)
            return
        try:
            if isinstance(message, Result):
                await self._complete(run, message.result, message.progress)
            else:
                await self._failed(run, message)
        finally:
            # Kept alive no longer, ended or not: a claim that lapses is taken over.
            self._ending.pop(run.job.id, None)

    async def _complete(self, run: Running, result: dict, final: dict | None) -> None:
        job = run.job
        result["timing"]["queued_s"] = job.started - job.created
        last = job.progress["iteration"] if job.progress else 0
        if final is None and last < result["iterations"]:
            final = {"iteration": result["iterations"],
                     "iterations": job.request["settings"]["iterations"],
                     "best_fitness": result["fitness"], "best_length": result["length"],
                     "feasible": result["feasible"]}
            if job.request["progress_path"]:
                final["path"] = result["path"]
        status, error = "succeeded", None
        if run.cancelling or run.kill_reason:
            code = run.kill_reason or "CANCELLED"
            status, error = ending(code, "cancelled while running; result holds the best "
                                   "so far" if code == "CANCELLED" else
                                   "the service shut down while the job ran; result holds "
                                   "the best so far")
        await self._end(job, run.claim, status, error, result=result, progress=final,
                        busy_s=run.busy_s())

    async def _failed(self, run: Running, failure: Failure) -> None:
        if failure.code == "OUT_OF_MEMORY":
            status, error = ending(failure.code, failure.detail)
        else:
            status = "failed"
            error = problem(422 if failure.code != "INTERNAL" else 500, failure.code,
                            failure.detail)
        await self._end(run.job, run.claim, status, error, busy_s=run.busy_s())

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
            # A seeded plan is safe to run again: the next idle worker does, as a new attempt
            # (written when it starts, so that a node lost meanwhile does not count it).
            job.attempts += 1
            self._next.append(Started(run.claim, job))
            self._slot.set()
            return
        detail = {
            "TIMEOUT": f"the job overran its time limit of {job.time_limit_s:g} s "
                       "and its worker was stopped",
            "CANCELLED": "cancelled; the worker did not stop in time and was stopped",
            "SHUTTING_DOWN": "the service shut down while the job ran",
        }.get(code, f"the worker process running the job exited unexpectedly "
                    f"(exit code {worker.process.exitcode}; killed or out of memory)")
        await self._end(job, run.claim, *ending(code, detail), busy_s=run.busy_s())

    async def _end(self, job: JobState, claim: Claim, status: str, error,
                   result: dict | None = None, progress: dict | None = None,
                   busy_s: float | None = None) -> None:
        ended = await finish(self.store, self.metrics, job, status, result=result, error=error,
                             progress=progress)
        await self.queue.done(claim, busy_s if ended else None)

    # -- liveness ----------------------------------------------------------------------
    async def _beat(self) -> None:
        while True:
            beat = NodeBeat(self.node, self.pool.ready, self.pool.busy)
            # Claims waiting for a respawned worker are this node's too: kept alive, no other
            # node takes them over while the replacement loads.
            claims = ([r.claim for r in self.running.values()] + list(self._ending.values())
                      + [s.claim for s in self._next])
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
