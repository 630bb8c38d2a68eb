"""A job's replayable event log: late subscribers and resumptions see every event, once."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass


@dataclass(frozen=True)
class LoggedEvent:
    id: int
    event: str
    data: dict


class EventLog:
    """Append-only; event ids are 1, 2, 3, ... so ``after(last_id)`` is a slice."""

    def __init__(self) -> None:
        self._events: list[LoggedEvent] = []
        self._changed = asyncio.Event()
        self.closed = False

    def append(self, event: str, data: dict, *, final: bool = False) -> LoggedEvent:
        if self.closed:
            raise RuntimeError("event log is closed")
        logged = LoggedEvent(len(self._events) + 1, event, data)
        self._events.append(logged)
        self.closed = final
        self._changed.set()
        self._changed = asyncio.Event()
        return logged

    @property
    def last_id(self) -> int:
        return len(self._events)

    async def after(self, last_id: int, timeout: float | None = None) -> list[LoggedEvent]:
        """Events with id > last_id; waits (up to ``timeout``) while there are none."""
        changed = self._changed
        if last_id >= len(self._events) and not self.closed:
            try:
                await asyncio.wait_for(changed.wait(), timeout)
            except TimeoutError:
                return []
        return self._events[max(0, last_id):]
