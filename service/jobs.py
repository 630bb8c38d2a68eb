"""The job manager: what the routes ask of jobs (submit, read, list, stream, cancel, wait),
over a job store and a queue, with a local dispatcher when this process runs workers."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
import uuid
from collections import Counter, OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass

import anyio
import anyio.to_thread

from service.dispatch import Dispatcher
from service.endings import finish
from service.limits import plan_work
from service.metrics import ServiceMetrics
from service.problems import MAX_MSG, SHUTDOWN_RETRY_AFTER, ServiceError, problem
from service.queue import Admission, JobQueue, Load
from service.schemas import FieldError, PlanRequest
from service.settings import ServiceSettings
from service.store import FINISHED, JobState, JobStore, LoggedEvent, StoreUnavailable

log = logging.getLogger("service.jobs")
MAX_PROMISES = 10_000  # clients whose Retry-After promises are remembered at once
# Seconds a unit of plan_work is taken to need before any job has run here: twice what a
# small fleet job (30 x 50 on 7 discs, 26 ms) took on a 2-core machine. A guess of a whole
# second a job told a crowd of refused small jobs to come back minutes later.
PRIOR_SECONDS_PER_WORK = 5e-6
LOAD_FRESH_S = 0.05
# A job at most this large (obstacles, points of their outlines and of the result) is encoded
# on the event loop: a small fleet job's JSON (7 kB, some 200 of these) takes 70 us to
# encode, a hop to a thread and back 150 us of CPU; the job's JSON grows by some 30 bytes a
# point, 0.3 ms of encoding at this bound.
INLINE_JSON_POINTS = 1024


@dataclass(frozen=True)
class FeedStart:
    """Where a client's feed stream starts (its events after ``after``) and the client's
    latest event then: those up to ``newest`` are resumed, the rest end while it is open."""

    after: int
    newest: int


class JobManager:
    def __init__(self, settings: ServiceSettings, metrics: ServiceMetrics, store: JobStore,
                 queue: JobQueue, *, shared: bool) -> None:
        self.settings = settings
        self.metrics = metrics
        self.store = store
        self.queue = queue
        self.shared = shared
        self.dispatcher = (Dispatcher(settings, store, queue, metrics)
                           if settings.workers > 0 else None)
        self.accepting = False
        self.stopped = False  # every job here has ended or been handed back: feeds close
        self._ended = False
        self._janitor: asyncio.Task | None = None
        self._subscribers: Counter[str] = Counter()
        self._held: Counter[str] = Counter()  # each client's submissions waiting for a slot
        # When each client (and, under "", the whole queue) was last told a slot frees.
        self._promised: dict[str, float] = {}
        self._load_read: tuple[float, Load] | None = None  # (when, the load then)
        # Finished jobs' JSON by id, with the client whose job it is, least recently read
        # first (a finished job's JSON does not change).
        self._encoded: OrderedDict[str, tuple[str, bytes]] = OrderedDict()
        self._encoded_bytes = 0

    # -- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        if self.dispatcher is not None:
            self.dispatcher.start()
        self.accepting = True
        self._janitor = asyncio.get_running_loop().create_task(self._sweep_forever())

    async def shutdown(self) -> None:
        """End the jobs here (see ``end_jobs``), then release the store and the queue."""
        await self.end_jobs()
        await self.queue.close()
        await self.store.close()

    async def end_jobs(self) -> None:
        """Embedded: cancel queued jobs, let running ones stop within the grace period.
        Shared: the jobs belong to the deployment; local ones are handed back. Runs once:
        the server calls it before it drains connections, so open event streams get their
        final event, and the lifespan's shutdown calls it again."""
        if self._ended:
            return
        self._ended = True
        self.accepting = False
        if self._janitor:
            self._janitor.cancel()
        if self.dispatcher is not None:
            self.dispatcher.pause()
        if not self.shared:
            while (claim := await self.queue.take("shutdown", timeout=0)) is not None:
                job = await self.store.get(claim.job_id)
                if job is not None:
                    await finish(self.store, self.metrics, job, "cancelled",
                                 error=problem(503, "SHUTTING_DOWN",
                                               "service shut down before the job ran",
                                               retry_after=SHUTDOWN_RETRY_AFTER))
        if self.dispatcher is not None:
            await self.dispatcher.shutdown(self.settings.shutdown_grace_s,
                                           hand_back=self.shared)
        self.stopped = True

    async def readiness(self) -> dict:
        """What /readyz reports; raises 503 when this replica cannot serve."""
        if not self.accepting:
            raise ServiceError(503, "SHUTTING_DOWN", "the service is shutting down",
                               retry_after=SHUTDOWN_RETRY_AFTER)
        await self.store.ping()
        local = self.dispatcher.ready if self.dispatcher else 0
        if self.dispatcher is not None and local == 0:
            error = self.dispatcher.spawn_error
            raise ServiceError(503, "NOT_READY", error or "no worker process is ready yet",
                               retry_after=1.0)
        workers, busy = await self.workers()
        return {"status": "ready", "workers": workers, "busy": busy,
                "queued": await self.queue.depth()}

    async def workers(self) -> tuple[int, int]:
        """Worker processes and busy ones: the deployment's in shared mode, else this pool's."""
        if self.shared:
            return await self.queue.live_workers()
        return self.dispatcher.ready, self.dispatcher.busy

    async def refresh_metrics(self) -> None:
        workers, busy = await self.workers()
        self.metrics.workers.set(workers)
        self.metrics.busy_workers.set(busy)
        self.metrics.queue_depth.set(await self.queue.depth())

    # -- requests ----------------------------------------------------------------------
    async def submit(self, request: PlanRequest, client: str, *, listed: bool = True,
                     time_limit_s: float | None = None, work: float | None = None,
                     hold: bool = False) -> JobState:
        """Queue the plan; ``work`` is its size if the caller has it (limits.plan_work).

        With ``hold``, a plan the full queue refuses waits here, when its slot is likely
        to free within ``admission_wait_s``, and tries again each time a slot frees: a
        client that waits out each Retry-After (whole seconds) would leave the workers
        idle while slots of small jobs free every few milliseconds."""
        if not self.accepting:
            raise ServiceError(503, "SHUTTING_DOWN", "the service is shutting down",
                               retry_after=SHUTDOWN_RETRY_AFTER)
        limit = min(time_limit_s or self.settings.jobs.max_job_time_s,
                    request.settings.time_limit_s or math.inf)
        if work is None:
            # A grid's size counts its boundary cells: tens of milliseconds for the largest
            # grids, a thread's work rather than the event loop's.
            work = (await anyio.to_thread.run_sync(plan_work, request) if request.map.grid
                    else plan_work(request))
        # Absent optional parts (a map's bounds or grid, a seed) stay absent: the worker
        # hands the map to the planner as the contract spells it.
        job = JobState(id=uuid.uuid4().hex, client=client,
                       request=request.model_dump(exclude_none=True),
                       time_limit_s=limit, listed=listed, created=time.time(), work=work)
        admitted = await self._admit(job)
        # The load a refusal is judged by: read once, for the hold and its Retry-After alike.
        load = None
        if admitted != "queued" and hold and self._may_hold(job, admitted):
            load = await self._load()
        if load is not None and await self._hold_fits(job, load):
            load = None  # stale once the hold has waited
            held_until = time.monotonic() + self.settings.jobs.admission_wait_s
            self._held[client] += 1
            try:
                while admitted != "queued" and (left := held_until - time.monotonic()) > 0:
                    await self.queue.room(left)
                    if not self.accepting:
                        # The drain that ended the queued jobs has run: a job queued now
                        # would never be taken.
                        raise ServiceError(503, "SHUTTING_DOWN", "the service is shutting "
                                           "down", retry_after=SHUTDOWN_RETRY_AFTER)
                    admitted = await self._admit(job)
            finally:
                self._held[client] -= 1
                if not self._held[client]:
                    del self._held[client]
        if admitted != "queued":
            raise await self._refusal(job, admitted, load)
        s = request.settings
        log.info("job %s client=%s queued algorithm=%s search=%s population=%d iterations=%d "
                 "nodes=%s obstacles=%d", job.id, client, request.algorithm, request.search,
                 s.population, s.iterations, s.nodes, len(request.map.obstacles))
        return job

    def _share(self) -> int:
        """Queued jobs one client may hold while others wait."""
        return max(1, math.floor(self.settings.jobs.max_queue * self.settings.jobs.queue_share))

    async def _admit(self, job: JobState) -> Admission:
        """Queue ``job``, or leave no trace of it and say why not."""
        # Idle local workers take that many queued jobs at once, before the queue's bound
        # applies: a burst of submissions may arrive before the dispatcher has run.
        extra = self.dispatcher.idle_workers if self.dispatcher is not None else 0
        share = self._share()
        try:
            return await self.queue.admit(job, self.settings.jobs.max_queue + extra,
                                          share + extra,
                                          reserve=min(share, self.settings.jobs.max_queue))
        except StoreUnavailable:
            # The client hears 503 and may send the plan again: a job queued before the
            # answer was lost must not run as well (a worker drops a job without a record).
            await self.store.remove(job.id)
            raise

    def _may_hold(self, job: JobState, admitted: Admission) -> bool:
        """Whether a refused submission may wait here for a slot at all: the whole queue is
        full (any job leaving makes room for it) and its client holds fewer than MAX_QUEUE
        here. A client at its share while others wait is not held: only its own jobs
        leaving make room, and its held requests would look again in vain for every other
        client's."""
        return (admitted == "full" and self.settings.jobs.admission_wait_s > 0
                and self._held[job.client] < self.settings.jobs.max_queue)

    async def _load(self) -> Load:
        """The queue's load, read at most every LOAD_FRESH_S: each refused submission of a
        crowd reckons with it, and it changes by a job or two in that time."""
        now = time.monotonic()
        if self._load_read is None or now - self._load_read[0] > LOAD_FRESH_S:
            self._load_read = (now, await self.queue.load())
        return self._load_read[1]

    async def _hold_fits(self, job: JobState, load: Load) -> bool:
        """Whether the slots due before this submission (one per submission held on this
        replica) come within ``admission_wait_s``."""
        interval = await self._slot_interval("", job.work, load)
        return (sum(self._held.values()) + 1) * interval <= self.settings.jobs.admission_wait_s

    async def _refusal(self, job: JobState, admitted: Admission,
                       load: Load | None) -> ServiceError:
        """The 429 of a refused submission, with the Retry-After of its slot (``load`` the
        queue's, if just read)."""
        share = self._share()
        own = admitted == "client_full"
        load = load or await self._load()
        wait = await self._retry_after(job.client if own else "", job.work, load)
        if own:
            return ServiceError(429, "CLIENT_QUEUE_FULL", f"this client has {share} jobs "
                                "queued, its share of the queue; retry later", retry_after=wait)
        return ServiceError(429, "QUEUE_FULL", f"{load.depth} jobs are already queued; retry "
                            "later", retry_after=wait)

    async def forget(self, job_id: str) -> None:
        """Drop a job and its log now, as a sync plan once answered: nobody can read it."""
        with contextlib.suppress(StoreUnavailable):
            await self.store.remove(job_id)

    async def stop_orphan(self, job_id: str) -> None:
        """Stop the worker of a job whose record left the store (expired or evicted)."""
        with contextlib.suppress(StoreUnavailable):
            await self.queue.cancel(job_id)

    async def get(self, job_id: str, client: str) -> JobState:
        """The client's job; another client's job is as unknown as a missing one."""
        job = await self.store.get(job_id)
        if job is None or job.client != client:
            raise ServiceError(404, "JOB_NOT_FOUND", f"no job with id {job_id[:MAX_MSG]!r} "
                               "(unknown, or finished longer ago than the retention time)")
        return job

    async def many(self, job_ids: list[str], client: str) -> list[JobState]:
        """Those of the jobs that are the client's listed ones, in the order given."""
        return [job for job in await self.store.many(job_ids)
                if job is not None and job.client == client and job.listed]

    async def job_json(self, job: JobState) -> bytes:
        """``job`` as the API's JSON, encoded off the event loop unless it is small (a
        10,000-disc request is most of a megabyte); a finished job's is encoded once and
        kept while it fits in ``job_json_cache_bytes``, least recently read out first."""
        finished = job.status in FINISHED and bool(job.finished)
        if finished and (kept := self._encoded.get(job.id)) is not None:
            self._encoded.move_to_end(job.id)
            return kept[1]

        def encode() -> bytes:
            return job.view().model_dump_json().encode()

        body = encode() if _small(job) else await anyio.to_thread.run_sync(encode)
        cap = self.settings.jobs.job_json_cache_bytes
        if finished and len(body) <= cap and job.id not in self._encoded:
            self._encoded[job.id] = (job.client, body)
            self._encoded_bytes += len(body)
            while self._encoded_bytes > cap:
                self._encoded_bytes -= len(self._encoded.popitem(last=False)[1][1])
        return body

    async def ended_json(self, job_id: str, client: str) -> bytes | None:
        """The client's finished job as the API's JSON: encoded already (every stream that
        follows the client's jobs sends it, and a read of the store is a round trip in
        shared mode), else read and encoded; None if it is unknown, another client's, not
        finished, or the store does not answer."""
        kept = self._encoded.get(job_id)
        if kept is not None and kept[0] == client:
            self._encoded.move_to_end(job_id)
            return kept[1]
        try:
            job = await self.get(job_id, client)
        except (ServiceError, StoreUnavailable):
            return None
        return await self.job_json(job) if job.status in FINISHED else None

    async def cancel(self, job_id: str, client: str) -> JobState:
        job = await self.get(job_id, client)
        if job.status == "queued" and await self.queue.withdraw(job.id, job.client):
            await finish(self.store, self.metrics, job, "cancelled",
                         error=problem(409, "CANCELLED", "cancelled before it ran"))
        elif job.status not in FINISHED and not job.cancel_requested:
            await self.store.update(job.id, cancel_requested=True)
            await self.queue.cancel(job.id)
        with contextlib.suppress(TimeoutError):
            await self.wait(job.id, self.settings.jobs.kill_grace_s + 1.0)
        return await self.get(job_id, client)

    async def events_after(self, job_id: str, last_id: int,
                           timeout: float = 15.0) -> tuple[list[LoggedEvent], bool]:
        return await self.store.events_after(job_id, last_id, timeout)

    async def feed_after(self, client: str, last_id: int,
                         timeout: float = 1.0) -> list[LoggedEvent]:
        return await self.store.feed_after(client, last_id, timeout)

    async def feed_start(self, client: str, last_id: int | None) -> FeedStart:
        """Where a client's feed stream starts: after ``last_id``, or (None) after its
        latest event, so that only jobs ending from now on come; 422 past the latest."""
        newest = await self.store.feed_last_id(client)
        if last_id is None:
            return FeedStart(newest, newest)
        if last_id > newest:
            detail = (f"Last-Event-ID is past this client's last event, id {newest}; resume "
                      f"with an id from 0 to {newest}")
            raise ServiceError(422, "INVALID_REQUEST", detail, errors=[FieldError(
                loc=["header", "Last-Event-ID"], msg=detail, type="invalid_request")])
        return FeedStart(last_id, newest)

    async def check_resume(self, job_id: str, last_id: int) -> None:
        """422 if a stream's ``Last-Event-ID`` is past the job's last event: no such event
        was sent, and a stream after it would skip the events up to it, or (for an ended
        log) send nothing and close without the final event."""
        newest = await self.store.last_event_id(job_id)
        if last_id > newest:
            detail = (f"Last-Event-ID is past this job's last event, id {newest}; resume "
                      f"with an id from 0 to {newest}")
            raise ServiceError(422, "INVALID_REQUEST", detail, errors=[FieldError(
                loc=["header", "Last-Event-ID"], msg=detail, type="invalid_request")])

    def check_subscribers(self, job_id: str, what: str | None = None) -> None:
        """429 if the job (or the stream ``what`` names) already has as many open streams
        here as a job may."""
        if self._subscribers[job_id] >= self.settings.events.max_subscribers_per_job:
            raise ServiceError(429, "TOO_MANY_SUBSCRIBERS",
                               f"{what or 'job ' + job_id} already has "
                               f"{self._subscribers[job_id]} open event streams here; retry "
                               "later", retry_after=5.0)

    @contextlib.contextmanager
    def subscribed(self, job_id: str) -> Iterator[None]:
        self._subscribers[job_id] += 1
        try:
            yield
        finally:
            self._subscribers[job_id] -= 1
            if not self._subscribers[job_id]:
                del self._subscribers[job_id]

    async def wait(self, job_id: str, timeout: float | None) -> JobState | None:
        """The job once its log is closed; TimeoutError after ``timeout`` seconds."""
        loop = asyncio.get_running_loop()
        deadline = math.inf if timeout is None else loop.time() + timeout
        last = 0
        while True:
            left = deadline - loop.time()
            if left <= 0:
                raise TimeoutError
            events, closed = await self.store.events_after(job_id, last, min(left, 5.0))
            if events:
                last = events[-1].id
            if closed:
                return await self.store.get(job_id)

    async def wait_for(self, job: JobState, client: str, timeout: float) -> JobState:
        """The client's ``job`` once it has ended, or as it is after ``timeout`` seconds; at
        once if the client already holds MAX_WAITS_PER_CLIENT long-polls here (each holds
        a connection and a task, so their number is bounded like event streams')."""
        slot = f"wait:{client}"
        if self._subscribers[slot] >= self.settings.events.max_waits_per_client:
            return job
        with self.subscribed(slot), contextlib.suppress(TimeoutError):
            await self.wait(job.id, timeout)
        return await self.get(job.id, client)

    async def recent(self, client: str, limit: int, status: str | None,
                     before: float | None) -> list[JobState]:
        return await self.store.recent(client, limit, status, before)

    async def _slot_interval(self, line: str, work: float, load: Load) -> float:
        """Seconds between two slots freeing for ``line`` (a client's own share, or "" for
        the whole queue). A slot frees each time a worker ends a job, and the jobs the
        workers take next are those waiting: so every mean waiting job's work (``work`` if
        none wait) times the seconds a unit of work took recently, over the workers (for a
        client's own share, times the clients whose shares are full, as the dispatch is
        fair)."""
        per_work = load.seconds_per_work or PRIOR_SECONDS_PER_WORK
        mean_work = load.queued_work / load.depth if load.depth else work
        mean = per_work * mean_work
        workers = load.workers if self.shared else (await self.workers())[0]
        interval = mean / max(1, workers)
        if line:
            interval *= max(1.0, load.depth / self._share())
        # A slot frees within the longest a job may run, whatever the estimate says.
        return min(interval, self.settings.jobs.max_job_time_s)

    async def _retry_after(self, line: str, work: float, load: Load) -> float:
        """Seconds until a slot frees for this request. Each earlier 429 on the same line
        was promised one of the slots, so a crowd of retries is spread over them instead
        of all coming back at once; but no later than the slot after everything ahead of
        it now (the jobs waiting and the submissions held here, or a client's own share),
        which the rest of a crowd is told alike: a refused request that comes back is
        promised again, and a chain of promises that outgrew the backlog would leave the
        workers idle while the refused wait."""
        interval = await self._slot_interval(line, work, load)
        now = time.monotonic()
        ahead = self._share() if line else load.depth + sum(self._held.values())
        at = min(max(now, self._promised.get(line, now)) + interval,
                 now + (ahead + 1) * interval)
        if len(self._promised) >= MAX_PROMISES:
            self._promised = {k: t for k, t in self._promised.items() if t > now}
        self._promised[line] = at
        return min(at - now, self.settings.jobs.max_job_time_s)

    async def _sweep_forever(self) -> None:
        while True:
            await asyncio.sleep(min(30.0, self.settings.jobs.job_ttl_s / 2))
            with contextlib.suppress(StoreUnavailable):
                await self.store.sweep()


def _small(job: JobState) -> bool:
    """Whether the job's JSON encodes in well under a millisecond: no grid, and at most
    INLINE_JSON_POINTS obstacles, polygon points, path points (with their headings) and
    convergence values in all."""
    area = job.request["map"]
    obstacles = area["obstacles"]
    if area.get("grid") is not None or len(obstacles) > INLINE_JSON_POINTS:
        return False
    result, progress = job.result or {}, job.progress or {}
    points = (sum(len(o.get("points", ())) or 1 for o in obstacles)
              + 2 * len(result.get("path", ())) + len(result.get("waypoints", ()))
              + len(result.get("convergence", ())) + len(progress.get("path") or ()))
    return points <= INLINE_JSON_POINTS
