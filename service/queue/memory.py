"""The embedded mode's queue: per-client lines in this process, handed out to the local pool
so that the next free worker goes to the waiting client with the fewest running jobs, the
least recently served first among equals (round-robin)."""

from __future__ import annotations

import asyncio
import itertools
import time
from collections import Counter, deque
from collections.abc import AsyncIterator

from service.queue import Admission, Claim, Load, NodeBeat, Started, Wakeups, admission
from service.store import FINISHED, JobState, JobStore


class MemoryQueue:
    def __init__(self, store: JobStore) -> None:
        self._store = store
        # Each client's waiting jobs as (arrival number, job id): the number breaks ties
        # between equally served clients in arrival order.
        self._lines: dict[str, deque[tuple[int, str]]] = {}
        self._arrivals = itertools.count()
        self._waiting = 0
        self._running: Counter[str] = Counter()
        self._served: dict[str, int] = {}  # when each active client last got a worker
        self._turns = itertools.count()
        self._changed = asyncio.Event()
        self._subscribers: list[asyncio.Queue[str]] = []
        self._runs: deque[tuple[float, float]] = deque(maxlen=50)  # (seconds, work)
        self._work: dict[str, float] = {}  # of each job waiting or running
        self._beats: dict[str, NodeBeat] = {}
        self._rooms = Wakeups()  # held submissions: each slot that frees wakes one

    async def put(self, job_id: str, client: str, limit: int, client_limit: int,
                  reserve: int | None = None, work: float = 1.0) -> Admission:
        own = len(self._lines.get(client, ()))
        verdict = admission(self._waiting, own, limit, client_limit, reserve)
        if verdict != "queued":
            return verdict
        self._work[job_id] = work
        line = self._lines.setdefault(client, deque())
        line.append((next(self._arrivals), job_id))
        self._waiting += 1
        self._changed.set()
        return "queued"

    async def admit(self, job: JobState, limit: int, client_limit: int,
                    reserve: int | None = None) -> Admission:
        store = self._store
        # Nothing awaits between these steps in memory: a take sees the job kept and queued.
        # A job kept already was admitted before (the contract: an admission may be resent).
        if await store.get(job.id) is not None:
            return "queued"
        await store.add(job)
        verdict = await self.put(job.id, job.client, limit, client_limit, reserve, job.work)
        if verdict != "queued":
            await store.remove(job.id)
        return verdict

    async def withdraw(self, job_id: str, client: str) -> bool:
        line = self._lines.get(client, ())
        for entry in line:
            if entry[1] == job_id:
                line.remove(entry)
                self._work.pop(job_id, None)
                self._waiting -= 1
                self._drop_if_empty(client)
                self._rooms.wake_one()
                return True
        return False

    async def take(self, node: str, timeout: float) -> Claim | None:
        if not self._waiting:
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), timeout)
            except TimeoutError:
                return None
        if not self._waiting:
            return None
        client = min(self._lines, key=lambda c: (self._running[c], self._served.get(c, -1),
                                                 self._lines[c][0][0]))
        _, job_id = self._lines[client].popleft()
        self._waiting -= 1
        self._drop_if_empty(client)
        self._running[client] += 1
        self._served[client] = next(self._turns)
        self._rooms.wake_one()
        return Claim(job_id, client)

    async def start(self, node: str, timeout: float) -> Started | None:
        claim = await self.take(node, timeout)
        if claim is None:
            return None
        job = await self._store.get(claim.job_id)
        if job is not None and job.status not in FINISHED:
            job.status, job.started, job.attempts = "running", time.time(), job.attempts + 1
            await self._store.update(job.id, status=job.status, started=job.started,
                                     attempts=job.attempts)
        return Started(claim, job)

    async def room(self, timeout: float) -> None:
        await self._rooms.wait(timeout)

    def _drop_if_empty(self, client: str) -> None:
        if not self._lines[client]:
            del self._lines[client]
            self._forget_if_idle(client)

    def _stopped(self, client: str) -> None:
        self._running[client] -= 1
        if self._running[client] <= 0:
            del self._running[client]
            self._forget_if_idle(client)

    def _forget_if_idle(self, client: str) -> None:
        """A client with nothing waiting or running keeps no state here."""
        if client not in self._lines and client not in self._running:
            self._served.pop(client, None)

    async def done(self, claim: Claim, busy_s: float | None = None) -> None:
        work = self._work.pop(claim.job_id, 1.0)
        if busy_s is not None:
            self._runs.append((busy_s, work))
        self._stopped(claim.client)

    async def hand_back(self, claim: Claim) -> None:
        self._stopped(claim.client)
        self._lines.setdefault(claim.client, deque()).appendleft((-1, claim.job_id))
        self._waiting += 1
        self._changed.set()

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        self._beats[node] = beat

    async def depth(self) -> int:
        return self._waiting

    async def live_workers(self) -> tuple[int, int]:
        beats = self._beats.values()
        return sum(b.processes for b in beats), sum(b.busy for b in beats)

    async def cancel(self, job_id: str) -> None:
        for subscriber in self._subscribers:
            subscriber.put_nowait(job_id)

    async def cancels(self) -> AsyncIterator[str]:
        subscriber: asyncio.Queue[str] = asyncio.Queue()
        self._subscribers.append(subscriber)
        try:
            while True:
                yield await subscriber.get()
        finally:
            self._subscribers.remove(subscriber)

    async def record_duration(self, seconds: float, work: float = 1.0) -> None:
        self._runs.append((seconds, work))

    async def load(self) -> Load:
        queued = sum(self._work.get(job_id, 1.0) for line in self._lines.values()
                     for _, job_id in line)
        per_work = (sum(s for s, _ in self._runs) / sum(w for _, w in self._runs)
                    if self._runs else None)
        workers, _ = await self.live_workers()
        return Load(self._waiting, queued, per_work, workers)

    async def close(self) -> None:
        return None
