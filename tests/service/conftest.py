"""Service fixtures: the app in-process over httpx, and real uvicorn servers on loopback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass

import httpx
import pytest

from service.app import create_app
from service.settings import ServiceSettings


@pytest.fixture(scope="session")
def anyio_backend() -> str:
    return "asyncio"


@pytest.fixture(scope="session")
async def client(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """One app with its real process pool for the whole session, driven over ASGI."""
    app = create_app(ServiceSettings(workers=2, max_queue=8, max_body_bytes=200_000,
                                     max_obstacles=500, sync_budget=2_000_000))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c


async def wait_ready(c: httpx.AsyncClient, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (await c.get("/readyz")).status_code == 200:
            return
        await _sleep(0.05)
    raise TimeoutError("service never became ready")


async def _sleep(seconds: float) -> None:
    import anyio

    await anyio.sleep(seconds)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LiveServer:
    process: subprocess.Popen
    url: str

    def worker_pids(self) -> list[int]:
        """The server's worker processes (spawned interpreters, not the resource tracker)."""
        pids = []
        for entry in os.listdir("/proc"):
            try:
                with open(f"/proc/{entry}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                with open(f"/proc/{entry}/cmdline", "rb") as f:
                    cmdline = f.read()
            except (OSError, ValueError, IndexError):
                continue
            if ppid == self.process.pid and b"spawn_main" in cmdline:
                pids.append(int(entry))
        return pids


def start_server(**env: str) -> LiveServer:
    port = free_port()
    environ = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
               "PLANNER_LOG_LEVEL": "warning", **env}
    process = subprocess.Popen([sys.executable, "-m", "service"], env=environ)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return LiveServer(process, url)
        except httpx.TransportError:
            pass
        if process.poll() is not None:
            raise RuntimeError(f"server exited with {process.returncode}")
        time.sleep(0.1)
    process.kill()
    raise TimeoutError("live server never became ready")


def stop_server(server: LiveServer) -> None:
    if server.process.poll() is None:
        server.process.terminate()
        try:
            server.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.process.kill()
            server.process.wait()


@pytest.fixture(scope="session")
def live() -> Iterator[LiveServer]:
    """A real uvicorn on a loopback port with two workers, shared by the stream tests."""
    server = start_server(PLANNER_WORKERS="2", PLANNER_PROGRESS_INTERVAL_S="0.02")
    yield server
    stop_server(server)


@pytest.fixture
def lone_server() -> Iterator[LiveServer]:
    """A one-worker server of a test's own, for tests that kill workers or shut it down."""
    server = start_server(PLANNER_WORKERS="1", PLANNER_SHUTDOWN_GRACE_S="3")
    yield server
    stop_server(server)
