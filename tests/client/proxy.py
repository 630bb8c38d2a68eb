"""A loopback TCP proxy that cuts event-stream connections short, to test resumption."""

from __future__ import annotations

import contextlib
import socket
import threading


class DroppingProxy:
    """Forwards 127.0.0.1:port to ``upstream``; the first ``drops`` connections whose request
    asks for an event stream are closed after ``after_bytes`` bytes of the response."""

    def __init__(self, upstream: tuple[str, int], drops: int, after_bytes: int) -> None:
        self.upstream, self.drops, self.after_bytes = upstream, drops, after_bytes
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
                if budget is not None:
                    data = data[:budget]
                    state["budget"] = budget - len(data)
                client.sendall(data)
                if state["budget"] == 0:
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
                            state["budget"] = self.after_bytes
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
