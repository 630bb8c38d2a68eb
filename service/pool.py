"""A pool of long-lived worker processes read from the event loop without threads or polling.

Each worker has its own pipe and cancel flag, so a worker that dies fails only its own job
(concurrent.futures' pool would break every job in flight) and a running job can be told
to stop between two iterations.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing as mp
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from multiprocessing.context import SpawnProcess

from service.messages import FromWorker, Ready, Stop, Task
from service.worker.process import CancelFlag, worker_main

log = logging.getLogger("service.pool")


@dataclass(eq=False)
class Worker:
    process: SpawnProcess
    conn: Connection
    cancel: CancelFlag
    ready: bool = False
    job_id: str | None = None
    gone: bool = False
    stopping: bool = False  # the pool means to end it: its exit is no death
    timers: list[asyncio.TimerHandle] = field(default_factory=list)

    @property
    def idle(self) -> bool:
        return self.ready and self.job_id is None and not self.gone


OnMessage = Callable[[Worker, FromWorker], None]
OnDeath = Callable[[Worker], None]


class WorkerPool:
    """Spawns ``size`` workers and replaces any that die; messages arrive via callbacks."""

    def __init__(self, size: int, on_message: OnMessage, on_death: OnDeath,
                 memory_limit_mb: int | None = None, nice: int = 0, threads: int = 1) -> None:
        self.size = size
        self._memory_limit_mb = memory_limit_mb
        self._nice = nice
        self._threads = threads
        self._ctx = mp.get_context("spawn")
        self._on_message = on_message
        self._on_death = on_death
        self.workers: list[Worker] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closing = False
        self._respawn_delay = 0.0  # grows while workers die before they get ready
        self.spawn_error: str | None = None  # why the last respawn failed, while it does

    def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        for _ in range(self.size):
            self._spawn()

    def _spawn(self) -> None:
        parent, child = self._ctx.Pipe(duplex=True)
        try:
            cancel = CancelFlag(self._ctx)
            process = self._ctx.Process(
                target=worker_main,
                args=(child, cancel, self._memory_limit_mb, self._nice, self._threads),
                daemon=True,
                name="planner-worker")
            process.start()
        finally:
            child.close()
        worker = Worker(process, parent, cancel)
        self.workers.append(worker)
        self._loop.add_reader(parent.fileno(), self._readable, worker)
        self._loop.add_reader(process.sentinel, self._exited, worker)

    def _respawn(self) -> None:
        if self._closing:
            return
        try:
            self._spawn()
        except OSError as exc:  # e.g. EMFILE: try again later rather than lose the slot
            self.spawn_error = f"cannot start a worker process: {exc}"
            self._respawn_delay = min(30.0, max(0.5, 2 * self._respawn_delay))
            log.error("%s; retrying in %.1f s", self.spawn_error, self._respawn_delay)
            self._loop.call_later(self._respawn_delay, self._respawn)
        else:
            self.spawn_error = None

    def _readable(self, worker: Worker) -> None:
        try:
            message = worker.conn.recv()
        except (EOFError, OSError):
            # The pipe closes a moment before the process exits: its sentinel ends it, so
            # the event loop never waits for an exit here.
            self._loop.remove_reader(worker.conn.fileno())
            return
        if isinstance(message, Ready):
            worker.ready = True
            self._respawn_delay = 0.0
        self._on_message(worker, message)

    def _exited(self, worker: Worker) -> None:
        if worker.gone:
            return
        worker.gone = True
        for handle in worker.timers:
            handle.cancel()
        self._loop.remove_reader(worker.conn.fileno())
        self._loop.remove_reader(worker.process.sentinel)
        # Only the sentinel calls this: the process is exiting, so the join waits at most
        # for the kernel to finish that (a zero timeout could miss the exit code).
        worker.process.join(timeout=1)
        worker.conn.close()
        self.workers.remove(worker)
        if not self._closing:
            if not worker.ready:
                self._respawn_delay = min(30.0, max(0.5, 2 * self._respawn_delay))
            log.warning("worker pid %s exited with code %s; replacing it in %.1f s",
                        worker.process.pid, worker.process.exitcode, self._respawn_delay)
            self._loop.call_later(self._respawn_delay, self._respawn)
        self._on_death(worker)

    def idle_worker(self) -> Worker | None:
        return next((w for w in self.workers if w.idle), None)

    @property
    def idle(self) -> int:
        return sum(1 for w in self.workers if w.idle)

    def run(self, worker: Worker, task: Task) -> None:
        worker.job_id = task.job_id
        worker.cancel.clear()  # before sending: a cancel from now on reaches this task
        worker.conn.send(task)

    def kill(self, worker: Worker) -> None:
        """End the worker's process now (past a time limit or a cancel's grace)."""
        worker.stopping = True
        worker.process.kill()

    def finish(self, worker: Worker) -> None:
        """The worker's job is over: drop its timers; during shutdown, let it exit."""
        worker.job_id = None
        for handle in worker.timers:
            handle.cancel()
        worker.timers.clear()
        if self._closing and not worker.gone:
            worker.stopping = True
            with contextlib.suppress(OSError):
                worker.conn.send(Stop())

    def later(self, worker: Worker, delay: float, fn: Callable[[], None]) -> None:
        """Run ``fn`` after ``delay`` unless the worker has died by then."""
        worker.timers.append(self._loop.call_later(delay, fn))

    @property
    def busy(self) -> int:
        return sum(1 for w in self.workers if w.job_id is not None)

    @property
    def ready(self) -> int:
        return sum(1 for w in self.workers if w.ready and not w.gone)

    def begin_close(self) -> None:
        """Stop replacing workers and let idle ones exit; busy ones carry on."""
        self._closing = True
        for w in list(self.workers):
            if w.job_id is None:
                w.stopping = True
                with contextlib.suppress(OSError):
                    w.conn.send(Stop())

    async def close(self, grace: float, *, cancel: bool = True) -> None:
        """Stop idle workers at once, give busy ones ``grace`` seconds, then kill."""
        self.begin_close()
        if cancel:
            for w in self.workers:
                w.cancel.set()
        deadline = self._loop.time() + grace
        while self.workers and self._loop.time() < deadline:
            await asyncio.sleep(0.05)
        for w in list(self.workers):
            self.kill(w)
        while self.workers:
            await asyncio.sleep(0.01)
