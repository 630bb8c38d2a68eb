"""A loopback TCP proxy that cuts event-stream connections short, or stalls them, to test
resumption."""

from __future__ import annotations

import contextlib
import socket
import threading


class DroppingProxy:
    """Forwards 127.0.0.1:port to ``upstream``; the first ``drops`` connections whose request
    asks for an event stream are closed after ``after_bytes`` bytes of the response. With
    ``stall_after_events``, such a connection instead stops forwarding, and stays open,
    once the response has carried that many events (their blank lines counted)."""

    def __init__(self, upstream: tuple[str, int], drops: int, after_bytes: int = 0,
                 stall_after_events: int | None = None) -> None:
        self.upstream, self.drops, self.after_bytes = upstream, drops, after_bytes
        self.stall_after_events = stall_after_events
        self.dropped = 0
        self._lock = threading.Lock()
        self._server = socket.create_server(("127.0.0.1", 0))
        self.port = self._server.getsockname()[1]
        self._stop = threading.Event()
        threading.Thread(target=self._accept, daemon=True).start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def close(self) -> None:
        self._stop.set()
        self._server.close()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client: socket.socket) -> None:
        upstream = socket.create_connection(self.upstream)
        # Keep-alive lets one connection carry a POST and then the event stream, so every
        # request is inspected, and counting starts at the stream's request.
        state = {"budget": None}
        threading.Thread(target=self._requests, args=(client, upstream, state),
                         daemon=True).start()
        try:
            while True:
                data = upstream.recv(65536)
                if not data:
                    break
                budget = state["budget"]
                if budget is not None and self.stall_after_events is not None:
                    events = data.count(b"\n\n")
                    if events >= budget:
                        data = data[:_nth(data, b"\n\n", budget) + 2]
                    state["budget"] = budget - events
                elif budget is not None:
                    data = data[:budget]
                    state["budget"] = budget - len(data)
                client.sendall(data)
                if state["budget"] is not None and state["budget"] <= 0:
                    if self.stall_after_events is not None:
                        self._stop.wait()  # open, silent, until the proxy closes
                    break
        except OSError:
            pass
        self._close(client, upstream)

    def _requests(self, client: socket.socket, upstream: socket.socket, state: dict) -> None:
        try:
            while True:
                data = client.recv(65536)
                if not data:
                    break
                if b"/events" in data and data.startswith(b"GET"):
                    with self._lock:
                        if self.dropped < self.drops:
                            self.dropped += 1
                            state["budget"] = (self.after_bytes if self.stall_after_events
                                               is None else self.stall_after_events)
                upstream.sendall(data)
        except OSError:
            pass
        self._close(client, upstream)

    @staticmethod
    def _close(*sockets: socket.socket) -> None:
        for s in sockets:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()


def _nth(data: bytes, sep: bytes, n: int) -> int:
    """Where the ``n``-th ``sep`` in ``data`` starts."""
    at = -1
    for _ in range(n):
        at = data.index(sep, at + 1)
    return at
