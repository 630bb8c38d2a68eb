"""uvicorn's httptools protocol with a deadline and a size cap for each request head, so that
idle, trickling and endless heads are closed instead of held open and buffered for ever."""

from __future__ import annotations

import asyncio

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol


class GuardedHttpTools(HttpToolsProtocol):
    """Close a connection whose next request head has not fully arrived ``head_timeout_s``
    after the connection opened or its first byte came (uvicorn's keep-alive timer covers
    the silence between requests but stops at the first byte), and answer 400 to a head
    still arriving past ``max_head_bytes`` (llhttp itself would collect it without end; a
    head that arrives whole in one read is measured by the HeaderLimit middleware)."""

    head_timeout_s = 10.0
    max_head_bytes = 16_384
    _head_timer: asyncio.TimerHandle | None = None
    # Between two requests, from the end of a response until the next head is complete.
    _awaiting_head = True
    _head_bytes = 0  # of the head that reads so far have left incomplete
    _progress = 0  # heads completed and body pieces parsed, to tell a read's bytes apart

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm_head_timer()

    def data_received(self, data: bytes) -> None:
        progress = self._progress
        super().data_received(data)
        if self.transport.is_closing():
            return
        if progress == self._progress:  # no head completed and no body came: all head
            self._head_bytes += len(data)
            if self._head_bytes > self.max_head_bytes:
                self._cancel_head_timer()
                self.send_400_response("Request head too large.")
                return
        if self._awaiting_head and self._head_timer is None:
            self._arm_head_timer()

    def on_headers_complete(self) -> None:
        self._progress += 1
        self._awaiting_head, self._head_bytes = False, 0
        self._cancel_head_timer()
        super().on_headers_complete()

    def on_body(self, body: bytes) -> None:
        self._progress += 1
        super().on_body(body)

    def on_response_complete(self) -> None:
        # The keep-alive timer watches the idle time from here; a pipelined request's head
        # is complete already.
        self._cancel_head_timer()
        self._awaiting_head = not self.pipeline
        super().on_response_complete()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel_head_timer()
        super().connection_lost(exc)

    def _arm_head_timer(self) -> None:
        self._cancel_head_timer()
        self._head_timer = self.loop.call_later(self.head_timeout_s, self._head_expired)

    def _cancel_head_timer(self) -> None:
        if self._head_timer is not None:
            self._head_timer.cancel()
            self._head_timer = None

    def _head_expired(self) -> None:
        self._head_timer = None
        if self._awaiting_head and not self.transport.is_closing():
            self.transport.close()


def guarded_protocol(head_timeout_s: float, max_head_bytes: int) -> type[GuardedHttpTools]:
    """The protocol class for ``uvicorn.Config(http=...)`` with these head limits."""
    return type("GuardedHttpTools", (GuardedHttpTools,),
                {"head_timeout_s": head_timeout_s, "max_head_bytes": max_head_bytes})
