"""An in-memory replayable event log: late subscribers and resumptions see every event, once."""

from __future__ import annotations

import asyncio

from service.store import LoggedEvent


class EventLog:
    """Append-only; event ids are 1, 2, 3, ... so ``after(last_id)`` is a slice."""

    def __init__(self) -> None:
        self._events: list[LoggedEvent] = []
        self._changed = asyncio.Event()
        self.closed = False
        self.bytes = 0

    def append(self, event: str, text: str, *, final: bool = False) -> int:
        if self.closed:
            return 0
        logged = LoggedEvent(len(self._events) + 1, event, text)
        self._events.append(logged)
        self.bytes += len(text)
        self.closed = final
        self._changed.set()
        self._changed = asyncio.Event()
        return logged.id

    @property
    def last_id(self) -> int:
        return len(self._events)

    async def after(self, last_id: int, timeout: float) -> tuple[list[LoggedEvent], bool]:
        changed, closed = self._changed, self.closed
        if last_id >= len(self._events) and not closed:
            try:
                await asyncio.wait_for(changed.wait(), timeout)
            except TimeoutError:
                return [], False
            closed = self.closed
        events = self._events[max(0, last_id):]
        return events, closed
