"""An in-memory replayable event log: late subscribers and resumptions see every event, once."""

from __future__ import annotations

import asyncio
from collections import deque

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

    @property
    def last_text(self) -> str:
        return self._events[-1].text if self._events else ""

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


class Feed:
    """A client's feed of events (GET /v1/events), keeping the ``cap`` latest; ids are
    given by the store and increase, so a resumption after a long gap gets what is left,
    and a feed begun again after ``start`` never repeats an id."""

    def __init__(self, cap: int, start: int = 0) -> None:
        self._events: deque[LoggedEvent] = deque(maxlen=cap)
        self._changed = asyncio.Event()
        self.last_id = start

    def __len__(self) -> int:
        return len(self._events)

    def append(self, event_id: int, event: str, text: str) -> int:
        self.last_id = event_id
        self._events.append(LoggedEvent(event_id, event, text))
        self._changed.set()
        self._changed = asyncio.Event()
        return self.last_id

    async def after(self, last_id: int, timeout: float) -> list[LoggedEvent]:
        changed = self._changed
        # Nothing newer than ``last_id`` kept: wait, also when ``last_id`` lies below where
        # a feed begun again starts (returning at once would spin its stream's loop).
        if not self._events or self._events[-1].id <= last_id:
            try:
                await asyncio.wait_for(changed.wait(), timeout)
            except TimeoutError:
                return []
        return [e for e in self._events if e.id > last_id]
