"""The embedded mode's queue: a deque in this process, handed out to the local pool."""

from __future__ import annotations

import asyncio
from collections import Counter, deque
from collections.abc import AsyncIterator

from service.queue import Admission, Claim, NodeBeat


class MemoryQueue:
    def __init__(self) -> None:
        self._waiting: deque[Claim] = deque()
        self._per_client: Counter[str] = Counter()
        self._changed = asyncio.Event()
        self._subscribers: list[asyncio.Queue[str]] = []
        self._durations: deque[float] = deque(maxlen=50)
        self._beats: dict[str, NodeBeat] = {}

    async def put(self, job_id: str, client: str, limit: int, client_limit: int) -> Admission:
        if len(self._waiting) >= limit:
            return "full"
        if self._per_client[client] >= client_limit:
            return "client_full"
        self._waiting.append(Claim(job_id, client))
        self._per_client[client] += 1
        self._changed.set()
        return "queued"

    async def withdraw(self, job_id: str, client: str) -> bool:
        try:
            self._waiting.remove(Claim(job_id, client))
        except ValueError:
            return False
        self._per_client[client] -= 1
        return True

    async def take(self, node: str, timeout: float) -> Claim | None:
        if not self._waiting:
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), timeout)
            except TimeoutError:
                return None
        if not self._waiting:
            return None
        claim = self._waiting.popleft()
        self._per_client[claim.client] -= 1
        return claim

    async def done(self, claim: Claim) -> None:
        return None

    async def hand_back(self, claim: Claim) -> None:
        self._waiting.appendleft(Claim(claim.job_id, claim.client))
        self._per_client[claim.client] += 1
        self._changed.set()

    async def keep(self, node: str, claims: list[Claim], beat: NodeBeat) -> None:
        self._beats[node] = beat

    async def depth(self) -> int:
        return len(self._waiting)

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

    async def record_duration(self, seconds: float) -> None:
        self._durations.append(seconds)

    async def mean_duration(self) -> float | None:
        return sum(self._durations) / len(self._durations) if self._durations else None

    async def close(self) -> None:
        return None
