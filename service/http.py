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
    head that arrives whole in one read is measured by the HeaderLimit middleware). A read
    that ends one request and starts the next counts whole towards the next head."""

    head_timeout_s = 10.0
    max_head_bytes = 16_384
    _head_timer: asyncio.TimerHandle | None = None
    # From the end of a request and its response until the next head is complete.
    _awaiting_head = True
    _in_head = False  # between a message's first byte and its head's end
    _between = True  # the parser is between two requests (read to the end of the last)
    _head_bytes = 0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._arm_head_timer()

    def data_received(self, data: bytes) -> None:
        in_head, between = self._in_head, self._between
        super().data_received(data)
        if self.transport.is_closing():
            return
        if self._in_head and (in_head or between):  # the read went into a head still open
            self._head_bytes += len(data)
            if self._head_bytes > self.max_head_bytes:
                self._cancel_head_timer()
                if self.cycle is not None and not self.cycle.response_complete:
                    self.transport.close()  # a pipelined head behind an answer under way
                else:
                    self.send_400_response("Request head too large.")
                return
        if self._awaiting_head and self._head_timer is None:
            self._arm_head_timer()

    def on_message_begin(self) -> None:
        self._in_head, self._between, self._head_bytes = True, False, 0
        super().on_message_begin()

    def on_headers_complete(self) -> None:
        self._in_head = self._awaiting_head = False
        self._cancel_head_timer()
        super().on_headers_complete()

    def on_message_complete(self) -> None:
        self._between = True
        super().on_message_complete()
        if self.cycle.response_complete and not self.pipeline:
            # Answered before its body had all come (a 401, a 429): the next head is
            # awaited from now on.
            self._awaiting_head = True
            self._arm_head_timer()

    def on_response_complete(self) -> None:
        # The keep-alive timer watches the idle time from here. A request still sending its
        # body is not awaiting a head, nor is a pipelined one whose head is complete.
        self._cancel_head_timer()
        self._awaiting_head = self._between and not self.pipeline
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
