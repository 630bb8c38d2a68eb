"""The embedded mode's queue: a deque in this process, handed out to the local pool."""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import AsyncIterator

from service.queue import Claim, NodeBeat


class MemoryQueue:
    def __init__(self) -> None:
        self._waiting: deque[str] = deque()
        self._changed = asyncio.Event()
        self._subscribers: list[asyncio.Queue[str]] = []
        self._durations: deque[float] = deque(maxlen=50)
        self._beats: dict[str, NodeBeat] = {}

    async def put(self, job_id: str, limit: int) -> bool:
        if len(self._waiting) >= limit:
            return False
        self._waiting.append(job_id)
        self._changed.set()
        return True

    async def withdraw(self, job_id: str) -> bool:
        try:
            self._waiting.remove(job_id)
        except ValueError:
            return False
        return True

    async def take(self, node: str, timeout: float) -> Claim | None:
        if not self._waiting:
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), timeout)
            except TimeoutError:
                return None
        return Claim(self._waiting.popleft()) if self._waiting else None

    async def done(self, claim: Claim) -> None:
        return None

    async def hand_back(self, claim: Claim) -> None:
        self._waiting.appendleft(claim.job_id)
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
